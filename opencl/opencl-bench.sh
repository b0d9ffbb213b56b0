#!/bin/sh
# bench.sh MPR_RENDER MODELS_DIR [RUNS] - times `mpr-render --repeat RUNS`
# for each case and backend and prints one Markdown table row per case:
#   | model | size | backend 1 median ms | backend 2 median ms | ...
# CASES (default below) lists model:dims:size; BACKENDS (default
# "opencl cpu") the backends, in column order. 3D cases use the paper's
# camera (-p 0.3) and shaded output, like the CUDA tables.
set -e
render=${1:?usage: bench.sh MPR_RENDER MODELS_DIR [RUNS]}
models=${2:?usage: bench.sh MPR_RENDER MODELS_DIR [RUNS]}
runs=${3:-5}
backends=${BACKENDS:-"opencl cpu"}
cases=${CASES:-"text:2:512 text:2:1024 gears-2d:2:512 gears-2d:2:1024
architecture:3:256 gears-3d:3:256 bear:3:256 hello-world:3:256"}
for c in $cases; do
    model=${c%%:*}; rest=${c#*:}; dims=${rest%%:*}; size=${rest#*:}
    if [ "$dims" = 3 ]; then flags="-3 -p 0.3 -m shaded"; else flags="-2"; fi
    row="| $model | ${size}^$dims |"
    for be in $backends; do
        # "...: N runs, min A ms, median B ms, max C ms (device)"
        med=$("$render" -B "$be" $flags -s "$size" -r "$runs" "$models/$model.vm" 2>&1 |
              sed -n 's/.*median \([0-9.]*\) ms.*/\1/p')
        row="$row ${med:-failed} |"
    done
    echo "$row"
done
