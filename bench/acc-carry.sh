#!/bin/sh
# acc-carry.sh BUILD DEST [REFS] - fills DEST (a git-ignored folder of the
# checkout that travels to the device machine, e.g. /work/main/.dev/acc)
# with what bench/acc-device.sh runs there: bench/gpu-carry.sh's programs
# and libraries, plus bench/cl-diag, bench/accuracy/trade and the
# bench/accuracy/run of this source tree (as accuracy-run), the f64
# references of REFS (bench/accuracy/run --refs-only --refs REFS), gzipped,
# and acc-device.sh as DEST/run.sh.
set -e
B=$1; D=$2; R=$3
[ -n "$B" ] && [ -n "$D" ] || { echo "usage: $0 BUILD DEST [REFS]" >&2; exit 2; }
SRC=$(cd "$(dirname "$0")/.." && pwd)
sh "$SRC/bench/gpu-carry.sh" "$B" "$D" > /dev/null
real() { if [ -x "$(dirname "$1")/.libs/$(basename "$1")" ]; then echo "$(dirname "$1")/.libs/$(basename "$1")"; else echo "$1"; fi; }
for p in bench/cl-diag bench/accuracy/trade; do cp "$(real "$B/$p")" "$D/new/"; done
cp "$SRC/bench/accuracy/run" "$D/accuracy-run"
cp "$SRC/bench/acc-device.sh" "$D/run.sh"
rm -f "$D/gpu-device.sh"
if [ -n "$R" ]; then
    mkdir -p "$D/refs"
    for f in "$R"/ref-*.bin; do gzip -9c "$f" > "$D/refs/$(basename "$f").gz"; done
fi
du -sh "$D"
