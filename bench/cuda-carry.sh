#!/bin/sh
# cuda-carry.sh BUILD_DIR - fills .device-carry/ (git-ignored) with what
# bench/cuda-device.sh runs on the device machine: the test and benchmark
# binaries, libmpr and the shared libraries the machine may lack, and the
# shared models (never committed).
set -e
B=${1:-build-cuda}
C=.device-carry
rm -rf "$C"
mkdir -p "$C/lib" "$C/models"
cp "$B/tests/.libs/test-cuda" "$B/bench/.libs/cuda-bench" "$B/.libs/mpr-render" "$C/"
cp -L "$B/.libs/libmpr.so.0" "$C/lib/"
for l in libcudart.so.13 libpng16.so.16 libOpenCL.so.1; do
    p=$(ldd "$B/.libs/libmpr.so.0" | awk -v l=$l '$1 == l { print $3 }')
    [ -n "$p" ] && cp -L "$p" "$C/lib/"
done
cp ../shared/models/*.vm "$C/models/"
du -sh "$C"
