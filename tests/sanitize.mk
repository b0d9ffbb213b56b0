# tests/sanitize.mk - the test suite under AddressSanitizer (with
# LeakSanitizer) and UndefinedBehaviorSanitizer, and a bounded fuzzing run;
# included by Makefile.am, both run by .ci/run.
#
# `make check-sanitize': builds the distributed sources (make distdir) once
# more in sanitize-build/ with SANITIZE_CFLAGS and runs `make check' there.
# Any finding fails the test that triggered it (-fno-sanitize-recover; leaks
# make the program exit non-zero). The GPU backends and the Guile bindings
# are left out: device code is not instrumented, and Guile loads libmpr
# into an uninstrumented interpreter. Tests that replace malloc (the
# allocation-failure tests) skip themselves under ASan.
#
# `make check-fuzz': builds the libFuzzer targets (tests/fuzz/build.sh,
# clang) and runs each for FUZZ_SECONDS from a copy of its seed corpus and
# the regression inputs (tests/fuzz/run.sh).
SANITIZE_CC = $(CC)
SANITIZE_FLAGS = -fsanitize=address,undefined -fsanitize=float-cast-overflow \
	-fno-sanitize-recover=all
SANITIZE_CFLAGS = -g -O1 -fno-omit-frame-pointer $(SANITIZE_FLAGS)
SANITIZE_CONFIGURE_FLAGS = --disable-shared --without-cuda --without-opencl --without-guile
SANITIZE_ENV = ASAN_OPTIONS=detect_leaks=1:abort_on_error=0:strict_string_checks=1 \
	UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1

check-sanitize: distdir
	rm -rf sanitize-build
	mkdir sanitize-build
	cd sanitize-build && ../$(distdir)/configure CC='$(SANITIZE_CC)' \
	  CFLAGS='$(SANITIZE_CFLAGS)' LDFLAGS='$(SANITIZE_FLAGS)' MPR_MODELS='$(MPR_MODELS)' \
	  $(SANITIZE_CONFIGURE_FLAGS) > configure.log
	cd sanitize-build && $(MAKE) $(AM_MAKEFLAGS) > build.log
	@cd sanitize-build && if $(SANITIZE_ENV) $(MAKE) $(AM_MAKEFLAGS) check > check.log 2>&1; then \
	  sed -n 's/^# \(TOTAL\|PASS\|SKIP\|FAIL\|ERROR\): */  \1 /p' test-suite.log | tr '\n' ' '; \
	  echo; echo "check-sanitize: no finding"; \
	else \
	  cat test-suite.log; echo "check-sanitize: FAILED (logs in sanitize-build/)"; exit 1; \
	fi
	$(am__remove_distdir)
	rm -rf sanitize-build

FUZZ_SECONDS = 60
check-fuzz:
	FUZZ_SECONDS='$(FUZZ_SECONDS)' $(SHELL) $(srcdir)/tests/fuzz/run.sh "$(abs_builddir)/fuzz-build"

clean-local: clean-sanitize
clean-sanitize:
	-rm -rf sanitize-build fuzz-build
.PHONY: check-sanitize check-fuzz clean-sanitize
EXTRA_DIST += tests/fuzz/run.sh
