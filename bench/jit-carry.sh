#!/bin/sh
# jit-carry.sh BUILD_DIR [TILED_CACHE] - fills .dev/jit/ of the checkout that
# the device machine receives (git-ignored) with what bench/jit-device.sh
# runs: gpu-brute, test-codegen and test-cuda-jit (libmpr linked in
# statically; build with --disable-shared or the default), the shared
# libraries the machine may lack, the shared models (never committed), the
# script itself and a prebuilt disk cache of the tiled modules
# (gpu-brute --prebuild --tiled DIR ...), which saves device time.
set -e
B=${1:-build}
T=${2:-}
C=.dev/jit
rm -rf "$C"
mkdir -p "$C/lib" "$C/models" "$C/tcache"
cp "$B/bench/gpu-brute" "$B/tests/test-codegen" "$B/tests/test-cuda-jit" "$C/"
cp "$(dirname "$0")/jit-device.sh" "$C/"
for l in libcudart.so.13 libpng16.so.16 libOpenCL.so.1; do
    p=$(ldd "$B/bench/gpu-brute" "$B/tests/test-codegen" | awk -v l=$l '$1 == l { print $3; exit }')
    [ -n "$p" ] && cp -L "$p" "$C/lib/"
done
cp ../shared/models/*.vm "$C/models/"
[ -n "$T" ] && cp "$T"/*.cubin "$C/tcache/"
du -sh "$C"
