/*
 * errors.h - the internal side of error reporting and of memory: every
 * library file that can fail includes this (not the backend interface).
 *
 * Failures are recorded with mpr__fail (the thread's message, read by
 * mpr_errmsg) and returned as an mpr_status; backend calls also keep the
 * message on the backend (mpr__be_fail in backend/backend.h). Nothing here
 * prints or exits.
 *
 * All host memory of the library goes through mpr__malloc / mpr__calloc /
 * mpr__realloc / mpr__free, which call the allocator installed with
 * mpr_set_allocator (the C library's by default), so that tests can fail
 * the Nth allocation and embedders can account for memory.
 */
#ifndef MPR_ERRORS_H
#define MPR_ERRORS_H

#include "mpr.h"

#include <stdarg.h>
#include <stddef.h>

/* Records `fmt` (printf-style; NULL: the status's own sentence) as the
 * thread's error message and returns st. */
mpr_status mpr__fail(mpr_status st, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
mpr_status mpr__vfail(mpr_status st, const char *fmt, va_list ap);

/* The library's allocator (see mpr_set_allocator). mpr__calloc checks
 * n * size for overflow; mpr__free(NULL) does nothing. */
void *mpr__malloc(size_t size);
void *mpr__calloc(size_t n, size_t size);
void *mpr__realloc(void *p, size_t size);
void mpr__free(void *p);

#endif /* MPR_ERRORS_H */
