# tests/formats.mk - rules for this area (included by Makefile.am)
