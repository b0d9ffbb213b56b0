#!/bin/sh
# tests/test-cli.sh - mpr-render as a user meets it: bad values are bad
# usage (exit 2) with a message naming the program; output errors are
# reported once, with the system's reason, and exit 1 (a full disk, a full
# standard output, a missing folder); the previous output survives a
# failed write; -o - writes the PNG to standard output; /dev/zero fails at
# once. TAP output.
set -u
R="$(cd "${top_builddir:-.}" && pwd)/mpr-render"
tmp=$(mktemp -d "${TMPDIR:-/tmp}/mpr-test-cli-XXXXXX") || { echo "1..0 # SKIP no temporary folder"; exit 0; }
trap 'rm -rf "$tmp"' EXIT INT TERM
n=0
failed=0
ok() {
    n=$((n + 1))
    if [ "$1" -eq 0 ]; then echo "ok $n - $2"; else echo "not ok $n - $2"; failed=$((failed + 1)); fi
}
# Runs mpr-render; $rc, $tmp/out, $tmp/err hold the outcome.
run() {
    "$R" "$@" > "$tmp/out" 2> "$tmp/err"
    rc=$?
}
err1() { head -n 1 "$tmp/err"; }

model="$tmp/circle.sexp"
echo '(- (sqrt (+ (square x) (square y))) 0.5)' > "$model"
"$R" -s 8 -o "$tmp/warm.png" "$model" || { echo "1..0 # SKIP mpr-render does not run"; exit 0; }

# Bad values: exit 2, "mpr-render: ..." and the hint.
for args in "-b -inf,1,-1,1" "-b -1,1,nan,1" "-b -1,1,-1,1,-1,inf" "-p nan" "-p inf" "-p -inf" \
            "-3 -s 64x64x65536" "-s 0" "-s 65537" "-t 0" "-P exact" "--foo" "-Q"; do
    # shellcheck disable=SC2086
    run $args "$model"
    case $(err1) in
    "mpr-render: "*) named=0 ;;
    *) named=1 ;;
    esac
    grep -q "^Try 'mpr-render --help'.$" "$tmp/err"
    hint=$?
    [ "$rc" -eq 2 ] && [ "$named" -eq 0 ] && [ "$hint" -eq 0 ]
    ok $? "'$args' is bad usage: exit 2 ($rc), $(err1)"
done
run --foo "$model"
[ "$(err1)" = "mpr-render: unknown option '--foo'" ]
ok $? "an unknown option is named, and the program by its name, not its path"
run "$model" -o
[ "$rc" -eq 2 ] && [ "$(err1)" = "mpr-render: option '-o' needs a value" ]
ok $? "a missing value: $(err1)"

# Output that cannot be written: exit 1, one message with the reason.
run -s 16 -o /dev/full "$model"
[ "$rc" -eq 1 ] && [ "$(wc -l < "$tmp/err")" -eq 1 ] && grep -q "No space left on device" "$tmp/err"
ok $? "-o /dev/full: exit 1 ($rc), one message: $(err1)"
run -s 16 -o "$tmp/no/such/dir/x.png" "$model"
[ "$rc" -eq 1 ] && [ "$(wc -l < "$tmp/err")" -eq 1 ] && grep -q "No such file or directory" "$tmp/err"
ok $? "a missing folder: exit 1 ($rc), one message: $(err1)"
"$R" -s 16 -r 2 -S "$model" > /dev/full 2> "$tmp/err"
rc=$?
[ "$rc" -eq 1 ] && grep -q "<stdout>: write failed: No space left on device" "$tmp/err"
ok $? "-r 2 -S > /dev/full: exit 1 ($rc): $(err1)"
"$R" --help > /dev/full 2> "$tmp/err"
[ $? -eq 1 ]
ok $? "--help > /dev/full: exit 1"

# A failed write keeps the previous file: a file size limit as a full
# disk (SIGXFSZ ignored, so the write fails with EFBIG).
"$R" -s 32 -o "$tmp/keep.png" "$model"
cp "$tmp/keep.png" "$tmp/keep.orig"
( trap '' XFSZ; ulimit -f 4 && exec "$R" -s 2048 -o "$tmp/keep.png" "$model" ) \
    > /dev/null 2> "$tmp/err"
rc=$?
cmp -s "$tmp/keep.png" "$tmp/keep.orig"
same=$?
left=$(ls -A "$tmp" | grep -c '^\.keep\.png\.tmp-')
[ "$rc" -eq 1 ] && [ "$same" -eq 0 ] && [ "$left" -eq 0 ] && grep -q "File too large" "$tmp/err"
ok $? "a write failing half-way (file size limit): exit 1 ($rc), the old file intact, no temporary left: $(err1)"

# -o -: the PNG on standard output, no file named '-'; -S goes to stderr then.
( cd "$tmp" && "$R" -s 16 -S -o - "$model" > "$tmp/stdout.png" 2> "$tmp/err" )
rc=$?
sig=$(head -c 8 "$tmp/stdout.png" | od -An -tx1 | tr -d ' \n')
end=$(tail -c 8 "$tmp/stdout.png" | od -An -tx1 | tr -d ' \n')
[ "$rc" -eq 0 ] && [ "$sig" = 89504e470d0a1a0a ] && [ "$end" = 49454e44ae426082 ] && [ ! -e "$tmp/-" ] \
    && grep -q "^stats:" "$tmp/err"
ok $? "-o - writes a whole PNG to standard output, no file '-', stats on stderr"
echo '(+ x y)' | ( cd "$tmp" && "$R" -s 8 -o - - ) > "$tmp/stdin.png" 2> "$tmp/err"
[ $? -eq 0 ] && [ "$(head -c 4 "$tmp/stdin.png" | od -An -tx1 | tr -d ' \n')" = 89504e47 ]
ok $? "a model on standard input, the PNG on standard output"

# -m bits: a 1-bit PNG (IHDR's bit depth, byte 25, is 1; 8 for -m mask)
# of the same size; --mode bits is 2D only.
run -s 37x20 -m bits -o "$tmp/bits.png" "$model"
b=$(od -An -tu1 -j24 -N1 "$tmp/bits.png" 2>/dev/null | tr -d ' ')
run -s 37x20 -o "$tmp/mask.png" "$model"
m=$(od -An -tu1 -j24 -N1 "$tmp/mask.png" 2>/dev/null | tr -d ' ')
[ "$b" = 1 ] && [ "$m" = 8 ] && [ "$(od -An -tx1 -j16 -N8 "$tmp/bits.png")" = "$(od -An -tx1 -j16 -N8 "$tmp/mask.png")" ]
ok $? "-m bits writes a 1-bit PNG (bit depth $b, -m mask $m) of the same size"
run -3 -m bits -s 8 "$model"
[ "$rc" -eq 2 ]
ok $? "-3 -m bits is bad usage: $(err1)"

# /dev/zero fails at once (with memory limited where that works: not
# under AddressSanitizer).
if ( ulimit -v 1000000 && exec "$R" --version ) > /dev/null 2>&1; then
    ( ulimit -v 1000000 && exec "$R" /dev/zero ) > /dev/null 2> "$tmp/err"
else
    "$R" /dev/zero > /dev/null 2> "$tmp/err"
fi
rc=$?
[ "$rc" -eq 1 ] && [ "$(err1)" = "mpr-render: /dev/zero:1:1: unexpected byte 0x00" ]
ok $? "/dev/zero: exit 1 ($rc) at the first byte: $(err1)"

echo "1..$n"
[ "$failed" -eq 0 ]
