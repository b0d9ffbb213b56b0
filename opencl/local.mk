# opencl/local.mk - the OpenCL backend (built when configure finds OpenCL).
# Its tests (tests/local.mk) are built whether or not it is, and skip.
#
# The kernels are compiled by the OpenCL driver at run time from text that
# is embedded in the library here: opencl/opencl-embed.sh turns the shared op
# headers and opencl/opencl-kernels.cl into opencl/opencl-kernels-src.c (an array of C
# string literals), with nothing but sh and sed.
EXTRA_DIST += opencl/README.md opencl/opencl-embed.sh opencl/opencl-bench.sh
noinst_HEADERS += opencl/opencl-jit.h

MPR_OPENCL_EMBEDDED = \
	$(srcdir)/opencl/opencl-embed.sh \
	$(srcdir)/libmpr/mpr-ops.def \
	$(srcdir)/libmpr/core/tape.h \
	$(srcdir)/libmpr/math/mpr-math.h \
	$(srcdir)/libmpr/math/mpr-math-rules.h \
	$(srcdir)/libmpr/math/mpr-math-real.inc \
	$(srcdir)/libmpr/math/mpr-sample.h \
	$(srcdir)/libmpr/math/mpr-shade.h \
	$(srcdir)/gpu/gp-dialect.h \
	$(srcdir)/gpu/gp-format.h \
	$(srcdir)/gpu/gp-pipeline.h \
	$(srcdir)/gpu/gp-kernels.inc \
	$(srcdir)/gpu/gp-space.inc

opencl/opencl-kernels-src.c: $(MPR_OPENCL_EMBEDDED)
	$(AM_V_GEN)$(MKDIR_P) opencl && \
	$(SHELL) $(srcdir)/opencl/opencl-embed.sh $(srcdir) > $@-t && mv -f $@-t $@

if HAVE_OPENCL
libmpr_la_SOURCES += opencl/opencl-backend.c opencl/opencl-jit.c
nodist_libmpr_la_SOURCES += opencl/opencl-kernels-src.c
libmpr_la_CPPFLAGS += $(OPENCL_CFLAGS) -I$(top_srcdir)/opencl -I$(top_srcdir)
libmpr_la_LIBADD += $(OPENCL_LIBS)
BUILT_SOURCES += opencl/opencl-kernels-src.c
CLEANFILES += opencl/opencl-kernels-src.c
endif
