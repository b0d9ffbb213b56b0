/*
 * apribadi-count.h - counters for the stats build of apribadi's renderer
 * (ours; forced into render.c with -include by build-apribadi). Without
 * PEER_STATS the macros that build-apribadi inserts are no-ops.
 */
#ifndef APRIBADI_COUNT_H
#define APRIBADI_COUNT_H
#ifdef PEER_STATS
#include <stdatomic.h>
/* Indexed by log2 of the side, in pixels, of the region specialised. */
extern _Atomic long long peer_spec_calls[13], peer_spec_in[13], peer_spec_out[13],
    peer_spec_const[13], peer_leaf_calls, peer_leaf_len, peer_leaf_geom;
extern int peer_resolution;
static inline int peer_lvl(float xlen) {
    int s = (int)(xlen * (float)peer_resolution / 2.0f + 0.5f), l = 0;
    while ((1 << l) < s && l < 12) l++;
    return l;
}
#define PEER_SPECIALIZE(len, xlen) (peer_spec_calls[peer_lvl(xlen)]++, peer_spec_in[peer_lvl(xlen)] += (long long)(len))
#define PEER_SUBCODE(len, xlen) \
    ((len) == 1 ? (void)peer_spec_const[peer_lvl(xlen)]++ : (void)(peer_spec_out[peer_lvl(xlen)] += (long long)(len)))
#define PEER_LEAF(code, len)                                                   \
    do {                                                                       \
        long long g_ = 0;                                                      \
        for (size_t i_ = 0; i_ < (len); i_++)                                  \
            g_ += (code)[i_].op == OP_LINE || (code)[i_].op == OP_ELLIPSE;     \
        peer_leaf_calls++; peer_leaf_len += (long long)(len); peer_leaf_geom += g_; \
    } while (0)
#else
#define PEER_SPECIALIZE(len, xlen) ((void)0)
#define PEER_SUBCODE(len, xlen) ((void)0)
#define PEER_LEAF(code, len) ((void)0)
#endif
#endif
