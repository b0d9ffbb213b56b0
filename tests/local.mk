# tests/local.mk - C tests of the core and the CPU backend.
noinst_HEADERS += tests/tap.h
