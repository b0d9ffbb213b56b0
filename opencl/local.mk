# opencl/local.mk - the OpenCL backend (built when configure finds OpenCL)
# and its cross-backend test.
#
# The kernels are compiled by the OpenCL driver at run time from text that
# is embedded in the library here: opencl/embed.sh turns the shared op
# headers and opencl/kernels.cl into opencl/kernels-src.c (an array of C
# string literals), with nothing but sh and sed.
EXTRA_DIST += opencl/README.md opencl/embed.sh opencl/kernels.cl opencl/bench.sh
noinst_HEADERS += opencl/opencl-shared.h

MPR_OPENCL_EMBEDDED = \
	$(srcdir)/opencl/embed.sh \
	$(srcdir)/libmpr/tape.h \
	$(srcdir)/libmpr/mpr-math.h \
	$(srcdir)/libmpr/mpr-math-rules.h \
	$(srcdir)/libmpr/mpr-math-real.inc \
	$(srcdir)/libmpr/mpr-sample.h \
	$(srcdir)/opencl/opencl-shared.h \
	$(srcdir)/opencl/kernels.cl

opencl/kernels-src.c: $(MPR_OPENCL_EMBEDDED)
	$(AM_V_GEN)$(MKDIR_P) opencl && \
	$(SHELL) $(srcdir)/opencl/embed.sh $(srcdir) > $@-t && mv -f $@-t $@

if HAVE_OPENCL
libmpr_la_SOURCES += opencl/opencl.c
nodist_libmpr_la_SOURCES = opencl/kernels-src.c
libmpr_la_CPPFLAGS += $(OPENCL_CFLAGS) -I$(top_srcdir)/opencl
libmpr_la_LIBADD += $(OPENCL_LIBS)
BUILT_SOURCES += opencl/kernels-src.c
CLEANFILES += opencl/kernels-src.c

check_PROGRAMS += tests/test-opencl
tests_test_opencl_SOURCES = tests/test-opencl.c
tests_test_opencl_CPPFLAGS = $(AM_CPPFLAGS) -I$(top_srcdir)/libmpr -I$(top_srcdir)/tests
tests_test_opencl_LDADD = libmpr.la -lm
TESTS += tests/test-opencl

check_PROGRAMS += tests/test-opencl-oom
tests_test_opencl_oom_SOURCES = tests/test-opencl-oom.c
tests_test_opencl_oom_CPPFLAGS = $(AM_CPPFLAGS) -I$(top_srcdir)/tests
tests_test_opencl_oom_CFLAGS = $(AM_CFLAGS) -fno-builtin
tests_test_opencl_oom_LDADD = libmpr.la -ldl
TESTS += tests/test-opencl-oom
endif
