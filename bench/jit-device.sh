#!/bin/sh
# jit-device.sh - what helper jit's device call runs (compiled tapes), from
# the repository root, with everything in $C (default .dev/jit, filled by
# bench/jit-carry.sh): STAGES among prebuild, brute, tests, tiled2, outline,
# compile (default: prebuild brute tests tiled2). Logs and CSV files go to
# $OUT.
#   prebuild the tiled modules into $C/tcache2, in the background (nice)
#   tests    test-cuda-jit (also under compute-sanitizer memcheck) and
#            test-codegen (generated CUDA against a CUDA interpreter)
#   brute    bench/gpu-brute on every shared model: NVRTC compile, first and
#            steady frame of the compiled brute force, libmpr's CUDA backend
#            beside it, the check against the CPU backend, and the one-level
#            compiled hierarchy (tiled; modules from the carried cache)
#   tiled2   after the prebuild: one and two levels of compiled hierarchy
#            (k_tiles*, k_subtiles*, k_guided*) on every model
#   outline  the tiled hierarchy with outlined interval rules (text, prospero,
#            gears-2d)
#   compile  NVRTC times of every generated variant, one process per model
C=${C:-.dev/jit}
OUT=${OUT:-/tmp/out}
mkdir -p "$OUT"
export LD_LIBRARY_PATH="$PWD/$C/lib:/usr/local/cuda/lib64${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
M=$C/models
D2="text prospero gears-2d"
D3="architecture gears-3d bear colonnade"
args() { for m in $D2; do printf ' -2 %s/%s.vm' "$M" "$m"; done; for m in $D3; do printf ' -3 %s/%s.vm' "$M" "$m"; done; }
stages=${*:-prebuild brute tests tiled2}
nvidia-smi --query-gpu=name,driver_version,clocks.sm,clocks.max.sm,clocks.mem,temperature.gpu,power.draw --format=csv > "$OUT/gpu.txt" 2>&1
cat "$OUT/gpu.txt"
ls /usr/local/cuda/lib64/libnvrtc.so* 2>&1 | head -3
uptime
N=$C/new          # binaries of the current code, when $C holds an older build too
[ -x "$N/gpu-brute" ] || N=$C
for s in $stages; do
    t0=$(date +%s)
    case $s in
    prebuild)
        # The modules of the tiled stages, compiled at low priority in the
        # background (one process per model) while the timed stages run.
        mkdir -p "$C/tcache2"
        for m in $D2; do nice -n 19 "$N/gpu-brute" --prebuild --tiled "$C/tcache2" -2 "$M/$m.vm" > "$OUT/prebuild-$m.txt" 2>&1 & done
        for m in $D3; do nice -n 19 "$N/gpu-brute" --prebuild --tiled "$C/tcache2" -3 "$M/$m.vm" > "$OUT/prebuild-$m.txt" 2>&1 & done ;;
    tiled2)
        wait
        cat "$OUT"/prebuild-*.txt
        timeout 150 "$N/gpu-brute" -r 20 --no-check --no-libmpr --tiled "$C/tcache2" --s2 1024,4096 --s3 512,1024 \
            --t2 8,16 --t3 8 --l2 64,8,32,8 --l3 32,8,64,8 --csv "$OUT/tiled2.csv" $(args) > "$OUT/tiled2.log" 2>&1
        echo "gpu-brute tiled2 rc=$?"
        grep -v 'brute:' "$OUT/tiled2.log" ;;
    tests)
        timeout 60 "$N/test-cuda-jit" > "$OUT/test-cuda-jit.log" 2>&1
        echo "test-cuda-jit rc=$? ok=$(grep -c '^ok' "$OUT/test-cuda-jit.log") not-ok=$(grep -c '^not ok' "$OUT/test-cuda-jit.log")"
        grep -A3 '^not ok' "$OUT/test-cuda-jit.log" | head -20
        timeout 60 compute-sanitizer --tool memcheck --error-exitcode 9 "$N/test-cuda-jit" > "$OUT/sanitize-jit.log" 2>&1
        echo "memcheck test-cuda-jit rc=$? $(grep 'ERROR SUMMARY' "$OUT/sanitize-jit.log")"
        MPR_MODELS=$M timeout 120 "$N/test-codegen" > "$OUT/test-codegen.log" 2>&1
        echo "test-codegen rc=$? ok=$(grep -c '^ok' "$OUT/test-codegen.log") not-ok=$(grep -c '^not ok' "$OUT/test-codegen.log")"
        grep -A3 '^not ok' "$OUT/test-codegen.log" | head -30
        grep -E 'CUDA: NVRTC|^# ' "$OUT/test-codegen.log" | head -8 ;;
    brute)
        timeout 300 "$C/gpu-brute" -r 20 --tiled "$C/tcache" --csv "$OUT/brute.csv" $(args) > "$OUT/brute.log" 2>&1
        echo "gpu-brute rc=$?"
        cat "$OUT/brute.log" ;;
    outline)
        timeout 90 "$C/gpu-brute" -r 20 --no-check --no-libmpr --tiled "$C/tcache" --tiled-outline --s2 1024,4096 \
            --csv "$OUT/outline.csv" -2 "$M/text.vm" -2 "$M/prospero.vm" -2 "$M/gears-2d.vm" > "$OUT/outline.log" 2>&1
        echo "gpu-brute outline rc=$?"
        grep -v 'brute:' "$OUT/outline.log" ;;
    compile)
        for m in $D2 $D3; do
            timeout 150 "$C/gpu-brute" --compile-only -2 "$M/$m.vm" > "$OUT/compile-$m.txt" 2>&1 &
        done
        wait
        head -3 "$OUT/compile-text.txt"
        for m in $D2 $D3; do tail -n +4 "$OUT/compile-$m.txt"; done ;;
    esac
    echo "== stage $s: $(( $(date +%s) - t0 )) s"
done
