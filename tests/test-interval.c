/*
 * test-interval - interval rules: hand-checked results per op, and
 * soundness of every op of the opcode table: for random boxes (including
 * degenerate, huge, tiny, infinite and straddling domain edges), every
 * point sampled inside, evaluated in double (mpr_tape_eval_d), lies in the
 * float interval, and a point that is NaN only occurs
 * when the interval is the full (unknown) one.
 */
#include "mpr.h"
#include "randexpr.h"
#include "tap.h"

#include <math.h>
#include <stdint.h>

static uint64_t rng = 0x9e3779b97f4a7c15ULL;
static uint64_t next_u64(void) {
    rng ^= rng << 13; rng ^= rng >> 7; rng ^= rng << 17;
    return rng;
}
static double uniform(void) { return (next_u64() >> 11) * (1.0 / 9007199254740992.0); }

/* Interesting endpoints: magnitudes from tiny to huge, zeros, infinities,
 * domain edges and multiples of pi/2. */
static float pick_value(void) {
    switch (next_u64() % 12) {
    case 0: return 0.0f;
    case 1: return (next_u64() & 1) ? 1.0f : -1.0f;
    case 2: return (float)((next_u64() % 9) - 4) * 1.5707963f;
    case 3: return (float)((uniform() - 0.5) * 1e-30);
    case 4: return (float)((uniform() - 0.5) * 1e30);
    case 5: return (next_u64() & 1) ? INFINITY : -INFINITY;
    case 6: return (float)((uniform() - 0.5) * 2e4);
    case 7: return (float)((uniform() - 0.5) * 100.0);
    default: return (float)((uniform() - 0.5) * 8.0);
    }
}

static mpr_interval pick_box(void) {
    float a = pick_value(), b = (next_u64() % 5 == 0) ? a : pick_value();
    if (next_u64() % 3 == 0) b = a + (float)(uniform() * 2.0);   /* narrow */
    if (b != b) b = a;
    mpr_interval r = {fminf(a, b), fmaxf(a, b)};
    if (r.lower != r.lower) r.lower = r.upper;
    return r;
}

static double sample_in(mpr_interval iv) {
    double lo = iv.lower, hi = iv.upper;
    uint64_t k = next_u64() % 8;
    if (lo == hi || k == 0) return lo;
    if (k == 1) return hi;
    if (isinf(lo) && isinf(hi)) return (uniform() - 0.5) * 1e38 * (k == 2 ? 3 : 1);
    if (isinf(lo)) return k == 2 ? lo : hi - uniform() * 1e30;
    if (isinf(hi)) return k == 2 ? hi : lo + uniform() * 1e30;
    double v = lo + uniform() * (hi - lo);
    return (float)v >= iv.lower && (float)v <= iv.upper ? (double)(float)v : lo;
}

/* Every op of the opcode table (randexpr.h builds the lists from it);
 * their reference values are the double rules at the float inputs
 * (mpr_tape_eval_d: C's double functions, min/max ignoring NaN), so a new
 * op is checked with no edit here. */
static int ops[sizeof rx_unary / sizeof *rx_unary + sizeof rx_binary / sizeof *rx_binary];
static size_t nops;

/* A tape computing op(x, y). */
static mpr_tape *op_tape(int op) {
    mpr_tree *t = mpr_op_arity(op) == 1 ? mpr_tree_unary(op, mpr_tree_x())
                                        : mpr_tree_binary(op, mpr_tree_x(), mpr_tree_y());
    mpr_tape *tape = NULL;
    if (mpr_tape_compile(t, &tape) != MPR_OK) tape = NULL;
    mpr_tree_unref(t);
    return tape;
}

static int is_full(mpr_interval r) { return r.lower == -INFINITY && r.upper == INFINITY; }

static mpr_interval ev(mpr_tape *t, float xl, float xh, float yl, float yh) {
    mpr_interval x = {xl, xh}, y = {yl, yh}, z = {0, 0};
    return mpr_tape_eval_interval(t, x, y, z);
}

/* r contains [lo, hi] and is within `slack` of it (relative + absolute). */
static int tight(mpr_interval r, double lo, double hi, double slack) {
    return r.lower <= lo && r.upper >= hi && r.lower >= lo - slack * (1 + fabs(lo)) &&
           r.upper <= hi + slack * (1 + fabs(hi));
}

static void hand_checked(void) {
    mpr_tape *t;
    t = op_tape(MPR_OP_ADD);
    ok(tight(ev(t, 1, 2, 3, 4), 4, 6, 1e-6), "add [1,2]+[3,4] = [4,6]");
    mpr_interval r = ev(t, 1, 2, -2, -1);
    ok(tight(r, -1, 1, 1e-6), "add [1,2]+[-2,-1] = [-1,1] (got %g %g)", r.lower, r.upper);
    r = ev(t, 1, 1, -1, -1);
    ok(r.lower == 0.0f && r.upper == 0.0f, "add: an exact zero sum is not widened");
    ok(is_full(ev(t, -INFINITY, 0, 0, INFINITY)), "add: -inf + inf is unknown");
    mpr_tape_free(t);

    t = op_tape(MPR_OP_MUL);
    ok(tight(ev(t, -2, 3, -5, 4), -15, 12, 1e-6), "mul [-2,3]*[-5,4] = [-15,12]");
    ok(is_full(ev(t, 0, 1, 1, INFINITY)), "mul: 0 * inf corner is unknown");
    r = ev(t, 0, 0, -3, 3);
    ok(r.lower <= 0 && r.upper >= 0 && r.upper < 1e-30 && r.lower > -1e-30, "mul: 0 * [-3,3] = [0,0] (got %g %g)", r.lower, r.upper);
    mpr_tape_free(t);

    t = op_tape(MPR_OP_DIV);
    ok(tight(ev(t, 1, 2, 4, 8), 0.125, 0.5, 1e-6), "div [1,2]/[4,8] = [1/8,1/2]");
    ok(is_full(ev(t, 1, 2, -1, 1)), "div by an interval containing 0 is unknown");
    ok(is_full(ev(t, 1, 2, 0, 1)), "div by an interval touching 0 is unknown");
    mpr_tape_free(t);

    t = op_tape(MPR_OP_SQUARE);
    r = ev(t, -2, 3, 0, 0);
    ok(r.lower == 0.0f && r.upper >= 9.0f && r.upper < 9.0001f, "square [-2,3] = [0,9]");
    mpr_tape_free(t);

    t = op_tape(MPR_OP_SQRT);
    ok(tight(ev(t, 4, 9, 0, 0), 2, 3, 1e-6), "sqrt [4,9] = [2,3]");
    r = ev(t, 0, 4, 0, 0);
    ok(r.lower == 0.0f, "sqrt [0,4] has lower bound exactly 0");
    ok(is_full(ev(t, -1, 4, 0, 0)), "sqrt of a range reaching below 0 is unknown");
    ok(is_full(ev(t, -4, -1, 0, 0)), "sqrt of a negative range is unknown");
    mpr_tape_free(t);

    t = op_tape(MPR_OP_SIN);
    ok(tight(ev(t, 0, 3.14159f, 0, 0), 0, 1, 1e-5), "sin [0,pi] = [0,1]");
    ok(tight(ev(t, 0.1f, 0.2f, 0, 0), sin(0.1f), sin(0.2f), 1e-6), "sin [0.1,0.2] is tight");
    r = ev(t, -1e6f, 1e6f, 0, 0);
    ok(r.lower == -1.0f && r.upper == 1.0f, "sin of a huge range = [-1,1]");
    ok(is_full(ev(t, 0, INFINITY, 0, 0)), "sin with an infinite bound is unknown");
    mpr_tape_free(t);

    t = op_tape(MPR_OP_COS);
    ok(tight(ev(t, -0.5f, 0.5f, 0, 0), cos(0.5f), 1, 1e-6), "cos [-0.5,0.5] = [cos 0.5, 1]");
    mpr_tape_free(t);

    t = op_tape(MPR_OP_TAN);
    ok(is_full(ev(t, 1, 2, 0, 0)), "tan over a pole is unknown");
    ok(tight(ev(t, -0.5f, 0.5f, 0, 0), tan(-0.5f), tan(0.5f), 1e-6), "tan [-0.5,0.5]");
    mpr_tape_free(t);

    t = op_tape(MPR_OP_ASIN);
    ok(is_full(ev(t, -2, 0.5f, 0, 0)), "asin beyond -1 is unknown");
    ok(tight(ev(t, -1, 1, 0, 0), -M_PI / 2, M_PI / 2, 1e-6), "asin [-1,1] = [-pi/2, pi/2]");
    mpr_tape_free(t);

    t = op_tape(MPR_OP_ACOS);
    ok(tight(ev(t, -1, 1, 0, 0), 0, M_PI, 1e-6), "acos [-1,1] = [0, pi]");
    ok(is_full(ev(t, 0.5f, 1.5f, 0, 0)), "acos beyond 1 is unknown");
    mpr_tape_free(t);

    t = op_tape(MPR_OP_EXP);
    r = ev(t, 100, 200, 0, 0);
    ok(r.lower > 3e38f && r.upper == INFINITY, "exp overflow gives [FLT_MAX-ish, inf]");
    r = ev(t, -200, -100, 0, 0);
    ok(r.lower == 0.0f && r.upper > 0.0f, "exp underflow keeps lower bound 0, upper > 0");
    mpr_tape_free(t);

    t = op_tape(MPR_OP_LOG);
    r = ev(t, 0, 1, 0, 0);
    ok(r.lower == -INFINITY && r.upper >= 0.0f && r.upper < 1e-6f, "log [0,1] = [-inf, 0]");
    ok(is_full(ev(t, -1, 1, 0, 0)), "log of a range below 0 is unknown");
    mpr_tape_free(t);

    t = op_tape(MPR_OP_ATAN2);
    r = ev(t, -1, 1, -1, 1);
    ok(r.lower <= -M_PI && r.upper >= M_PI, "atan2 around the origin is [-pi, pi]");
    ok(tight(ev(t, 1, 2, 1, 2), atan2(1, 2), atan2(2, 1), 1e-6), "atan2 in the first quadrant from corners");
    mpr_tape_free(t);

    t = op_tape(MPR_OP_POW);
    ok(tight(ev(t, -2, 3, 2, 2), 0, 9, 1e-5), "pow([-2,3], 2) = [0,9]");
    ok(tight(ev(t, -2, -1, 3, 3), -8, -1, 1e-5), "pow([-2,-1], 3) = [-8,-1]");
    ok(is_full(ev(t, -2, -1, 0.5f, 0.5f)), "pow of a negative base, fractional exponent is unknown");
    ok(tight(ev(t, 1, 4, 0.5f, 0.5f), 1, 2, 1e-5), "pow([1,4], 0.5) = [1,2]");
    r = ev(t, -0.0f, 0.5f, -1, 0.5f);
    ok(r.upper == INFINITY && r.lower == -INFINITY, "pow([-0,0.5], [-1,0.5]) reaches +inf (and -inf at -0)");
    mpr_tape_free(t);

    t = op_tape(MPR_OP_MOD);
    ok(tight(ev(t, 0.25f, 0.75f, 1, 1), 0.25, 0.75, 1e-6), "mod([0.25,0.75], 1) inside one period");
    r = ev(t, 0.5f, 1.5f, 1, 1);
    ok(r.lower <= 0 && r.upper >= 1, "mod across a period boundary covers [0,1]");
    ok(is_full(ev(t, 1, 2, -1, 1)), "mod by a range containing 0 is unknown");
    mpr_tape_free(t);

    t = op_tape(MPR_OP_MIN);
    r = ev(t, -INFINITY, INFINITY, 1, 2);
    ok(r.lower == -INFINITY && r.upper == 2.0f, "min(unknown, [1,2]) = [-inf, 2] (fmin ignores NaN)");
    mpr_tape_free(t);

    t = op_tape(MPR_OP_FLOOR);
    r = ev(t, -1.5f, 2.5f, 0, 0);
    ok(r.lower == -2 && r.upper == 2, "floor [-1.5, 2.5] = [-2, 2] exactly");
    ok(is_full(ev(t, -INFINITY, INFINITY, 0, 0)), "floor of unknown is unknown");
    mpr_tape_free(t);
    t = op_tape(MPR_OP_CEIL);
    r = ev(t, -1.5f, 2.5f, 0, 0);
    ok(r.lower == -1 && r.upper == 3, "ceil [-1.5, 2.5] = [-1, 3]");
    mpr_tape_free(t);
    t = op_tape(MPR_OP_ROUND);
    r = ev(t, -2.5f, 0.5f, 0, 0);
    ok(r.lower == -3 && r.upper == 1, "round [-2.5, 0.5] = [-3, 1] (halfway away from 0)");
    mpr_tape_free(t);

    t = op_tape(MPR_OP_NOT);
    r = ev(t, 0, 0, 0, 0);
    mpr_interval r2 = ev(t, 0.5f, 3, 0, 0), r3 = ev(t, -1, 1, 0, 0), r4 = ev(t, -INFINITY, INFINITY, 0, 0);
    ok(r.lower == 1 && r.upper == 1 && r2.lower == 0 && r2.upper == 0 && r3.lower == 0 && r3.upper == 1 &&
       r4.lower == 0 && r4.upper == 1, "not: [0,0] -> 1, no zero -> 0, else [0,1] (unknown too: NaN gives 0)");
    mpr_tape_free(t);

    t = op_tape(MPR_OP_COMPARE);
    r = ev(t, 0, 1, 2, 3);
    r2 = ev(t, 0, 2, 2, 3);
    r3 = ev(t, 1, 1, 1, 1);
    r4 = ev(t, -INFINITY, INFINITY, 0, 0);
    mpr_interval r5 = ev(t, 0, 3, 1, 2), r6 = ev(t, 3, 4, 1, 3);
    ok(r.lower == -1 && r.upper == -1 && r2.lower == -1 && r2.upper == 0 && r3.lower == 0 && r3.upper == 0 &&
       r4.lower == -1 && r4.upper == 1 && r5.lower == -1 && r5.upper == 1 && r6.lower == 0 && r6.upper == 1,
       "compare: below, touching, equal points, unknown, overlapping, touching above");
    mpr_tape_free(t);

    t = op_tape(MPR_OP_AND);
    r = ev(t, 0, 0, 5, 6);
    r2 = ev(t, 1, 2, 5, 6);
    r3 = ev(t, -1, 1, 5, 6);
    r4 = ev(t, -INFINITY, INFINITY, 5, 6);
    ok(r.lower == 0 && r.upper == 0 && r2.lower == 5 && r2.upper == 6 && r3.lower == 0 && r3.upper == 6 &&
       r4.lower == 0 && r4.upper == 6, "and: a = 0 -> a, a != 0 -> b, else b and 0 (unknown a too)");
    mpr_tape_free(t);
    t = op_tape(MPR_OP_OR);
    r = ev(t, 0, 0, 5, 6);
    r2 = ev(t, 1, 2, 5, 6);
    r3 = ev(t, -1, 1, 5, 6);
    ok(r.lower == 5 && r.upper == 6 && r2.lower == 1 && r2.upper == 2 && r3.lower == -1 && r3.upper == 6 &&
       is_full(ev(t, -INFINITY, INFINITY, 5, 6)), "or: a = 0 -> b, a != 0 -> a, else the hull; unknown a -> unknown");
    mpr_tape_free(t);
    t = op_tape(MPR_OP_NANFILL);
    r = ev(t, 1, 2, 5, 6);
    ok(r.lower == 1 && r.upper == 2 && is_full(ev(t, -INFINITY, INFINITY, 5, 6)),
       "nanfill: a defined -> a; a unknown -> unknown");
    mpr_tape_free(t);

    t = op_tape(MPR_OP_NTH_ROOT);
    ok(tight(ev(t, -8, 27, 3, 3), -2, 3, 1e-5), "nth-root([-8, 27], 3) = [-2, 3]");
    ok(tight(ev(t, 4, 9, 2, 2), 2, 3, 1e-5), "nth-root([4, 9], 2) = [2, 3]");
    ok(is_full(ev(t, -1, 4, 2, 2)), "an even root reaching below 0 is unknown");
    ok(tight(ev(t, 4, 16, -2, -2), 0.25, 0.5, 1e-5), "nth-root([4, 16], -2) = [1/4, 1/2]");
    r = ev(t, 0, 4, -2, -2);
    ok(r.upper == INFINITY && r.lower <= 0.5f && r.lower > 0.4999f, "nth-root([0, 4], -2) = [1/2, inf]");
    ok(is_full(ev(t, -1, 1, -3, -3)), "an odd negative root across 0 is unknown (a pole)");
    ok(is_full(ev(t, 1, 2, 2.5f, 2.5f)) && is_full(ev(t, 1, 2, 0, 0)) && is_full(ev(t, 1, 2, 2, 3)),
       "nth-root with an index that is not one integer (or 0) is unknown");
    r = ev(t, 1e30f, 1e30f, 3, 3);
    ok(r.lower <= 1e10f && r.upper >= 1e10f && r.lower > 0.9999e10f, "nth-root(1e30, 3) holds 1e10 (%.9g, %.9g)",
       r.lower, r.upper);
    mpr_tape_free(t);

    /* The free-variable leaf: a point, its value (a bound tape's new one). */
    mpr_tree *vx = mpr_tree_add(mpr_tree_x(), mpr_tree_var_named("v", 0.25));
    mpr_tape *bound = NULL;
    double nv = -1;
    t = NULL;
    if (mpr_tape_compile(vx, &t) != MPR_OK || mpr_tape_bind(t, &nv, 1, &bound) != MPR_OK) bound = NULL;
    ok(bound && tight(ev(t, 1, 2, 0, 0), 1.25, 2.25, 1e-6) && tight(ev(bound, 1, 2, 0, 0), 0, 1, 1e-6),
       "x + v: [1,2] + 0.25 = [1.25,2.25]; bound to -1, [0,1]");
    mpr_tape_free(bound);
    mpr_tape_free(t);
    t = NULL;
    if (mpr_tape_compile(mpr_tree_rhs(vx), &t) != MPR_OK) t = NULL;
    r = ev(t, -5, 5, -5, 5);
    ok(t && r.lower == 0.25f && r.upper == 0.25f, "a lone variable is the point [v, v] over any box");
    mpr_tape_free(t);
    mpr_tree_unref(vx);
}

static void soundness(long checks_wanted) {
    long checks = 0, bad = 0, nan_bad = 0;
    for (size_t i = 0; i < sizeof rx_unary / sizeof *rx_unary; i++) ops[nops++] = rx_unary[i];
    for (size_t i = 0; i < sizeof rx_binary / sizeof *rx_binary; i++) ops[nops++] = rx_binary[i];
    for (size_t oi = 0; oi < nops; oi++) {
        int op = ops[oi];
        mpr_tape *t = op_tape(op);
        long per_op = checks_wanted / (long)nops;
        long c0 = checks, bad0 = bad + nan_bad;
        while (checks - c0 < per_op) {
            mpr_interval x = pick_box(), y = pick_box(), z = {0, 0};
            if ((op == MPR_OP_POW || op == MPR_OP_NTH_ROOT) && next_u64() % 2) {   /* integers */
                float n = (float)((long)(next_u64() % 9) - 4);
                y.lower = y.upper = n;
            }
            if (op == MPR_OP_MOD && next_u64() % 2) {
                float c = (float)(uniform() * 4 + 0.1);
                y.lower = y.upper = c;
            }
            mpr_interval r = mpr_tape_eval_interval(t, x, y, z);
            for (int s = 0; s < 8; s++) {
                double a = sample_in(x), b = sample_in(y);
                double v = mpr_tape_eval_d(t, (float)a, (float)b, 0.0);
                checks++;
                if (v != v) {
                    if (!is_full(r) && nan_bad++ < 5)
                        diag("%s: NaN at (%.9g, %.9g) but interval [%.9g, %.9g] for x [%g,%g] y [%g,%g]",
                             mpr_op_name(op), a, b, r.lower, r.upper, x.lower, x.upper, y.lower, y.upper);
                    continue;
                }
                if (!(r.lower <= v && v <= r.upper)) {
                    if (bad++ < 10)
                        diag("%s: value %.9g at (%.9g, %.9g) outside [%.9g, %.9g] (x [%g,%g] y [%g,%g])",
                             mpr_op_name(op), v, a, b, r.lower, r.upper, x.lower, x.upper, y.lower, y.upper);
                }
            }
        }
        ok(bad + nan_bad == bad0, "%s: sound over %ld sampled points", mpr_op_name(op), checks - c0);
        mpr_tape_free(t);
    }
    ok(bad == 0 && nan_bad == 0, "%ld soundness checks: %ld outside, %ld hidden NaN", checks, bad, nan_bad);
}

int main(void) {
    tap_plan(0);
    hand_checked();
    soundness(1100000);
    return tap_done();
}
