# tests/local.mk - C tests of the core and the CPU backend.
noinst_HEADERS += tests/tap.h

TEST_CFLAGS = -I$(top_srcdir)/libmpr -I$(top_srcdir)/tests
check_PROGRAMS += tests/test-interval
tests_test_interval_CPPFLAGS = $(AM_CPPFLAGS) $(TEST_CFLAGS)
tests_test_interval_LDADD = libmpr.la -lm
TESTS += tests/test-interval
noinst_HEADERS += tests/randexpr.h tests/randcsg.h
check_PROGRAMS += tests/test-tree tests/test-eval
tests_test_tree_CPPFLAGS = $(AM_CPPFLAGS) $(TEST_CFLAGS)
tests_test_tree_LDADD = libmpr.la -lm $(PTHREAD_LIBS)
tests_test_eval_CPPFLAGS = $(AM_CPPFLAGS) $(TEST_CFLAGS)
tests_test_eval_LDADD = libmpr.la -lm
TESTS += tests/test-tree tests/test-eval
check_PROGRAMS += tests/test-render
tests_test_render_CPPFLAGS = $(AM_CPPFLAGS) $(TEST_CFLAGS) $(PNG_CFLAGS)
tests_test_render_LDADD = libmpr.la -lm $(PNG_LIBS)
TESTS += tests/test-render
check_PROGRAMS += tests/test-threads
tests_test_threads_CPPFLAGS = $(AM_CPPFLAGS) $(TEST_CFLAGS)
tests_test_threads_LDADD = libmpr.la $(PTHREAD_LIBS)
TESTS += tests/test-threads
noinst_HEADERS += tests/alloc-hook.h
check_PROGRAMS += tests/test-oom
tests_test_oom_CPPFLAGS = $(AM_CPPFLAGS) $(TEST_CFLAGS)
tests_test_oom_LDADD = libmpr.la -lm
TESTS += tests/test-oom
noinst_HEADERS += tests/render-check.h
check_PROGRAMS += tests/test-backends
tests_test_backends_CPPFLAGS = $(AM_CPPFLAGS) $(TEST_CFLAGS)
tests_test_backends_LDADD = libmpr.la -lm
TESTS += tests/test-backends
# The GPU backends' own tests are built in every configuration; each skips
# when its backend is not compiled in or has no device.
check_PROGRAMS += tests/test-cuda tests/test-opencl tests/test-opencl-oom
tests_test_cuda_CPPFLAGS = $(AM_CPPFLAGS) $(TEST_CFLAGS) -DTEST_GP_BACKEND='"cuda"'
tests_test_cuda_LDADD = libmpr.la -lm
if HAVE_CUDA
# (the kept-frame check reads device memory with the CUDA runtime itself)
tests_test_cuda_CPPFLAGS += $(CUDA_CPPFLAGS) -DTEST_CUDA_RT=1
tests_test_cuda_LDADD += $(CUDA_LIBS)
endif
tests_test_opencl_CPPFLAGS = $(AM_CPPFLAGS) $(TEST_CFLAGS)
tests_test_opencl_LDADD = libmpr.la -lm
tests_test_opencl_oom_CPPFLAGS = $(AM_CPPFLAGS) $(TEST_CFLAGS)
tests_test_opencl_oom_LDADD = libmpr.la -lm
TESTS += tests/test-cuda tests/test-opencl tests/test-opencl-oom
check_PROGRAMS += tests/test-api
tests_test_api_CPPFLAGS = $(AM_CPPFLAGS) $(TEST_CFLAGS)
tests_test_api_LDADD = libmpr.la -lm
TESTS += tests/test-api
# The vectorised evaluators against the scalar rules (eval-simd.c compiled
# in, with the library's flags for it).
check_PROGRAMS += tests/test-eval-simd
tests_test_eval_simd_SOURCES = tests/test-eval-simd.c libmpr/core/eval-simd.c
tests_test_eval_simd_CPPFLAGS = $(AM_CPPFLAGS) $(TEST_CFLAGS)
tests_test_eval_simd_CFLAGS = $(AM_CFLAGS) -O3 -fno-math-errno -Wno-psabi
tests_test_eval_simd_LDADD = -lm
TESTS += tests/test-eval-simd
# The CPU's batched sample points and boxes against mpr-sample.h's rules
# (cpu-sample.c compiled in, with the library's flags for it).
check_PROGRAMS += tests/test-cpu-sample
tests_test_cpu_sample_SOURCES = tests/test-cpu-sample.c cpu/cpu-sample.c libmpr/core/errors.c
tests_test_cpu_sample_CPPFLAGS = $(AM_CPPFLAGS) $(TEST_CFLAGS) -I$(srcdir)/cpu
tests_test_cpu_sample_CFLAGS = $(AM_CFLAGS) -O3 -Wno-psabi
tests_test_cpu_sample_LDADD = -lm
TESTS += tests/test-cpu-sample
# The mesher's QEFs (mesh-qef.c compiled in): batched eigen-decompositions
# against single ones, their accuracy, planes, creases and corners solved.
check_PROGRAMS += tests/test-qef
tests_test_qef_SOURCES = tests/test-qef.c libmpr/mesh/mesh-qef.c
tests_test_qef_CPPFLAGS = $(AM_CPPFLAGS) $(TEST_CFLAGS)
tests_test_qef_LDADD = -lm
TESTS += tests/test-qef
check_PROGRAMS += tests/test-atomic
tests_test_atomic_CPPFLAGS = $(AM_CPPFLAGS) $(TEST_CFLAGS)
tests_test_atomic_CFLAGS = $(AM_CFLAGS) -fno-builtin
tests_test_atomic_LDADD = libmpr.la $(PTHREAD_LIBS)
TESTS += tests/test-atomic
TESTS += tests/test-cli.sh
EXTRA_DIST += tests/test-cli.sh
# Sign-demand pruning against brute force, exactly.
check_PROGRAMS += tests/test-signs
tests_test_signs_CPPFLAGS = $(AM_CPPFLAGS) $(TEST_CFLAGS)
tests_test_signs_LDADD = libmpr.la -lm
TESTS += tests/test-signs
# The CPU backend's 2D hierarchies (tuning tiles2d) against brute force.
check_PROGRAMS += tests/test-levels
tests_test_levels_CPPFLAGS = $(AM_CPPFLAGS) $(TEST_CFLAGS)
tests_test_levels_LDADD = libmpr.la -lm
TESTS += tests/test-levels
