# gpu/local.mk - what the GPU backends share: the device pipeline written
# once for CUDA and OpenCL C (gpu/*.h), and its host-side passes in the core
# (libmpr/core/waves.c: SSA form and wave schedules; rebalance.c: min/max
# chains balanced), tested on the CPU by tests/test-waves.
libmpr_la_SOURCES += libmpr/core/waves.c libmpr/core/rebalance.c
noinst_HEADERS += libmpr/core/waves.h

# Linked statically: it calls internal (hidden) functions.
check_PROGRAMS += tests/test-waves
tests_test_waves_CPPFLAGS = $(AM_CPPFLAGS) $(TEST_CFLAGS)
tests_test_waves_LDFLAGS = -static
tests_test_waves_LDADD = libmpr.la -lm $(PTHREAD_LIBS)
TESTS += tests/test-waves
