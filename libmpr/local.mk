# libmpr/local.mk - the C core and the CPU backend.
libmpr_la_SOURCES += \
	libmpr/status.c \
	libmpr/tree.c
noinst_HEADERS += \
	libmpr/backend.h \
	libmpr/mpr-math.h \
	libmpr/mpr-math-rules.h \
	libmpr/mpr-sample.h \
	libmpr/tape.h \
	libmpr/util.h
