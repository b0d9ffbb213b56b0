# bench/local.mk - rules for this area (included by Makefile.am)
#
# `make bench` (or bench/run from a build directory) measures the CPU
# backend, the compiled-C brute force and any GPU backend present, and
# rewrites its sections of bench/RESULTS.md and the doc/img/bench-*.png
# plots. Never part of `make check`: it takes long and its numbers are
# timings.
noinst_PROGRAMS += bench/mpr-bench
bench_mpr_bench_SOURCES = bench/mpr-bench.c
bench_mpr_bench_CPPFLAGS = $(AM_CPPFLAGS) -I$(top_srcdir)/programs
bench_mpr_bench_LDADD = libmpr.la -ldl -lm $(PTHREAD_LIBS)

# Re-rendering with a free variable (mpr_tape_bind) against recompiling.
noinst_PROGRAMS += bench/mpr-vars-bench
bench_mpr_vars_bench_SOURCES = bench/mpr-vars-bench.c
bench_mpr_vars_bench_LDADD = libmpr.la -lm

EXTRA_DIST += bench/run bench/plots.gp

# The CPU engine work (issue 13): interleaved A/B timing of two mpr-render
# builds, and image equality of two builds on the shared models.
EXTRA_DIST += bench/ab-cpu bench/cmp-images

# Peers built from their public sources (bench/peers/README.md); never built
# by make: the scripts fetch and build them outside the tree.
EXTRA_DIST += bench/peers/README.md bench/peers/get bench/peers/build-all \
	bench/peers/build-janos95 bench/peers/build-apribadi bench/peers/build-libfive \
	bench/peers/run bench/peers/profile bench/peers/janos95-main.cpp \
	bench/peers/apribadi-main.c bench/peers/apribadi-simde.h bench/peers/apribadi-count.h \
	bench/peers/libfive-render.cpp bench/peers/imgcmp.c bench/peers/prune-sim.c

bench: mpr-render$(EXEEXT) bench/mpr-bench$(EXEEXT)
	MPR_MODELS='$(MPR_MODELS)' $(SHELL) $(srcdir)/bench/run --build . --src $(srcdir) $(BENCH_FLAGS)
.PHONY: bench

# The mesher's benchmark (bench/mesh-run drives it, and libfive's mesher
# beside it where a libfive build exists).
noinst_PROGRAMS += bench/mesh-bench
bench_mesh_bench_SOURCES = bench/mesh-bench.c
bench_mesh_bench_CPPFLAGS = $(AM_CPPFLAGS) -I$(top_srcdir)/libmpr -I$(top_srcdir)/tests -I$(top_srcdir)/programs
bench_mesh_bench_LDADD = libmpr.la -lm
EXTRA_DIST += bench/mesh-run bench/mesh-models bench/mesh-libfive.cpp bench/mesh-carry.sh bench/mesh-device.sh
