#!/bin/sh
# gpu-device.sh [STAGES] - one device-machine call of the GPU pipeline, run
# from the checkout's root with everything in $C (default .dev/gpu, filled by
# bench/gpu-carry.sh). Logs go to $L and are packed into $OUT/logs.tgz after
# every stage (only a few files come back from a call); the summary is the
# end of the output.
# Stages (default: env tests race sanitize repeat bench brute tiled opencl
# prof; a call runs at most 10 minutes, so give each call a few of them, e.g.
# "env tests", "race", "sanitize", "bench brute"):
#   env      card, driver, clocks (nvidia-smi), tools
#   tests    in parallel: test-backends (every backend, op, size, view,
#            model and precision against the CPU), test-cuda (backend cuda:
#            the pipeline's tuning variants), test-cuda-faults, test-extremes,
#            test-api, test-cuda-jit, test-codegen, test-opencl
#   race     compute-sanitizer racecheck over test-cuda's tuning walk, split
#            over RACE_SPLIT (13) processes, and over its parts that compile
#            no modules (stats, pool, device, demand, switch), all at once,
#            at most SAN_TIMEOUT (540) s each
#   sanitize compute-sanitizer memcheck and synccheck over the whole of
#            test-cuda (every tuning variant; SAN_QUICK=1: its quick subset),
#            racecheck over its parts leaf and jit3d (they compile NVRTC
#            modules: carry them in $C/xdg); with race, every part of
#            test-cuda under all three tools
#   repeat   test-cuda's frames again and again for $REPEAT_S seconds
#            (MPR_CUDA_TEST_REPEAT), fresh backends every round, every image
#            equal to the first round's: intermittent device faults
#   bench    cuda-bench: the baseline build (old/, if carried) and each of
#            $BACKENDS of the new one, every case of $CASES, $FRAMES frames,
#            images checked against the CPU backend; then cuda with the
#            tuning series $GP_TUNINGS on $GP_CASES (at most $GP_TIMEOUT s)
#   brute    gpu-brute: the compiled brute force (NVRTC modules from
#            $C/bcache), kernel time by CUDA events, image checked
#   leaf     the compiled leaves (tuning jit, CUDA 2D): test-cuda's leaf
#            part, then cuda-bench on $LEAF_CASES with the series
#            $LEAF_TUNINGS (interpreted / the default (auto) / jit=1 / 16^2
#            and 64^2 leaf roots / jit=-1 waiting; modules from $C/xdg/mpr
#            when carried, else NVRTC compiles them first: a minute each
#            for text and prospero)
#   tiled    gpu-brute --tiled: the compiled hierarchy (modules from
#            $C/tcache) against the brute force
#   opencl   cuda-bench -B opencl beside cuda at 1024^2 / 1024^3
#   prof     Nsight Compute per-kernel times of 2 frames: $PROF_BUILDS
#            (new, old) x $PROF_RUNS (mpr-render arguments, ';' apart)
C=${C:-.dev/gpu}
OUT=${OUT:-/tmp/out}
L=${L:-/tmp/gpu-logs}
mkdir -p "$OUT" "$L"
C=$(cd "$C" && pwd)
M=$C/models
FRAMES=${FRAMES:-30}
CASES=${CASES:-text:2:512,text:2:1024,text:2:2048,text:2:4096,prospero:2:512,prospero:2:1024,prospero:2:2048,prospero:2:4096,gears-2d:2:512,gears-2d:2:1024,gears-2d:2:2048,gears-2d:2:4096,architecture:3:256,architecture:3:512,architecture:3:1024,gears-3d:3:256,gears-3d:3:512,gears-3d:3:1024,bear:3:256,bear:3:512,bear:3:1024}
BACKENDS=${BACKENDS:-cuda}
SAN_QUICK=${SAN_QUICK:-0}
SAN_TIMEOUT=${SAN_TIMEOUT:-540}
RACE_SPLIT=${RACE_SPLIT:-13}
REPEAT_S=${REPEAT_S:-60}
GP_CASES=${GP_CASES:-text:2:512,gears-2d:2:512,text:2:4096,prospero:2:4096,gears-2d:2:4096,architecture:3:256,gears-3d:3:256}
GP_TUNINGS=${GP_TUNINGS:-;root2d=64;threads2d=1024,threads3d=1024;rebalance=0}
export MPR_MODELS=$M
LIBS=$C/lib:/usr/local/cuda/lib64
new() { LD_LIBRARY_PATH=$C/new:$LIBS "$@"; }
old() { LD_LIBRARY_PATH=$C/old:$LIBS "$@"; }
pack() { (cd "$L" && tar czf "$OUT/logs.tgz" .) 2>/dev/null; }
tap() { echo "$1 rc=$2 ok=$(grep -c '^ok' "$L/$1.log") not-ok=$(grep -c '^not ok' "$L/$1.log") skip=$(grep -c '# SKIP' "$L/$1.log")" | tee -a "$L/summary.txt"; }
# san TOOL NAME [VAR=VALUE...]: test-cuda under compute-sanitizer TOOL in the
# background, with those variables, into $L/san-TOOL-NAME.log and .rc
san() {
    tool=$1 name=$2; shift 2
    SANS="$SANS $tool-$name"
    ( env "$@" LD_LIBRARY_PATH="$C/new:$LIBS" timeout "$SAN_TIMEOUT" compute-sanitizer --tool "$tool" --error-exitcode 9 \
          "$C/new/test-cuda" > "$L/san-$tool-$name.log" 2>&1; echo $? > "$L/san-$tool-$name.rc" ) &
}
san_summary() {
    for n in $SANS; do
        f=$L/san-$n.log n=san-$n
        echo "compute-sanitizer ${n#san-} rc=$(cat "$L/$n.rc") ok=$(grep -c '^ok' "$f") not-ok=$(grep -c '^not ok' "$f") $(grep -E 'ERROR SUMMARY|RACECHECK SUMMARY' "$f" | tr '\n' ' ')" | tee -a "$L/summary.txt"
        grep -m2 -A8 'Invalid\|Race reported\|Barrier error\|Error:' "$f" | head -20
    done
    SANS=
}
# NVIDIA's OpenCL driver, when the machine has one but no ICD file for it.
ocl=$(ls /usr/lib/x86_64-linux-gnu/libnvidia-opencl.so* /usr/local/nvidia/lib64/libnvidia-opencl.so* /usr/lib64/libnvidia-opencl.so* 2>/dev/null | head -1)
if [ -n "$ocl" ] && ! grep -qs nvidia /etc/OpenCL/vendors/*; then
    mkdir -p /tmp/icd; echo "$ocl" > /tmp/icd/nvidia.icd; export OCL_ICD_VENDORS=/tmp/icd
fi
LEAF_CASES=${LEAF_CASES:-text:2:512,text:2:1024,text:2:2048,text:2:4096,prospero:2:512,prospero:2:1024,prospero:2:2048,prospero:2:4096,gears-2d:2:512,gears-2d:2:1024,gears-2d:2:2048,gears-2d:2:4096}
LEAF_TUNINGS=${LEAF_TUNINGS:-jit=0;;jit=1,jit_wait=-1;jit=1,jit_wait=-1,leaf_root=16;jit=1,jit_wait=-1,leaf_root=64;jit=-1,jit_wait=-1}
[ -d "$C/xdg" ] && export XDG_CACHE_HOME=$C/xdg
stages=${*:-env tests race sanitize repeat bench brute leaf tiled opencl prof}
T0=$(date +%s)
for s in $stages; do
    t0=$(date +%s)
    case $s in
    env)
        nvidia-smi --query-gpu=name,driver_version,memory.total,clocks.sm,clocks.max.sm,clocks.mem,temperature.gpu,power.draw,power.limit --format=csv | tee "$L/gpu.txt"
        nvidia-smi > "$L/nvidia-smi.txt" 2>&1
        { nvcc --version | tail -2; which compute-sanitizer ncu; ls /etc/OpenCL/vendors 2>&1; echo "OCL_ICD_VENDORS=$OCL_ICD_VENDORS ($ocl)";
          ls /usr/lib/x86_64-linux-gnu /usr/local/nvidia/lib64 2>/dev/null | grep -i 'nvidia-opencl\|libcuda.so' | head; nproc; uptime; } > "$L/env.txt" 2>&1
        cat "$L/env.txt" ;;
    tests)
        ( new timeout 320 "$C/new/test-backends" > "$L/test-backends.log" 2>&1; echo $? > "$L/test-backends.rc" ) &
        ( new timeout 300 "$C/new/test-cuda" > "$L/test-cuda.log" 2>&1; echo $? > "$L/test-cuda.rc" ) &
        ( new timeout 240 "$C/new/test-opencl-gp" > "$L/test-opencl-gp.log" 2>&1; echo $? > "$L/test-opencl-gp.rc" ) &
        ( new timeout 240 "$C/new/test-extremes" > "$L/test-extremes.log" 2>&1; echo $? > "$L/test-extremes.rc" ) &
        ( new timeout 120 "$C/new/test-api" > "$L/test-api.log" 2>&1; echo $? > "$L/test-api.rc" ) &
        ( new timeout 120 "$C/new/test-cuda-jit" > "$L/test-cuda-jit.log" 2>&1; echo $? > "$L/test-cuda-jit.rc" ) &
        ( new timeout 240 "$C/new/test-codegen" > "$L/test-codegen.log" 2>&1; echo $? > "$L/test-codegen.rc" ) &
        ( new timeout 240 "$C/new/test-opencl" > "$L/test-opencl.log" 2>&1; echo $? > "$L/test-opencl.rc" ) &
        wait
        # (alone: it compares the whole card's free memory before and after)
        new timeout 240 "$C/new/test-cuda-faults" > "$L/test-cuda-faults.log" 2>&1; echo $? > "$L/test-cuda-faults.rc"
        TL="test-backends test-cuda test-opencl-gp test-cuda-faults test-extremes test-api test-cuda-jit test-codegen test-opencl"
        for t in $TL; do tap $t "$(cat "$L/$t.rc")"; done
        for t in $TL; do grep -A4 '^not ok' "$L/$t.log" | head -40; done
        grep '^# ' "$L/test-backends.log" | head -8 ;;
    race)
        # racecheck, several times slower than the other tools: test-cuda's
        # tuning walk (MPR_CUDA_TEST_LIST) over RACE_SPLIT processes, the
        # parts that compile no modules and the switch check one each, all
        # at once (about 500 s on an H200 with 16 host cores)
        MPR_CUDA_TEST_LIST=1 new "$C/new/test-cuda" > "$L/walk.txt" 2>/dev/null
        i=0
        while [ $i -lt "$RACE_SPLIT" ]; do
            tl=$(awk -v n="$RACE_SPLIT" -v i=$i 'NR % n == i' "$L/walk.txt" | paste -sd';' -)
            [ -n "$tl" ] && san racecheck "walk-$i" MPR_CUDA_TEST_PARTS=paths MPR_CUDA_TEST_TUNINGS="$tl"
            i=$((i + 1))
        done
        for part in stats pool device demand; do san racecheck "$part" MPR_CUDA_TEST_PARTS=$part; done
        san racecheck switch MPR_CUDA_TEST_SWITCH=6
        wait
        san_summary ;;
    sanitize)
        # memcheck and synccheck over the whole of test-cuda (SAN_QUICK=1:
        # its quick subset) and racecheck over the parts that compile NVRTC
        # modules (the compiled 2D leaves, the compiled 3D kernels): these
        # need the host's cores, which the race stage's processes take
        for tool in memcheck synccheck; do san $tool all MPR_CUDA_TEST_QUICK=$SAN_QUICK; done
        for part in leaf jit3d; do san racecheck "$part" MPR_CUDA_TEST_PARTS=$part; done
        wait
        san_summary ;;
    repeat)
        MPR_CUDA_TEST_REPEAT=$REPEAT_S new timeout $((REPEAT_S + 200)) "$C/new/test-cuda" > "$L/test-repeat.log" 2>&1
        echo $? > "$L/test-repeat.rc"
        tap test-repeat "$(cat "$L/test-repeat.rc")"
        grep -E '^(not )?ok|^# ' "$L/test-repeat.log" | cut -c1-240 ;;
    bench)
        if [ -x "$C/old/cuda-bench" ]; then
            MPR_BENCH_CHECK=1 old timeout 200 "$C/old/cuda-bench" cuda "$M" "$FRAMES" "$CASES" "" "$L/bench-old.csv" > "$L/bench-old.log" 2>&1
            echo "cuda-bench old cuda rc=$?" | tee -a "$L/summary.txt"
        fi
        for b in $BACKENDS; do
            MPR_BENCH_CHECK=1 new timeout 200 "$C/new/cuda-bench" $b "$M" "$FRAMES" "$CASES" "" "$L/bench-$b.csv" > "$L/bench-$b.log" 2>&1
            echo "cuda-bench $b rc=$?" | tee -a "$L/summary.txt"
        done
        new timeout ${GP_TIMEOUT:-120} "$C/new/cuda-bench" cuda "$M" "$FRAMES" "$GP_CASES" "$GP_TUNINGS" "$L/bench-gp-tunings.csv" > "$L/bench-gp-tunings.log" 2>&1
        echo "cuda-bench cuda tunings rc=$?" | tee -a "$L/summary.txt"
        for b in old $BACKENDS gp-tunings; do [ -f "$L/bench-$b.log" ] && grep -v '^    levels' "$L/bench-$b.log" | cut -c1-150 | sed "s/^/$b /"; done ;;
    brute)
        a=""
        for m in text prospero gears-2d; do a="$a -2 $M/$m.vm"; done
        for m in architecture gears-3d bear; do a="$a -3 $M/$m.vm"; done
        cp -r "$C/bcache" /tmp/bcache 2>/dev/null || mkdir -p /tmp/bcache
        new timeout 240 "$C/new/gpu-brute" -r 20 --no-libmpr --cache /tmp/bcache --s2 512,1024,2048,4096 --s3 256,512,1024 \
            --csv "$L/brute.csv" $a > "$L/brute.log" 2>&1
        echo "gpu-brute rc=$?" | tee -a "$L/summary.txt"
        cut -c1-200 "$L/brute.log" ;;
    leaf)
        MPR_CUDA_TEST_PARTS=leaf new timeout 300 "$C/new/test-cuda" > "$L/test-leaf.log" 2>&1
        tap test-leaf $?
        grep -A4 '^not ok' "$L/test-leaf.log" | head -20
        MPR_BENCH_CHECK=1 new timeout 400 "$C/new/cuda-bench" cuda "$M" "$FRAMES" "$LEAF_CASES" "$LEAF_TUNINGS" \
            "$L/bench-leaf.csv" > "$L/bench-leaf.log" 2>&1
        echo "cuda-bench leaf rc=$?" | tee -a "$L/summary.txt"
        grep -v '^    levels' "$L/bench-leaf.log" | cut -c1-190 ;;
    tiled)
        a=""
        for m in ${TILED2:-text}; do a="$a -2 $M/$m.vm"; done
        for m in $TILED3; do a="$a -3 $M/$m.vm"; done
        cp -r "$C/tcache" /tmp/tcache 2>/dev/null || mkdir -p /tmp/tcache
        new timeout 200 "$C/new/gpu-brute" -r 20 --no-libmpr --no-check --cache /tmp/bcache --tiled /tmp/tcache \
            --s2 1024,4096 --s3 512,1024 --t2 8,16 --t3 8 --csv "$L/tiled.csv" $a > "$L/tiled.log" 2>&1
        echo "gpu-brute tiled rc=$?" | tee -a "$L/summary.txt"
        grep -v 'brute:' "$L/tiled.log" | cut -c1-220 ;;
    opencl)
        [ -n "$OCL_ICD_VENDORS" ] || { echo "no NVIDIA OpenCL driver: opencl stage skipped" | tee -a "$L/summary.txt"; continue; }
        oc=text:2:1024,prospero:2:1024,gears-2d:2:1024,architecture:3:1024,gears-3d:3:1024,bear:3:1024
        for v in new; do
            $v timeout 150 "$C/$v/cuda-bench" opencl "$M" 20 "$oc" "" "$L/opencl-$v.csv" > "$L/opencl-$v.log" 2>&1
            echo "cuda-bench opencl $v rc=$?" | tee -a "$L/summary.txt"
            grep -v '^    levels' "$L/opencl-$v.log" | sed "s/^/$v /"
        done ;;
    cldiag)
        # opencl-gp on the machine's OpenCL GPU, one small render a process
        # (a fault poisons the context): which kernels and shapes fail.
        for a in "-s 64 --brute" "-s 64" "-s 256" "-3 -s 32 --brute" "-3 -s 32" "-3 -s 64 -m depth"; do
            new timeout 30 "$C/new/mpr-render" -B opencl-gp -r 2 $a "$M/text.vm" > "$L/cl.txt" 2>&1
            echo "opencl-gp mpr-render $a: rc=$? $(tail -1 "$L/cl.txt" | cut -c1-220)"
        done | tee "$L/cldiag.txt"
        for t in "space=1" "threads2d=64,threads3d=64" "threads2d=1024" "root2d=256" "rebalance=0" "keep=1024" "space=0"; do
            new timeout 30 "$C/new/cuda-bench" opencl-gp "$M" 2 text:2:128 "$t" > "$L/cl.txt" 2>&1
            echo "opencl-gp cuda-bench [$t]: rc=$? $(grep -v '^device\|levels' "$L/cl.txt" | tail -1 | cut -c1-200)"
        done | tee -a "$L/cldiag.txt" ;;
    prof)
        # Per-kernel device times (Nsight Compute) of 2 frames, for each
        # build of $PROF_BUILDS (new, old) and each mpr-render argument
        # list of $PROF_RUNS (';'-separated, models by name from $M).
        p() { echo "== $*"
              ncu --clock-control none --metrics gpu__time_duration.sum --csv "$@" 2>/dev/null | grep '^"' |
                  awk -F'","' 'NR > 1 { n = $5; sub(/\(.*/, "", n); print n "\t" $NF }' | sed 's/"//g' | tail -12; }
        runs=${PROF_RUNS:-"-s 512 text.vm;-s 512 gears-2d.vm;-s 4096 gears-2d.vm;-3 -s 256 -p 0.3 -m normals architecture.vm"}
        for b in ${PROF_BACKENDS:-cuda}; do
            echo "$runs" | tr ';' '\n' | while read -r a; do
                set -- $a
                eval "m=\${$#}"
                a=$(echo "$a" | sed "s|[^ ]*\$|$M/$m|")
                for v in ${PROF_BUILDS:-new}; do
                    [ -x "$C/$v/mpr-render" ] || continue
                    (export LD_LIBRARY_PATH=$C/$v:$LIBS; echo "[$b $v]"; p timeout 60 "$C/$v/mpr-render" -B $b -r 2 $a)
                done
            done
        done > "$L/prof.txt" 2>&1
        cat "$L/prof.txt" ;;
    esac
    echo "== stage $s: $(( $(date +%s) - t0 )) s (total $(( $(date +%s) - T0 )) s)" | tee -a "$L/summary.txt"
    pack
done
cat "$L/summary.txt"
