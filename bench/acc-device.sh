#!/bin/sh
# acc-device.sh [STAGES] - one device-machine call for issue 17 (the GPU
# accuracy trade, opencl-gp on NVIDIA's OpenCL, PoCL 5), run from the
# checkout's root with everything in $C (default .dev/acc, filled by
# bench/acc-carry.sh). Logs go to $L and are packed into $OUT/logs.tgz after
# every stage; the summary is the end of the output.
# Stages (default: env nv trade pocl bench):
#   env    card, driver, OpenCL platforms (cl-diag -l)
#   nv     opencl-gp on NVIDIA's OpenCL driver (tuning nvidia=1, sync=1:
#          a failure names its step), one process per trial (bench/cl-diag):
#          a 64^2 brute force (the points kernel only), text 256^2, gears-3d
#          128^3, each for the variants $NV_VARIANTS (tunings / compiler
#          options); the first variant under which every trial is OK is
#          written to $L/nv-variant and used by `bench`; then the six models
#          at 256 in every mode with that variant, against the CPU
#   pocl   the device machine's PoCL alone (its compiler aborts on one of
#          the kernels): opencl-gp and opencl frames one process each, with
#          PoCL's debug log (the last kernel it prepared before an abort),
#          then the same with POCL_WORK_GROUP_METHOD=cbs and with the
#          pipeline's uniform-barrier variant
#          (test-extremes runs beside it, OpenCL hidden: the offset and
#          domain-edge cases on cuda and cuda-gp)
#   trade  bench/accuracy/run --backend $ACC_BACKEND (default cuda-gp): the
#          precision modes on the card against the cached f64 references
#          ($C/refs, computed on the development machine), and against the
#          CPU backend's images; the GPU offset series 10 .. 1e7
#   nv2    after the fix (dynamic group memory declared uint4): bear f64
#          (group memory bound), larger frames, and the old declaration
#          (-DMPR__GP_SMEM_BYTES=1), which should fault
#   tests  test-opencl-gp, test-backends, test-api, test-extremes against
#          NVIDIA's OpenCL, cuda and cuda-gp; beside them PoCL 5.0 with the
#          points kernel's barrier-free variant (-DMPR__GP_POINTS_SERIAL=1)
#   bench  cuda-bench side by side: cuda-gp, opencl-gp, opencl and cuda,
#          every shared model at 1024^2 / 1024^3, $FRAMES frames, each
#          backend in its own process
C=${C:-.dev/acc}
OUT=${OUT:-/tmp/out}
L=${L:-/tmp/acc-logs}
mkdir -p "$OUT" "$L"
C=$(cd "$C" && pwd)
M=$C/models
FRAMES=${FRAMES:-20}
export MPR_MODELS=$M
LIBS=$C/lib:/usr/local/cuda/lib64
new() { LD_LIBRARY_PATH=$C/new:$LIBS "$@"; }
pack() { (cd "$L" && tar czf "$OUT/logs.tgz" .) 2>/dev/null; }
# NVIDIA's OpenCL driver, when the machine has one but no ICD file for it;
# a folder with PoCL's ICD files alone for the pocl stage.
ocl=$(ls /usr/lib/x86_64-linux-gnu/libnvidia-opencl.so* /usr/local/nvidia/lib64/libnvidia-opencl.so* /usr/lib64/libnvidia-opencl.so* 2>/dev/null | head -1)
mkdir -p /tmp/icd-nv /tmp/icd-pocl
[ -n "$ocl" ] && echo "$ocl" > /tmp/icd-nv/nvidia.icd
for f in /etc/OpenCL/vendors/*; do
    [ -f "$f" ] || continue
    if grep -qi nvidia "$f"; then cp "$f" /tmp/icd-nv/; else cp "$f" /tmp/icd-pocl/; fi
done
NV_VARIANTS=${NV_VARIANTS:-"|;params=1|;space=1|;params=1,space=1|;|-cl-opt-disable;params=1|-DMPR__GP_UNIFORM_BARRIERS=1"}
stages=${*:-env nv trade pocl bench}
T0=$(date +%s)
for s in $stages; do
    t0=$(date +%s)
    case $s in
    env)
        nvidia-smi --query-gpu=name,driver_version,memory.total,clocks.sm,clocks.max.sm,clocks.mem --format=csv | tee "$L/gpu.txt"
        { nproc; ls -l /etc/OpenCL/vendors /tmp/icd-nv /tmp/icd-pocl; echo "nvidia opencl: $ocl"; } > "$L/env.txt" 2>&1
        cat "$L/env.txt"
        OCL_ICD_VENDORS=/tmp/icd-nv new "$C/new/cl-diag" -l 2>&1 | tee "$L/backends-nv.txt"
        OCL_ICD_VENDORS=/tmp/icd-pocl new "$C/new/cl-diag" -l 2>&1 | tee "$L/backends-pocl.txt" ;;
    nv)
        [ -s /tmp/icd-nv/nvidia.icd ] || { echo "no NVIDIA OpenCL driver: nv skipped"; continue; }
        export OCL_ICD_VENDORS=/tmp/icd-nv
        rm -f "$L/nv-variant"
        echo "$NV_VARIANTS" | tr ';' '\n' > "$L/nv-variants.txt"
        i=0
        while IFS= read -r v; do
            i=$((i + 1))
            tun=${v%%|*}; cop=${v#*|}
            tn="nvidia=1,sync=1${tun:+,$tun}"
            ( new timeout 100 "$C/new/cl-diag" -m "$M" -T 60 "opencl-gp|$tn|$cop|circle:2:64:sound:brute" \
                  "opencl-gp|$tn|$cop|text:2:256" "opencl-gp|$tn|$cop|gears-3d:3:128" > "$L/nv-$i.txt" 2>&1 ) &
        done < "$L/nv-variants.txt"
        wait
        i=0
        while IFS= read -r v; do
            i=$((i + 1))
            echo "== variant $i [$v]"; cut -c1-400 "$L/nv-$i.txt"
            if [ ! -f "$L/nv-variant" ] && [ "$(grep -c ': OK' "$L/nv-$i.txt")" = 3 ]; then echo "$v" > "$L/nv-variant"; fi
        done < "$L/nv-variants.txt"
        if [ -f "$L/nv-variant" ]; then
            v=$(cat "$L/nv-variant"); tun=${v%%|*}; cop=${v#*|}
            echo "== working variant [$v]: the six models in every mode"
            t=""
            for sc in text:2:256 prospero:2:256 gears-2d:2:256 architecture:3:128 gears-3d:3:128 bear:3:128; do
                for m in sound fast f64; do t="$t opencl-gp|nvidia=1${tun:+,$tun}|$cop|$sc:$m"; done
            done
            new timeout 150 "$C/new/cl-diag" -m "$M" -T 60 $t > "$L/nv-models.txt" 2>&1
            cut -c1-300 "$L/nv-models.txt"
        else
            echo "no variant worked on NVIDIA's OpenCL" | tee -a "$L/summary.txt"
        fi
        unset OCL_ICD_VENDORS ;;
    pocl)
        # (beside it, CPU-bound too: test-extremes on cpu, cuda, cuda-gp:
        # the offsets and domain edges on the card, OpenCL hidden)
        ( OCL_ICD_VENDORS=/nonexistent new timeout 240 "$C/new/test-extremes" > "$L/test-extremes.log" 2>&1
          echo "test-extremes (OpenCL hidden) rc=$? ok=$(grep -c '^ok' "$L/test-extremes.log") not-ok=$(grep -c '^not ok' "$L/test-extremes.log")" > "$L/test-extremes.res" ) &
        export OCL_ICD_VENDORS=/tmp/icd-pocl
        # ptrial N ENV TRIAL: one trial in the background; its line, then
        # the last kernels PoCL prepared and any assertion, in pocl-N.res
        ptrial() {
            ( env $2 POCL_DEBUG=general POCL_KERNEL_CACHE=0 LD_LIBRARY_PATH=$C/new:$LIBS timeout 150 "$C/new/cl-diag" -m "$M" -T 140 "$3" \
                  > "$L/pocl-$1.txt" 2> "$L/pocl-$1.err"; echo "[$2] $(cat "$L/pocl-$1.txt")" > "$L/pocl-$1.res"
              echo "    last prepared: $(grep -o "Preparing kernel [a-z_0-9]*" "$L/pocl-$1.err" | tail -2 | tr '\n' ' ')" >> "$L/pocl-$1.res"
              grep -m1 "Assertion\|region_entry" "$L/pocl-$1.err" | sed 's/^/    /' >> "$L/pocl-$1.res" ) &
        }
        i=0
        for t in "opencl-gp|||circle:2:64:sound:brute" "opencl-gp|||text:2:128" "opencl-gp|||text:2:128:fast" \
                 "opencl-gp|||gears-3d:3:64" "opencl-gp|||gears-3d:3:64:sound:brute" "opencl-gp|||text:2:128:f64" \
                 "opencl-gp|space=1||text:2:128" "opencl|||text:2:128" "opencl|||gears-3d:3:64" "opencl|||text:2:128:fast"; do
            i=$((i + 1)); echo "$t" > "$L/pocl-$i.trial"; ptrial $i "" "$t"
        done
        wait
        # the trials that crashed, again with PoCL's other work-group method
        # and (the pipeline's) with its uniform-barrier variant
        n=$i
        for j in $(seq 1 $n); do
            grep -q "CRASH\|TIMEOUT" "$L/pocl-$j.res" || continue
            t=$(cat "$L/pocl-$j.trial")
            i=$((i + 1)); ptrial $i "POCL_WORK_GROUP_METHOD=cbs" "$t"
            case $t in opencl-gp*)
                i=$((i + 1)); ptrial $i "" "$(echo "$t" | sed 's/^\(opencl-gp|[^|]*\)|/\1|-DMPR__GP_UNIFORM_BARRIERS=1/')" ;;
            esac
        done
        wait
        for f in $(ls -v "$L"/pocl-*.res); do cut -c1-600 "$f"; done
        cat "$L/test-extremes.res" | tee -a "$L/summary.txt"; grep -A3 '^not ok' "$L/test-extremes.log" | head -20
        grep -c '^ok.*cuda-gp' "$L/test-extremes.log" | sed 's/^/test-extremes cuda-gp rows ok: /'
        rm -f "$L"/pocl-*.err
        unset OCL_ICD_VENDORS ;;
    nv2)
        # after the fix: the case that ran out of group memory, larger
        # frames, and the old byte declaration of group memory (the cause:
        # it should fault)
        [ -s /tmp/icd-nv/nvidia.icd ] || { echo "no NVIDIA OpenCL driver: nv2 skipped"; continue; }
        OCL_ICD_VENDORS=/tmp/icd-nv new timeout 120 "$C/new/cl-diag" -m "$M" -T 60 "opencl-gp|||bear:3:128:f64" \
            "opencl-gp|||text:2:1024" "opencl-gp|||bear:3:512:f64" "opencl-gp|||prospero:2:1024:f64" \
            "opencl-gp|sync=1|-DMPR__GP_SMEM_BYTES=1|circle:2:64:sound:brute" \
            "opencl-gp|sync=1|-DMPR__GP_SMEM_BYTES=1|text:2:256" > "$L/nv2.txt" 2>&1
        cut -c1-300 "$L/nv2.txt" ;;
    tests)
        # test binaries against NVIDIA's OpenCL (and cuda, cuda-gp); beside
        # them, PoCL 5.0 with the points kernel's barrier-free variant
        [ -s /tmp/icd-nv/nvidia.icd ] && export OCL_ICD_VENDORS=/tmp/icd-nv
        for t in test-opencl-gp test-backends test-api test-extremes; do
            ( new timeout 200 "$C/new/$t" > "$L/$t.log" 2>&1; echo $? > "$L/$t.rc" ) &
        done
        unset OCL_ICD_VENDORS
        i=100
        for t in "opencl-gp|||circle:2:64:sound:brute" "opencl-gp|||text:2:128" "opencl-gp|||text:2:128:fast" \
                 "opencl-gp|||gears-3d:3:64" "opencl-gp|||text:2:128:f64" "opencl-gp|space=1||text:2:128" "opencl-gp|||gears-3d:3:64:f64"; do
            i=$((i + 1))
            tt=$(echo "$t" | sed 's/^\(opencl-gp|[^|]*\)|/\1|-DMPR__GP_POINTS_SERIAL=1/')
            ( OCL_ICD_VENDORS=/tmp/icd-pocl POCL_DEBUG=general POCL_KERNEL_CACHE=0 LD_LIBRARY_PATH=$C/new:$LIBS timeout 150 \
                  "$C/new/cl-diag" -m "$M" -T 140 "$tt" > "$L/pocl-$i.txt" 2> "$L/pocl-$i.err"
              echo "[pocl 5] $(cat "$L/pocl-$i.txt")" > "$L/pocl-$i.res"
              echo "    last prepared: $(grep -o "Preparing kernel [a-z_0-9]*" "$L/pocl-$i.err" | tail -2 | tr '\n' ' ')" >> "$L/pocl-$i.res"
              grep -m1 "Assertion" "$L/pocl-$i.err" | sed 's/^/    /' >> "$L/pocl-$i.res"; rm -f "$L/pocl-$i.err" ) &
        done
        wait
        for t in test-opencl-gp test-backends test-api test-extremes; do
            echo "$t rc=$(cat "$L/$t.rc") ok=$(grep -c '^ok' "$L/$t.log") not-ok=$(grep -c '^not ok' "$L/$t.log") skip=$(grep -c '# SKIP' "$L/$t.log")" | tee -a "$L/summary.txt"
            grep -A3 '^not ok' "$L/$t.log" | head -16
        done
        grep -c '^ok.*opencl-gp' "$L/test-backends.log" | sed 's/^/test-backends opencl-gp rows ok: /'
        grep -c '^ok.*opencl-gp' "$L/test-extremes.log" | sed 's/^/test-extremes opencl-gp rows ok: /'
        grep '^# device\|^# .*NVIDIA' "$L/test-opencl-gp.log" | head -3
        for f in $(ls -v "$L"/pocl-1[0-9][0-9].res); do cut -c1-400 "$f"; done ;;
    trade)
        [ -s /tmp/icd-nv/nvidia.icd ] && export OCL_ICD_VENDORS=/tmp/icd-nv
        mkdir -p "$L/acc" /tmp/refs
        for f in "$C"/refs/*.gz; do [ -f "$f" ] && gzip -dc "$f" > "/tmp/refs/$(basename "$f" .gz)"; done
        ACC_RUNS=${ACC_RUNS:-5}
        export ACC_SIZES3D=${ACC_SIZES3D:-"128 256"}
        new timeout 300 sh "$C/accuracy-run" --backend "${ACC_BACKEND:-cuda-gp}" --trade "$C/new/trade" --models "$M" \
            --refs /tmp/refs --out "$L/acc" --threads 0 --runs "$ACC_RUNS" > "$L/trade.log" 2>&1
        echo "accuracy run ${ACC_BACKEND:-cuda-gp} rc=$?" | tee -a "$L/summary.txt"
        cat "$L/acc/"trade-*.md
        unset OCL_ICD_VENDORS ;;
    bench)
        [ -s /tmp/icd-nv/nvidia.icd ] && export OCL_ICD_VENDORS=/tmp/icd-nv
        cs=text:2:1024,prospero:2:1024,gears-2d:2:1024,architecture:3:1024,gears-3d:3:1024,bear:3:1024
        for b in cuda-gp opencl-gp opencl cuda; do
            tn=""
            chk=0; [ $b = opencl-gp ] && chk=1      # (images against the CPU: the new one only)
            MPR_BENCH_CHECK=$chk new timeout 150 "$C/new/cuda-bench" $b "$M" "$FRAMES" "$cs" "$tn" "$L/bench-$b.csv" > "$L/bench-$b.log" 2>&1
            echo "cuda-bench $b [$tn] rc=$?" | tee -a "$L/summary.txt"
        done
        for b in cuda-gp opencl-gp opencl cuda; do [ -f "$L/bench-$b.log" ] && grep -v '^    levels' "$L/bench-$b.log" | cut -c1-170 | sed "s/^/$b /"; done
        unset OCL_ICD_VENDORS ;;
    *) echo "unknown stage $s" ;;
    esac
    echo "stage $s: $(($(date +%s) - t0)) s" | tee -a "$L/summary.txt"
    pack
done
echo "== summary (total $(($(date +%s) - T0)) s)"
cat "$L/summary.txt"
pack
