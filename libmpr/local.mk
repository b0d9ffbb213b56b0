# libmpr/local.mk - the library's core: trees, tapes, evaluators, op math,
# errors and memory, the backend interface and registry (the formats are
# in libmpr/formats/local.mk, the CPU backend in cpu/local.mk).
libmpr_la_SOURCES += \
	libmpr/core/errors.c \
	libmpr/core/tree.c \
	libmpr/core/tape.c \
	libmpr/core/shorten.c \
	libmpr/core/demand.c \
	libmpr/core/eval.c \
	libmpr/core/image.c \
	libmpr/core/codegen.c \
	libmpr/core/jit.c \
	libmpr/core/atomic-file.c \
	libmpr/backend/backend.c
noinst_HEADERS += \
	libmpr/core/errors.h \
	libmpr/core/atomic-file.h \
	libmpr/core/eval.h \
	libmpr/core/tape.h \
	libmpr/core/util.h \
	libmpr/core/simd.h \
	libmpr/core/codegen.h \
	libmpr/core/fnv.h \
	libmpr/core/jit.h \
	libmpr/math/mpr-math.h \
	libmpr/math/mpr-math-rules.h \
	libmpr/math/mpr-math-real.inc \
	libmpr/math/mpr-sample.h \
	libmpr/math/mpr-shade.h \
	libmpr/backend/backend.h
libmpr_la_CFLAGS = $(AM_CFLAGS) -O3
# The vectorised batch evaluators: their own flags (-fno-math-errno lets
# sqrt vectorise; see the comment at the top of eval-simd.c; -Wno-psabi:
# gcc notes that 32-byte vector arguments changed ABI in GCC 4.6, which
# concerns no caller here: the functions are static).
noinst_LTLIBRARIES += libmpr-simd.la
libmpr_simd_la_SOURCES = libmpr/core/eval-simd.c
libmpr_simd_la_CPPFLAGS = $(AM_CPPFLAGS)
libmpr_simd_la_CFLAGS = $(AM_CFLAGS) -O3 -fno-math-errno -Wno-psabi
libmpr_la_LIBADD += libmpr-simd.la

# Compiled tapes (libmpr/core/codegen.h): the texts every generated module
# embeds are turned into C string literals at build time, as the OpenCL
# kernels are.
MPR_CODEGEN_EMBEDDED = \
	$(srcdir)/libmpr/core/codegen-embed.sh \
	$(srcdir)/libmpr/core/codegen-kernels.h \
	$(srcdir)/libmpr/mpr-ops.def \
	$(srcdir)/libmpr/math/mpr-math.h \
	$(srcdir)/libmpr/math/mpr-math-rules.h \
	$(srcdir)/libmpr/math/mpr-math-real.inc \
	$(srcdir)/libmpr/math/mpr-sample.h \
	$(srcdir)/libmpr/math/mpr-shade.h
EXTRA_DIST += libmpr/core/codegen-embed.sh libmpr/core/codegen-kernels.h
nodist_libmpr_la_SOURCES += libmpr/core/codegen-src.c
BUILT_SOURCES += libmpr/core/codegen-src.c
CLEANFILES += libmpr/core/codegen-src.c
libmpr/core/codegen-src.c: $(MPR_CODEGEN_EMBEDDED)
	$(AM_V_GEN)$(MKDIR_P) libmpr/core && \
	$(SHELL) $(srcdir)/libmpr/core/codegen-embed.sh $(srcdir) > $@-t && mv -f $@-t $@

# Generated code against the interpreter (C through $(CC); OpenCL C on the
# first OpenCL device). It calls internal functions, so it links the
# static library.
if MPR_HAVE_STATIC
check_PROGRAMS += tests/test-codegen
tests_test_codegen_SOURCES = tests/test-codegen.c
tests_test_codegen_CPPFLAGS = $(AM_CPPFLAGS) $(TEST_CFLAGS) -I$(top_srcdir) -DMPR_TEST_CC='"$(CC)"' $(OPENCL_CFLAGS)
tests_test_codegen_LDFLAGS = -static
tests_test_codegen_LDADD = libmpr.la $(OPENCL_LIBS) $(PNG_LIBS) -ldl -lm $(PTHREAD_LIBS)
TESTS += tests/test-codegen
if HAVE_CUDA
tests_test_codegen_CPPFLAGS += $(CUDA_CPPFLAGS)
tests_test_codegen_LDADD += $(CUDA_LIBS) -lstdc++
endif
else
EXTRA_DIST += tests/test-codegen.c
endif
