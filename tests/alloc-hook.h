/*
 * alloc-hook.h - out-of-memory tests through the library's allocator hook
 * (mpr_set_allocator): an allocator that makes the Nth allocation fail and
 * counts the blocks alive, and the sweep every OOM test runs. Include it
 * in one file of a test; everything is static.
 *
 *   alloc_hook_install();                   once, before any other call
 *   n = alloc_sweep("what", call, check, ctx);
 *
 * alloc_sweep runs call(ctx) with allocation 0 failing, then 1, 2, ...
 * until a call no longer reaches the failing allocation. Every call must
 * return MPR_OK or MPR_ERR_NOMEM (a call returns another status, such as
 * MPR_ERR_INTERNAL, to report a wrong result of its own, like an OUT
 * pointer not NULLed) and leave as many blocks allocated as before it. If
 * `check` is not NULL it runs after each call with nothing failing (the
 * allocator disarmed) and returns 0 when the library is still whole (for
 * instance, a backend renders the same image again). The result is the
 * number of failure points tried, or -1 after a diagnostic.
 *
 * Only the library's own host allocations are counted and failed: those of
 * the C library (threads, stdio), of OpenCL or CUDA drivers and of libpng
 * itself do not go through the hook (libpng's do, since mpr_image_write_png
 * hands it the library's allocator).
 */
#ifndef MPR_ALLOC_HOOK_H
#define MPR_ALLOC_HOOK_H

#include "mpr.h"
#include "tap.h"

#include <stdatomic.h>
#include <stdlib.h>

static atomic_long alloc_fail_at = -1;   /* the allocation that fails; -1 none */
static atomic_long alloc_seen;           /* allocations since arming */
static atomic_long alloc_live;           /* blocks allocated through the hook */

static inline int alloc__fail(void) {
    long at = atomic_load(&alloc_fail_at);
    return at >= 0 && atomic_fetch_add(&alloc_seen, 1) == at;
}

static inline void *alloc__malloc(size_t n, void *user) {
    (void)user;
    if (alloc__fail()) return NULL;
    void *p = malloc(n);
    if (p) atomic_fetch_add(&alloc_live, 1);
    return p;
}

static inline void *alloc__realloc(void *p, size_t n, void *user) {
    (void)user;
    if (alloc__fail()) return NULL;
    return realloc(p, n);        /* never NULL in, never 0 bytes (mpr.h) */
}

static inline void alloc__free(void *p, void *user) {
    (void)user;
    if (p) atomic_fetch_sub(&alloc_live, 1);
    free(p);
}

static inline void alloc_hook_install(void) {
    mpr_allocator a = {alloc__malloc, alloc__realloc, alloc__free, NULL};
    if (mpr_set_allocator(&a) != MPR_OK) {
        printf("Bail out! mpr_set_allocator: %s\n", mpr_errmsg());
        exit(1);
    }
}

/* Inside a call: allocations between these two neither fail nor count
 * (for checking a result with the library's help). */
static long alloc__paused = -1;
static inline void alloc_pause(void) { alloc__paused = atomic_exchange(&alloc_fail_at, -1); }
static inline void alloc_resume(void) { atomic_store(&alloc_fail_at, alloc__paused); }

typedef mpr_status (*alloc_call)(void *ctx);
typedef int (*alloc_check)(void *ctx);

/* alloc_sweep_release: the same, but a failing call may also free blocks
 * it did not allocate (a backend that drops its resident tape when a new
 * one fails to upload); only blocks left over count as leaked. */
static inline long alloc__sweep(const char *what, alloc_call call, alloc_check check, void *ctx, int may_release);
static inline long alloc_sweep(const char *what, alloc_call call, alloc_check check, void *ctx) {
    return alloc__sweep(what, call, check, ctx, 0);
}
static inline long alloc_sweep_release(const char *what, alloc_call call, alloc_check check, void *ctx) {
    return alloc__sweep(what, call, check, ctx, 1);
}

static inline long alloc__sweep(const char *what, alloc_call call, alloc_check check, void *ctx, int may_release) {
    for (long n = 0;; n++) {
        long before = atomic_load(&alloc_live);
        atomic_store(&alloc_seen, 0);
        atomic_store(&alloc_fail_at, n);
        mpr_status st = call(ctx);
        atomic_store(&alloc_fail_at, -1);
        int hit = atomic_load(&alloc_seen) > n;
        if (st != MPR_OK && st != MPR_ERR_NOMEM) {
            diag("%s, allocation %ld failing: %s (%s)", what, n, mpr_status_name(st), mpr_errmsg());
            return -1;
        }
        if (atomic_load(&alloc_live) > before || (!may_release && atomic_load(&alloc_live) != before)) {
            diag("%s, allocation %ld failing: %ld blocks leaked", what, n, atomic_load(&alloc_live) - before);
            return -1;
        }
        if (check && check(ctx) != 0) {
            diag("%s, allocation %ld failing: the next call went wrong", what, n);
            return -1;
        }
        if (!hit) return n;
    }
}

#endif /* MPR_ALLOC_HOOK_H */
