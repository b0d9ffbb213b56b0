/*
 * errors.c - status names, messages, the per-thread error message, and the
 * library's allocator hook.
 */
#include "config.h"
#include "backend/backend.h"

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static _Thread_local char mpr__errbuf[1024];

MPR_API const char *mpr_version(void) { return PACKAGE_VERSION; }

MPR_API const char *mpr_status_name(mpr_status s) {
    switch (s) {
#define MPR__NAME(name, value, msg) case MPR_##name: return "MPR_" #name;
    MPR_STATUS_LIST(MPR__NAME)
#undef MPR__NAME
    default: return "MPR_UNKNOWN";
    }
}

MPR_API const char *mpr_status_str(mpr_status s) {
    switch (s) {
#define MPR__MSG(name, value, msg) case MPR_##name: return msg;
    MPR_STATUS_LIST(MPR__MSG)
#undef MPR__MSG
    default: return "unknown status";
    }
}

MPR_API const char *mpr_errmsg(void) { return mpr__errbuf; }

mpr_status mpr__vfail(mpr_status st, const char *fmt, va_list ap) {
    if (fmt) vsnprintf(mpr__errbuf, sizeof mpr__errbuf, fmt, ap);
    else snprintf(mpr__errbuf, sizeof mpr__errbuf, "%s", mpr_status_str(st));
    return st;
}

mpr_status mpr__fail(mpr_status st, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    mpr__vfail(st, fmt, ap);
    va_end(ap);
    return st;
}

mpr_status mpr__be_fail(mpr_backend *be, mpr_status st, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    mpr__vfail(st, fmt, ap);
    va_end(ap);
    if (be) snprintf(be->errmsg, sizeof be->errmsg, "%s", mpr__errbuf);
    return st;
}

/* ---- allocator ------------------------------------------------------- */

static void *mpr__libc_malloc(size_t n, void *user) { (void)user; return malloc(n); }
static void *mpr__libc_realloc(void *p, size_t n, void *user) { (void)user; return realloc(p, n); }
static void mpr__libc_free(void *p, void *user) { (void)user; free(p); }

static mpr_allocator mpr__alloc = {mpr__libc_malloc, mpr__libc_realloc, mpr__libc_free, NULL};

MPR_API mpr_status mpr_set_allocator(const mpr_allocator *a) {
    if (!a) {
        mpr__alloc.malloc = mpr__libc_malloc;
        mpr__alloc.realloc = mpr__libc_realloc;
        mpr__alloc.free = mpr__libc_free;
        mpr__alloc.user = NULL;
        return MPR_OK;
    }
    if (!a->malloc || !a->realloc || !a->free)
        return mpr__fail(MPR_ERR_INVALID, "mpr_set_allocator: every function must be set");
    mpr__alloc = *a;
    return MPR_OK;
}

MPR_API void mpr_get_allocator(mpr_allocator *a) {
    if (a) *a = mpr__alloc;
}

void *mpr__malloc(size_t size) { return mpr__alloc.malloc(size ? size : 1, mpr__alloc.user); }

void *mpr__calloc(size_t n, size_t size) {
    if (size && n > SIZE_MAX / size) return NULL;
    size_t bytes = n * size;
    void *p = mpr__alloc.malloc(bytes ? bytes : 1, mpr__alloc.user);
    if (p) memset(p, 0, bytes);
    return p;
}

void *mpr__realloc(void *p, size_t size) {
    if (!p) return mpr__malloc(size);
    return mpr__alloc.realloc(p, size ? size : 1, mpr__alloc.user);
}

void mpr__free(void *p) {
    if (p) mpr__alloc.free(p, mpr__alloc.user);
}

MPR_API void mpr_free(void *p) { mpr__free(p); }
