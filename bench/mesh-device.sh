#!/bin/sh
# mesh-device.sh - run on the device machine from the checkout's root, after
# bench/mesh-carry.sh filled .dev/gmesh (the folder this script sits in):
#   1. tests/test-mesh-gpu (cuda meshes against the CPU's; PoCL hidden
#      with OCL_ICD_VENDORS=/nonexistent, so opencl-gp SKIPs there);
#   2. mpr-mesh --backend cuda on a model (the program's path);
#   3. bench/mesh-run: the CPU mesher (all cores) and the same with cuda
#      evaluating the points, architecture, bear and gears-3d at 256 and 512
#      cells a side, mpr-render's 3D render of the same grid as the baseline.
# Everything goes to $OUT (default ./mesh-out): nvidia-smi, *.txt.
# Environment: THREADS (default nproc), REPEAT (default 5 at 256, 3 at 512).
set -u
D=$(cd "$(dirname "$0")" && pwd)
OUT=${OUT:-$PWD/mesh-out}
mkdir -p "$OUT"
export LD_LIBRARY_PATH="$D/build:$D/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
export OCL_ICD_VENDORS=/nonexistent
export MPR_MODELS="$D/models"
THREADS=${THREADS:-$(nproc)}
{ nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv; nproc; uptime; } > "$OUT/machine.txt" 2>&1
timeout 45 "$D/build/tests/test-mesh-gpu" > "$OUT/test-mesh-gpu.txt" 2>&1
echo "rc=$?" >> "$OUT/test-mesh-gpu.txt"
timeout 15 "$D/build/mpr-mesh" -S -r 256 --backend cuda -o "$OUT/bear-256.stl" "$D/models/bear.vm" > "$OUT/mpr-mesh.txt" 2>&1
echo "rc=$?" >> "$OUT/mpr-mesh.txt"
rm -f "$OUT/bear-256.stl"
# Stage times (surface = the octree with its point batches) of one model.
for b in cpu cuda; do
    for res in 256 512; do
        timeout 15 "$D/build/bench/mesh-bench" -t "$THREADS" -r 3 -B "$b" "$D/models/bear.vm" "$res" \
            >> "$OUT/stages.txt" 2>&1
    done
done
for res in 256 512; do
    rep=${REPEAT:-5}
    [ "$res" = 512 ] && rep=${REPEAT:-3}
    lim=50
    [ "$res" = 512 ] && lim=70
    timeout "$lim" sh "$D/mesh-run" --build "$D/build" --res "$res" --threads "$THREADS" --repeat "$rep" \
        --adapt "" --models-list "architecture bear gears-3d" --backends cuda > "$OUT/mesh-run-$res.txt" 2>&1
    echo "rc=$?" >> "$OUT/mesh-run-$res.txt"
done
tail -n +1 "$OUT"/*.txt
