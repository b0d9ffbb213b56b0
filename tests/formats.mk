# tests/formats.mk - tests and fuzz targets of the format readers, included
# by Makefile.am.
check_PROGRAMS += tests/test-formats
TESTS += tests/test-formats
tests_test_formats_SOURCES = tests/test-formats.c
tests_test_formats_CPPFLAGS = $(AM_CPPFLAGS) -I$(top_srcdir)/tests
tests_test_formats_LDADD = libmpr.la
