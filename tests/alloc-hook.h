/*
 * alloc-hook.h - makes the Nth heap allocation fail, and counts live
 * blocks, by replacing malloc, calloc, realloc and free in the test program
 * (forwarding to glibc's __libc_* entry points). Include it in exactly one
 * file of a test. ALLOC_HOOKS is 0 where this cannot work (not glibc, or
 * under AddressSanitizer); tests then skip.
 *
 *   alloc_fail_at = n;  alloc_seen = 0;   arm: allocation n fails
 *   ... call ...
 *   alloc_fail_at = -1;                   disarm
 *   alloc_seen > n                        the call reached allocation n
 *   alloc_live                            blocks currently allocated
 */
#ifndef MPR_ALLOC_HOOK_H
#define MPR_ALLOC_HOOK_H

#include <stddef.h>

#ifndef __has_feature
#define __has_feature(x) 0
#endif
#if defined(__GLIBC__) && !defined(__SANITIZE_ADDRESS__) && !__has_feature(address_sanitizer)
#define ALLOC_HOOKS 1

extern void *__libc_malloc(size_t n);
extern void *__libc_calloc(size_t n, size_t m);
extern void *__libc_realloc(void *p, size_t n);
extern void __libc_free(void *p);

#include <errno.h>
#include <stdatomic.h>
static atomic_long alloc_fail_at = -1;
static atomic_long alloc_seen;
static atomic_long alloc_live;

static int alloc__fail(void) {
    long at = atomic_load(&alloc_fail_at);
    if (at >= 0 && atomic_fetch_add(&alloc_seen, 1) == at) {
        errno = ENOMEM;          /* as malloc does (glibc's threads rely on it) */
        return 1;
    }
    return 0;
}

/* The library is built with -fvisibility=hidden; these must be found. */
__attribute__((visibility("default"))) void *malloc(size_t n) {
    if (alloc__fail()) return NULL;
    void *p = __libc_malloc(n);
    if (p) atomic_fetch_add(&alloc_live, 1);
    return p;
}
__attribute__((visibility("default"))) void *calloc(size_t n, size_t m) {
    if (alloc__fail()) return NULL;
    void *p = __libc_calloc(n, m);
    if (p) atomic_fetch_add(&alloc_live, 1);
    return p;
}
__attribute__((visibility("default"))) void *realloc(void *q, size_t n) {
    if (alloc__fail()) return NULL;
    void *p = __libc_realloc(q, n);
    if (p && !q) atomic_fetch_add(&alloc_live, 1);
    if (q && n == 0 && !p) atomic_fetch_sub(&alloc_live, 1);
    return p;
}
__attribute__((visibility("default"))) void free(void *p) {
    if (p) atomic_fetch_sub(&alloc_live, 1);
    __libc_free(p);
}
#else
#define ALLOC_HOOKS 0
#endif

#endif /* MPR_ALLOC_HOOK_H */
