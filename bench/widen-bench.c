/*
 * widen-bench - the GPU backends' host step that turns a frame's mask bits
 * into a GRAY8 mask (gpu/gp-host.c, mpr__gp_widen_row): the byte table
 * against the AVX2 loop, on the same random bits, into the same image.
 *
 *   widen-bench [-s N] [-r ROUNDS]
 *
 * N^2 pixels (default 1024); each round times one widening of every row
 * with each variant (interleaved), and prints the medians in microseconds
 * and their ratio. Exits 1 if the two images differ at any width from 1 to
 * 130 or at N.
 */
#include "config.h"
#include "gp-host.h"
#include "prog-time.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int same_at(uint32_t w, const uint8_t *src) {
    uint8_t a[1024], b[1024];
    mpr__gp_widen_row(src, a, w, 0);
    mpr__gp_widen_row(src, b, w, 1);
    return !memcmp(a, b, w);
}

int main(int argc, char **argv) {
    uint32_t n = 1024;
    int rounds = 30;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "-s") && i + 1 < argc) n = (uint32_t)atoi(argv[++i]);
        else if (!strcmp(argv[i], "-r") && i + 1 < argc) rounds = atoi(argv[++i]);
        else { fprintf(stderr, "usage: widen-bench [-s N] [-r ROUNDS]\n"); return 2; }
    }
    if (n < 8 || n > 65536 || rounds < 1) { fprintf(stderr, "widen-bench: bad size or rounds\n"); return 2; }
    const size_t pitch = (n + 7) / 8;
    uint8_t *bits = malloc(pitch * n), *img = malloc((size_t)n * n), *ref = malloc((size_t)n * n);
    double *t0 = malloc(sizeof *t0 * (size_t)rounds), *t1 = malloc(sizeof *t1 * (size_t)rounds);
    if (!bits || !img || !ref || !t0 || !t1) { fprintf(stderr, "widen-bench: out of memory\n"); return 1; }
    srand(1);
    for (size_t i = 0; i < pitch * n; i++) bits[i] = (uint8_t)rand();
    int bad = 0;
    for (uint32_t w = 1; w <= 130; w++) bad |= !same_at(w, bits);
    for (int r = 0; r < rounds; r++) {
        double a = now_ms();
        for (uint32_t y = 0; y < n; y++) mpr__gp_widen_row(bits + y * pitch, ref + (size_t)y * n, n, 0);
        double b = now_ms();
        for (uint32_t y = 0; y < n; y++) mpr__gp_widen_row(bits + y * pitch, img + (size_t)y * n, n, 1);
        double c = now_ms();
        t0[r] = (b - a) * 1e3;
        t1[r] = (c - b) * 1e3;
    }
    bad |= memcmp(ref, img, (size_t)n * n) != 0;
    const double m0 = median_ms(t0, (size_t)rounds), m1 = median_ms(t1, (size_t)rounds);
    printf("widen %u^2: table %.1f us, simd %.1f us (median of %d), simd / table %.2f%s\n", n, m0, m1, rounds,
           m1 / m0, bad ? "; IMAGES DIFFER" : "");
    free(bits); free(img); free(ref); free(t0); free(t1);
    return bad;
}
