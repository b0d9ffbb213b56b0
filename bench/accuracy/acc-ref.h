/*
 * acc-ref.h - an exact-reference soundness checker for interval evaluation
 * (used by tests/test-accuracy.c and bench/accuracy/soundness.c).
 *
 * A random expression DAG (tests/randexpr.h) is flattened through the
 * public tree API (mpr_tree_op / lhs / rhs / value) into a node list in
 * topological order. For a box, the REFERENCE evaluates every node with
 * intervals over MPFR at ACC_PREC (128) bits with directed rounding, and
 * MPFI for sin, cos and tan (the non-monotone ops that need exact argument
 * reduction): this is the exact interval extension of the same DAG, clause
 * by clause, enclosed to within 2^-127 relative. Each node carries a flag
 * "may be NaN somewhere in the box", set by the real semantics of the op
 * with C's conventions at the edges:
 *     sqrt, log of a range reaching below 0; asin, acos outside [-1, 1];
 *     sin, cos, tan of an infinite endpoint; Inf - Inf in + and -;
 *     0 * Inf in *; 0 / 0 and Inf / Inf in / (x / 0 for x != 0 is +-Inf:
 *     unbounded, not NaN); pow of a negative base unless
 *     the exponent is one exact finite integer; mod by a range containing
 *     0 or with an infinite divisor or dividend; any operand NaN (for min
 *     and max: both operands).
 * The reference is real-valued: a zero is +0 (x / [0, 1] and
 * pow([0, 1], -1) reach +Inf only); the float semantics of signed zeros
 * at points are tests/test-eval's business.
 * A node that may be NaN is the interval [-inf, +inf] (the library's
 * "unknown"). Ops that MPFI lacks are written here from MPFR primitives:
 *     atan2  the box touching the origin or the negative x axis gives
 *            [-pi, pi]; otherwise the four corners (the angle is monotone
 *            along any segment that misses the origin);
 *     pow    exact integer exponent: by monotone pieces of x^n; otherwise
 *            base >= 0: the four corners (monotone in each argument);
 *     mod    k = floor(a / b) computed with directed rounding; if it is
 *            the same integer over the box, a - k b (intersected with
 *            [0, b.hi] or [b.lo, 0]), else that whole range; a point a
 *            and b give the exactly rounded point value (mpfr_fmod).
 *     floor, ceil, round   monotone: the ends, exact (mpfr_floor ...);
 *     not, compare         the set of results {-1, 0, 1} the ranges allow
 *            (an operand that may be NaN allows 0: never NaN themselves);
 *     and, or, nanfill     the chosen operand, or the hull of the choices
 *            the ranges allow (a NaN a: and gives b, or gives NaN,
 *            nanfill b);
 *     nth-root  the real root, mpfr_rootn_ui at 512 bits then directed
 *            rounding: increasing for n > 0, decreasing on each side of
 *            0 for n < 0 (+Inf at 0); NaN for an index that is not one
 *            integer (0, |n| >= 2^24), for even roots below 0.
 *
 * A library interval [lo, hi] is SOUND for a node if it contains the
 * reference range (lo <= ref.lo and ref.hi <= hi, compared exactly), and
 * is [-inf, +inf] whenever the reference may be NaN. By inclusion
 * monotonicity a sound library contains the exact extension at every node,
 * so a failure is a rule that is unsound for some box (or a bug here: the
 * reference is itself cross-checked against MPFR point evaluations).
 *
 * Besides the public mpr_tape_eval_interval (sound f32, one tape per
 * node), nodes are evaluated with the library's op rules directly from
 * mpr-math.h: float sound (s = 1, must equal the public API bit for bit),
 * float FAST (s = 0: measures how often round-to-nearest bounds miss) and,
 * where the library has them, the double rules of the f64 mode.
 */
#ifndef MPR_ACC_REF_H
#define MPR_ACC_REF_H

#include "mpr.h"
#include "math/mpr-math.h"
#include "randexpr.h"

#include <mpfi.h>
#include <mpfr.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define ACC_PREC 128
#define ACC_MAXN 1024
#define ACC_HASH 4096

typedef struct {
    mpfr_t lo, hi;
    int nan;          /* may be NaN somewhere in the box (then lo/hi = -+inf) */
} acc_rv;

typedef struct {
    int n;
    const mpr_tree *node[ACC_MAXN];
    int op[ACC_MAXN], a[ACC_MAXN], b[ACC_MAXN];
    float val[ACC_MAXN];
    mpr_tape *tape[ACC_MAXN];            /* per non-leaf node, its subtree */
    const mpr_tree *hkey[ACC_HASH];
    int hval[ACC_HASH];
    acc_rv rv[ACC_MAXN];                 /* reference intervals */
    mpr__iv fs[ACC_MAXN], ff[ACC_MAXN];   /* float sound / fast rules */
#ifdef MPR__HAVE_F64_RULES
    mpr__ivd ds[ACC_MAXN];                /* double sound rules */
#endif
    mpfr_t pt[ACC_MAXN];                 /* point values (reference self-check) */
    mpfr_t t1, t2, t3, t4, big;
    mpfi_t i1;
    acc_rv tmp1, tmp2;
    int no_ref;                          /* an op with no exact reference here, or 0 */
} acc_dag;

/* ---- the DAG ------------------------------------------------------- */

static void acc_rv_init(acc_rv *r) { mpfr_init2(r->lo, ACC_PREC); mpfr_init2(r->hi, ACC_PREC); r->nan = 0; }
static void acc_rv_clear(acc_rv *r) { mpfr_clear(r->lo); mpfr_clear(r->hi); }

static acc_dag *acc_dag_new(void) {
    acc_dag *d = calloc(1, sizeof *d);
    if (!d) return NULL;
    for (int i = 0; i < ACC_MAXN; i++) { acc_rv_init(&d->rv[i]); mpfr_init2(d->pt[i], ACC_PREC); }
    mpfr_inits2(ACC_PREC, d->t1, d->t2, d->t3, d->t4, (mpfr_ptr)0);
    mpfr_init2(d->big, 4 * ACC_PREC);
    mpfi_init2(d->i1, ACC_PREC);
    acc_rv_init(&d->tmp1);
    acc_rv_init(&d->tmp2);
    return d;
}

static void acc_dag_reset(acc_dag *d) {
    for (int i = 0; i < d->n; i++) { mpr_tape_free(d->tape[i]); d->tape[i] = NULL; }
    d->n = 0;
    memset(d->hkey, 0, sizeof d->hkey);
}

static void acc_dag_free(acc_dag *d) {
    if (!d) return;
    acc_dag_reset(d);
    for (int i = 0; i < ACC_MAXN; i++) { acc_rv_clear(&d->rv[i]); mpfr_clear(d->pt[i]); }
    mpfr_clears(d->t1, d->t2, d->t3, d->t4, (mpfr_ptr)0);
    mpfr_clear(d->big);
    mpfi_clear(d->i1);
    acc_rv_clear(&d->tmp1);
    acc_rv_clear(&d->tmp2);
    free(d);
    mpfr_free_cache();
}

static size_t acc_hash(const mpr_tree *t) {
    return (size_t)((((uintptr_t)t >> 4) * 0x9E3779B97F4A7C15ULL) >> 52) & (ACC_HASH - 1);
}

/* Adds t and its operands; returns the index, or -1 when too large. */
static int acc_add(acc_dag *d, const mpr_tree *t) {
    size_t h = acc_hash(t);
    while (d->hkey[h]) {
        if (d->hkey[h] == t) return d->hval[h];
        h = (h + 1) & (ACC_HASH - 1);
    }
    int op = mpr_tree_op(t), ar = mpr_op_arity(op), a = -1, b = -1;
    if (ar >= 1 && (a = acc_add(d, mpr_tree_lhs(t))) < 0) return -1;
    if (ar == 2 && (b = acc_add(d, mpr_tree_rhs(t))) < 0) return -1;
    if (d->n >= ACC_MAXN || d->n >= ACC_HASH / 2) return -1;
    int i = d->n++;
    d->node[i] = t; d->op[i] = op; d->a[i] = a; d->b[i] = b;
    d->val[i] = op == MPR_OP_CONST ? mpr_tree_value(t) : 0.0f;
    d->tape[i] = NULL;
    h = acc_hash(t);
    while (d->hkey[h]) h = (h + 1) & (ACC_HASH - 1);
    d->hkey[h] = t;
    d->hval[h] = i;
    return i;
}

/* Flattens t (borrowed; must outlive the use) and compiles one tape per
 * non-leaf node if `tapes`. Returns the node count, or -1. */
static int acc_dag_build(acc_dag *d, const mpr_tree *t, int tapes) {
    acc_dag_reset(d);
    if (!t || acc_add(d, t) < 0) { acc_dag_reset(d); return -1; }
    if (tapes)
        for (int i = 0; i < d->n; i++)
            if (mpr_op_arity(d->op[i]) > 0 && mpr_tape_compile(d->node[i], &d->tape[i]) != MPR_OK)
                d->tape[i] = NULL;
    return d->n;
}

/* ---- reference interval ops --------------------------------------- */

static void acc_full(acc_rv *r) { mpfr_set_inf(r->lo, -1); mpfr_set_inf(r->hi, 1); r->nan = 1; }
static void acc_unbounded(acc_rv *r) { mpfr_set_inf(r->lo, -1); mpfr_set_inf(r->hi, 1); r->nan = 0; }
/* Bounds beyond 2^+-ACC_EXP are moved outward to +-inf or 0 (far past
 * f32 and f64, so the library has overflowed or underflowed there too):
 * this keeps argument reduction and fmod of huge values cheap. */
#define ACC_EXP 4096
static void acc_clamp(mpfr_ptr v, int up) {
    if (!mpfr_regular_p(v)) return;
    long e = mpfr_get_exp(v);
    int neg = mpfr_sgn(v) < 0;
    if (e > ACC_EXP) {
        if (up != neg) mpfr_set_inf(v, neg ? -1 : 1);          /* away from 0 */
        else { mpfr_set_ui_2exp(v, 1, ACC_EXP, MPFR_RNDN); if (neg) mpfr_neg(v, v, MPFR_RNDN); }
    } else if (e < -ACC_EXP) {
        if (up != neg) { mpfr_set_ui_2exp(v, 1, -ACC_EXP, MPFR_RNDN); if (neg) mpfr_neg(v, v, MPFR_RNDN); }
        else mpfr_set_zero(v, 1);                               /* towards 0 */
    }
}
/* +0 for zeros (the reference is real-valued), full for NaN bounds. */
static void acc_fix(acc_rv *r) {
    if (r->nan || mpfr_nan_p(r->lo) || mpfr_nan_p(r->hi)) { acc_full(r); return; }
    acc_clamp(r->lo, 0);
    acc_clamp(r->hi, 1);
    if (mpfr_zero_p(r->lo)) mpfr_set_zero(r->lo, 1);
    if (mpfr_zero_p(r->hi)) mpfr_set_zero(r->hi, 1);
}
static int acc_has0(const acc_rv *a) { return mpfr_sgn(a->lo) <= 0 && mpfr_sgn(a->hi) >= 0; }
static int acc_infend(const acc_rv *a) { return mpfr_inf_p(a->lo) || mpfr_inf_p(a->hi); }
static int acc_point(const acc_rv *a) { return mpfr_equal_p(a->lo, a->hi); }

static void acc_set_f(acc_rv *r, float lo, float hi) {
    if (lo != lo || hi != hi) { acc_full(r); return; }
    mpfr_set_flt(r->lo, lo, MPFR_RNDN);
    mpfr_set_flt(r->hi, hi, MPFR_RNDN);
    r->nan = 0;
    acc_fix(r);
}

typedef int (*acc_fn1)(mpfr_ptr, mpfr_srcptr, mpfr_rnd_t);

/* min / max of four corner values of f(a, b), directed. */
typedef int (*acc_fn2)(mpfr_ptr, mpfr_srcptr, mpfr_srcptr, mpfr_rnd_t);
static void acc_corners(acc_dag *d, acc_rv *r, acc_fn2 f, const acc_rv *a, const acc_rv *b) {
    mpfr_srcptr as[2] = {a->lo, a->hi}, bs[2] = {b->lo, b->hi};
    int first = 1;
    for (int i = 0; i < 2; i++)
        for (int j = 0; j < 2; j++) {
            f(d->t1, as[i], bs[j], MPFR_RNDD);
            f(d->t2, as[i], bs[j], MPFR_RNDU);
            if (mpfr_nan_p(d->t1) || mpfr_nan_p(d->t2)) { acc_full(r); return; }
            if (first || mpfr_less_p(d->t1, r->lo)) mpfr_set(r->lo, d->t1, MPFR_RNDN);
            if (first || mpfr_greater_p(d->t2, r->hi)) mpfr_set(r->hi, d->t2, MPFR_RNDN);
            first = 0;
        }
    r->nan = 0;
}

static void acc_mul(acc_dag *d, acc_rv *r, const acc_rv *a, const acc_rv *b) {
    if ((acc_has0(a) && acc_infend(b)) || (acc_has0(b) && acc_infend(a))) { acc_full(r); return; }
    acc_corners(d, r, mpfr_mul, a, b);
}

static void acc_sub(acc_rv *r, const acc_rv *a, const acc_rv *b) {
    if ((mpfr_inf_p(a->hi) && mpfr_sgn(a->hi) > 0 && mpfr_inf_p(b->hi) && mpfr_sgn(b->hi) > 0) ||
        (mpfr_inf_p(a->lo) && mpfr_sgn(a->lo) < 0 && mpfr_inf_p(b->lo) && mpfr_sgn(b->lo) < 0)) {
        acc_full(r);
        return;
    }
    mpfr_sub(r->lo, a->lo, b->hi, MPFR_RNDD);
    mpfr_sub(r->hi, a->hi, b->lo, MPFR_RNDU);
    r->nan = 0;
}

/* r = a mod b for finite a, b with 0 outside b (see the header comment). */
static void acc_mod(acc_dag *d, acc_rv *r, const acc_rv *a, const acc_rv *b) {
    int pos = mpfr_sgn(b->lo) > 0;
    if (acc_point(a) && acc_point(b)) {
        mpfr_fmod(d->big, a->lo, b->lo, MPFR_RNDN);          /* exact */
        if (!mpfr_zero_p(d->big) && (mpfr_sgn(d->big) < 0) != (mpfr_sgn(b->lo) < 0)) {
            mpfr_add(r->lo, d->big, b->lo, MPFR_RNDD);
            mpfr_add(r->hi, d->big, b->lo, MPFR_RNDU);
        } else {
            mpfr_set(r->lo, d->big, MPFR_RNDD);
            mpfr_set(r->hi, d->big, MPFR_RNDU);
        }
        r->nan = 0;
        return;
    }
    /* q = a / b (0 is outside b), k = floor(q) if constant over the box */
    acc_corners(d, &d->tmp1, mpfr_div, a, b);
    mpfr_floor(d->t3, d->tmp1.lo);
    mpfr_floor(d->t4, d->tmp1.hi);
    int known = !d->tmp1.nan && mpfr_equal_p(d->t3, d->t4) && mpfr_number_p(d->t3);
    if (known) {
        mpfr_set(d->tmp1.lo, d->t3, MPFR_RNDN);
        mpfr_set(d->tmp1.hi, d->t3, MPFR_RNDN);
        d->tmp1.nan = 0;
        acc_mul(d, &d->tmp2, &d->tmp1, b);                   /* k b */
        acc_sub(r, a, &d->tmp2);                             /* a - k b */
        known = !r->nan;
    }
    /* the true range lies in [0, b.hi] (b > 0) or [b.lo, 0] (b < 0) */
    if (pos) { mpfr_set_zero(d->t3, 1); mpfr_set(d->t4, b->hi, MPFR_RNDN); }
    else { mpfr_set(d->t3, b->lo, MPFR_RNDN); mpfr_set_zero(d->t4, 1); }
    if (known) {
        if (mpfr_less_p(r->lo, d->t3)) mpfr_set(r->lo, d->t3, MPFR_RNDN);
        if (mpfr_greater_p(r->hi, d->t4)) mpfr_set(r->hi, d->t4, MPFR_RNDN);
        if (!mpfr_greater_p(r->lo, r->hi)) return;
    }
    mpfr_set(r->lo, d->t3, MPFR_RNDN);
    mpfr_set(r->hi, d->t4, MPFR_RNDN);
    r->nan = 0;
}

/* x^n for an exact integer n (mpfr_pow with directed rounding). */
static void acc_pow_int(acc_dag *d, acc_rv *r, const acc_rv *a, mpfr_srcptr n) {
    if (mpfr_zero_p(n)) { mpfr_set_ui(r->lo, 1, MPFR_RNDN); mpfr_set_ui(r->hi, 1, MPFR_RNDN); r->nan = 0; return; }
    mpfr_div_2ui(d->t3, n, 1, MPFR_RNDN);
    int even = mpfr_integer_p(d->t3), neg = mpfr_sgn(n) < 0;
    int lo_side = mpfr_sgn(a->hi) <= 0, hi_side = mpfr_sgn(a->lo) >= 0;   /* a <= 0, a >= 0 */
    mpfr_srcptr L = a->lo, H = a->hi;
    r->nan = 0;
    if (!neg && !even) {                     /* increasing */
        mpfr_pow(r->lo, L, n, MPFR_RNDD); mpfr_pow(r->hi, H, n, MPFR_RNDU);
    } else if (!neg) {                       /* even: |x|^n */
        if (hi_side) { mpfr_pow(r->lo, L, n, MPFR_RNDD); mpfr_pow(r->hi, H, n, MPFR_RNDU); }
        else if (lo_side) { mpfr_pow(r->lo, H, n, MPFR_RNDD); mpfr_pow(r->hi, L, n, MPFR_RNDU); }
        else {
            mpfr_pow(d->t1, L, n, MPFR_RNDU); mpfr_pow(d->t2, H, n, MPFR_RNDU);
            mpfr_set_zero(r->lo, 1);
            mpfr_max(r->hi, d->t1, d->t2, MPFR_RNDN);
        }
    } else if (acc_has0(a)) {                /* negative power reaching 0 */
        if (!even && mpfr_sgn(L) < 0) { acc_unbounded(r); return; }
        if (!even) {                         /* [+0, H]: zero is +0, x^n > 0 */
            mpfr_pow(r->lo, H, n, MPFR_RNDD);
            mpfr_set_inf(r->hi, 1);
            return;
        }
        mpfr_abs(d->t1, L, MPFR_RNDN); mpfr_abs(d->t2, H, MPFR_RNDN);
        mpfr_max(d->t1, d->t1, d->t2, MPFR_RNDN);
        mpfr_pow(r->lo, d->t1, n, MPFR_RNDD);
        mpfr_set_inf(r->hi, 1);
    } else if (!even || hi_side) {           /* decreasing on the side */
        mpfr_pow(r->lo, H, n, MPFR_RNDD); mpfr_pow(r->hi, L, n, MPFR_RNDU);
    } else {                                 /* even, negative side: increasing */
        mpfr_pow(r->lo, L, n, MPFR_RNDD); mpfr_pow(r->hi, H, n, MPFR_RNDU);
    }
}

static void acc_mono(acc_rv *r, acc_fn1 f, const acc_rv *a, int increasing) {
    f(r->lo, increasing ? a->lo : a->hi, MPFR_RNDD);
    f(r->hi, increasing ? a->hi : a->lo, MPFR_RNDU);
    r->nan = 0;
}

/* sin, cos, tan by MPFI. A range as wide as a period, or beyond 2^64 in
 * magnitude (where f32 and f64 steps exceed a period anyway), is answered
 * directly ([-1, 1], or unbounded for tan): MPFI's argument reduction of
 * huge values is very slow. */
static void acc_trig(acc_dag *d, acc_rv *r, int (*f)(mpfi_ptr, mpfi_srcptr), const acc_rv *a) {
    if (acc_infend(a)) { acc_full(r); return; }
    mpfr_sub(d->t1, a->hi, a->lo, MPFR_RNDU);
    mpfr_const_pi(d->t2, MPFR_RNDD);
    if (f != mpfi_tan) mpfr_mul_2ui(d->t2, d->t2, 1, MPFR_RNDD);
    if (mpfr_greaterequal_p(d->t1, d->t2) || (mpfr_cmpabs_ui(a->lo, 1) > 0 && mpfr_get_exp(a->lo) > 64) ||
        (mpfr_cmpabs_ui(a->hi, 1) > 0 && mpfr_get_exp(a->hi) > 64)) {
        if (f == mpfi_tan) { acc_unbounded(r); return; }
        mpfr_set_si(r->lo, -1, MPFR_RNDN);
        mpfr_set_si(r->hi, 1, MPFR_RNDN);
        r->nan = 0;
        return;
    }
    mpfi_interv_fr(d->i1, a->lo, a->hi);
    f(d->i1, d->i1);
    mpfi_get_left(r->lo, d->i1);
    mpfi_get_right(r->hi, d->i1);
    r->nan = 0;
}

static void acc_set_si(acc_rv *r, long lo, long hi) {
    mpfr_set_si(r->lo, lo, MPFR_RNDN);
    mpfr_set_si(r->hi, hi, MPFR_RNDN);
    r->nan = 0;
}

/* r = the hull of a and b (b may be NULL: the point 0). */
static void acc_hull(acc_rv *r, const acc_rv *a, const acc_rv *b) {
    if (a->nan || (b && b->nan)) { acc_full(r); return; }
    mpfr_set(r->lo, a->lo, MPFR_RNDN);
    mpfr_set(r->hi, a->hi, MPFR_RNDN);
    if (b) {
        if (mpfr_less_p(b->lo, r->lo)) mpfr_set(r->lo, b->lo, MPFR_RNDN);
        if (mpfr_greater_p(b->hi, r->hi)) mpfr_set(r->hi, b->hi, MPFR_RNDN);
    } else {
        if (mpfr_sgn(r->lo) > 0) mpfr_set_zero(r->lo, 1);
        if (mpfr_sgn(r->hi) < 0) mpfr_set_zero(r->hi, 1);
    }
    r->nan = 0;
}

static void acc_copy(acc_rv *r, const acc_rv *a) {
    mpfr_set(r->lo, a->lo, MPFR_RNDN);
    mpfr_set(r->hi, a->hi, MPFR_RNDN);
    r->nan = a->nan;
}

/* not, compare, and, or, nanfill: the results the ranges allow. A range
 * that may be NaN is [-inf, inf] and holds 0. */
static void acc_logic(acc_dag *d, acc_rv *r, int op, const acc_rv *a, const acc_rv *b) {
    (void)d;
    int zero = !a->nan && mpfr_zero_p(a->lo) && mpfr_zero_p(a->hi);
    int nonzero = !a->nan && (mpfr_sgn(a->lo) > 0 || mpfr_sgn(a->hi) < 0);
    switch (op) {
    case MPR_OP_NOT:
        if (zero) acc_set_si(r, 1, 1);
        else if (nonzero) acc_set_si(r, 0, 0);
        else acc_set_si(r, 0, 1);
        return;
    case MPR_OP_COMPARE: {
        /* the numbers of the ranges ([-inf, inf] for a NaN-possible one),
         * and 0 for a NaN operand */
        long lo, hi;
        if (mpfr_less_p(a->hi, b->lo)) lo = hi = -1;
        else if (mpfr_greater_p(a->lo, b->hi)) lo = hi = 1;
        else if (acc_point(a) && acc_point(b) && mpfr_equal_p(a->lo, b->lo)) lo = hi = 0;
        else {
            lo = mpfr_greaterequal_p(a->lo, b->hi) ? 0 : -1;
            hi = mpfr_lessequal_p(a->hi, b->lo) ? 0 : 1;
        }
        if (a->nan || b->nan) { lo = lo > 0 ? 0 : lo; hi = hi < 0 ? 0 : hi; }
        acc_set_si(r, lo, hi);
        return;
    }
    case MPR_OP_AND:                         /* a == 0 ? a : b */
        if (zero) acc_set_si(r, 0, 0);
        else if (nonzero) acc_copy(r, b);
        else acc_hull(r, b, NULL);           /* b, or a's zero (a NaN a gives b) */
        return;
    case MPR_OP_OR:                          /* a != 0 ? a : b */
        if (a->nan) acc_full(r);
        else if (nonzero) acc_copy(r, a);
        else if (zero) acc_copy(r, b);
        else acc_hull(r, a, b);
        return;
    default:                                 /* nanfill: isnan(a) ? b : a */
        if (!a->nan) acc_copy(r, a);
        else if (b->nan) acc_full(r);
        else acc_unbounded(r);               /* a's numbers (unknown) or b */
        return;
    }
}

/* Is b one integer n that nth-root takes (not 0, |n| < 2^24)? */
static int acc_root_index(const acc_rv *b, long *n) {
    if (b->nan || !acc_point(b) || !mpfr_integer_p(b->lo) || mpfr_zero_p(b->lo) ||
        mpfr_cmpabs_ui(b->lo, 16777216) >= 0)
        return 0;
    *n = mpfr_get_si(b->lo, MPFR_RNDN);
    return 1;
}

/* rop = the real n-th root of x (n != 0; odd n for x < 0) rounded by rnd:
 * at 512 bits, then (for n < 0) its reciprocal, rounded once. */
static void acc_root(acc_dag *d, mpfr_ptr rop, mpfr_srcptr x, long n, mpfr_rnd_t rnd) {
    unsigned long k = (unsigned long)(n < 0 ? -n : n);
    if (n > 0) {
        mpfr_rootn_ui(d->big, x, k, rnd);
        mpfr_set(rop, d->big, rnd);
        return;
    }
    /* 1 / root: decreasing in the root, so the root is rounded the other way */
    mpfr_rootn_ui(d->big, x, k, rnd == MPFR_RNDD ? MPFR_RNDU : MPFR_RNDD);
    if (mpfr_zero_p(d->big)) { mpfr_set_inf(rop, mpfr_signbit(d->big) ? -1 : 1); return; }
    mpfr_ui_div(rop, 1, d->big, rnd);
}

/* Reference interval of node i from its operands. */
static void acc_ref_node(acc_dag *d, int i, const mpr_interval box[3]) {
    acc_rv *r = &d->rv[i];
    int op = d->op[i];
    switch (op) {
    case MPR_OP_VAR_X: acc_set_f(r, box[0].lower, box[0].upper); return;
    case MPR_OP_VAR_Y: acc_set_f(r, box[1].lower, box[1].upper); return;
    case MPR_OP_VAR_Z: acc_set_f(r, box[2].lower, box[2].upper); return;
    case MPR_OP_CONST: acc_set_f(r, d->val[i], d->val[i]); return;
    default: break;
    }
    const acc_rv *a = &d->rv[d->a[i]], *b = d->b[i] >= 0 ? &d->rv[d->b[i]] : NULL;
    if (op == MPR_OP_NOT || op == MPR_OP_COMPARE || op == MPR_OP_AND || op == MPR_OP_OR ||
        op == MPR_OP_NANFILL) {
        acc_logic(d, r, op, a, b);
        acc_fix(r);
        return;
    }
    if (op == MPR_OP_MIN || op == MPR_OP_MAX) {
        if (a->nan && b->nan) { acc_full(r); return; }
        /* a NaN-possible operand is [-inf, inf]: fmin ignores the NaN and
         * the other operand bounds the result */
        if (op == MPR_OP_MIN) { mpfr_min(r->lo, a->lo, b->lo, MPFR_RNDN); mpfr_min(r->hi, a->hi, b->hi, MPFR_RNDN); }
        else { mpfr_max(r->lo, a->lo, b->lo, MPFR_RNDN); mpfr_max(r->hi, a->hi, b->hi, MPFR_RNDN); }
        r->nan = 0;
        acc_fix(r);
        return;
    }
    if (a->nan || (b && b->nan)) { acc_full(r); return; }
    r->nan = 0;
    switch (op) {
    case MPR_OP_NEG:
        mpfr_neg(d->t1, a->hi, MPFR_RNDN); mpfr_neg(r->hi, a->lo, MPFR_RNDN); mpfr_set(r->lo, d->t1, MPFR_RNDN);
        break;
    case MPR_OP_ABS:
        if (mpfr_sgn(a->lo) >= 0) { mpfr_set(r->lo, a->lo, MPFR_RNDN); mpfr_set(r->hi, a->hi, MPFR_RNDN); }
        else if (mpfr_sgn(a->hi) <= 0) { mpfr_neg(r->lo, a->hi, MPFR_RNDN); mpfr_neg(r->hi, a->lo, MPFR_RNDN); }
        else { mpfr_neg(d->t1, a->lo, MPFR_RNDN); mpfr_max(r->hi, d->t1, a->hi, MPFR_RNDN); mpfr_set_zero(r->lo, 1); }
        break;
    case MPR_OP_SQUARE:
        mpfr_set_si(d->t4, 2, MPFR_RNDN);
        acc_pow_int(d, r, a, d->t4);
        break;
    case MPR_OP_SQRT:
        if (mpfr_sgn(a->lo) < 0) { acc_full(r); return; }
        acc_mono(r, mpfr_sqrt, a, 1);
        break;
    case MPR_OP_LOG:
        if (mpfr_sgn(a->lo) < 0) { acc_full(r); return; }
        acc_mono(r, mpfr_log, a, 1);
        break;
    case MPR_OP_EXP: acc_mono(r, mpfr_exp, a, 1); break;
    case MPR_OP_ATAN: acc_mono(r, mpfr_atan, a, 1); break;
    case MPR_OP_ASIN:
    case MPR_OP_ACOS:
        if (mpfr_cmp_si(a->lo, -1) < 0 || mpfr_cmp_si(a->hi, 1) > 0) { acc_full(r); return; }
        acc_mono(r, op == MPR_OP_ASIN ? mpfr_asin : mpfr_acos, a, op == MPR_OP_ASIN);
        break;
    case MPR_OP_SIN: acc_trig(d, r, mpfi_sin, a); break;
    case MPR_OP_COS: acc_trig(d, r, mpfi_cos, a); break;
    case MPR_OP_TAN: acc_trig(d, r, mpfi_tan, a); break;
    case MPR_OP_ADD:
        if ((mpfr_inf_p(a->hi) && mpfr_sgn(a->hi) > 0 && mpfr_inf_p(b->lo) && mpfr_sgn(b->lo) < 0) ||
            (mpfr_inf_p(a->lo) && mpfr_sgn(a->lo) < 0 && mpfr_inf_p(b->hi) && mpfr_sgn(b->hi) > 0)) {
            acc_full(r);
            return;
        }
        mpfr_add(r->lo, a->lo, b->lo, MPFR_RNDD);
        mpfr_add(r->hi, a->hi, b->hi, MPFR_RNDU);
        break;
    case MPR_OP_SUB: acc_sub(r, a, b); break;
    case MPR_OP_MUL: acc_mul(d, r, a, b); break;
    case MPR_OP_DIV:
        if (acc_infend(a) && acc_infend(b)) { acc_full(r); return; }      /* Inf / Inf */
        if (acc_has0(b)) {
            /* 0 / 0 is NaN; x / +0 is +-Inf by the sign of x */
            if (acc_has0(a)) { acc_full(r); return; }
            int apos = mpfr_sgn(a->lo) > 0;
            if (mpfr_sgn(b->lo) == 0 && mpfr_sgn(b->hi) > 0) {             /* b in [+0, hi] */
                if (apos) { mpfr_div(r->lo, a->lo, b->hi, MPFR_RNDD); mpfr_set_inf(r->hi, 1); }
                else { mpfr_set_inf(r->lo, -1); mpfr_div(r->hi, a->hi, b->hi, MPFR_RNDU); }
            } else {
                acc_unbounded(r);           /* both signs of b, or b = [0, 0] */
            }
            break;
        }
        acc_corners(d, r, mpfr_div, a, b);
        break;
    case MPR_OP_ATAN2:   /* atan2(a, b): y = a, x = b */
        if (mpfr_sgn(b->lo) <= 0 && acc_has0(a)) {
            mpfr_const_pi(r->hi, MPFR_RNDU);
            mpfr_neg(r->lo, r->hi, MPFR_RNDN);
            break;
        }
        acc_corners(d, r, mpfr_atan2, a, b);
        break;
    case MPR_OP_POW:
        if (acc_point(b) && mpfr_number_p(b->lo) && mpfr_integer_p(b->lo)) {
            mpfr_set(d->t4, b->lo, MPFR_RNDN);
            acc_pow_int(d, r, a, d->t4);
            break;
        }
        if (mpfr_sgn(a->lo) < 0) { acc_full(r); return; }
        acc_corners(d, r, mpfr_pow, a, b);
        break;
    case MPR_OP_MOD:
        if (acc_has0(b) || acc_infend(a) || acc_infend(b)) { acc_full(r); return; }
        acc_mod(d, r, a, b);
        break;
    case MPR_OP_FLOOR: mpfr_floor(r->lo, a->lo); mpfr_floor(r->hi, a->hi); break;
    case MPR_OP_CEIL: mpfr_ceil(r->lo, a->lo); mpfr_ceil(r->hi, a->hi); break;
    case MPR_OP_ROUND: mpfr_round(r->lo, a->lo); mpfr_round(r->hi, a->hi); break;
    case MPR_OP_NTH_ROOT: {
        long n;
        if (!acc_root_index(b, &n) || (n % 2 == 0 && mpfr_sgn(a->lo) < 0)) { acc_full(r); return; }
        if (n > 0) {
            acc_root(d, r->lo, a->lo, n, MPFR_RNDD);
            acc_root(d, r->hi, a->hi, n, MPFR_RNDU);
        } else if (acc_has0(a)) {
            if (mpfr_sgn(a->lo) < 0) { acc_unbounded(r); return; }   /* -Inf below 0, +Inf at 0 */
            acc_root(d, r->lo, a->hi, n, MPFR_RNDD);
            mpfr_set_inf(r->hi, 1);
        } else {
            acc_root(d, r->lo, a->hi, n, MPFR_RNDD);
            acc_root(d, r->hi, a->lo, n, MPFR_RNDU);
        }
        break;
    }
    default:
        /* An op of the table this independent reference does not define:
         * the tree is not checked (acc_check_tree), and the run says so. */
        d->no_ref = op;
        acc_full(r);
        return;
    }
    acc_fix(r);
}

static void acc_ref_eval(acc_dag *d, const mpr_interval box[3]) {
    for (int i = 0; i < d->n; i++) acc_ref_node(d, i, box);
}

/* ---- the library's rules, walked over the same DAG ---------------- */

static void acc_rules_eval(acc_dag *d, const mpr_interval box[3]) {
    for (int i = 0; i < d->n; i++) {
        int op = d->op[i], ch = 0;
        mpr__iv s, f;
        switch (op) {
        case MPR_OP_VAR_X: case MPR_OP_VAR_Y: case MPR_OP_VAR_Z: {
            const mpr_interval *bx = &box[op - MPR_OP_VAR_X];
            s = f = mpr__iv_norm(mpr__iv_make(bx->lower, bx->upper));
            break;
        }
        case MPR_OP_CONST: s = f = mpr__iv_norm(mpr__iv_make(d->val[i], d->val[i])); break;
        default: {
            mpr__iv z = mpr__iv_make(0.0f, 0.0f);
            int bi = d->b[i];
            s = mpr__iv_op(op, d->fs[d->a[i]], bi >= 0 ? d->fs[bi] : z, 1, &ch);
            f = mpr__iv_op(op, d->ff[d->a[i]], bi >= 0 ? d->ff[bi] : z, 0, &ch);
        }
        }
        d->fs[i] = s;
        d->ff[i] = f;
#ifdef MPR__HAVE_F64_RULES
        mpr__ivd ds;
        switch (op) {
        case MPR_OP_VAR_X: case MPR_OP_VAR_Y: case MPR_OP_VAR_Z: {
            const mpr_interval *bx = &box[op - MPR_OP_VAR_X];
            ds = mpr__d_iv_norm(mpr__d_iv_make(bx->lower, bx->upper));
            break;
        }
        case MPR_OP_CONST: ds = mpr__d_iv_norm(mpr__d_iv_make(d->val[i], d->val[i])); break;
        default: {
            mpr__ivd z = mpr__d_iv_make(0.0, 0.0);
            int bi = d->b[i];
            ds = mpr__d_iv_op(op, d->ds[d->a[i]], bi >= 0 ? d->ds[bi] : z, 1, &ch);
        }
        }
        d->ds[i] = ds;
#endif
    }
}

/* Is [lo, hi] (doubles; floats convert exactly) sound for reference r? */
static int acc_contains(const acc_rv *r, double lo, double hi) {
    if (lo != lo || hi != hi) return 0;
    if (r->nan) return lo == -INFINITY && hi == INFINITY;
    return mpfr_cmp_d(r->lo, lo) >= 0 && mpfr_cmp_d(r->hi, hi) <= 0;
}

/* ---- reference self-check: MPFR point values lie in the reference -- */

static void acc_pt_node(acc_dag *d, int i, const double p[3]) {
    mpfr_ptr r = d->pt[i];
    int op = d->op[i];
    switch (op) {
    case MPR_OP_VAR_X: case MPR_OP_VAR_Y: case MPR_OP_VAR_Z:
        mpfr_set_d(r, p[op - MPR_OP_VAR_X], MPFR_RNDN);
        if (mpfr_zero_p(r)) mpfr_set_zero(r, 1);
        return;
    case MPR_OP_CONST:
        mpfr_set_flt(r, d->val[i], MPFR_RNDN);
        if (mpfr_zero_p(r)) mpfr_set_zero(r, 1);   /* a -0 constant is +0 here too */
        return;
    default: break;
    }
    mpfr_srcptr a = d->pt[d->a[i]], b = d->b[i] >= 0 ? d->pt[d->b[i]] : NULL;
    switch (op) {
    case MPR_OP_NEG: mpfr_neg(r, a, MPFR_RNDN); break;
    case MPR_OP_ABS: mpfr_abs(r, a, MPFR_RNDN); break;
    case MPR_OP_SQUARE: mpfr_sqr(r, a, MPFR_RNDN); break;
    case MPR_OP_SQRT: mpfr_sqrt(r, a, MPFR_RNDN); break;
    case MPR_OP_SIN: mpfr_sin(r, a, MPFR_RNDN); break;
    case MPR_OP_COS: mpfr_cos(r, a, MPFR_RNDN); break;
    case MPR_OP_TAN: mpfr_tan(r, a, MPFR_RNDN); break;
    case MPR_OP_ASIN: mpfr_asin(r, a, MPFR_RNDN); break;
    case MPR_OP_ACOS: mpfr_acos(r, a, MPFR_RNDN); break;
    case MPR_OP_ATAN: mpfr_atan(r, a, MPFR_RNDN); break;
    case MPR_OP_EXP: mpfr_exp(r, a, MPFR_RNDN); break;
    case MPR_OP_LOG: mpfr_log(r, a, MPFR_RNDN); break;
    case MPR_OP_ADD: mpfr_add(r, a, b, MPFR_RNDN); break;
    case MPR_OP_SUB: mpfr_sub(r, a, b, MPFR_RNDN); break;
    case MPR_OP_MUL: mpfr_mul(r, a, b, MPFR_RNDN); break;
    case MPR_OP_DIV: mpfr_div(r, a, b, MPFR_RNDN); break;
    case MPR_OP_MIN:
        if (mpfr_nan_p(b) || (!mpfr_nan_p(a) && mpfr_lessequal_p(a, b))) mpfr_set(r, a, MPFR_RNDN);
        else mpfr_set(r, b, MPFR_RNDN);
        break;
    case MPR_OP_MAX:
        if (mpfr_nan_p(b) || (!mpfr_nan_p(a) && mpfr_greaterequal_p(a, b))) mpfr_set(r, a, MPFR_RNDN);
        else mpfr_set(r, b, MPFR_RNDN);
        break;
    case MPR_OP_ATAN2: mpfr_atan2(r, a, b, MPFR_RNDN); break;
    case MPR_OP_POW: mpfr_pow(r, a, b, MPFR_RNDN); break;
    case MPR_OP_MOD:
        if (mpfr_zero_p(b) || mpfr_inf_p(a) || mpfr_inf_p(b) || mpfr_nan_p(a) || mpfr_nan_p(b)) {
            mpfr_set_nan(r);
            break;
        }
        mpfr_fmod(d->big, a, b, MPFR_RNDN);
        if (!mpfr_zero_p(d->big) && (mpfr_sgn(d->big) < 0) != (mpfr_sgn(b) < 0))
            mpfr_add(r, d->big, b, MPFR_RNDN);
        else
            mpfr_set(r, d->big, MPFR_RNDN);
        break;
    case MPR_OP_FLOOR: mpfr_floor(r, a); break;
    case MPR_OP_CEIL: mpfr_ceil(r, a); break;
    case MPR_OP_ROUND: mpfr_round(r, a); break;
    case MPR_OP_NOT: mpfr_set_si(r, mpfr_zero_p(a) ? 1 : 0, MPFR_RNDN); break;
    case MPR_OP_COMPARE:
        mpfr_set_si(r, mpfr_less_p(a, b) ? -1 : mpfr_greater_p(a, b) ? 1 : 0, MPFR_RNDN);
        break;
    case MPR_OP_AND: mpfr_set(r, mpfr_zero_p(a) ? a : b, MPFR_RNDN); break;
    case MPR_OP_OR: mpfr_set(r, !mpfr_zero_p(a) ? a : b, MPFR_RNDN); break;   /* NaN != 0 */
    case MPR_OP_NANFILL: mpfr_set(r, mpfr_nan_p(a) ? b : a, MPFR_RNDN); break;
    case MPR_OP_NTH_ROOT: {
        if (mpfr_nan_p(b) || !mpfr_integer_p(b) || mpfr_zero_p(b) || mpfr_cmpabs_ui(b, 16777216) >= 0) {
            mpfr_set_nan(r);
            break;
        }
        long n = mpfr_get_si(b, MPFR_RNDN);
        unsigned long k = (unsigned long)(n < 0 ? -n : n);
        if (mpfr_sgn(a) < 0 && k % 2 == 0) { mpfr_set_nan(r); break; }
        mpfr_rootn_ui(d->big, a, k, MPFR_RNDN);
        if (n < 0) mpfr_ui_div(r, 1, d->big, MPFR_RNDN);
        else mpfr_set(r, d->big, MPFR_RNDN);
        break;
    }
    default: mpfr_set_nan(r); break;
    }
    if (mpfr_zero_p(r)) mpfr_set_zero(r, 1);   /* real-valued: no -0 */
    if (mpfr_regular_p(r) && mpfr_get_exp(r) > ACC_EXP) mpfr_set_inf(r, mpfr_sgn(r));
    if (mpfr_regular_p(r) && mpfr_get_exp(r) < -ACC_EXP) mpfr_set_zero(r, 1);
}

/* 0 if some node's point value at p escapes its reference interval
 * (beyond 2^-100 relative, the point evaluation's own rounding). */
static int acc_selfcheck_point(acc_dag *d, const double p[3], int *bad_node) {
    for (int i = 0; i < d->n; i++) {
        acc_pt_node(d, i, p);
        const acc_rv *r = &d->rv[i];
        mpfr_ptr v = d->pt[i];
        if (r->nan) continue;
        if (mpfr_nan_p(v)) { *bad_node = i; return 0; }
        if (mpfr_inf_p(v)) {
            if (mpfr_sgn(v) > 0 ? !mpfr_inf_p(r->hi) : !mpfr_inf_p(r->lo)) { *bad_node = i; return 0; }
            continue;
        }
        mpfr_abs(d->t1, v, MPFR_RNDN);
        mpfr_mul_2si(d->t1, d->t1, -100, MPFR_RNDN);
        mpfr_add(d->t2, v, d->t1, MPFR_RNDN);
        mpfr_sub(d->t3, v, d->t1, MPFR_RNDN);
        if (mpfr_less_p(d->t2, r->lo) || mpfr_greater_p(d->t3, r->hi)) { *bad_node = i; return 0; }
    }
    return 1;
}

/* ---- random boxes -------------------------------------------------- */

static float acc_special(rx_rng *r) {
    switch (rx_next(r) % 10) {
    case 0: return 0.0f;
    case 1: return (rx_next(r) & 1) ? 1.0f : -1.0f;
    case 2: return (float)((int)(rx_next(r) % 9) - 4) * 1.5707963f;
    case 3: return (float)((rx_unit(r) - 0.5) * 2e-30);
    case 4: return (float)((rx_unit(r) - 0.5) * 2e30);
    case 5: return (float)((int)(rx_next(r) % 7) - 3);
    case 6: return (float)((rx_unit(r) - 0.5) * 2e4);
    default: return (float)((rx_unit(r) - 0.5) * 4.0);
    }
}

/* One axis: ordinary, degenerate, huge, tiny, straddling 0 or +-1, near a
 * multiple of pi/2, touching 0, or with infinite ends. */
static mpr_interval acc_axis(rx_rng *r) {
    float u, v;
    switch (rx_next(r) % 16) {
    case 0: case 1: u = acc_special(r); v = u; break;                           /* degenerate */
    case 2: u = (float)(-rx_unit(r) * 1e30); v = (float)(rx_unit(r) * 1e30); break;   /* huge */
    case 3: u = (float)((rx_unit(r) - 0.5) * 2e30); v = (float)((rx_unit(r) - 0.5) * 2e30); break;
    case 4: u = (float)(-rx_unit(r) * 1e-30); v = (float)(rx_unit(r) * 1e-30); break; /* tiny */
    case 5: u = (rx_next(r) & 1) ? 1.0f : -1.0f;                                 /* domain edge */
            v = u + (float)((rx_unit(r) - 0.5) * ((rx_next(r) & 1) ? 1e-3 : 1.0)); break;
    case 6: u = acc_special(r); v = u + (float)(rx_unit(r) * 1e-3); break;          /* narrow */
    case 7: u = 0.0f; v = (float)((rx_unit(r) - 0.5) * 4.0); break;              /* touching 0 */
    case 8: {                                                                     /* infinite */
        uint64_t k = rx_next(r) % 3;
        u = k == 1 ? acc_special(r) : -INFINITY;
        v = k == 0 ? acc_special(r) : INFINITY;
        break;
    }
    default: u = (float)(rx_unit(r) * 4 - 2); v = (float)(rx_unit(r) * 4 - 2); break;
    }
    mpr_interval b = {fminf(u, v), fmaxf(u, v)};
    return b;
}

static void acc_box(rx_rng *r, mpr_interval box[3]) {
    if (rx_next(r) % 4 == 0) { rx_box(r, box); return; }
    for (int a = 0; a < 3; a++) box[a] = acc_axis(r);
}

/* A point of the box (corners and interior; finite where possible). */
static double acc_in(rx_rng *r, mpr_interval b) {
    double lo = b.lower, hi = b.upper;
    uint64_t k = rx_next(r) % 6;
    if (k == 0 || lo == hi) return lo;
    if (k == 1) return hi;
    if (isinf(lo) && isinf(hi)) return (rx_unit(r) - 0.5) * 1e6;
    if (isinf(lo)) return hi - rx_unit(r) * 1e6;
    if (isinf(hi)) return lo + rx_unit(r) * 1e6;
    float f = (float)(lo + rx_unit(r) * (hi - lo));
    return (f < b.lower || f > b.upper) ? lo : f;
}

/* ---- one run ------------------------------------------------------- */

typedef struct {
    long trees, boxes;                 /* (tree, box) pairs */
    long node_checks;                  /* (non-leaf node, box) pairs */
    long api_bad, api_out_bad;         /* public API unsound: per node / at the root */
    long api_mismatch;                 /* API != the sound float rules */
    long fast_bad, fast_out_bad;       /* FAST rules unsound */
    long fast_nan_bad;                 /* ... where the reference may be NaN */
    long fast_flip, fast_flip_out;     /* FAST says < 0 or >= 0 wrongly (a tile decision) */
    long fast_reported;
    long f64_bad, f64_out_bad;         /* double rules unsound */
    long ref_full, lib_full;           /* nodes with reference / library unknown */
    long self_points, self_bad;        /* reference self-check */
    long no_ref_trees;                 /* trees with an op the reference lacks */
    int no_ref_ops[MPR_OP__MAX];       /* those ops (1 = seen) */
    int have_f64;
    int report;                        /* print this many violations */
    long reported;
} acc_stats;

static void acc_print_violation(acc_dag *d, const char *what, int i, const mpr_interval box[3],
                                double lo, double hi) {
    char *s = NULL;
    size_t len = 0;
    mpr_tree_print(d->node[i], MPR_FORMAT_SEXP, &s, &len);
    while (s && len && s[len - 1] == '\n') s[--len] = 0;
    printf("# %s violation: %s\n#   box x [%a, %a] y [%a, %a] z [%a, %a]\n", what, s ? s : "?",
           box[0].lower, box[0].upper, box[1].lower, box[1].upper, box[2].lower, box[2].upper);
    printf("#   library [%.17g, %.17g]  reference %s[", lo, hi, d->rv[i].nan ? "(may be NaN) " : "");
    mpfr_printf("%.20Rg, %.20Rg]\n", d->rv[i].lo, d->rv[i].hi);
    free(s);
}

/* Checks one tree over `nbox` boxes; `npts` self-check points per box. */
static void acc_check_tree(acc_dag *d, rx_rng *r, int nbox, int npts, acc_stats *st) {
    int root = d->n - 1;
    st->trees++;
    for (int bi = 0; bi < nbox; bi++) {
        mpr_interval box[3];
        acc_box(r, box);
        d->no_ref = 0;
        acc_ref_eval(d, box);
        if (d->no_ref) {
            st->no_ref_trees++;
            if (d->no_ref > 0 && d->no_ref < MPR_OP__MAX) st->no_ref_ops[d->no_ref] = 1;
            return;
        }
        acc_rules_eval(d, box);
        st->boxes++;
        for (int i = 0; i < d->n; i++) {
            if (!d->tape[i]) continue;
            mpr_interval v = mpr_tape_eval_interval(d->tape[i], box[0], box[1], box[2]);
            st->node_checks++;
            st->ref_full += d->rv[i].nan;
            st->lib_full += v.lower == -INFINITY && v.upper == INFINITY;
            if (!acc_contains(&d->rv[i], v.lower, v.upper)) {
                st->api_bad++;
                if (i == root) st->api_out_bad++;
                if (st->reported++ < st->report)
                    acc_print_violation(d, "sound (mpr_tape_eval_interval)", i, box, v.lower, v.upper);
            }
            if (memcmp(&v.lower, &d->fs[i].lo, sizeof(float)) || memcmp(&v.upper, &d->fs[i].hi, sizeof(float))) {
                if (st->api_mismatch++ < st->report)
                    printf("# API [%a, %a] != rules [%a, %a] at node %d\n", v.lower, v.upper, d->fs[i].lo, d->fs[i].hi, i);
            }
            if (!acc_contains(&d->rv[i], d->ff[i].lo, d->ff[i].hi)) {
                const acc_rv *rf = &d->rv[i];
                st->fast_bad++;
                if (rf->nan) {
                    st->fast_nan_bad++;
                    if (st->fast_reported++ < st->report / 4)
                        acc_print_violation(d, "fast (NaN hidden)", i, box, d->ff[i].lo, d->ff[i].hi);
                }
                if (i == root) st->fast_out_bad++;
                /* a wrong decision: filled (hi < 0) or empty (lo >= 0) */
                int flip = (d->ff[i].hi < 0 && (rf->nan || mpfr_sgn(rf->hi) >= 0)) ||
                           (d->ff[i].lo >= 0 && (rf->nan || mpfr_sgn(rf->lo) < 0));
                st->fast_flip += flip;
                if (i == root) st->fast_flip_out += flip;
            }
#ifdef MPR__HAVE_F64_RULES
            st->have_f64 = 1;
            if (!acc_contains(&d->rv[i], d->ds[i].lo, d->ds[i].hi)) {
                st->f64_bad++;
                if (i == root) st->f64_out_bad++;
                if (st->reported++ < st->report)
                    acc_print_violation(d, "f64 rules", i, box, d->ds[i].lo, d->ds[i].hi);
            }
#endif
        }
        for (int k = 0; k < npts; k++) {
            double p[3] = {acc_in(r, box[0]), acc_in(r, box[1]), acc_in(r, box[2])};
            int bad = -1;
            st->self_points++;
            if (!acc_selfcheck_point(d, p, &bad)) {
                if (st->self_bad++ < st->report) {
                    char *s = NULL;
                    size_t len = 0;
                    mpr_tree_print(d->node[bad], MPR_FORMAT_SEXP, &s, &len);
                    while (s && len && s[len - 1] == '\n') s[--len] = 0;
                    printf("# reference self-check: %s at (%a, %a, %a)", s ? s : "?", p[0], p[1], p[2]);
                    mpfr_printf(" = %.20Rg outside [%.20Rg, %.20Rg]\n", d->pt[bad], d->rv[bad].lo, d->rv[bad].hi);
                    free(s);
                }
            }
        }
    }
}

/* The ops of the opcode table that random trees hold but the reference
 * lacks, as "name, name" into buf ("" if none). */
static const char *acc_missing_ops(const acc_stats *st, char *buf, size_t n) {
    buf[0] = 0;
    for (int op = 0; op < MPR_OP__MAX; op++)
        if (st->no_ref_ops[op])
            snprintf(buf + strlen(buf), n - strlen(buf), "%s%s", buf[0] ? ", " : "", mpr_op_name(op));
    return buf;
}

/* Runs until `want_boxes` (tree, box) pairs are checked. */
static void acc_run(uint64_t seed, long want_boxes, int nbox, int npts, acc_stats *st) {
    acc_dag *d = acc_dag_new();
    rx_rng r = {seed ? seed : 1};
    if (!d) return;
    while (st->boxes < want_boxes) {
        int depth = 1 + (int)(rx_next(&r) % 8);
        mpr_tree *t = rx_tree(&r, depth, rx_next(&r) % 3 == 0);
        if (t && acc_dag_build(d, t, 1) > 0 && mpr_op_arity(d->op[d->n - 1]) > 0)
            acc_check_tree(d, &r, nbox, npts, st);
        acc_dag_reset(d);
        mpr_tree_unref(t);
    }
    acc_dag_free(d);
}

#endif /* MPR_ACC_REF_H */
