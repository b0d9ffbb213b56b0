/*
 * tap.h - a tiny TAP producer for C tests (one test program = one TAP
 * stream; the Automake TAP driver reads it).
 *
 *   int main(void) {
 *       tap_plan(0);                 // 0: print the plan at the end
 *       ok(1 + 1 == 2, "addition");
 *       is_int(f(), 3, "f() is 3");
 *       tap_skip_all("no GPU");      // instead, when nothing can run
 *       return tap_done();
 *   }
 */
#ifndef MPR_TAP_H
#define MPR_TAP_H

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int tap__n, tap__failed, tap__planned;

static inline void tap_plan(int n) {
    tap__planned = n;
    if (n > 0) printf("1..%d\n", n);
}

static inline int tap_okv(int cond, const char *fmt, va_list ap) {
    tap__n++;
    printf("%sok %d - ", cond ? "" : "not ", tap__n);
    vprintf(fmt, ap);
    printf("\n");
    if (!cond) tap__failed++;
    fflush(stdout);
    return cond;
}

static inline int ok(int cond, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
static inline int ok(int cond, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    int r = tap_okv(cond, fmt, ap);
    va_end(ap);
    return r;
}

/* Diagnostics go to stdout as TAP comments. */
static inline void diag(const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 1, 2)))
#endif
    ;
static inline void diag(const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    printf("# ");
    vprintf(fmt, ap);
    printf("\n");
    va_end(ap);
    fflush(stdout);
}

static inline void tap_skip(int n, const char *why) {
    for (int i = 0; i < n; i++) {
        tap__n++;
        printf("ok %d # SKIP %s\n", tap__n, why);
    }
    fflush(stdout);
}

/* Skips the whole program (prints "1..0 # SKIP why") and exits 0. */
static inline void tap_skip_all(const char *why) {
    printf("1..0 # SKIP %s\n", why);
    fflush(stdout);
    exit(0);
}

#define is_int(got, want, ...) \
    do { long long g_ = (long long)(got), w_ = (long long)(want); \
         if (!ok(g_ == w_, __VA_ARGS__)) diag("  got %lld, want %lld", g_, w_); } while (0)

static inline int tap_done(void) {
    if (tap__planned == 0) printf("1..%d\n", tap__n);
    fflush(stdout);
    return tap__failed ? 1 : 0;
}

/* The folder of the shared benchmark models, or NULL (tests then skip). */
static inline const char *tap_models_dir(void) {
    const char *d = getenv("MPR_MODELS");
    return (d && *d) ? d : NULL;
}

#endif /* MPR_TAP_H */
