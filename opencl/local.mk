# opencl/local.mk - the OpenCL backend "opencl" (built when configure finds
# OpenCL): opencl-gp.c runs the shared GPU pipeline of gpu/, opencl-device.c
# holds the driver calls, opencl-jit.c is the compile queue's OpenCL side.
# Its tests (tests/local.mk, gpu/local.mk) are built whether or not it is,
# and skip.
#
# The kernels are compiled by the OpenCL driver at run time from text that
# is embedded in the library here: opencl/opencl-gp-embed.sh turns the
# shared op headers and gpu/gp-* into opencl/opencl-gp-src.c (arrays of C
# string literals), with nothing but sh and sed.
EXTRA_DIST += opencl/README.md opencl/opencl-gp-embed.sh opencl/opencl-bench.sh
noinst_HEADERS += opencl/opencl-jit.h opencl/opencl-device.h

MPR_OPENCL_MATH = \
	$(srcdir)/libmpr/mpr-ops.def \
	$(srcdir)/libmpr/core/tape.h \
	$(srcdir)/libmpr/math/mpr-math.h \
	$(srcdir)/libmpr/math/mpr-math-rules.h \
	$(srcdir)/libmpr/math/mpr-math-real.inc \
	$(srcdir)/libmpr/math/mpr-sample.h \
	$(srcdir)/libmpr/math/mpr-shade.h \
	$(srcdir)/libmpr/mesh/mesh-refine.h

opencl/opencl-gp-src.c: $(srcdir)/opencl/opencl-gp-embed.sh $(MPR_OPENCL_MATH) \
		$(srcdir)/gpu/gp-dialect.h $(srcdir)/gpu/gp-format.h $(srcdir)/gpu/gp-pipeline.h \
		$(srcdir)/gpu/gp-kernels.inc $(srcdir)/gpu/gp-space.inc
	$(AM_V_GEN)$(MKDIR_P) opencl && \
	$(SHELL) $(srcdir)/opencl/opencl-gp-embed.sh $(srcdir) > $@-t && mv -f $@-t $@

if HAVE_OPENCL
libmpr_la_SOURCES += opencl/opencl-gp.c opencl/opencl-device.c opencl/opencl-jit.c
nodist_libmpr_la_SOURCES += opencl/opencl-gp-src.c
libmpr_la_CPPFLAGS += $(OPENCL_CFLAGS) -I$(top_srcdir)/opencl -I$(top_srcdir)
libmpr_la_LIBADD += $(OPENCL_LIBS)
BUILT_SOURCES += opencl/opencl-gp-src.c
CLEANFILES += opencl/opencl-gp-src.c
endif
