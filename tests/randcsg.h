/*
 * randcsg.h - random CSG-like shapes for tests: min / max of discs
 * (balls), slabs, half-spaces and random expressions (randexpr.h), through
 * neg and the addition or subtraction of constants: the shapes that
 * sign-demand pruning and tape shortening act on.
 */
#ifndef MPR_TEST_RANDCSG_H
#define MPR_TEST_RANDCSG_H

#include "mpr.h"
#include "randexpr.h"

static inline mpr_tree *rnd_prim(rx_rng *r) {
    float cx = (float)(rx_unit(r) * 2 - 1), cy = (float)(rx_unit(r) * 2 - 1), cz = (float)(rx_unit(r) * 2 - 1);
    float rad = (float)(0.05 + rx_unit(r) * 0.5);
    switch (rx_next(r) % 4) {
    case 0: /* a ball (a disc on the slice) */
        return mpr_tree_binary(MPR_OP_SUB,
            mpr_tree_unary(MPR_OP_SQRT, mpr_tree_binary(MPR_OP_ADD,
                mpr_tree_binary(MPR_OP_ADD,
                    mpr_tree_unary(MPR_OP_SQUARE, mpr_tree_binary(MPR_OP_SUB, mpr_tree_x(), mpr_tree_const(cx))),
                    mpr_tree_unary(MPR_OP_SQUARE, mpr_tree_binary(MPR_OP_SUB, mpr_tree_y(), mpr_tree_const(cy)))),
                mpr_tree_unary(MPR_OP_SQUARE, mpr_tree_binary(MPR_OP_SUB, mpr_tree_z(), mpr_tree_const(cz))))),
            mpr_tree_const(rad));
    case 1: /* a slab along a random axis */
        return mpr_tree_binary(MPR_OP_SUB,
            mpr_tree_unary(MPR_OP_ABS, mpr_tree_binary(MPR_OP_SUB,
                rx_next(r) & 1 ? mpr_tree_x() : mpr_tree_y(), mpr_tree_const(cx))),
            mpr_tree_const(rad));
    case 2: /* a half-space, written as c - m or m + c */
        return rx_next(r) & 1 ? mpr_tree_binary(MPR_OP_SUB, mpr_tree_const(cy), mpr_tree_binary(MPR_OP_ADD, mpr_tree_x(), mpr_tree_z()))
                              : mpr_tree_binary(MPR_OP_ADD, mpr_tree_binary(MPR_OP_MUL, mpr_tree_y(), mpr_tree_const(cz)), mpr_tree_const(cx));
    default: /* anything (every op, wild constants) */
        return rx_tree(r, 3, 1);
    }
}

static inline mpr_tree *rnd_csg(rx_rng *r, int depth) {
    if (depth == 0 || rx_next(r) % 6 == 0) return rnd_prim(r);
    switch (rx_next(r) % 8) {
    case 0: return mpr_tree_unary(MPR_OP_NEG, rnd_csg(r, depth - 1));
    case 1: return mpr_tree_binary(MPR_OP_SUB, rnd_csg(r, depth - 1), mpr_tree_const((float)(rx_unit(r) * 0.2 - 0.1)));
    case 2: return mpr_tree_binary(MPR_OP_ADD, mpr_tree_const((float)(rx_unit(r) * 0.2 - 0.1)), rnd_csg(r, depth - 1));
    case 3: case 4: return mpr_tree_binary(MPR_OP_MIN, rnd_csg(r, depth - 1), rnd_csg(r, depth - 1));
    default: return mpr_tree_binary(MPR_OP_MAX, rnd_csg(r, depth - 1), rnd_csg(r, depth - 1));
    }
}

#endif /* MPR_TEST_RANDCSG_H */
