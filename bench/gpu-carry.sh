#!/bin/sh
# gpu-carry.sh BUILD [BASE_BUILD] DEST - fills DEST (a git-ignored folder of
# the checkout that travels to the device machine, e.g. /work/main/.dev/gpu)
# with what bench/gpu-device.sh runs there:
#   DEST/new/    libmpr.so.0 of BUILD, its test and benchmark programs and
#                the compile helper mpr-nvrtc (found beside the library)
#   DEST/old/    libmpr.so.0, mpr-render and cuda-bench (built with
#                -DCUDA_BENCH_NO_TUNING) of BASE_BUILD, the baseline
#   DEST/lib/    the shared libraries the device machine may lack
#   DEST/models/ the shared models (never committed)
#   DEST/bcache/ NVRTC modules of the compiled brute force, if BUILD's
#                gpu-brute --prebuild --cache wrote them to $BCACHE
#   DEST/tcache/ the tiled modules ($TCACHE), likewise
#   DEST/xdg/mpr/ the compiled-leaf modules of tuning jit ($LCACHE, made by
#                BUILD's gpu-brute --prebuild-leaf), found there through
#                XDG_CACHE_HOME=DEST/xdg
#   DEST/gpu-device.sh
set -e
B=$1
if [ $# -ge 3 ]; then O=$2; D=$3; else O=; D=$2; fi
[ -n "$B" ] && [ -n "$D" ] || { echo "usage: $0 BUILD [BASE_BUILD] DEST" >&2; exit 2; }
SRC=$(cd "$(dirname "$0")/.." && pwd)
MODELS=${MPR_MODELS:-$SRC/../shared/models}
rm -rf "$D"
mkdir -p "$D/new" "$D/lib" "$D/models"
real() { if [ -x "$(dirname "$1")/.libs/$(basename "$1")" ]; then echo "$(dirname "$1")/.libs/$(basename "$1")"; else echo "$1"; fi; }
for p in tests/test-cuda tests/test-opencl-gp tests/test-backends tests/test-cuda-faults tests/test-extremes tests/test-api tests/test-opencl \
         tests/test-cuda-jit tests/test-codegen bench/cuda-bench bench/gpu-brute mpr-render cuda/mpr-nvrtc; do
    [ -e "$B/$p" ] && cp "$(real "$B/$p")" "$D/new/"
done
cp -L "$B/.libs/libmpr.so.0" "$D/new/"
for l in libcudart.so.13 libpng16.so.16 libOpenCL.so.1; do
    p=$(ldd "$B/.libs/libmpr.so.0" | awk -v l=$l '$1 == l { print $3 }')
    [ -n "$p" ] && cp -L "$p" "$D/lib/"
done
if [ -n "$O" ]; then
    mkdir -p "$D/old"
    cp -L "$O/.libs/libmpr.so.0" "$D/old/"
    cp "$(real "$O/mpr-render")" "$D/old/"
    OSRC=$(sed -n "s/^abs_top_srcdir = //p" "$O/Makefile")
    ${CC:-cc} -O2 -DCUDA_BENCH_NO_TUNING -I"$OSRC/libmpr" -I"$SRC/programs" -o "$D/old/cuda-bench" "$SRC/bench/cuda-bench.c" \
        -L"$O/.libs" -lmpr -lm
fi
cp "$MODELS"/*.vm "$D/models/"
[ -n "$BCACHE" ] && [ -d "$BCACHE" ] && cp -r "$BCACHE" "$D/bcache"
[ -n "$TCACHE" ] && [ -d "$TCACHE" ] && cp -r "$TCACHE" "$D/tcache"
[ -n "$LCACHE" ] && [ -d "$LCACHE" ] && mkdir -p "$D/xdg" && cp -r "$LCACHE" "$D/xdg/mpr"
cp "$SRC/bench/gpu-device.sh" "$D/"
du -sh "$D"
