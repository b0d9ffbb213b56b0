# libmpr/formats/local.mk - the text formats and libfive archives (readers
# and printers), included by Makefile.am.
libmpr_la_SOURCES += \
	libmpr/formats/formats.c \
	libmpr/formats/read-sexp.c \
	libmpr/formats/read-vm.c \
	libmpr/formats/read-frep.c \
	libmpr/formats/print.c
noinst_HEADERS += libmpr/formats/formats.h
EXTRA_DIST += doc/FORMATS.md
