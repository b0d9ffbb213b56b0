# cpu/local.mk - the CPU backend (always built; the reference every other
# backend is tested against).
libmpr_la_SOURCES += cpu/cpu-backend.c cpu/cpu-sample.c
noinst_HEADERS += cpu/cpu-sample.h
