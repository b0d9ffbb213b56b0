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

static void deriv_per_op(rx_rng *r) {
    /* Every op of the table (randexpr.h's lists); nth-root with the index
     * 3 (NaN for other operands), and/or/not with a sign test as the
     * condition so that both branches are taken. */
    int ops[sizeof rx_unary / sizeof *rx_unary + sizeof rx_binary / sizeof *rx_binary], nops = 0;
    for (size_t i = 0; i < sizeof rx_unary / sizeof *rx_unary; i++) ops[nops++] = rx_unary[i];
    for (size_t i = 0; i < sizeof rx_binary / sizeof *rx_binary; i++) ops[nops++] = rx_binary[i];
    for (int o = 0; o < nops; o++) {
        int op = ops[o];
        mpr_tree *a = lin(0.7f, 0.3f, -0.2f, 0.1f);
        if (op == MPR_OP_AND || op == MPR_OP_OR || op == MPR_OP_NOT)
            a = mpr_tree_max(mpr_tree_compare(a, mpr_tree_const(0)), mpr_tree_const(0));
        mpr_tree *b = op == MPR_OP_NTH_ROOT ? mpr_tree_const(3) : lin(0.0f, 0.5f, -0.4f, 1.3f);
        mpr_tree *t = mpr_op_arity(op) == 1 ? (mpr_tree_unref(b), mpr_tree_unary(op, a))
                                            : mpr_tree_binary(op, a, b);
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
    ok(iv_bad == 0, "%ld points lie in their box's interval (NaN only under the unknown interval)", iv_n);
    ok(sh_bad == 0, "%ld points: shortened tapes evaluate exactly like the full tape", sh_n);
    ok(shorter > 1000, "shortening removed clauses in %ld boxes (mean %.1f -> %.1f clauses)", shorter,
       len_full / (trees * 6.0), len_short / (trees * 6.0));
    return tap_done();
}
