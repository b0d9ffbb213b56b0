#!/bin/sh
# tests/fuzz/build.sh [OUTDIR] - builds the libFuzzer targets fuzz-sexp,
# fuzz-vm and fuzz-frep with clang (CC, default clang-14), compiling the
# reader sources directly with -fsanitize=fuzzer,address,undefined so no
# libtool build is needed. Run, for instance:
#   nice -n 15 OUTDIR/fuzz-sexp -max_len=4096 -timeout=5 -rss_limit_mb=2048 \
#       -max_total_time=600 CORPUSDIR tests/fuzz/corpus-sexp
set -e
here=$(cd "$(dirname "$0")" && pwd)
top=$(cd "$here/../.." && pwd)
out=${1:-$top/build-fuzz}
CC=${CC:-clang-14}
mkdir -p "$out"
printf '#define PACKAGE_VERSION "fuzz"\n' > "$out/config.h"
lib=""
for s in core/errors.c core/tree.c core/atomic-file.c formats/formats.c formats/read-sexp.c formats/read-vm.c \
         formats/read-frep.c formats/print.c; do
    lib="$lib $top/libmpr/$s"
done
for t in sexp vm frep; do
    $CC -std=c11 -D_GNU_SOURCE -g -O1 -Wall -Wextra -ffp-contract=off \
        -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined \
        -I"$out" -I"$top/libmpr" -o "$out/fuzz-$t" "$here/fuzz-$t.c" $lib -lm -lpthread
    echo "built $out/fuzz-$t"
done
