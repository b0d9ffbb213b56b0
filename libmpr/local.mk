# libmpr/local.mk - the C core and the CPU backend.
libmpr_la_SOURCES += \
	libmpr/status.c \
	libmpr/tree.c \
	libmpr/tape.c \
	libmpr/eval.c \
	libmpr/backend.c \
	libmpr/image.c \
	libmpr/render-cpu.c
noinst_HEADERS += \
	libmpr/backend.h \
	libmpr/eval.h \
	libmpr/mpr-math.h \
	libmpr/mpr-math-rules.h \
	libmpr/mpr-math-real.inc \
	libmpr/mpr-sample.h \
	libmpr/tape.h \
	libmpr/util.h
libmpr_la_CFLAGS = $(AM_CFLAGS) -O3

bin_PROGRAMS += mpr-render
mpr_render_SOURCES = libmpr/mpr-render.c
mpr_render_CPPFLAGS = $(AM_CPPFLAGS) -DMPR_LIBEXECDIR='"$(libexecdir)"'
mpr_render_LDADD = libmpr.la
