# cpu/local.mk - the CPU backend (always built; the reference every other
# backend is tested against).
libmpr_la_SOURCES += cpu/cpu-backend.c
noinst_HEADERS += cpu/cpu-sample.h
# The projection tables (cpu-sample.c) pass 32-byte vectors between static
# inline functions, and gcc notes an ABI change of GCC 4.6 for them even
# under a -Wpsabi pragma; it concerns no caller here, so the file gets
# -Wno-psabi (a library of its own for its flags, as eval-simd.c has).
noinst_LTLIBRARIES += libmpr-cpusample.la
libmpr_cpusample_la_SOURCES = cpu/cpu-sample.c
libmpr_cpusample_la_CPPFLAGS = $(AM_CPPFLAGS)
libmpr_cpusample_la_CFLAGS = $(AM_CFLAGS) -O3 -Wno-psabi
libmpr_la_LIBADD += libmpr-cpusample.la
