# tests/accuracy.mk - accuracy and numerical-extremes tests, and the
# accuracy benchmarks of bench/accuracy/ (included by Makefile.am).
# The exact reference links MPFI over MPFR and GMP (Debian: libmpfi-dev):
# only `make check` needs them, and without them (configure says so) the
# MPFI-based test is not built.
ACC_LIBS = -lmpfi -lmpfr -lgmp -lm
ACC_CPPFLAGS = $(AM_CPPFLAGS) -I$(top_srcdir)/libmpr -I$(top_srcdir)/tests -I$(top_srcdir)/bench/accuracy
noinst_HEADERS += bench/accuracy/acc-ref.h

if HAVE_MPFI
check_PROGRAMS += tests/test-accuracy
TESTS += tests/test-accuracy
tests_test_accuracy_SOURCES = tests/test-accuracy.c
tests_test_accuracy_CPPFLAGS = $(ACC_CPPFLAGS)
tests_test_accuracy_LDADD = libmpr.la $(ACC_LIBS)

# The long soundness run needs MPFI too, so it is built with the tests
# (make check, or make bench/accuracy/soundness), not by plain make.
check_PROGRAMS += bench/accuracy/soundness
bench_accuracy_soundness_SOURCES = bench/accuracy/soundness.c
bench_accuracy_soundness_CPPFLAGS = $(ACC_CPPFLAGS)
bench_accuracy_soundness_LDADD = libmpr.la $(ACC_LIBS)
endif

# Focused reproductions of library bugs the accuracy tests found.
check_PROGRAMS += tests/test-accuracy-bugs
TESTS += tests/test-accuracy-bugs
tests_test_accuracy_bugs_SOURCES = tests/test-accuracy-bugs.c
tests_test_accuracy_bugs_CPPFLAGS = $(ACC_CPPFLAGS)
tests_test_accuracy_bugs_LDADD = libmpr.la -lm

# The speed / accuracy trade (bench/accuracy/run drives it).
noinst_PROGRAMS += bench/accuracy/trade
bench_accuracy_trade_SOURCES = bench/accuracy/trade.c
bench_accuracy_trade_CPPFLAGS = $(AM_CPPFLAGS) -I$(top_srcdir)/libmpr -I$(top_srcdir)/programs
bench_accuracy_trade_LDADD = libmpr.la -lm $(PTHREAD_LIBS)
dist_noinst_SCRIPTS += bench/accuracy/run

check_PROGRAMS += tests/test-extremes
TESTS += tests/test-extremes
tests_test_extremes_SOURCES = tests/test-extremes.c
tests_test_extremes_CPPFLAGS = $(AM_CPPFLAGS) -I$(top_srcdir)/tests
tests_test_extremes_LDADD = libmpr.la -lm

EXTRA_DIST += doc/ACCURACY.md doc/img/accuracy-trade.png doc/img/accuracy-trade-cuda-gp.png \
	doc/img/accuracy-trade-opencl-gp.png doc/img/accuracy-trade-cuda.png
