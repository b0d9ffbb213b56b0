# libmpr/local.mk - the library's core: trees, tapes, evaluators, op math,
# errors and memory, the backend interface and registry (the formats are
# in libmpr/formats/local.mk, the CPU backend in cpu/local.mk).
libmpr_la_SOURCES += \
	libmpr/core/errors.c \
	libmpr/core/tree.c \
	libmpr/core/tape.c \
	libmpr/core/shorten.c \
	libmpr/core/eval.c \
	libmpr/core/image.c \
	libmpr/core/atomic-file.c \
	libmpr/backend/backend.c
noinst_HEADERS += \
	libmpr/core/errors.h \
	libmpr/core/atomic-file.h \
	libmpr/core/eval.h \
	libmpr/core/tape.h \
	libmpr/core/util.h \
	libmpr/math/mpr-math.h \
	libmpr/math/mpr-math-rules.h \
	libmpr/math/mpr-math-real.inc \
	libmpr/math/mpr-sample.h \
	libmpr/math/mpr-shade.h \
	libmpr/backend/backend.h
libmpr_la_CFLAGS = $(AM_CFLAGS) -O3
