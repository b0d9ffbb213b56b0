# Makefile.am - libmpr, one non-recursive Makefile. Each area of the tree
# keeps its rules in a fragment (AREA/local.mk) included below.
ACLOCAL_AMFLAGS = -I m4

AM_CPPFLAGS = -I$(top_srcdir)/libmpr -I$(top_builddir)
AM_CFLAGS = $(MPR_CFLAGS) $(PTHREAD_CFLAGS)

lib_LTLIBRARIES = libmpr.la
libmpr_la_SOURCES =
nodist_libmpr_la_SOURCES =
libmpr_la_LIBADD = $(PNG_LIBS)
libmpr_la_LDFLAGS = -version-info $(MPR_LT_VERSION) -no-undefined
libmpr_la_CPPFLAGS = $(AM_CPPFLAGS) $(PNG_CFLAGS)
include_HEADERS = libmpr/mpr.h libmpr/mpr-ops.def
noinst_HEADERS =
pkgconfig_DATA = mpr.pc

bin_PROGRAMS =
bin_SCRIPTS =
noinst_PROGRAMS =
noinst_LTLIBRARIES =
check_PROGRAMS =
check_LTLIBRARIES =
dist_noinst_SCRIPTS =
dist_noinst_DATA =
TESTS =
XFAIL_TESTS =
EXTRA_DIST = README.md doc/ARCHITECTURE.md bench/RESULTS.md
CLEANFILES =
DISTCLEANFILES =
BUILT_SOURCES =

# Tests speak TAP (tests/tap.h for C, tests/srfi64-tap.scm for Scheme).
LOG_DRIVER = env AM_TAP_AWK='$(AWK)' $(SHELL) $(top_srcdir)/build-aux/tap-driver.sh
TEST_EXTENSIONS = .scm .sh
SCM_LOG_DRIVER = $(LOG_DRIVER)
SH_LOG_DRIVER = $(LOG_DRIVER)
AM_TESTS_ENVIRONMENT = \
	MPR_MODELS='$(MPR_MODELS)'; export MPR_MODELS; \
	top_srcdir='$(abs_top_srcdir)'; export top_srcdir; \
	top_builddir='$(abs_top_builddir)'; export top_builddir; \
	POCL_EXTRA_BUILD_FLAGS="$${POCL_EXTRA_BUILD_FLAGS-$(TEST_POCL_FLAGS)}"; export POCL_EXTRA_BUILD_FLAGS;
# PoCL builds the tests' OpenCL kernels without its optimizer: optimising
# the four root kernels costs PoCL 3.1 about an hour of a core on a cold
# kernel cache (every CI run), unoptimised they build in seconds. The
# optimised kernels: `make check TEST_POCL_FLAGS=` (bench/RESULTS.md,
# "PoCL: compile time against frame time").
TEST_POCL_FLAGS = -cl-opt-disable

AM_DISTCHECK_CONFIGURE_FLAGS = MPR_MODELS='$(MPR_MODELS)'

include libmpr/local.mk
include libmpr/formats/local.mk
include libmpr/mesh/local.mk
include cpu/local.mk
include programs/local.mk
include tests/local.mk
include tests/formats.mk
include tests/accuracy.mk
include gpu/local.mk
include tests/mesh.mk
include tests/sanitize.mk
include tests/oclgrind.mk
include cuda/local.mk
include opencl/local.mk
include guile/local.mk
include guile/mesh.mk
include doc/local.mk
include bench/local.mk

# `make example`: the README's first command renders this shape.
EXAMPLE = $(srcdir)/examples/bracket.scm
example: mpr-render$(EXEEXT)
	@if test ! -x ./pre-inst-env; then \
	  echo "make example needs the Guile bindings (apt-get install guile-3.0-dev; ./configure --with-guile)"; exit 1; fi
	./pre-inst-env ./mpr-render --3d --mode shaded -s 768 -p 0.3 -o example.png $(EXAMPLE)
	@echo "wrote example.png"
