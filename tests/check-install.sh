#!/bin/sh
# check-install.sh - install libmpr into a fresh prefix as a non-root user
# and run what was installed, away from the build tree and with a clean
# environment.
#
#     make check-install            (or: sh tests/check-install.sh, from a
#                                    configured build tree)
#
# From the distributed sources (make distdir), configures a build with
# --prefix=TMP/prefix (CPU only), builds it, and checks that:
#   - a staged install (DESTDIR) puts every file under the prefix;
#   - `make install` works without root (run as root, the build and the
#     install run as the user nobody);
#   - the installed mpr-render renders a .scm script (through the installed
#     mpr-scm-to-vm and the installed Guile modules, without compiling
#     them again) and a .vm model; mpr-repl --help works; mpr-repl loads a
#     script given by a relative name;
#   - the manual pages and `info libmpr' are installed;
#   - `make uninstall' leaves no file in the prefix.
# Prints TAP-like lines and exits non-zero on the first failure.
set -eu

top_builddir=$(pwd)
test -f "$top_builddir/Makefile" || { echo "run from a configured build tree" >&2; exit 2; }
tmp=$(mktemp -d "${TMPDIR:-/tmp}/mpr-install.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
n=0
ok() { n=$((n + 1)); echo "ok $n - $*"; }
fail() { n=$((n + 1)); echo "not ok $n - $*"; exit 1; }

make -s distdir distdir="$tmp/src" >/dev/null || fail "make distdir"
echo "# the distributed sources are in $tmp/src"

# The steps a non-root user takes.
cat > "$tmp/steps.sh" <<'EOF'
set -eu
tmp=$1
prefix=$tmp/prefix
n=0
ok() { n=$((n + 1)); echo "ok $n - $*"; }
fail() { n=$((n + 1)); echo "not ok $n - $*"; for f in "$tmp"/*.log; do echo "# $f:"; tail -20 "$f" | sed 's/^/#   /'; done; exit 1; }
mkdir -p "$tmp/build" "$tmp/home" "$tmp/work"
cd "$tmp/build"
"$tmp/src/configure" --prefix="$prefix" --without-cuda --without-opencl --with-guile \
    MPR_MODELS= >"$tmp/configure.log" 2>&1 || fail "configure --prefix=$prefix"
ok "configure --prefix (as $(id -un))"
make -j2 >"$tmp/make.log" 2>&1 || fail "make"
ok "make"
make install DESTDIR="$tmp/stage" >"$tmp/stage.log" 2>&1 || fail "make install DESTDIR"
outside=$(cd "$tmp/stage" && find . ! -type d | sed 's|^\.||' | grep -v "^$prefix/" || true)
[ -z "$outside" ] || { echo "$outside" | sed 's/^/#   outside the prefix: /'; fail "every installed file is under the prefix"; }
ok "every installed file is under the prefix"
make install >"$tmp/install.log" 2>&1 || fail "make install without root"
ok "make install without root"
for f in bin/mpr-render bin/mpr-repl libexec/mpr/mpr-scm-to-vm \
         share/guile/site/3.0/mpr/kernel.scm lib/guile/3.0/site-ccache/mpr/kernel.go \
         share/guile/site/3.0/mpr/stdlib.scm lib/guile/3.0/site-ccache/mpr/stdlib.go \
         share/man/man1/mpr-render.1 share/man/man1/mpr-repl.1 share/info/libmpr.info; do
    [ -e "$prefix/$f" ] || fail "installed: $f"
done
ok "programs, modules (sources and compiled), manual pages and info manual installed"

# Run the installed programs with a clean environment, from elsewhere.
run() { env -i HOME="$tmp/home" PATH=/usr/bin:/bin TMPDIR="$tmp" "$@"; }
cd "$tmp/work"
printf '(define r 0.5)\n(display "printed")\n(sphere r)\n' > ball.scm
run "$prefix/bin/mpr-render" -o ball.png ball.scm >render.out 2>&1 || { cat render.out; fail "installed mpr-render on a .scm"; }
head -c 8 ball.png | od -An -c | grep -q 'P   N   G' || fail "mpr-render wrote a PNG"
grep -q printed render.out || fail "the script's output on stderr"
ok "installed mpr-render renders a .scm script"
printf '_0 var-x\n_1 square _0\n_2 const 0.25\n_3 sub _1 _2\n' > slab.vm
run "$prefix/bin/mpr-render" -o slab.png slab.vm || fail "installed mpr-render on a .vm"
ok "installed mpr-render renders a .vm model"
if find "$tmp/home" -name '*.go' | grep -q .; then fail "the installed .go files are used (nothing compiled again)"; fi
ok "the installed .go files are used (nothing compiled again)"
run "$prefix/bin/mpr-repl" --help >help.out 2>&1 || fail "installed mpr-repl --help"
grep -q "mpr-repl" help.out || fail "mpr-repl --help prints a usage"
ok "installed mpr-repl --help"
echo '(display (list (shape? r) (shape? (sphere 1))))' | run "$prefix/bin/mpr-repl" ball.scm >repl.out 2>&1 \
    || { cat repl.out; fail "installed mpr-repl ball.scm"; }
grep -q "(#f #t)" repl.out || { cat repl.out; fail "mpr-repl loads a relative script"; }
ok "installed mpr-repl loads a script by a relative name"
if [ -x /usr/bin/man ]; then
    man -M "$prefix/share/man" -w mpr-render >/dev/null 2>&1 || fail "man -M finds mpr-render(1)"
    ok "man -M finds mpr-render(1)"
fi
cd "$tmp/build"
make uninstall >"$tmp/uninstall.log" 2>&1 || fail "make uninstall"
left=$(find "$prefix" ! -type d)
[ -z "$left" ] || { echo "$left" | sed 's/^/#   left: /'; fail "make uninstall removes every file"; }
ok "make uninstall removes every file"
echo "1..$n"
EOF

if [ "$(id -u)" = 0 ]; then
    command -v setpriv >/dev/null || fail "setpriv (util-linux) is needed to run as nobody"
    chown -R nobody "$tmp"
    chmod 755 "$tmp"
    setpriv --reuid=nobody --regid=nogroup --clear-groups \
        env -i PATH=/usr/bin:/bin:/usr/local/bin HOME="$tmp/home" sh "$tmp/steps.sh" "$tmp"
else
    sh "$tmp/steps.sh" "$tmp"
fi
