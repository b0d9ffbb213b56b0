# tests/oclgrind.mk - `make check-oclgrind': the OpenCL kernels under
# Oclgrind (Debian package oclgrind), its data-race detection on: a few
# tiny renders (tests/oclgrind-scenes.c) judged against the CPU, and the
# findings judged by tests/oclgrind-check.sh. Run by .ci/run; skipped when
# Oclgrind or the OpenCL backend is missing. It takes a few minutes:
# Oclgrind simulates every work item.
check_PROGRAMS += tests/oclgrind-scenes
tests_oclgrind_scenes_CPPFLAGS = $(AM_CPPFLAGS) $(TEST_CFLAGS)
tests_oclgrind_scenes_LDADD = libmpr.la -lm
EXTRA_DIST += tests/oclgrind-check.sh
OCLGRIND = oclgrind

check-oclgrind: tests/oclgrind-scenes$(EXEEXT)
	@if ! command -v $(OCLGRIND) > /dev/null 2>&1; then \
	  echo "check-oclgrind: $(OCLGRIND) not found (apt-get install oclgrind): skipped"; exit 0; fi; \
	if ! grep -q '^#define MPR_HAVE_OPENCL 1' config.h; then \
	  echo "check-oclgrind: built without OpenCL: skipped"; exit 0; fi; \
	OCLGRIND_LOG=oclgrind.log OCLGRIND_TAP=oclgrind.tap MPR_MODELS='$(MPR_MODELS)' \
	  $(SHELL) $(srcdir)/tests/oclgrind-check.sh $(OCLGRIND) ./tests/oclgrind-scenes$(EXEEXT)

clean-local: clean-oclgrind
clean-oclgrind:
	-rm -f oclgrind.log oclgrind.tap
.PHONY: check-oclgrind clean-oclgrind
