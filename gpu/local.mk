# gpu/local.mk - what the GPU backends share: the device pipeline written
# once for CUDA and OpenCL C (gpu/*.h), and its host-side passes in the core
# (libmpr/core/waves.c: SSA form and wave schedules; rebalance.c: min/max
# chains balanced), tested on the CPU by tests/test-waves.
libmpr_la_SOURCES += libmpr/core/waves.c libmpr/core/rebalance.c gpu/gp-host.c gpu/gp-mesh.c
libmpr_la_CPPFLAGS += -I$(top_srcdir)/gpu
noinst_HEADERS += libmpr/core/waves.h gpu/gp-host.h gpu/gp-format.h gpu/gp-dialect.h \
	gpu/gp-pipeline.h
EXTRA_DIST += gpu/gp-kernels.inc gpu/gp-space.inc gpu/README.md

# Linked statically: it calls internal (hidden) functions.
check_PROGRAMS += tests/test-waves
tests_test_waves_CPPFLAGS = $(AM_CPPFLAGS) $(TEST_CFLAGS)
tests_test_waves_LDFLAGS = -static
tests_test_waves_LDADD = libmpr.la -lm $(PTHREAD_LIBS)
TESTS += tests/test-waves

# The host's widening of mask bits into GRAY8 (table against AVX2), static
# for the same reason.
noinst_PROGRAMS += bench/widen-bench
bench_widen_bench_CPPFLAGS = $(AM_CPPFLAGS) -I$(top_srcdir)/gpu -I$(top_srcdir)/libmpr -I$(top_srcdir)/programs
bench_widen_bench_LDFLAGS = -static
bench_widen_bench_LDADD = libmpr.la -lm $(PTHREAD_LIBS)

# Device faults, host threads and memory limits, for each GPU backend
# present (SKIP otherwise).
check_PROGRAMS += tests/test-cuda-faults
tests_test_cuda_faults_CPPFLAGS = $(AM_CPPFLAGS) $(TEST_CFLAGS)
tests_test_cuda_faults_LDADD = libmpr.la -lm $(PTHREAD_LIBS)
TESTS += tests/test-cuda-faults

# Frame times of a GPU backend (cuda or opencl) with pipeline variants side
# by side (bench/cuda-device.sh runs it on the device machine).
noinst_PROGRAMS += bench/cuda-bench
bench_cuda_bench_SOURCES = bench/cuda-bench.c
bench_cuda_bench_CPPFLAGS = $(AM_CPPFLAGS) -I$(top_srcdir)/programs
bench_cuda_bench_LDADD = libmpr.la -lm

# Which frames of a GPU backend work, each in a process of its own (the
# OpenCL-on-NVIDIA diagnosis: bench/cl-diag.c).
noinst_PROGRAMS += bench/cl-diag
bench_cl_diag_SOURCES = bench/cl-diag.c
bench_cl_diag_LDADD = libmpr.la -lm

# What is particular to the pipeline (tuning variants, the pool, stats):
# tests/test-cuda.c, built for the backend cuda (tests/local.mk) and here
# for opencl (as test-opencl-gp: test-opencl has the device-choice checks).
check_PROGRAMS += tests/test-opencl-gp
tests_test_opencl_gp_SOURCES = tests/test-cuda.c
tests_test_opencl_gp_CPPFLAGS = $(AM_CPPFLAGS) $(TEST_CFLAGS) -DTEST_GP_BACKEND='"opencl"'
tests_test_opencl_gp_LDADD = libmpr.la -lm
if HAVE_OPENCL
# (the kept-frame check reads device memory with OpenCL itself)
tests_test_opencl_gp_CPPFLAGS += $(OPENCL_CFLAGS) -DTEST_OPENCL_RT=1
tests_test_opencl_gp_LDADD += $(OPENCL_LIBS)
endif
TESTS += tests/test-opencl-gp
