/*
 * demand.c - sign demand: which clauses of a tape matter only through
 * the sign of their value against a threshold.
 *
 * A mask or a first hit needs only whether f < 0. That demand flows from
 * the result back through the tape: min and max pass a demand "v < t" or
 * "v > t" on to both operands; neg flips it (-m < t iff m > -t); m - c,
 * m + c, c - m with a constant c turn a demand on 0 into one on m
 * (m - c < 0 iff m < c, exactly: the rounded difference has the sign of
 * the exact one, and NaN compares false either way); copy passes it on.
 * Every other op demands the value of its operands, and so does a value
 * whose readers disagree. The demand of a clause depends only on its
 * readers, so the one computed on the root tape holds for every tape
 * shortened from it (a shortened tape's clause has the same readers or
 * fewer, and fewer readers never need more than the value).
 *
 * The interval evaluator uses it at min and max (eval-simd.c): under
 * "< t", min(a, b) where a >= t on the whole box is b, as far as the sign
 * test goes, and likewise for the other three cases; the operand kept must
 * not be the unknown interval (which may hide a NaN, which fmin/fmax
 * ignore). Its choice then shortens the tape exactly as a min/max choice,
 * and the shortened tape agrees with the original on every comparison the
 * image is made of, so images are unchanged; only values (and gradients)
 * differ, so renders that draw normals do not use it.
 */
#include "config.h"
#include "core/tape.h"
#include "math/mpr-math.h"

#include <string.h>

static void mpr__dem_combine(uint8_t *sk, float *st, uint32_t slot, int kind, float t) {
    if (slot < MPR__FIRST_SLOT) return;
    if (sk[slot] == MPR__DEMAND_NONE) { sk[slot] = (uint8_t)kind; st[slot] = t; return; }
    if (sk[slot] != kind || (kind != MPR__DEMAND_VALUE && st[slot] != t)) sk[slot] = MPR__DEMAND_VALUE;
}

/* zero_only: thresholds the constants would give (m - c, m + c, c - m)
 * become a demand of the value, so that only the result's "< 0" and its
 * flips through neg remain, which no binding of the constants changes. */
static void mpr__demand_core(const mpr__tape *t, uint8_t *sk, float *st, uint8_t *dkind, float *dthr,
                             int zero_only) {
    memset(sk, MPR__DEMAND_NONE, t->n_slots);
    if (!t->out_is_const) mpr__dem_combine(sk, st, t->out, MPR__DEMAND_LT, 0.0f);
    for (uint32_t i = t->n_clauses; i-- > 0;) {
        const mpr__clause *c = &t->clauses[i];
        int kind = sk[c->out];
        float th = st[c->out];
        sk[c->out] = MPR__DEMAND_NONE;          /* earlier writers: other values */
        if (kind == MPR__DEMAND_NONE) kind = MPR__DEMAND_VALUE;   /* dead here */
        dkind[i] = (uint8_t)kind;
        dthr[i] = th;
        int ac = (c->flags & MPR__ARG_A_CONST) != 0, bc = (c->flags & MPR__ARG_B_CONST) != 0;
        int ar = mpr__op_arity(c->op);
        int flip = kind == MPR__DEMAND_LT ? MPR__DEMAND_GT : MPR__DEMAND_LT;
        if (kind != MPR__DEMAND_VALUE) {
            switch (c->op) {
            case MPR_OP_MIN: case MPR_OP_MAX:
                if (!ac) mpr__dem_combine(sk, st, c->a, kind, th);
                if (!bc) mpr__dem_combine(sk, st, c->b, kind, th);
                continue;
            case MPR_OP_COPY:
                if (!ac) mpr__dem_combine(sk, st, c->a, kind, th);
                continue;
            case MPR_OP_NEG:
                if (!ac) mpr__dem_combine(sk, st, c->a, flip, -th);
                continue;
            case MPR_OP_SUB:
                if (zero_only) break;
                if (th == 0.0f && !ac && bc) { mpr__dem_combine(sk, st, c->a, kind, t->consts[c->b]); continue; }
                if (th == 0.0f && ac && !bc) { mpr__dem_combine(sk, st, c->b, flip, t->consts[c->a]); continue; }
                break;
            case MPR_OP_ADD:
                if (zero_only) break;
                if (th == 0.0f && !ac && bc) { mpr__dem_combine(sk, st, c->a, kind, -t->consts[c->b]); continue; }
                if (th == 0.0f && ac && !bc) { mpr__dem_combine(sk, st, c->b, kind, -t->consts[c->a]); continue; }
                break;
            default:
                break;
            }
        }
        if (ar >= 1 && !ac) mpr__dem_combine(sk, st, c->a, MPR__DEMAND_VALUE, 0.0f);
        if (ar >= 2 && !bc) mpr__dem_combine(sk, st, c->b, MPR__DEMAND_VALUE, 0.0f);
    }
}

void mpr__tape_demand(const mpr__tape *t, uint8_t *sk, float *st, uint8_t *dkind, float *dthr) {
    mpr__demand_core(t, sk, st, dkind, dthr, 0);
}

void mpr__tape_demand_zero(const mpr__tape *t, uint8_t *sk, float *st, uint8_t *dkind, float *dthr) {
    mpr__demand_core(t, sk, st, dkind, dthr, 1);
}
