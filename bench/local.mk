# bench/local.mk - rules for this area (included by Makefile.am)
#
# `make bench` (or bench/run from a build directory) measures the CPU
# backend, the compiled-C brute force and any GPU backend present, and
# rewrites its sections of bench/RESULTS.md and the doc/img/bench-*.png
# plots. Never part of `make check`: it takes long and its numbers are
# timings.
noinst_PROGRAMS += bench/mpr-bench
bench_mpr_bench_SOURCES = bench/mpr-bench.c
bench_mpr_bench_LDADD = libmpr.la -ldl -lm $(PTHREAD_LIBS)

EXTRA_DIST += bench/run bench/plots.gp

bench: mpr-render$(EXEEXT) bench/mpr-bench$(EXEEXT)
	MPR_MODELS='$(MPR_MODELS)' $(SHELL) $(srcdir)/bench/run --build . --src $(srcdir) $(BENCH_FLAGS)
.PHONY: bench

# The mesher's benchmark (bench/mesh-run drives it, and libfive's mesher
# beside it where a libfive build exists).
noinst_PROGRAMS += bench/mesh-bench
bench_mesh_bench_SOURCES = bench/mesh-bench.c
bench_mesh_bench_CPPFLAGS = $(AM_CPPFLAGS) -I$(top_srcdir)/libmpr -I$(top_srcdir)/tests
bench_mesh_bench_LDADD = libmpr.la -lm
EXTRA_DIST += bench/mesh-run bench/mesh-libfive.cpp
