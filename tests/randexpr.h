/*
 * randexpr.h - random expressions for property tests (every op of the
 * opcode table, bounded depth, constants including 0, +-tiny, +-huge, Inf and NaN).
 */
#ifndef MPR_RANDEXPR_H
#define MPR_RANDEXPR_H

#include "mpr.h"
#include <math.h>
#include <stdint.h>

typedef struct { uint64_t s; } rx_rng;

static inline uint64_t rx_next(rx_rng *r) {
    r->s ^= r->s << 13; r->s ^= r->s >> 7; r->s ^= r->s << 17;
    return r->s;
}
static inline double rx_unit(rx_rng *r) { return (rx_next(r) >> 11) * (1.0 / 9007199254740992.0); }

/* The ops trees can hold, by arity, from the opcode table (mpr_op_arity
 * and the generic constructors), in opcode order: a new op takes part in
 * every random test without an edit. */
static int rx_ops[2][MPR_OP__MAX], rx_nops[2];

static inline void rx_init_ops(void) {
    if (rx_nops[0]) return;
    for (int op = 0; op < MPR_OP__MAX; op++) {
        int ar = mpr_op_arity(op);
        if (ar < 1) continue;
        mpr_tree *t = ar == 1 ? mpr_tree_unary(op, mpr_tree_x()) : mpr_tree_binary(op, mpr_tree_x(), mpr_tree_y());
        if (!t) continue;                /* kind TAPE (copy) */
        mpr_tree_unref(t);
        rx_ops[ar - 1][rx_nops[ar - 1]++] = op;
    }
}

static inline float rx_const(rx_rng *r, int wild) {
    switch (rx_next(r) % (wild ? 10 : 6)) {
    case 0: return 0.0f;
    case 1: return (float)(rx_next(r) % 5) - 2.0f;
    case 6: return (float)((rx_unit(r) - 0.5) * 2e-30);
    case 7: return (float)((rx_unit(r) - 0.5) * 2e30);
    case 8: return (rx_next(r) & 1) ? INFINITY : -INFINITY;
    case 9: return NAN;
    default: return (float)((rx_unit(r) - 0.5) * 4.0);
    }
}

/* A random tree of depth <= depth. `smooth` restricts to ops that keep
 * values finite on [-1,1]^3 most of the time (for derivative tests). */
static inline mpr_tree *rx_tree(rx_rng *r, int depth, int wild) {
    rx_init_ops();
    uint64_t k = rx_next(r) % 10;
    if (depth <= 0 || k == 0) {
        switch (rx_next(r) % 4) {
        case 0: return mpr_tree_x();
        case 1: return mpr_tree_y();
        case 2: return mpr_tree_z();
        default: return mpr_tree_const(rx_const(r, wild));
        }
    }
    if (k < 4) {
        int op = rx_ops[0][rx_next(r) % (uint64_t)rx_nops[0]];
        return mpr_tree_unary(op, rx_tree(r, depth - 1, wild));
    }
    int op = rx_ops[1][rx_next(r) % (uint64_t)rx_nops[1]];
    if (k < 7) op = (rx_next(r) & 1) ? MPR_OP_MIN : MPR_OP_MAX;   /* plenty of choices */
    return mpr_tree_binary(op, rx_tree(r, depth - 1, wild), rx_tree(r, depth - 1, wild));
}

/* A random box inside [-2,2]^3 (sometimes degenerate on an axis). */
static inline void rx_box(rx_rng *r, mpr_interval b[3]) {
    for (int a = 0; a < 3; a++) {
        float u = (float)(rx_unit(r) * 4 - 2), v = (rx_next(r) % 6 == 0) ? u : (float)(rx_unit(r) * 4 - 2);
        b[a].lower = fminf(u, v);
        b[a].upper = fmaxf(u, v);
    }
}

static inline float rx_in(rx_rng *r, mpr_interval b) {
    float v = (float)(b.lower + rx_unit(r) * ((double)b.upper - b.lower));
    return v < b.lower ? b.lower : (v > b.upper ? b.upper : v);
}

#endif /* MPR_RANDEXPR_H */
