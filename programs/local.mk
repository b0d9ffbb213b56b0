# programs/local.mk - the command-line programs, built on the public API
# only (libmpr/mpr.h). model-load.c reads model files for all of them and
# holds their shared option and exit-status helpers.
noinst_HEADERS += programs/model-load.h
bin_PROGRAMS += mpr-render
mpr_render_SOURCES = programs/mpr-render.c programs/model-load.c
mpr_render_CPPFLAGS = $(AM_CPPFLAGS) -DMPR_LIBEXECDIR='"$(libexecdir)"'
mpr_render_LDADD = libmpr.la
bin_PROGRAMS += mpr-mesh
mpr_mesh_SOURCES = programs/mpr-mesh.c programs/model-load.c
mpr_mesh_CPPFLAGS = $(AM_CPPFLAGS) -DMPR_LIBEXECDIR='"$(libexecdir)"'
mpr_mesh_LDADD = libmpr.la -lm
# Timing helpers shared with the benchmarks (bench/).
noinst_HEADERS += programs/prog-time.h
