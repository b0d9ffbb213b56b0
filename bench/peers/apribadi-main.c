/*
 * apribadi-main.c - our timing driver for apribadi/prospero-challenge-renderer.
 *
 * Replaces the peer's main.c (which times a fixed loop with a macOS-only
 * clock). Calls the peer's render() on the program that the peer's
 * preprocess.py generated from prospero.vm (prospero.c, included here as
 * the peer's main.c does).
 *
 *   apribadi SIZE REPEAT [OUT.pgm]
 *
 * SIZE: a power of two in [512, 4096] (the peer's precondition).
 * Threads: OMP_NUM_THREADS. One warm-up frame, then REPEAT timed frames,
 * each the wall clock (CLOCK_MONOTONIC) around one render() call. Prints
 * "... R runs, min A ms, median B ms, max C ms", the line format of
 * mpr-render --repeat. The image: 8 bits a pixel, top row first; the peer
 * writes 255 for filled and 0 for empty pixels it evaluates, and grays for
 * tiles it fills whole (192/160 filled, 64/96 empty): >= 128 is filled.
 */
#define _POSIX_C_SOURCE 200809L
#include <omp.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "render.h"
#include "prospero.c"

#ifdef PEER_STATS
#include "apribadi-count.h"
_Atomic long long peer_spec_calls[13], peer_spec_in[13], peer_spec_out[13], peer_spec_const[13],
    peer_leaf_calls, peer_leaf_len, peer_leaf_geom;
int peer_resolution;
#endif

static double now_ms(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

static int cmp_double(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

int main(int argc, char **argv) {
    if (argc < 3) {
        fprintf(stderr, "usage: %s SIZE REPEAT [OUT.pgm]\n", argv[0]);
        return 2;
    }
    size_t n = (size_t)atoi(argv[1]);
    int repeat = atoi(argv[2]);
    if (n < 512 || n > 4096 || (n & (n - 1))) {
        fprintf(stderr, "%s: SIZE must be a power of two in [512, 4096]\n", argv[0]);
        return 2;
    }
    if (repeat < 1) repeat = 1;
    uint8_t *img = malloc(n * n);
    double *ms = malloc((size_t)repeat * sizeof *ms);
    if (!img || !ms) return 1;
#ifdef PEER_STATS
    peer_resolution = (int)n;
#endif
    render(PROSPERO_GEOMETRY, PROSPERO_CODE_LEN, PROSPERO_CODE, -1.0f, 1.0f, -1.0f, 1.0f, n,
           (uint8_t(*)[n])img);
#ifdef PEER_STATS
    for (int l = 0; l < 13; l++) peer_spec_calls[l] = peer_spec_in[l] = peer_spec_out[l] = peer_spec_const[l] = 0;
    peer_leaf_calls = peer_leaf_len = peer_leaf_geom = 0;
#endif
    for (int r = 0; r < repeat; r++) {
        double t0 = now_ms();
        render(PROSPERO_GEOMETRY, PROSPERO_CODE_LEN, PROSPERO_CODE, -1.0f, 1.0f, -1.0f, 1.0f, n,
               (uint8_t(*)[n])img);
        ms[r] = now_ms() - t0;
    }
    qsort(ms, (size_t)repeat, sizeof *ms, cmp_double);
    printf("apribadi prospero 2d %zux%zu: %d runs, min %.3f ms, median %.3f ms, max %.3f ms (%d threads)\n",
           n, n, repeat, ms[0], ms[repeat / 2], ms[repeat - 1], omp_get_max_threads());
#ifdef PEER_STATS
    double px = (double)n * n * repeat, tot = 0;
    printf("stats: %zu instructions in the preprocessed program, per frame:\n", (size_t)PROSPERO_CODE_LEN);
    for (int l = 12; l >= 0; l--) {
        long long c = peer_spec_calls[l];
        if (!c) continue;
        long long sub = 16 * c - peer_spec_const[l];
        tot += 16.0 * peer_spec_in[l];
        printf("  specialise %4d -> 16 x %3d: %8.1f calls, mean program in %.1f, out (non-constant) %.1f, "
               "%.1f%% of subregions constant; %.2f instruction-boxes per pixel\n",
               1 << l, (1 << l) / 4, (double)c / repeat, (double)peer_spec_in[l] / c,
               sub ? (double)peer_spec_out[l] / sub : 0.0, 100.0 * peer_spec_const[l] / (16.0 * c),
               16.0 * peer_spec_in[l] / px);
    }
    double leaf = 256.0 * peer_leaf_len;
    printf("  leaves 16x16: %.1f, mean program %.1f (%.1f LINE/ELLIPSE), %.2f instruction-pixels per pixel\n",
           (double)peer_leaf_calls / repeat, peer_leaf_calls ? (double)peer_leaf_len / peer_leaf_calls : 0.0,
           peer_leaf_calls ? (double)peer_leaf_geom / peer_leaf_calls : 0.0, leaf / px);
    printf("  total instructions per pixel: %.2f (analysis %.2f + leaf %.2f)\n", (tot + leaf) / px, tot / px,
           leaf / px);
#endif
    if (argc > 3) {
        FILE *f = fopen(argv[3], "wb");
        if (!f || fprintf(f, "P5\n%zu %zu\n255\n", n, n) < 0 || fwrite(img, n * n, 1, f) != 1 || fclose(f) != 0) {
            fprintf(stderr, "%s: cannot write %s\n", argv[0], argv[3]);
            return 1;
        }
    }
    free(img);
    free(ms);
    return 0;
}
