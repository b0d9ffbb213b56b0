/*
 * test-eval-simd.c - the vectorised batch evaluators (libmpr/core/eval-simd.c,
 * compiled into this test) against the scalar rules of mpr-math.h: for
 * every op, both precisions modes and every operand kind (slot or
 * constant), every pair of intervals drawn from a table of awkward values
 * must give the same bits, and the same min/max choices (also under the
 * sign demand, against the GPU pipeline's scalar rule); points likewise.
 * The clone the loader picks for this CPU is the one tested (AVX2 on the
 * development machine; the AVX-512 clone is not run here).
 */
#include "config.h"
#include "core/eval.h"
#include "tap.h"

#include <float.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

static const float vals[] = {
    -INFINITY, -FLT_MAX, -1e30f, -7.5f, -3.0f, -1.0f, -0.5f, -1e-30f, -1e-40f, -0.0f,
    0.0f, 1e-40f, 1e-30f, 0.5f, 1.0f, 1.5707964f, 2.5f, 3.0f, 6.5f, 1e30f, FLT_MAX, INFINITY,
};
#define NV (sizeof vals / sizeof vals[0])

static int same(float a, float b) {
    uint32_t u, v;
    memcpy(&u, &a, 4); memcpy(&v, &b, 4);
    return u == v || (a != a && b != b);
}

static mpr__iv ivs[NV * NV];
static unsigned niv;

/* One op over every pair (a, b) in n-box batches; operand kinds by flags. */
static int check_op(int op, int arity, uint8_t flags, int sound, unsigned *cases) {
    static float slots[8 * 2 * MPR__BATCH];
    static uint8_t choices[MPR__BATCH];
    mpr__iv x[MPR__BATCH], y[MPR__BATCH], z[MPR__BATCH], out[MPR__BATCH];
    float consts[2];
    mpr__clause cl = {(uint8_t)op, flags, 0, 3, 0, 1};
    mpr__tape t = {&cl, 1, 4, consts, NULL, 2, 0, 3, 0};
    if (flags & MPR__ARG_A_CONST) cl.a = 0;
    if (flags & MPR__ARG_B_CONST) cl.b = 1;
    unsigned nb = arity == 2 ? niv : 1;
    int bad = 0;
    /* A constant operand takes the point values of the table. */
    for (unsigned ia = 0; ia < niv; ia++) {
        mpr__iv a = ivs[ia];
        if ((flags & MPR__ARG_A_CONST) && (!same(a.lo, a.hi) || isinf(a.lo))) continue;
        consts[0] = a.lo;
        for (unsigned ib0 = 0; ib0 < nb; ib0 += MPR__BATCH) {
            unsigned n = 0;
            for (unsigned ib = ib0; ib < nb && n < MPR__BATCH; ib++) {
                mpr__iv b = ivs[ib];
                if ((flags & MPR__ARG_B_CONST) && (!same(b.lo, b.hi) || isinf(b.lo))) continue;
                x[n] = a; y[n] = b; z[n] = a;
                n++;
            }
            if (!n) continue;
            for (unsigned k = 0; k < n; k++) {
                if (!(flags & MPR__ARG_B_CONST)) continue;
                consts[1] = y[k].lo;
                /* One constant per batch: evaluate box k alone. */
                mpr__eval_interval_batch(&t, slots, 1, &x[k], &y[k], &z[k], choices, out, sound, NULL, NULL);
                int ch = 0;
                mpr__iv r = mpr__iv_op(op, flags & MPR__ARG_A_CONST ? mpr__iv_make(a.lo, a.lo) : a,
                                       mpr__iv_make(y[k].lo, y[k].lo), sound, &ch);
                if (!same(out[0].lo, r.lo) || !same(out[0].hi, r.hi) ||
                    (mpr__op_is_choice(op) && choices[0] != ch)) {
                    if (bad++ < 3)
                        diag("op %d flags %d s %d: [%g %g] [%g %g] -> [%g %g], rule [%g %g]", op, flags,
                             sound, a.lo, a.hi, y[k].lo, y[k].hi, out[0].lo, out[0].hi, r.lo, r.hi);
                }
                (*cases)++;
            }
            if (flags & MPR__ARG_B_CONST) continue;
            mpr__eval_interval_batch(&t, slots, n, x, y, z, choices, out, sound, NULL, NULL);
            for (unsigned k = 0; k < n; k++) {
                int ch = 0;
                mpr__iv r = mpr__iv_op(op, x[k], y[k], sound, &ch);
                if (!same(out[k].lo, r.lo) || !same(out[k].hi, r.hi) ||
                    (mpr__op_is_choice(op) && choices[k] != ch)) {
                    if (bad++ < 3)
                        diag("op %d flags %d s %d: [%g %g] [%g %g] -> [%g %g] (%d), rule [%g %g] (%d)", op,
                             flags, sound, x[k].lo, x[k].hi, y[k].lo, y[k].hi, out[k].lo, out[k].hi,
                             choices[k], r.lo, r.hi, ch);
                }
                (*cases)++;
            }
        }
    }
    return bad;
}

/* The sign demand's choice at min / max: the batch's (mpr__v_signch, on
 * slot operands) against the scalar rule the GPU pipeline runs
 * (mpr__iv_signch), for both kinds and a few thresholds. */
static int check_demand(int op, unsigned *cases) {
    static float slots[8 * 2 * MPR__BATCH];
    static uint8_t choices[MPR__BATCH];
    mpr__iv x[MPR__BATCH], y[MPR__BATCH], z[MPR__BATCH], out[MPR__BATCH];
    static const float thr[] = {0.0f, -0.0f, 0.5f, -3.0f, INFINITY};
    mpr__clause cl = {(uint8_t)op, 0, 0, 3, 0, 1};
    mpr__tape t = {&cl, 1, 4, NULL, NULL, 0, 0, 3, 0};
    int bad = 0;
    for (int lt = 0; lt < 2; lt++)
        for (unsigned q = 0; q < sizeof thr / sizeof thr[0]; q++) {
            uint8_t dk = lt ? MPR__DEMAND_LT : MPR__DEMAND_GT;
            float dt = thr[q];
            for (unsigned ia = 0; ia < niv; ia++)
                for (unsigned ib0 = 0; ib0 < niv; ib0 += MPR__BATCH) {
                    unsigned n = 0;
                    for (unsigned ib = ib0; ib < niv && n < MPR__BATCH; ib++, n++) {
                        x[n] = ivs[ia]; y[n] = ivs[ib]; z[n] = ivs[ia];
                    }
                    mpr__eval_interval_batch(&t, slots, n, x, y, z, choices, out, 1, &dk, &dt);
                    for (unsigned k = 0; k < n; k++, (*cases)++) {
                        int ch = 0;
                        mpr__iv_op(op, x[k], y[k], 1, &ch);
                        const int want = mpr__iv_signch(op == MPR_OP_MIN, lt, dt, x[k], y[k], ch);
                        if (choices[k] != want && bad++ < 3)
                            diag("%s under %s %g: [%g %g] [%g %g] -> choice %d, rule %d", op == MPR_OP_MIN ? "min" : "max",
                                 lt ? "<" : ">", dt, x[k].lo, x[k].hi, y[k].lo, y[k].hi, choices[k], want);
                    }
                }
        }
    return bad;
}

static int check_points(int op, int arity, unsigned *cases) {
    static float slots[8 * MPR__BATCH];
    float x[MPR__BATCH], y[MPR__BATCH], z[MPR__BATCH], out[MPR__BATCH];
    mpr__clause cl = {(uint8_t)op, 0, 0, 3, 0, 1};
    mpr__tape t = {&cl, 1, 4, NULL, NULL, 0, 0, 3, 0};
    int bad = 0;
    for (unsigned i = 0; i < NV; i++) {
        unsigned n = 0;
        for (unsigned j = 0; j < (arity == 2 ? NV : 1); j++, n++) { x[n] = vals[i]; y[n] = vals[j]; z[n] = 0; }
        mpr__eval_batch(&t, slots, n, x, y, z, out);
        for (unsigned k = 0; k < n; k++, (*cases)++)
            if (!same(out[k], mpr__pt_op(op, x[k], y[k])) && bad++ < 3)
                diag("point op %d (%g, %g) -> %g, rule %g", op, x[k], y[k], out[k], mpr__pt_op(op, x[k], y[k]));
    }
    return bad;
}

/* exp, log, atan, acos, sin and cos are computed four lanes at once in double and
 * fall back to the rule near a float rounding boundary (eval-simd.c): many
 * random operands, in the ranges those kernels take and around them,
 * points and intervals, must still give the rule's bits. */
static uint64_t rng = 0x9e3779b97f4a7c15ull;
static float rand_operand(int op) {
    rng ^= rng << 13; rng ^= rng >> 7; rng ^= rng << 17;
    uint32_t u = (uint32_t)rng, pick = (uint32_t)(rng >> 40) % 10;
    float f;
    memcpy(&f, &u, sizeof f);
    if (f != f) f = 0.5f;
    float unit = (float)(u >> 8) * (1.0f / 16777216.0f);         /* [0, 1) */
    switch (pick) {
    case 0: case 1: return f;                                     /* any float */
    case 2: return (unit - 0.5f) * (op == MPR_OP_EXP ? 200.0f : 4.0f);
    case 3: return 1.0f + (unit - 0.5f) * 1e-3f;                  /* log near 1 */
    case 4: return (unit - 0.5f) * 2.0f;                          /* acos' domain */
    case 5: return unit * 1e-6f;
    case 6: return (unit - 0.5f) * 1e4f;
    case 7: return (float)(u % 200) * 0.78539816f - 80.0f;        /* sin / cos near k pi/4 */
    case 9: return (u & 1) ? INFINITY : -INFINITY;
    default: return -1.0f + unit * 1e-5f;                         /* acos near -1 */
    }
}

static int check_trans(int op, unsigned *cases) {
    static float slots[8 * 2 * MPR__BATCH];
    static uint8_t choices[MPR__BATCH];
    float x[MPR__BATCH], y[MPR__BATCH], z[MPR__BATCH], out[MPR__BATCH];
    mpr__iv bx[MPR__BATCH], by[MPR__BATCH], bz[MPR__BATCH], iout[MPR__BATCH];
    mpr__clause cl = {(uint8_t)op, 0, 0, 3, 0, 1};
    mpr__tape t = {&cl, 1, 4, NULL, NULL, 0, 0, 3, 0};
    int bad = 0;
    for (unsigned it = 0; it < 4000; it++) {
        for (unsigned k = 0; k < MPR__BATCH; k++) {
            x[k] = rand_operand(op); y[k] = z[k] = 0.0f;
            float b = rand_operand(op);
            bx[k] = mpr__iv_make(x[k] < b ? x[k] : b, x[k] < b ? b : x[k]);
            by[k] = bz[k] = mpr__iv_make(0.0f, 0.0f);
        }
        mpr__eval_batch(&t, slots, MPR__BATCH, x, y, z, out);
        for (unsigned k = 0; k < MPR__BATCH; k++, (*cases)++)
            if (!same(out[k], mpr__pt_op(op, x[k], 0.0f)) && bad++ < 3)
                diag("point op %d (%a) -> %a, rule %a", op, x[k], out[k], mpr__pt_op(op, x[k], 0.0f));
        int s = it & 1;
        mpr__eval_interval_batch(&t, slots, MPR__BATCH, bx, by, bz, choices, iout, s, NULL, NULL);
        for (unsigned k = 0; k < MPR__BATCH; k++, (*cases)++) {
            int ch = 0;
            mpr__iv r = mpr__iv_op(op, mpr__iv_norm(bx[k]), by[k], s, &ch);
            if ((!same(iout[k].lo, r.lo) || !same(iout[k].hi, r.hi)) && bad++ < 3)
                diag("interval op %d [%a %a] -> [%a %a], rule [%a %a]", op, bx[k].lo, bx[k].hi, iout[k].lo,
                     iout[k].hi, r.lo, r.hi);
        }
    }
    return bad;
}

/* The derivative batch (vectorised for the common ops and the
 * transcendental ones) against the rules, lane by lane: value and the
 * three derivatives, bit for bit. */
static int check_deriv(int op, int arity, uint8_t flags, unsigned *cases) {
    static float D[8 * 4 * MPR__BATCH];
    mpr__dv x[MPR__BATCH], y[MPR__BATCH], z[MPR__BATCH], out[MPR__BATCH];
    float consts[2];
    mpr__clause cl = {(uint8_t)op, flags, 0, 3, 0, 1};
    if (flags & MPR__ARG_A_CONST) cl.a = 0;
    if (flags & MPR__ARG_B_CONST) cl.b = 1;
    mpr__tape t = {&cl, 1, 4, consts, NULL, 2, 0, 3, 0};
    int bad = 0;
    for (unsigned it = 0; it < 200; it++) {
        unsigned n = 1 + it % MPR__BATCH;
        consts[0] = rand_operand(op); consts[1] = rand_operand(op);
        for (unsigned k = 0; k < n; k++) {
            x[k] = mpr__dv_make(rand_operand(op), 1.0f, 0.5f, -2.0f);
            y[k] = mpr__dv_make(rand_operand(op), -1.0f, 3.0f, 0.25f);
            z[k] = mpr__dv_make(0.5f, 0.0f, 0.0f, 1.0f);
        }
        mpr__eval_deriv_batch(&t, D, n, x, y, z, out);
        for (unsigned k = 0; k < n; k++, (*cases)++) {
            mpr__dv a = (flags & MPR__ARG_A_CONST) ? mpr__dv_make(consts[0], 0, 0, 0) : x[k];
            mpr__dv b = (flags & MPR__ARG_B_CONST) ? mpr__dv_make(consts[1], 0, 0, 0) : y[k];
            mpr__dv r = mpr__dv_op(op, a, b);
            if ((!same(out[k].v, r.v) || !same(out[k].dx, r.dx) || !same(out[k].dy, r.dy) ||
                 !same(out[k].dz, r.dz)) && bad++ < 3)
                diag("deriv op %d flags %d (%a, %a): (%a %a %a %a), rule (%a %a %a %a)", op, flags, x[k].v,
                     y[k].v, out[k].v, out[k].dx, out[k].dy, out[k].dz, r.v, r.dx, r.dy, r.dz);
        }
    }
    (void)arity;
    return bad;
}

int main(void) {
    tap_plan(0);
    for (unsigned i = 0; i < NV; i++)
        for (unsigned j = i; j < NV; j++)
            if (vals[i] <= vals[j] && !(vals[i] == 0 && vals[j] == 0 && signbit(vals[j]) && !signbit(vals[i])))
                ivs[niv++] = mpr__iv_make(vals[i], vals[j]);
#define X(NAME, name, num, arity, kind, sx, vm)                                            \
    if (arity > 0) {                                                                         \
        unsigned cases = 0;                                                                  \
        int bad = 0;                                                                         \
        for (int s = 0; s < 2; s++) {                                                        \
            bad += check_op(MPR_OP_##NAME, arity, 0, s, &cases);                             \
            bad += check_op(MPR_OP_##NAME, arity, MPR__ARG_A_CONST, s, &cases);              \
            if (arity == 2) bad += check_op(MPR_OP_##NAME, arity, MPR__ARG_B_CONST, s, &cases); \
        }                                                                                    \
        ok(bad == 0, "interval batch %s: %u cases, %d differ from the rule", #name, cases, bad); \
        cases = 0;                                                                           \
        bad = check_points(MPR_OP_##NAME, arity, &cases);                                    \
        ok(bad == 0, "point batch %s: %u cases, %d differ from the rule", #name, cases, bad);  \
        cases = 0;                                                                           \
        bad = check_deriv(MPR_OP_##NAME, arity, 0, &cases) +                                 \
              check_deriv(MPR_OP_##NAME, arity, MPR__ARG_A_CONST, &cases) +                  \
              (arity == 2 ? check_deriv(MPR_OP_##NAME, arity, MPR__ARG_B_CONST, &cases) : 0); \
        ok(bad == 0, "derivative batch %s: %u cases, %d differ from the rule", #name, cases, bad); \
    }
    MPR_OPCODES(X)
#undef X
    for (int mm = 0; mm < 2; mm++) {
        unsigned cases = 0;
        int bad = check_demand(mm ? MPR_OP_MAX : MPR_OP_MIN, &cases);
        ok(bad == 0 && cases > 0, "sign-demand choices of %s: %u cases, %d differ from mpr__iv_signch", mm ? "max" : "min",
           cases, bad);
    }
    static const int trans[] = {MPR_OP_EXP, MPR_OP_LOG, MPR_OP_ATAN, MPR_OP_ACOS, MPR_OP_SIN, MPR_OP_COS};
    for (unsigned i = 0; i < sizeof trans / sizeof trans[0]; i++) {
        unsigned cases = 0;
        int bad = check_trans(trans[i], &cases);
        ok(bad == 0, "random operands of op %d, points and intervals: %u cases, %d differ from the rule",
           trans[i], cases, bad);
    }
    return tap_done();
}
