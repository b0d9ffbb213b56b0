#!/bin/sh
# mesh-carry.sh BUILD DEST - fills DEST (a git-ignored folder of the checkout
# that travels to the device machine, e.g. /work/main/.dev/gmesh) with what
# bench/mesh-device.sh runs there (the mesher on the CPU and on cuda):
#   DEST/build/  libmpr.so.0 of BUILD, tests/test-mesh-gpu, bench/mesh-bench,
#                mpr-mesh and mpr-render, laid out as in a build folder so
#                that bench/mesh-run finds them
#   DEST/lib/    the shared libraries the device machine may lack
#   DEST/models/ the shared models (never committed)
#   DEST/mesh-run, DEST/run.sh (= bench/mesh-device.sh)
set -e
B=$1
D=$2
[ -n "$B" ] && [ -n "$D" ] || { echo "usage: $0 BUILD DEST" >&2; exit 2; }
SRC=$(cd "$(dirname "$0")/.." && pwd)
MODELS=${MPR_MODELS:-$SRC/../shared/models}
rm -rf "$D"
mkdir -p "$D/build/bench" "$D/build/tests" "$D/lib" "$D/models"
real() { if [ -x "$(dirname "$1")/.libs/$(basename "$1")" ]; then echo "$(dirname "$1")/.libs/$(basename "$1")"; else echo "$1"; fi; }
for p in tests/test-mesh-gpu bench/mesh-bench mpr-mesh mpr-render; do
    cp "$(real "$B/$p")" "$D/build/$p"
done
cp -L "$B/.libs/libmpr.so.0" "$D/build/"
for l in libcudart.so.13 libpng16.so.16 libOpenCL.so.1; do
    p=$(ldd "$B/.libs/libmpr.so.0" | awk -v l=$l '$1 == l { print $3 }')
    [ -n "$p" ] && cp -L "$p" "$D/lib/"
done
cp "$MODELS"/*.vm "$D/models/"
cp "$SRC/bench/mesh-run" "$D/mesh-run"
cp "$SRC/bench/mesh-device.sh" "$D/run.sh"
chmod +x "$D/run.sh" "$D/mesh-run"
du -sh "$D"
