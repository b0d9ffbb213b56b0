# libmpr/formats.mk - the text formats and libfive archives (readers and
# printers), included by Makefile.am.
libmpr_la_SOURCES += \
	libmpr/formats.c \
	libmpr/read-sexp.c \
	libmpr/read-vm.c \
	libmpr/read-frep.c \
	libmpr/print.c
noinst_HEADERS += libmpr/formats.h
EXTRA_DIST += doc/FORMATS.md
