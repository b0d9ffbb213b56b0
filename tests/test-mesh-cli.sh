#!/bin/sh
# test-mesh-cli.sh - the mpr-mesh program: exit status 0 / 1 / 2 as
# mpr-render, each output format by extension, counts printed, a bad model
# or an impossible resolution refused with a message, nothing written
# then; Scheme scripts with their settings. TAP on standard output.
set -u
BIN=${top_builddir:-.}/mpr-mesh
TMP=$(mktemp -d "${TMPDIR:-/tmp}/test-mesh-cli.XXXXXX")
trap 'rm -rf "$TMP"' EXIT
n=0
fail=0
ok() { n=$((n + 1)); if [ "$1" = 0 ]; then echo "ok $n - $2"; else echo "not ok $n - $2"; fail=1; fi; }

printf '(- (sqrt (+ (square x) (+ (square y) (square z)))) 0.7)\n' > "$TMP/ball.sexp"
printf '(+ x (\n' > "$TMP/bad.sexp"

"$BIN" -q -r 16 -o "$TMP/ball.stl" "$TMP/ball.sexp" > "$TMP/out" 2> "$TMP/err"
ok $? "a sphere meshes (exit 0)"
grep -q "triangles" "$TMP/out"; ok $? "prints the triangle count: $(cat "$TMP/out")"
size=$(wc -c < "$TMP/ball.stl")
tris=$(sed -n 's/.*: \([0-9]*\) triangles.*/\1/p' "$TMP/out")
[ "$size" = $((84 + 50 * tris)) ]; ok $? "binary STL of the printed count ($size bytes)"

for fmt in obj ply; do
    "$BIN" -q -r 12 -a 0.2 -o "$TMP/ball.$fmt" "$TMP/ball.sexp" > /dev/null 2>&1
    ok $? "writes .$fmt"
done
head -1 "$TMP/ball.ply" | grep -q '^ply$'; ok $? "the .ply is a PLY"
grep -q '^v ' "$TMP/ball.obj"; ok $? "the .obj has vertices"

"$BIN" -q -t 1 -r 8 -o "$TMP/one.stl" "$TMP/ball.sexp" > "$TMP/out" 2>&1
grep -q "(CPU, 1 thread" "$TMP/out"; ok $? "-t 1: the line names the one thread ($(cat "$TMP/out"))"

"$BIN" -q -r 16 -S -b -1,1,-1,1,0,1 -o "$TMP/half.stl" "$TMP/ball.sexp" > "$TMP/out" 2>&1
ok $? "bounds and --stats"
grep -q "before merging" "$TMP/out"; ok $? "--stats prints the counts"

"$BIN" -q -o "$TMP/x.stl" "$TMP/bad.sexp" > /dev/null 2> "$TMP/err"
[ $? = 1 ]; ok $? "a malformed model: exit 1"
grep -q "bad.sexp:[0-9]*:[0-9]*: " "$TMP/err"; ok $? "with FILE:LINE:COL ($(head -1 "$TMP/err"))"
[ ! -e "$TMP/x.stl" ]; ok $? "and no output file"

"$BIN" -q -r 40000 -o "$TMP/y.stl" "$TMP/ball.sexp" > /dev/null 2> "$TMP/err"
[ $? = 1 ]; ok $? "a resolution above the limit: exit 1"
grep -q "limit" "$TMP/err"; ok $? "saying so ($(head -1 "$TMP/err"))"

"$BIN" -q -r 16384 -M 16 -o "$TMP/y.stl" "$TMP/ball.sexp" > /dev/null 2> "$TMP/err"
[ $? = 1 ]; ok $? "a mesh beyond --max-memory: exit 1"
grep -q "memory limit" "$TMP/err"; ok $? "saying so"

for args in "-r 0" "-r abc" "-b 1,0,0,1" "-b nan,1,0,1" "-b -inf,1,0,1" "-a -1" "-t 0" "-o out.png" \
            "--frobnicate" "" "a b"; do
    # shellcheck disable=SC2086
    "$BIN" $args $( [ -n "$args" ] && [ "$args" != "a b" ] && echo "$TMP/ball.sexp") > /dev/null 2>&1
    [ $? = 2 ]; ok $? "bad usage '$args': exit 2"
done
# A libfive Studio script: its bounds and resolution (voxels per unit)
# are the defaults, the options override them, several shapes mesh as
# their union. Needs the Guile build (its pre-inst-env names the
# evaluator).
ENV=${top_builddir:-.}/pre-inst-env
if [ -x "$ENV" ] && [ -x "${top_builddir:-.}/guile/mpr-scm-to-vm" ]; then
    printf '(set-bounds! [-2 -2 -2] [2 2 2])\n(set-resolution! 4)\n(sphere 1)\n(box [0 0 0] [1.5 1.5 1.5])\n' \
        > "$TMP/studio.io"
    "$ENV" "$BIN" -q -o "$TMP/studio.stl" "$TMP/studio.io" > "$TMP/out" 2> "$TMP/err"
    ok $? "a Studio script meshes"
    grep -q " 16x16x16 cells" "$TMP/out"; ok $? "its bounds and resolution: 4 units at 4 a unit ($(cat "$TMP/out"))"
    grep -q "2 top-level shapes, meshed as their union" "$TMP/err"; ok $? "its two shapes: said so"
    "$ENV" "$BIN" -q -r 10 -b -1,1,-1,1,-1,1 -o "$TMP/studio.stl" "$TMP/studio.io" > "$TMP/out" 2> /dev/null
    grep -q " 10x10x10 cells" "$TMP/out"; ok $? "--resolution and --bounds override them"
    printf '(sphere 0.5)\n' | "$ENV" "$BIN" -q -f scm -r 8 -o "$TMP/stdin.stl" - > "$TMP/out" 2> /dev/null
    ok $? "a script on standard input with -f scm"
    printf '(let loop () (loop))\n' > "$TMP/loop.scm"
    "$ENV" "$BIN" -q --time-limit 1 -o "$TMP/loop.stl" "$TMP/loop.scm" > /dev/null 2> "$TMP/err"
    [ $? = 1 ] && grep -q "time limit" "$TMP/err"; ok $? "--time-limit stops a script: exit 1"
    # Every example script meshed with each GPU pipeline backend present,
    # against the CPU's mesh (tests/test-mesh-gpu compares vertex by
    # vertex; here: the same counts, and whether the files are identical).
    for be in cuda opencl-gp; do
        if ! "$BIN" -q -r 8 --backend "$be" -o "$TMP/gpu.stl" "$TMP/ball.sexp" > /dev/null 2> "$TMP/err"; then
            n=$((n + 1)); echo "ok $n # SKIP examples on $be: $(head -1 "$TMP/err")"
            continue
        fi
        for ex in "${top_srcdir:-.}"/examples/*.scm; do
            case $ex in */render-examples.scm) continue ;; esac
            name=$(basename "$ex")
            "$ENV" "$BIN" -q -r 32 -t 2 -o "$TMP/cpu.obj" "$ex" > "$TMP/cpu.out" 2>&1 &&
                "$ENV" "$BIN" -q -r 32 -t 2 --backend "$be" -o "$TMP/gpu.obj" "$ex" > "$TMP/gpu.out" 2>&1
            rc=$?
            c1=$(sed -n 's/.*: \([0-9]* triangles, [0-9]* vertices\).*/\1/p' "$TMP/cpu.out")
            c2=$(sed -n 's/.*: \([0-9]* triangles, [0-9]* vertices\).*/\1/p' "$TMP/gpu.out")
            if cmp -s "$TMP/cpu.obj" "$TMP/gpu.obj"; then same="identical files"; else same="files differ in rounding"; fi
            [ $rc = 0 ] && [ -n "$c1" ] && [ "$c1" = "$c2" ]
            ok $? "examples/$name on $be: $c2 as on the CPU ($same)"
        done
    done
else
    for what in "a Studio script" "its settings" "its shapes" "overrides" "stdin" "--time-limit"; do
        n=$((n + 1)); echo "ok $n # SKIP $what: no Guile build (pre-inst-env)"
    done
fi

"$BIN" --frobnicate "$TMP/ball.sexp" > /dev/null 2> "$TMP/err"
grep -q "^mpr-mesh: unknown option '--frobnicate'" "$TMP/err"; ok $? "an unknown option is named ($(head -1 "$TMP/err"))"
"$BIN" "$TMP/ball.sexp" -r > /dev/null 2> "$TMP/err"
[ $? = 2 ] && grep -q "needs a value" "$TMP/err"; ok $? "an option without its value: exit 2, said so"

"$BIN" --help > "$TMP/out"; ok $? "--help"
grep -q "resolution" "$TMP/out"; ok $? "--help lists the options"

echo "1..$n"
exit 0
