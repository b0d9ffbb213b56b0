# tests/mesh.mk - tests of the mesher (libmpr/mesh/).
noinst_HEADERS += tests/test-mesh-check.h
check_PROGRAMS += tests/test-mesh tests/test-mesh-oom
tests_test_mesh_CPPFLAGS = $(AM_CPPFLAGS) $(TEST_CFLAGS)
tests_test_mesh_LDADD = libmpr.la -lm
tests_test_mesh_oom_CPPFLAGS = $(AM_CPPFLAGS) $(TEST_CFLAGS)
tests_test_mesh_oom_LDADD = libmpr.la -lm
TESTS += tests/test-mesh tests/test-mesh-oom
# The GPU pipeline's mesh evaluator against the CPU's (SKIP without a device).
check_PROGRAMS += tests/test-mesh-gpu
tests_test_mesh_gpu_CPPFLAGS = $(AM_CPPFLAGS) $(TEST_CFLAGS)
tests_test_mesh_gpu_LDADD = libmpr.la -lm
TESTS += tests/test-mesh-gpu
TESTS += tests/test-mesh-cli.sh
EXTRA_DIST += tests/test-mesh-cli.sh
