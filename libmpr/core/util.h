/*
 * util.h - small internal containers: a pointer -> uint32 map and a
 * min-heap of uint32 (smallest free slot first).
 */
#ifndef MPR_UTIL_H
#define MPR_UTIL_H

#include "core/errors.h"

#include <stdint.h>
#include <stdlib.h>
#include <string.h>

typedef struct mpr__pmap {
    const void **keys;
    uint32_t *vals;
    size_t cap, count;            /* cap is a power of two */
} mpr__pmap;

static inline size_t mpr__phash(const void *p) {
    uint64_t x = (uint64_t)(uintptr_t)p;
    x ^= x >> 33; x *= 0xff51afd7ed558ccdULL; x ^= x >> 33;
    return (size_t)x;
}

static inline int mpr__pmap_init(mpr__pmap *m, size_t hint) {
    size_t cap = 64;
    while (cap < hint * 2) cap <<= 1;
    m->keys = mpr__calloc(cap, sizeof *m->keys);
    m->vals = mpr__malloc(cap * sizeof *m->vals);
    m->cap = cap; m->count = 0;
    if (!m->keys || !m->vals) { mpr__free(m->keys); mpr__free(m->vals); m->keys = NULL; m->vals = NULL; return -1; }
    return 0;
}

static inline void mpr__pmap_free(mpr__pmap *m) {
    mpr__free(m->keys); mpr__free(m->vals);
    m->keys = NULL; m->vals = NULL; m->cap = m->count = 0;
}

/* Returns a pointer to the value slot for key, or NULL if absent. */
static inline uint32_t *mpr__pmap_get(const mpr__pmap *m, const void *key) {
    size_t i = mpr__phash(key) & (m->cap - 1);
    while (m->keys[i]) {
        if (m->keys[i] == key) return &m->vals[i];
        i = (i + 1) & (m->cap - 1);
    }
    return NULL;
}

static inline int mpr__pmap_grow(mpr__pmap *m) {
    mpr__pmap n;
    if (mpr__pmap_init(&n, m->cap) != 0) return -1;
    for (size_t i = 0; i < m->cap; i++) {
        if (!m->keys[i]) continue;
        size_t j = mpr__phash(m->keys[i]) & (n.cap - 1);
        while (n.keys[j]) j = (j + 1) & (n.cap - 1);
        n.keys[j] = m->keys[i]; n.vals[j] = m->vals[i];
    }
    n.count = m->count;
    mpr__pmap_free(m);
    *m = n;
    return 0;
}

/* Inserts (key must be absent). Returns 0, or -1 when out of memory. */
static inline int mpr__pmap_put(mpr__pmap *m, const void *key, uint32_t val) {
    if ((m->count + 1) * 2 > m->cap && mpr__pmap_grow(m) != 0) return -1;
    size_t i = mpr__phash(key) & (m->cap - 1);
    while (m->keys[i]) i = (i + 1) & (m->cap - 1);
    m->keys[i] = key; m->vals[i] = val; m->count++;
    return 0;
}

/* Min-heap over a caller-provided array. */
static inline void mpr__heap_push(uint32_t *h, uint32_t *n, uint32_t v) {
    uint32_t i = (*n)++;
    while (i > 0) {
        uint32_t p = (i - 1) / 2;
        if (h[p] <= v) break;
        h[i] = h[p]; i = p;
    }
    h[i] = v;
}

static inline uint32_t mpr__heap_pop(uint32_t *h, uint32_t *n) {
    uint32_t top = h[0], v = h[--(*n)], i = 0;
    for (;;) {
        uint32_t c = 2 * i + 1;
        if (c >= *n) break;
        if (c + 1 < *n && h[c + 1] < h[c]) c++;
        if (v <= h[c]) break;
        h[i] = h[c]; i = c;
    }
    if (*n) h[i] = v;
    return top;
}

#endif /* MPR_UTIL_H */
