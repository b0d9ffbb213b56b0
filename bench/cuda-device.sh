#!/bin/sh
# cuda-device.sh - what one device-machine call runs, from the repository
# root: STAGES among test, sanitize, bench (default all). Binaries, the
# libraries they need and the models travel in .device-carry/ (built here
# by bench/cuda-carry.sh); logs go to $OUT. Stages: test, sanitize[-TOOL],
# prof (ncu per-kernel times), bench, bench-CASES (cuda-bench's
# model:dims:size list). bench/gpu-device.sh runs both CUDA backends.
C=.device-carry
OUT=${OUT:-/tmp/out}
mkdir -p "$OUT"
export LD_LIBRARY_PATH="$PWD/$C/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
export MPR_MODELS="$PWD/$C/models"
stages=${*:-test sanitize bench}
nvidia-smi --query-gpu=name,driver_version,clocks.sm,clocks.max.sm,clocks.mem,temperature.gpu,power.draw --format=csv > "$OUT/gpu.txt" 2>&1
cat "$OUT/gpu.txt"
for s in $stages; do
    case $s in
    test)
        timeout 300 "$C/test-cuda" > "$OUT/test.log" 2>&1
        echo "test-cuda rc=$? ok=$(grep -c '^ok' "$OUT/test.log") not-ok=$(grep -c '^not ok' "$OUT/test.log")"
        grep -A3 '^not ok' "$OUT/test.log" | head -60
        grep '^# ' "$OUT/test.log" | head -40 ;;
    sanitize|sanitize-*)
        tools="memcheck racecheck synccheck"
        [ "$s" != sanitize ] && tools=${s#sanitize-}
        for tool in $tools; do
            MPR_CUDA_TEST_QUICK=1 timeout 300 compute-sanitizer --tool $tool --error-exitcode 9 \
                "$C/test-cuda" > "$OUT/sanitize-$tool.log" 2>&1
            echo "compute-sanitizer $tool rc=$? $(grep -E 'ERROR SUMMARY|RACECHECK SUMMARY' "$OUT/sanitize-$tool.log" | tr '\n' ' ')"
            grep -m3 -B2 -A12 'Invalid\|Race\|Barrier\|Error' "$OUT/sanitize-$tool.log" | head -40
        done ;;
    prof)
        # Per-kernel device times (Nsight Compute) of 2 frames of mpr-render.
        p() { n=$1; shift; echo "== $*"
              ncu --metrics gpu__time_duration.sum --csv "$C/mpr-render" -B cuda "$@" 2>&1 |
                  grep '^"' | awk -F'","' 'NR > 1 { print $5 "\t" $NF }' |
                  sed 's/"//g; s/(cu_params[^\t]*//' | tail -"$n"; }
        M=$MPR_MODELS
        p 4 -r 2 -s 256 $M/text.vm
        p 4 -r 2 -s 1024 $M/text.vm
        p 4 -r 2 -s 4096 $M/text.vm
        for m in architecture bear gears-3d; do
            p 7 -r 2 -3 -s 1024 -p 0.3 -m normals $M/$m.vm
        done ;;
    bench)
        timeout 420 "$C/cuda-bench" cuda "$MPR_MODELS" 100 all "" "$OUT/bench.csv" > "$OUT/bench.log" 2>&1
        echo "cuda-bench rc=$?"
        cat "$OUT/bench.log" ;;
    bench-*)
        timeout 420 "$C/cuda-bench" cuda "$MPR_MODELS" 100 "${s#bench-}" "" "$OUT/bench-${s#bench-}.csv" > "$OUT/bench-${s#bench-}.log" 2>&1
        echo "cuda-bench ${s#bench-} rc=$?"
        cat "$OUT/bench-${s#bench-}.log" ;;
    esac
done
