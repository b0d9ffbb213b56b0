#!/bin/sh
# tests/fuzz/run.sh [OUTDIR] - builds the libFuzzer targets (build.sh) and
# runs each for FUZZ_SECONDS (default 60) seconds, from a fresh corpus
# seeded with its seed corpus and every regression input (the seed folders
# are only read). Any crash, leak, sanitizer finding or check failure stops
# that target with the input saved in OUTDIR/TARGET-crashes/ and makes this
# script fail; add such an input to tests/fuzz/regress/ once it is fixed.
# CI runs it through `make check-fuzz'.
set -e
here=$(cd "$(dirname "$0")" && pwd)
out=${1:-$(pwd)/fuzz-build}
secs=${FUZZ_SECONDS:-60}
mkdir -p "$out"
sh "$here/build.sh" "$out" > "$out/build.log" 2>&1 || { cat "$out/build.log"; exit 1; }
status=0
for t in sexp vm frep; do
    work="$out/$t-corpus"
    crashes="$out/$t-crashes"
    rm -rf "$work"
    mkdir -p "$work" "$crashes"
    if "$out/fuzz-$t" -max_total_time="$secs" -max_len=4096 -timeout=10 -rss_limit_mb=2048 \
            -dict="$here/$t.dict" -artifact_prefix="$crashes/" -print_final_stats=1 \
            "$work" "$here/corpus-$t" "$here/regress" > "$out/$t.log" 2>&1; then
        runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$out/$t.log")
        cov=$(grep -o 'cov: [0-9]*' "$out/$t.log" | tail -1)
        echo "fuzz-$t: ${secs}s, ${runs:-?} inputs, $cov, no finding"
    else
        echo "fuzz-$t: FAILED (log: $out/$t.log, input: $crashes/)"
        tail -40 "$out/$t.log"
        status=1
    fi
done
exit $status
