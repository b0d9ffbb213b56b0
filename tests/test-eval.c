/*
 * test-eval - the evaluators agree (point, batch, derivative value),
 * derivatives match finite differences, intervals of random expressions
 * contain the point values, and shortened tapes evaluate exactly like the
 * full tape everywhere in their box.
 */
#include "mpr.h"
#include "randexpr.h"
#include "tap.h"

#include <math.h>
#include <string.h>

static int same_float(float a, float b) { return (a != a && b != b) || a == b; }

/* g1 = 0.7x + 0.3y - 0.2z + 0.1 and g2 = 0.5y - 0.4z + 1.3 feed every op,
 * so each rule's chain-rule terms are exercised with all three seeds. */
static mpr_tree *lin(float a, float b, float c, float d) {
    return mpr_tree_add(mpr_tree_add(mpr_tree_add(mpr_tree_mul(mpr_tree_const(a), mpr_tree_x()),
                                                  mpr_tree_mul(mpr_tree_const(b), mpr_tree_y())),
                                     mpr_tree_mul(mpr_tree_const(c), mpr_tree_z())),
                        mpr_tree_const(d));
}

/* op(g1[, g2]) for every op of the opcode table that trees can hold (the
 * table's leaves and TAPE ops, i.e. copy, cannot be built: NULL):
 * nth-root with the index 3 (NaN for other operands), and/or/not with a
 * sign test as the condition so that both branches are taken. */
static mpr_tree *op_tree(int op) {
    int ar = mpr_op_arity(op);
    if (ar < 1) return NULL;
    mpr_tree *a = lin(0.7f, 0.3f, -0.2f, 0.1f);
    if (op == MPR_OP_AND || op == MPR_OP_OR || op == MPR_OP_NOT)
        a = mpr_tree_max(mpr_tree_compare(a, mpr_tree_const(0)), mpr_tree_const(0));
    if (ar == 1) return mpr_tree_unary(op, a);
    mpr_tree *b = op == MPR_OP_NTH_ROOT ? mpr_tree_const(3) : lin(0.0f, 0.5f, -0.4f, 1.3f);
    return mpr_tree_binary(op, a, b);
}

static void deriv_per_op(rx_rng *r) {
    for (int op = 0; op < MPR_OP__MAX; op++) {
        mpr_tree *t = op_tree(op);
        if (!t) continue;
        mpr_tape *tape = NULL;
        mpr_tape_compile(t, &tape);
        int n = 0, bad = 0;
        for (int i = 0; i < 2000 && n < 300; i++) {
            float c[3] = {(float)(rx_unit(r) * 2 - 1), (float)(rx_unit(r) * 2 - 1), (float)(rx_unit(r) * 2 - 1)};
            float d[4];
            mpr_tape_eval_deriv(tape, c[0], c[1], c[2], d);
            if (!isfinite(d[0])) continue;
            int smooth = 1;
            double fd[3];
            for (int a = 0; a < 3 && smooth; a++) {
                double est[3];
                for (int k = 0; k < 3; k++) {
                    double h = 2e-3 / (1 << k);
                    float p1[3] = {c[0], c[1], c[2]}, p2[3] = {c[0], c[1], c[2]};
                    p1[a] += (float)h; p2[a] -= (float)h;
                    est[k] = ((double)mpr_tape_eval(tape, p1[0], p1[1], p1[2]) -
                              mpr_tape_eval(tape, p2[0], p2[1], p2[2])) / ((double)p1[a] - p2[a]);
                }
                /* Three step sizes agree unless a kink or singularity is near. */
                if (!isfinite(est[0]) || fabs(est[0] - est[2]) > 1e-2 * (1 + fabs(est[0]))) smooth = 0;
                fd[a] = est[2];
            }
            if (!smooth) continue;
            n++;
            for (int a = 0; a < 3; a++)
                if (fabs(fd[a] - d[a + 1]) > 2e-2 * (1 + fabs(fd[a]))) {
                    if (bad++ < 3) diag("%s at (%g,%g,%g): d/d%c = %g, finite difference %g", mpr_op_name(op),
                                        c[0], c[1], c[2], "xyz"[a], d[a + 1], fd[a]);
                    break;
                }
        }
        ok(n >= 100 && bad == 0, "%s: derivatives match finite differences at %d points", mpr_op_name(op), n);
        mpr_tape_free(tape);
        mpr_tree_unref(t);
    }
}

/* mpr_tape_eval_d: the double rules, which the float ones approximate. */
static void eval_double(rx_rng *r) {
    ok(isnan(mpr_tape_eval_d(NULL, 0, 0, 0)), "mpr_tape_eval_d of no tape is NaN");
    /* x * x + y / 3 - z in double, operation for operation. */
    mpr_tree *t = mpr_tree_sub(mpr_tree_add(mpr_tree_mul(mpr_tree_x(), mpr_tree_x()),
                                            mpr_tree_div(mpr_tree_y(), mpr_tree_const(3))),
                               mpr_tree_z());
    mpr_tape *tape = NULL;
    mpr_tape_compile(t, &tape);
    mpr_tree_unref(t);
    int exact = 1;
    for (int i = 0; i < 1000; i++) {
        double x = rx_unit(r) * 4 - 2, y = rx_unit(r) * 4 - 2, z = rx_unit(r) * 4 - 2;
        volatile double xx = x * x, y3 = y / 3.0, s = xx + y3;
        if (mpr_tape_eval_d(tape, x, y, z) != s - z) exact = 0;
    }
    ok(exact, "mpr_tape_eval_d rounds like C's double arithmetic");
    mpr_tape_free(tape);
    /* x * 0.1 + v with a double constant and a free variable (1/3, then
     * bound to 2/3): the double evaluator uses them as written, the float
     * one rounded to float. */
    t = mpr_tree_add(mpr_tree_mul(mpr_tree_x(), mpr_tree_const_d(0.1)), mpr_tree_var_named("v", 1.0 / 3.0));
    mpr_tape *bound = NULL;
    double two3 = 2.0 / 3.0;
    ok(mpr_tape_compile(t, &tape) == MPR_OK && mpr_tape_bind(tape, &two3, 1, &bound) == MPR_OK,
       "x * 0.1 + v compiles and binds");
    mpr_tree_unref(t);
    int exact_d = 1, exact_f = 1;
    for (int i = 0; i < 1000 && bound; i++) {
        double x = rx_unit(r) * 4 - 2;
        volatile double p = x * 0.1;
        if (mpr_tape_eval_d(tape, x, 0, 0) != p + 1.0 / 3.0 || mpr_tape_eval_d(bound, x, 0, 0) != p + two3)
            exact_d = 0;
        float xf = (float)x;
        volatile float pf = xf * 0.1f;
        if (mpr_tape_eval(tape, xf, 0, 0) != pf + (float)(1.0 / 3.0) || mpr_tape_eval(bound, xf, 0, 0) != pf + (float)two3)
            exact_f = 0;
    }
    ok(bound && exact_d, "mpr_tape_eval_d uses the double constants and the variable's value (bound too)");
    ok(bound && exact_f, "mpr_tape_eval uses them rounded to float");
    mpr_tape_free(bound);
    mpr_tape_free(tape);
    for (int op = 0; op < MPR_OP__MAX; op++) {
        mpr_tree *e = op_tree(op);
        if (!e) continue;
        mpr_tape_compile(e, &tape);
        mpr_tree_unref(e);
        int n = 0, bad = 0;
        for (int i = 0; i < 500; i++) {
            float x = (float)(rx_unit(r) * 2 - 1), y = (float)(rx_unit(r) * 2 - 1), z = (float)(rx_unit(r) * 2 - 1);
            float f = mpr_tape_eval(tape, x, y, z);
            double d = mpr_tape_eval_d(tape, x, y, z);
            if (!isfinite(f) || !isfinite(d)) { bad += isfinite(f) != isfinite(d) && fabs(d) < 1e30; continue; }
            n++;
            if (fabs(d - f) > 1e-5 * (1 + fabs(d))) bad++;
        }
        ok(n > 100 && bad == 0, "%s: double and float evaluation agree to float rounding (%d points)",
           mpr_op_name(op), n);
        mpr_tape_free(tape);
    }
}

int main(void) {
    tap_plan(0);
    rx_rng r = {0x1234567887654321ULL};
    long agree_bad = 0, iv_bad = 0, iv_n = 0, sh_bad = 0, sh_n = 0;
    long shorter = 0, trees = 0;
    double len_full = 0, len_short = 0;
    enum { NP = 200 };
    float xs[NP], ys[NP], zs[NP], out[NP];
    for (int it = 0; it < 3000; it++) {
        mpr_tree *t = rx_tree(&r, 8, it % 3 == 0);
        mpr_tape *tape = NULL;
        if (!t || mpr_tape_compile(t, &tape) != MPR_OK) { mpr_tree_unref(t); continue; }
        trees++;
        /* point vs batch vs derivative value */
        for (int i = 0; i < NP; i++) {
            xs[i] = (float)(rx_unit(&r) * 4 - 2);
            ys[i] = (float)(rx_unit(&r) * 4 - 2);
            zs[i] = (float)(rx_unit(&r) * 4 - 2);
        }
        mpr_tape_eval_batch(tape, NP, xs, ys, zs, out);
        for (int i = 0; i < NP; i++) {
            float p = mpr_tape_eval(tape, xs[i], ys[i], zs[i]), d[4];
            mpr_tape_eval_deriv(tape, xs[i], ys[i], zs[i], d);
            if (!same_float(p, out[i]) || !same_float(p, d[0])) {
                if (agree_bad++ < 5) diag("tree %d: point %g batch %g deriv %g", it, p, out[i], d[0]);
            }
        }
        /* intervals and shortening over random boxes */
        for (int b = 0; b < 6; b++) {
            mpr_interval box[3], iv;
            rx_box(&r, box);
            mpr_tape *sh = NULL;
            if (mpr_tape_shorten(tape, box[0], box[1], box[2], &iv, &sh) != MPR_OK) continue;
            len_full += mpr_tape_clause_count(tape);
            len_short += mpr_tape_clause_count(sh);
            if (mpr_tape_clause_count(sh) < mpr_tape_clause_count(tape)) shorter++;
            int full = iv.lower == -INFINITY && iv.upper == INFINITY;
            for (int s = 0; s < 30; s++) {
                float x = rx_in(&r, box[0]), y = rx_in(&r, box[1]), z = rx_in(&r, box[2]);
                float f = mpr_tape_eval(tape, x, y, z), g = mpr_tape_eval(sh, x, y, z);
                sh_n++;
                if (!same_float(f, g)) {
                    if (sh_bad++ < 5) diag("tree %d: shortened tape gives %.9g, full %.9g", it, g, f);
                }
                iv_n++;
                if (f != f ? !full : !(iv.lower <= f && f <= iv.upper)) {
                    if (iv_bad++ < 5) diag("tree %d: f = %.9g outside [%.9g, %.9g]", it, f, iv.lower, iv.upper);
                }
            }
            mpr_tape_free(sh);
        }
        mpr_tape_free(tape);
        mpr_tree_unref(t);
    }
    ok(trees > 2500, "%ld random trees compiled", trees);
    ok(agree_bad == 0, "point, batch and derivative values agree bit for bit (%ld trees x %d points)", trees, NP);
    deriv_per_op(&r);
    eval_double(&r);
    ok(iv_bad == 0, "%ld points lie in their box's interval (NaN only under the unknown interval)", iv_n);
    ok(sh_bad == 0, "%ld points: shortened tapes evaluate exactly like the full tape", sh_n);
    ok(shorter > 1000, "shortening removed clauses in %ld boxes (mean %.1f -> %.1f clauses)", shorter,
       len_full / (trees * 6.0), len_short / (trees * 6.0));
    return tap_done();
}
