# tests/formats.mk - tests and fuzz targets of the format readers, included
# by Makefile.am.
check_PROGRAMS += tests/test-formats tests/test-formats-oom
TESTS += tests/test-formats tests/test-formats-oom
tests_test_formats_SOURCES = tests/test-formats.c tests/tree-equiv.h
tests_test_formats_CPPFLAGS = $(AM_CPPFLAGS) -I$(top_srcdir)/tests
tests_test_formats_LDADD = libmpr.la $(PTHREAD_LIBS)
tests_test_formats_oom_SOURCES = tests/test-formats-oom.c
tests_test_formats_oom_CPPFLAGS = $(AM_CPPFLAGS) -I$(top_srcdir)/tests
tests_test_formats_oom_LDADD = libmpr.la
noinst_HEADERS += tests/stream-feed.h tests/slurp.h
check_PROGRAMS += tests/test-stream
TESTS += tests/test-stream
tests_test_stream_SOURCES = tests/test-stream.c tests/tree-equiv.h
tests_test_stream_CPPFLAGS = $(AM_CPPFLAGS) -I$(top_srcdir)/tests
tests_test_stream_CFLAGS = $(AM_CFLAGS) -fno-builtin
tests_test_stream_LDADD = libmpr.la $(PTHREAD_LIBS)

# libFuzzer targets (configure CC=clang --enable-fuzzers; or, without
# configure, tests/fuzz/build.sh). The readers are compiled into each target
# so that they are instrumented.
MPR_FUZZ_LIB = libmpr/core/errors.c libmpr/core/tree.c libmpr/core/atomic-file.c \
	libmpr/formats/formats.c \
	libmpr/formats/read-sexp.c libmpr/formats/read-vm.c libmpr/formats/read-frep.c \
	libmpr/formats/print.c
MPR_FUZZ_FLAGS = -fsanitize=fuzzer,address,undefined
if ENABLE_FUZZERS
noinst_PROGRAMS += tests/fuzz/fuzz-sexp tests/fuzz/fuzz-vm tests/fuzz/fuzz-frep
endif
tests_fuzz_fuzz_sexp_SOURCES = tests/fuzz/fuzz-sexp.c tests/fuzz/fuzz-common.h $(MPR_FUZZ_LIB)
tests_fuzz_fuzz_sexp_CFLAGS = $(AM_CFLAGS) $(MPR_FUZZ_FLAGS)
tests_fuzz_fuzz_sexp_LDFLAGS = $(MPR_FUZZ_FLAGS)
tests_fuzz_fuzz_vm_SOURCES = tests/fuzz/fuzz-vm.c tests/fuzz/fuzz-common.h $(MPR_FUZZ_LIB)
tests_fuzz_fuzz_vm_CFLAGS = $(AM_CFLAGS) $(MPR_FUZZ_FLAGS)
tests_fuzz_fuzz_vm_LDFLAGS = $(MPR_FUZZ_FLAGS)
tests_fuzz_fuzz_frep_SOURCES = tests/fuzz/fuzz-frep.c tests/fuzz/fuzz-common.h $(MPR_FUZZ_LIB)
tests_fuzz_fuzz_frep_CFLAGS = $(AM_CFLAGS) $(MPR_FUZZ_FLAGS)
tests_fuzz_fuzz_frep_LDFLAGS = $(MPR_FUZZ_FLAGS)

EXTRA_DIST += \
	tests/fuzz/build.sh \
	tests/fuzz/sexp.dict \
	tests/fuzz/vm.dict \
	tests/fuzz/frep.dict \
	tests/fuzz/corpus-sexp/atom.sexp \
	tests/fuzz/corpus-sexp/circle.sexp \
	tests/fuzz/corpus-sexp/comments.sexp \
	tests/fuzz/corpus-sexp/nested.sexp \
	tests/fuzz/corpus-sexp/numbers.sexp \
	tests/fuzz/corpus-sexp/ops.sexp \
	tests/fuzz/corpus-sexp/vars.sexp \
	tests/fuzz/corpus-vm/circle.vm \
	tests/fuzz/corpus-vm/leaf.vm \
	tests/fuzz/corpus-vm/numbers.vm \
	tests/fuzz/corpus-vm/ops.vm \
	tests/fuzz/corpus-vm/vars.vm \
	tests/fuzz/corpus-frep/circle-default.frep \
	tests/fuzz/corpus-frep/circle-packed.frep \
	tests/fuzz/corpus-frep/ops-default.frep \
	tests/fuzz/corpus-frep/ops-packed.frep \
	tests/fuzz/corpus-frep/vars.frep \
	tests/fuzz/corpus-frep/free-vars.frep \
	tests/fuzz/regress/frep-default-add.frep \
	tests/fuzz/regress/frep-truncated-escape.frep \
	tests/fuzz/regress/sexp-nan-folding.sexp \
	tests/fuzz/regress/sexp-unclosed.sexp \
	tests/fuzz/regress/vm-duplicate.vm
