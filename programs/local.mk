# programs/local.mk - the command-line programs, built on the public API
# only (libmpr/mpr.h).
bin_PROGRAMS += mpr-render
mpr_render_SOURCES = programs/mpr-render.c
mpr_render_CPPFLAGS = $(AM_CPPFLAGS) -DMPR_LIBEXECDIR='"$(libexecdir)"'
mpr_render_LDADD = libmpr.la
# Timing helpers shared with the benchmarks (bench/).
noinst_HEADERS += programs/prog-time.h
