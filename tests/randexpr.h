/*
 * randexpr.h - random expressions for property tests (every op of the
 * opcode table, bounded depth, constants including 0, +-tiny, +-huge, Inf
 * and NaN).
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

/* Every operation of the opcode table (mpr-ops.def), by arity: the kinds
 * PURE and CHOICE (LEAF and the tape-only TAPE are not operations). */
#define RX_OP(NAME, name, num, arity, kind, sx, vm) RX_OP_##kind##_##arity(num)
#define RX_OP_LEAF_0(num)
#define RX_OP_TAPE_1(num)
#define RX_U_PURE_1(num) num,
#define RX_B_PURE_2(num) num,
#define RX_B_CHOICE_2(num) num,
#define RX_OP_PURE_1(num) RX_U_PURE_1(num)
#define RX_OP_PURE_2(num)
#define RX_OP_CHOICE_2(num)
static const int rx_unary[] = {MPR_OPCODES(RX_OP)};
#undef RX_OP_PURE_1
#undef RX_OP_PURE_2
#undef RX_OP_CHOICE_2
#define RX_OP_PURE_1(num)
#define RX_OP_PURE_2(num) RX_B_PURE_2(num)
#define RX_OP_CHOICE_2(num) RX_B_CHOICE_2(num)
static const int rx_binary[] = {MPR_OPCODES(RX_OP)};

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
        int op = rx_unary[rx_next(r) % (sizeof rx_unary / sizeof *rx_unary)];
        return mpr_tree_unary(op, rx_tree(r, depth - 1, wild));
    }
    int op = rx_binary[rx_next(r) % (sizeof rx_binary / sizeof *rx_binary)];
    if (k < 7) op = (rx_next(r) & 1) ? MPR_OP_MIN : MPR_OP_MAX;   /* plenty of choices */
    if (op == MPR_OP_NTH_ROOT && rx_next(r) % 4) {     /* mostly an integer index, as in use */
        mpr_tree *a = rx_tree(r, depth - 1, wild);
        return mpr_tree_binary(op, a, mpr_tree_const((float)((int)(rx_next(r) % 9) - 4)));
    }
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
