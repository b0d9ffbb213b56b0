#!/bin/sh
# oclgrind-check.sh OCLGRIND PROGRAM - runs PROGRAM (tests/oclgrind-scenes)
# under Oclgrind with its data-race detection (and its default checks of
# out-of-bounds and misaligned accesses), then judges the log:
#   - its TAP output must pass;
#   - no data race in local (group) memory, no invalid memory access, no
#     barrier divergence;
#   - a global-memory race is allowed only where one side is the 3D
#     culling read of a heightmap (a volatile 64-bit load racing with the
#     atomic max that raises it: gp-pipeline.h mpr__gp_hidden; what it
#     sees depends on timing and only decides whether work that cannot
#     change the image is skipped). Every other global race fails.
# The allowed races are counted in the summary.
set -u
OG=$1; PROG=$2
LOG=${OCLGRIND_LOG:-oclgrind.log}
TAPF=${OCLGRIND_TAP:-oclgrind.tap}
# (--max-errors: Oclgrind stops reporting after 1000 messages by default,
# and the allowed races alone can reach that)
"$OG" --data-races --max-errors 100000000 --log "$LOG" "$PROG" > "$TAPF" 2>> "$LOG"
rc=$?
cat "$TAPF"
awk -v rc=$rc -v tapf="$TAPF" '
    function flush() {
        if (kind == "") return
        if (kind == "gr" && vol) allowed++
        else { bad++; if (bad <= 5) printf "%s\n", block }
        kind = ""; block = ""; vol = 0
    }
    /data race at local memory/ { flush(); kind = "lr" }
    /data race at global memory/ { flush(); kind = "gr" }
    /^Invalid (read|write)|Work-group divergence|[Bb]arrier divergence|Uninitialized address/ { flush(); kind = "err" }
    /suppressing further errors/ { suppressed = 1 }
    { if (kind != "") { block = block $0 "\n"; if ($0 ~ /load volatile i64/) vol = 1 } }
    END {
        flush()
        notok = 0; oks = 0
        while ((getline l < tapf) > 0) { if (l ~ /^not ok/) notok++; else if (l ~ /^ok/) oks++ }
        printf "check-oclgrind: %d ok, %d not ok; %d findings; %d allowed heightmap culling races; exit %d\n", oks, notok, bad, allowed, rc
        if (suppressed) printf "check-oclgrind: Oclgrind suppressed some of its messages\n"
        exit (rc != 0 || notok > 0 || bad > 0 || oks == 0 || suppressed) ? 1 : 0
    }' "$LOG"
