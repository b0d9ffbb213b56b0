/*
 * fnv.h - 64-bit FNV-1a, header only (internal): the hash of cache keys
 * (codegen.h mpr__cg_hash) and of the compiled-module cache file's
 * machine code (cuda/nvrtc-rt.c, which the compile helper builds without
 * the rest of the library).
 */
#ifndef MPR_FNV_H
#define MPR_FNV_H

#include <stddef.h>
#include <stdint.h>

#define MPR__FNV_SEED 0xcbf29ce484222325ull

static inline uint64_t mpr__fnv1a(const void *p, size_t n, uint64_t h) {
    const unsigned char *s = (const unsigned char *)p;
    for (size_t i = 0; i < n; i++) {
        h ^= s[i];
        h *= 0x100000001b3ull;
    }
    return h;
}

#endif /* MPR_FNV_H */
