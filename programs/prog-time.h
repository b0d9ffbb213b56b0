/*
 * prog-time.h - wall-clock timing shared by the programs and benchmarks
 * (mpr-render --repeat, bench/mpr-bench, bench/cuda-bench,
 * bench/accuracy/trade): a monotonic clock in milliseconds and the
 * ordering and median of a set of times. Header-only: include it in one
 * file of a program.
 */
#ifndef MPR_PROG_TIME_H
#define MPR_PROG_TIME_H

#include <stddef.h>
#include <stdlib.h>
#include <time.h>

/* Milliseconds on the monotonic clock. */
static inline double now_ms(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

/* qsort comparison of doubles, ascending. */
static inline int cmp_double(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* Sorts v[0 .. n) and returns its median (the mean of the two middle
 * values for even n; 0 for none). */
static inline double median_ms(double *v, size_t n) {
    if (!n) return 0.0;
    qsort(v, n, sizeof *v, cmp_double);
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

#endif /* MPR_PROG_TIME_H */
