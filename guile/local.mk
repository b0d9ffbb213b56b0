# guile/local.mk - the Guile bindings (guile/), the Scheme standard library
# (scm/), the script evaluator and REPL, and their SRFI-64 tests.
#
# Modules are named (mpr NAME) and live in guile/mpr/ (the kernel: FFI,
# shapes, rendering, scripts, REPL) and scm/mpr/ (the standard library).
# Both install into $(GUILE_SITE)/mpr, their compiled .go files into
# $(GUILE_SITE_CCACHE)/mpr.  In the build tree, $(top_builddir)/pre-inst-env
# points Guile at the sources, the .go files and .libs/libmpr.

guile_in_files = \
	guile/mpr/config.scm.in \
	guile/pre-inst-env.in \
	guile/mpr-scm-to-vm.in \
	guile/mpr-repl.in

guile_test_files = \
	tests/guile-kernel.scm \
	tests/guile-stdlib.scm \
	tests/guile-text.scm \
	tests/guile-models.scm \
	tests/guile-scripts.scm \
	tests/guile-libfive.scm \
	tests/guile-docs.scm \
	tests/guile-render.scm

guile_example_files = \
	examples/bracket.scm \
	examples/hello-text.scm \
	examples/blobby.scm \
	examples/temple.scm \
	examples/render-examples.scm

# `make check-install': install a fresh build into a temporary prefix as a
# non-root user and run the installed programs (tests/check-install.sh).
check-install:
	$(SHELL) $(srcdir)/tests/check-install.sh
.PHONY: check-install

EXTRA_DIST += tests/check-install.sh
EXTRA_DIST += $(guile_in_files) $(guile_test_files) $(guile_example_files) \
	tests/srfi64-tap.scm doc/GUILE.md \
	doc/img/bracket.png doc/img/hello-text.png doc/img/blobby.png \
	doc/img/temple.png

if HAVE_GUILE

# Order matters only for readability: make works out the dependencies below.
mpr_kernel_scm = \
	guile/mpr/ffi.scm \
	guile/mpr/kernel.scm \
	guile/mpr/script.scm \
	guile/mpr/repl.scm
mpr_stdlib_scm = \
	scm/mpr/vec.scm \
	scm/mpr/csg.scm \
	scm/mpr/transforms.scm \
	scm/mpr/shapes.scm \
	scm/mpr/text.scm \
	scm/mpr/util.scm \
	scm/mpr/stdlib.scm

mprsitedir = $(GUILE_SITE)/mpr
dist_mprsite_DATA = $(mpr_kernel_scm) $(mpr_stdlib_scm)
nodist_mprsite_DATA = guile/mpr/config.scm

mprccachedir = $(GUILE_SITE_CCACHE)/mpr
nodist_mprccache_DATA = \
	guile/mpr/config.go \
	$(mpr_kernel_scm:.scm=.go) \
	$(mpr_stdlib_scm:.scm=.go)

mprlibexecdir = $(libexecdir)/mpr
nodist_mprlibexec_SCRIPTS = guile/mpr-scm-to-vm
nodist_bin_SCRIPTS = guile/mpr-repl
noinst_SCRIPTS = pre-inst-env

CLEANFILES += guile/mpr/config.scm $(nodist_mprccache_DATA) \
	guile/mpr-scm-to-vm guile/mpr-repl pre-inst-env

# The .go files must be installed after (so: be newer than) the sources, or
# Guile would consider them stale.  The target is named through a variable
# so that Automake adds this prerequisite instead of replacing its rule.
mpr_install_go_target = install-nodist_mprccacheDATA
$(mpr_install_go_target): install-dist_mprsiteDATA install-nodist_mprsiteDATA

guile_subst = $(SED) \
	-e 's|@GUILE[@]|$(GUILE)|g' \
	-e 's|@GUILE_SITE[@]|$(GUILE_SITE)|g' \
	-e 's|@GUILE_SITE_CCACHE[@]|$(GUILE_SITE_CCACHE)|g' \
	-e 's|@libdir[@]|$(libdir)|g' \
	-e 's|@VERSION[@]|$(VERSION)|g' \
	-e 's|@abs_top_srcdir[@]|$(abs_top_srcdir)|g' \
	-e 's|@abs_top_builddir[@]|$(abs_top_builddir)|g'

guile/mpr/config.scm: $(srcdir)/guile/mpr/config.scm.in Makefile
	$(AM_V_GEN)$(MKDIR_P) guile/mpr && $(guile_subst) $(srcdir)/guile/mpr/config.scm.in > $@.tmp && mv $@.tmp $@

guile/mpr-scm-to-vm: $(srcdir)/guile/mpr-scm-to-vm.in Makefile
	$(AM_V_GEN)$(MKDIR_P) guile && $(guile_subst) $(srcdir)/guile/mpr-scm-to-vm.in > $@.tmp && chmod +x $@.tmp && mv $@.tmp $@

guile/mpr-repl: $(srcdir)/guile/mpr-repl.in Makefile
	$(AM_V_GEN)$(MKDIR_P) guile && $(guile_subst) $(srcdir)/guile/mpr-repl.in > $@.tmp && chmod +x $@.tmp && mv $@.tmp $@

pre-inst-env: $(srcdir)/guile/pre-inst-env.in Makefile
	$(AM_V_GEN)$(guile_subst) $(srcdir)/guile/pre-inst-env.in > $@.tmp && chmod +x $@.tmp && mv $@.tmp $@

# Compiling: the sources come from srcdir (VPATH), config.scm from builddir.
guile_compile = \
	GUILE_AUTO_COMPILE=0 \
	GUILE_LOAD_COMPILED_PATH="$(abs_builddir)/guile:$(abs_builddir)/scm" \
	MPR_LIBDIR="$(abs_builddir)/.libs" \
	$(GUILD) compile --warn=unbound-variable --warn=arity-mismatch \
	  --warn=format --warn=shadowed-toplevel \
	  -L $(abs_builddir)/guile -L $(abs_srcdir)/guile -L $(abs_srcdir)/scm

.scm.go:
	$(AM_V_GEN)$(MKDIR_P) $(@D) && $(guile_compile) -o $@ $<

# Module dependencies (a module is compiled after the ones it imports).
guile/mpr/ffi.go: guile/mpr/config.go
guile/mpr/kernel.go: guile/mpr/ffi.go scm/mpr/vec.go
scm/mpr/csg.go: guile/mpr/kernel.go scm/mpr/vec.go
scm/mpr/transforms.go: guile/mpr/kernel.go scm/mpr/vec.go scm/mpr/csg.go
scm/mpr/shapes.go: guile/mpr/kernel.go scm/mpr/vec.go scm/mpr/csg.go \
	scm/mpr/transforms.go
scm/mpr/text.go: guile/mpr/kernel.go scm/mpr/vec.go scm/mpr/csg.go \
	scm/mpr/transforms.go scm/mpr/shapes.go
scm/mpr/util.go: guile/mpr/kernel.go
guile/mpr/script.go: guile/mpr/kernel.go scm/mpr/vec.go
scm/mpr/stdlib.go: guile/mpr/kernel.go scm/mpr/vec.go scm/mpr/csg.go \
	scm/mpr/transforms.go scm/mpr/shapes.go scm/mpr/text.go scm/mpr/util.go \
	guile/mpr/script.go
guile/mpr/repl.go: scm/mpr/stdlib.go guile/mpr/script.go

# Tests: SRFI-64 suites reported as TAP by tests/srfi64-tap.scm.
SCM_LOG_COMPILER = $(top_builddir)/pre-inst-env $(GUILE) --no-auto-compile \
	-l $(top_srcdir)/tests/srfi64-tap.scm
TESTS += $(guile_test_files)

endif HAVE_GUILE
