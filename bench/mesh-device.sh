#!/bin/sh
# mesh-device.sh - run on the device machine from the checkout's root, after
# bench/mesh-carry.sh filled the folder this script sits in (.dev/NAME):
#   1. tests/test-mesh-gpu (cuda meshes against the CPU's; PoCL hidden
#      with OCL_ICD_VENDORS=/nonexistent, so opencl SKIPs there);
#   2. mpr-mesh --backend cuda on a model (the program's path);
#   3. stage times (mesh-bench, mean ms per stage) of architecture, bear and
#      gears-3d at 512 cells a side: the CPU mesher, then cuda with each
#      setting of its tuning `mesh` (0: point batches only, one call per
#      refinement step, as before; 1: + the crossings in one call; 2: + the
#      leaf blocks' interval pass on the device; 3: both, the default);
#   4. bench/mesh-run at 512: the CPU mesher (all cores) and cuda,
#      architecture, bear and gears-3d, mpr-render's 3D render of the same
#      grid as the baseline;
#   5. the same three at 1024 (CPU and cuda, stage times);
#   6. bear at 512 with cuda on 4 and 8 threads.
# Everything goes to $OUT (default ./mesh-out): machine.txt, *.txt.
# Environment: THREADS (default nproc), REPEAT (default 3), STEPS (the
# order, default "3 4 1 5 2 6": what matters most first, since the files
# written so far come back when a call runs out of time); BACKEND (default
# cuda), RES and RES2 (default 512 and 1024) for a dry run elsewhere
# (BACKEND=opencl RES=64 RES2=96 on PoCL).
set -u
D=$(cd "$(dirname "$0")" && pwd)
OUT=${OUT:-$PWD/mesh-out}
mkdir -p "$OUT"
export LD_LIBRARY_PATH="$D/build:$D/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
export OCL_ICD_VENDORS=${OCL_ICD_VENDORS:-/nonexistent}
export MPR_MODELS="$D/models"
THREADS=${THREADS:-$(nproc)}
REPEAT=${REPEAT:-3}
STEPS=${STEPS:-3 4 1 5 2 6}
BE=${BACKEND:-cuda}
R=${RES:-512}
R2=${RES2:-1024}
B="$D/build/bench/mesh-bench"
{ nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv; nproc; uptime; } > "$OUT/machine.txt" 2>&1
for s in $STEPS; do
    case $s in
    1)
        timeout 60 "$D/build/tests/test-mesh-gpu" > "$OUT/test-mesh-gpu.txt" 2>&1
        echo "rc=$?" >> "$OUT/test-mesh-gpu.txt" ;;
    2)
        timeout 15 "$D/build/mpr-mesh" -S -r 256 --backend "$BE" -o "$OUT/bear-256.stl" "$D/models/bear.vm" \
            > "$OUT/mpr-mesh.txt" 2>&1
        echo "rc=$?" >> "$OUT/mpr-mesh.txt"
        rm -f "$OUT/bear-256.stl" ;;
    3)
        for m in architecture bear gears-3d; do
            echo "== $m $R cpu" >> "$OUT/stages.txt"
            timeout 30 "$B" -q -t "$THREADS" -r "$REPEAT" "$D/models/$m.vm" "$R" >> "$OUT/stages.txt" 2>&1
            for t in 0 1 2 3; do
                echo "== $m $R $BE mesh=$t" >> "$OUT/stages.txt"
                timeout 30 "$B" -q -t "$THREADS" -r "$REPEAT" -B "$BE" -T "mesh=$t" "$D/models/$m.vm" "$R" \
                    >> "$OUT/stages.txt" 2>&1
            done
        done ;;
    4)
        timeout 90 sh "$D/mesh-run" --build "$D/build" --res "$R" --threads "$THREADS" --repeat "$REPEAT" \
            --adapt "" --models-list "architecture bear gears-3d" --backends "$BE" > "$OUT/mesh-run-$R.txt" 2>&1
        echo "rc=$?" >> "$OUT/mesh-run-$R.txt" ;;
    5)
        for m in architecture bear gears-3d; do
            for b in cpu "$BE"; do
                echo "== $m $R2 $b" >> "$OUT/stages-$R2.txt"
                timeout 40 "$B" -q -t "$THREADS" -r "$REPEAT" -B "$b" "$D/models/$m.vm" "$R2" >> "$OUT/stages-$R2.txt" 2>&1
            done
        done ;;
    6)
        for th in 4 8; do
            echo "== bear $R $BE mesh=3 threads $th" >> "$OUT/threads.txt"
            timeout 30 "$B" -q -t "$th" -r "$REPEAT" -B "$BE" "$D/models/bear.vm" "$R" >> "$OUT/threads.txt" 2>&1
        done ;;
    esac
done
tail -n +1 "$OUT"/*.txt
