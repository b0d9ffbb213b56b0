# cuda/local.mk - the CUDA backend (built when configure finds nvcc; see
# cuda/NOTES.md): "cuda" (cuda-backend.cu: the shared GPU pipeline of gpu/
# compiled by nvcc), NVRTC for compiled tapes (cuda-jit.c) and the compiled
# brute force (bench/gpu-brute). Their tests (tests/local.mk, gpu/local.mk)
# are built whether or not CUDA is, and skip.
EXTRA_DIST += cuda/cuda-backend.cu cuda/NOTES.md \
	bench/gpu-brute.c cuda/cuda-jit.c cuda/nvrtc-rt.c cuda/mpr-nvrtc.c tests/test-cuda-jit.c
noinst_HEADERS += cuda/cuda-jit.h cuda/nvrtc-rt.h
dist_noinst_SCRIPTS += cuda/nvcc-libtool bench/cuda-device.sh bench/cuda-carry.sh bench/jit-device.sh \
	bench/jit-carry.sh bench/gpu-device.sh bench/gpu-carry.sh bench/acc-device.sh bench/acc-carry.sh

if HAVE_CUDA
# sm_90 machine code plus compute_90 PTX for later GPUs. --fmad=false keeps
# a * b + c unfused, as the CPU build's -ffp-contract=off does, so point
# values and derivatives round the same way on both. -Xptxas -v writes the
# register / spill / shared-memory report to cuda/*.ptxas.
MPR_NVCC_ARCH = -gencode arch=compute_90,code=[sm_90,compute_90]
MPR_NVCCFLAGS = $(MPR_NVCC_ARCH) -O3 -std=c++17 --fmad=false --ptxas-options=-v \
	--compiler-options=-fvisibility=hidden,-Wall,-Wno-unused-function
MPR_LTNVCC = $(LIBTOOL) $(AM_V_lt) --tag=CC $(AM_LIBTOOLFLAGS) $(LIBTOOLFLAGS) \
	--mode=compile $(SHELL) $(top_srcdir)/cuda/nvcc-libtool $(NVCC)

libmpr_la_LIBADD += cuda/cuda-backend.lo $(CUDA_LIBS) -lstdc++

MPR_CUDA_DEPS = $(top_srcdir)/libmpr/mpr.h $(top_srcdir)/libmpr/mpr-ops.def \
	$(top_srcdir)/libmpr/backend/backend.h $(top_srcdir)/libmpr/core/errors.h \
	$(top_srcdir)/libmpr/core/tape.h $(top_srcdir)/libmpr/math/mpr-math.h \
	$(top_srcdir)/libmpr/math/mpr-math-rules.h $(top_srcdir)/libmpr/math/mpr-math-real.inc \
	$(top_srcdir)/libmpr/math/mpr-sample.h $(top_srcdir)/libmpr/math/mpr-shade.h \
	$(top_srcdir)/libmpr/mesh/mesh-refine.h config.h

cuda/cuda-backend.lo: $(top_srcdir)/cuda/cuda-backend.cu $(top_srcdir)/gpu/gp-host.h \
		$(top_srcdir)/gpu/gp-dialect.h $(top_srcdir)/gpu/gp-format.h $(top_srcdir)/gpu/gp-pipeline.h \
		$(top_srcdir)/gpu/gp-kernels.inc $(top_srcdir)/gpu/gp-space.inc $(top_srcdir)/cuda/cuda-jit.h $(MPR_CUDA_DEPS)
	@$(MKDIR_P) cuda
	$(AM_V_GEN)$(MPR_LTNVCC) -prefer-pic $(MPR_NVCCFLAGS) $(NVCCFLAGS) \
		-I$(top_srcdir)/libmpr -I$(top_srcdir)/gpu -I$(top_builddir) $(CUDA_CPPFLAGS) \
		-c $(top_srcdir)/cuda/cuda-backend.cu -o $@ 2>cuda/cuda-backend.ptxas \
		|| { cat cuda/cuda-backend.ptxas >&2; exit 1; }

# Compiled tapes: NVRTC (opened at run time), caches, a compile thread
# that hands the compile to the helper mpr-nvrtc (a process of its own, so
# that nothing waits for NVRTC at exit; cuda/cuda-jit.h "THE HELPER").
libmpr_la_SOURCES += cuda/cuda-jit.c cuda/nvrtc-rt.c
libmpr_la_CPPFLAGS += $(CUDA_CPPFLAGS) -I$(top_srcdir) -DMPR_LIBEXECDIR='"$(libexecdir)"'
libmpr_la_LIBADD += -ldl

mprnvrtcdir = $(libexecdir)/mpr
mprnvrtc_PROGRAMS = cuda/mpr-nvrtc
cuda_mpr_nvrtc_SOURCES = cuda/mpr-nvrtc.c cuda/nvrtc-rt.c
cuda_mpr_nvrtc_CPPFLAGS = $(AM_CPPFLAGS) -I$(top_srcdir)
cuda_mpr_nvrtc_LDADD = -ldl

# The compiled brute force (bench/RESULTS.md) and the jit's test call
# internal functions: they link the static library.
if MPR_HAVE_STATIC
noinst_PROGRAMS += bench/gpu-brute
bench_gpu_brute_SOURCES = bench/gpu-brute.c
bench_gpu_brute_CPPFLAGS = $(AM_CPPFLAGS) $(CUDA_CPPFLAGS) -I$(top_srcdir)
bench_gpu_brute_LDFLAGS = -static
bench_gpu_brute_LDADD = libmpr.la $(CUDA_LIBS) $(PNG_LIBS) -ldl -lm $(PTHREAD_LIBS) -lstdc++

check_PROGRAMS += tests/test-cuda-jit
tests_test_cuda_jit_SOURCES = tests/test-cuda-jit.c
tests_test_cuda_jit_CPPFLAGS = $(AM_CPPFLAGS) $(TEST_CFLAGS) $(CUDA_CPPFLAGS) -I$(top_srcdir)
tests_test_cuda_jit_LDFLAGS = -static
tests_test_cuda_jit_LDADD = libmpr.la $(CUDA_LIBS) $(PNG_LIBS) -ldl -lm $(PTHREAD_LIBS) -lstdc++
TESTS += tests/test-cuda-jit
endif
endif

# The objects are built by hand above, so their libtool leftovers are too.
CLEANFILES += cuda/cuda-backend.lo cuda/cuda-backend.o cuda/cuda-backend.ptxas
clean-local: clean-cuda
clean-cuda:
	-rm -rf cuda/.libs
.PHONY: clean-cuda
