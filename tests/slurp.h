/*
 * slurp.h - slurp(path, &len): a file read whole into malloc'd memory
 * (the caller frees it), NULL when it cannot be opened or memory runs
 * out; *len gets its size. For tests that compare or feed whole files.
 */
#ifndef MPR_TEST_SLURP_H
#define MPR_TEST_SLURP_H

#include <stdio.h>
#include <stdlib.h>

static inline void *slurp(const char *path, size_t *len) {
    FILE *f = fopen(path, "rb");
    *len = 0;
    if (!f) return NULL;
    char *buf = NULL;
    size_t cap = 0, n = 0, k;
    do {
        if (n == cap) {
            cap = cap ? cap * 2 : 4096;
            char *nb = realloc(buf, cap);
            if (!nb) { free(buf); fclose(f); return NULL; }
            buf = nb;
        }
        k = fread(buf + n, 1, cap - n, f);
        n += k;
    } while (k > 0);
    fclose(f);
    *len = n;
    return buf;
}

#endif
