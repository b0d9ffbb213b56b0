/*
 * eval-simd.c - the CPU's batch evaluators in structure-of-arrays form,
 * written for the auto-vectoriser and compiled for several instruction
 * sets (chosen at run time).
 *
 * INTERVALS. A batch holds up to MPR__BATCH boxes (the children of one
 * tile). Slot s of the scratch holds their lower bounds at
 * slots[2 s MPR__BATCH ...] and their upper bounds at
 * slots[(2 s + 1) MPR__BATCH ...], so every clause is two or four
 * contiguous float loads, a few selects and two stores per box, with no
 * call and no branch. The common ops (+ - * / neg abs square sqrt min max
 * copy) have branch-free "lane" forms below that return exactly the bits
 * of their rules in mpr-math-real.inc (tests/test-eval-simd compares them
 * on every pair of a table of awkward values); every other op runs its
 * rule from mpr-math.h box by box.
 *
 * POINTS. The point batch is the same loop over lanes of floats, with the
 * point rules of mpr-math.h (all of them branch-free already).
 *
 * Lanes beyond n are padded with copies of lane 0 and computed with the
 * rest (the loops run over a multiple of 16 lanes, 8 for intervals), so
 * no remainder loop is needed; their results are never read.
 *
 * DISPATCH (core/simd.h). On x86-64 with GCC's function multiversioning
 * (target_clones) each evaluator exists as an AVX-512F, an AVX2 and a
 * baseline (SSE2) clone, and the dynamic loader picks one for the running
 * CPU once (an ifunc); the AVX-512F clone is built but untested here (the
 * development machine has none). Elsewhere the baseline alone is built.
 * The file is compiled with -fno-math-errno (libmpr/local.mk), which lets sqrt
 * vectorise; results are unchanged (sqrt is correctly rounded either way,
 * and no caller reads errno). Contraction stays off (-ffp-contract=off),
 * so no clone fuses a multiply and an add: every clone gives the same
 * bits. (The one exception, mpr__pt_trans's double kernels, fuse in its
 * FMA clones; their results are checked before use, so the floats they
 * return are the same in every clone.)
 */
#include "config.h"
#include "core/eval.h"
#include "core/simd.h"

#include <string.h>

#define MPR__L MPR__BATCH
/* Lanes computed: n rounded up to a multiple of 16 (two 8-lane vectors)
 * for points; intervals, whose loops step by one 8-lane vector, to a
 * multiple of 8 (a batch of one box, the root tile of a small view, then
 * costs 8 lanes, not 16). */
#define MPR__LANES(n) (((n) + 15u) & ~15u)
#define MPR__IV_LANES(n) (((n) + 7u) & ~7u)

/* ---- branch-free rules on 8 boxes (bit-equal to mpr-math-real.inc) ---- */

/* GCC's generic vectors of 8 floats: one ymm register in the AVX2 and
 * AVX-512 clones, two xmm in the baseline. (16-float vectors were tried:
 * GCC lowers their comparisons to scalar code on AVX2, twice as slow.)
 * Comparisons give -1 / 0 per lane; mpr__v_sel picks by such a mask. */
/* (Every function taking or returning these is inlined: no ABI is involved.) */
#pragma GCC diagnostic ignored "-Wpsabi"
typedef float mpr__vf __attribute__((vector_size(32)));
typedef int32_t mpr__vi __attribute__((vector_size(32)));
typedef uint8_t mpr__vb __attribute__((vector_size(8)));
#define MPR__V 8

#define MPR__S_STEP2 2.384185791015625e-07f     /* MPR__STEP_K(2) = 2 * 2^-23 */
#define MPR__S_CLAMP 8.2e31f                    /* MPR__RSTEPCLAMP */
#define MPR__S_DENORM 1.40129846e-45f
#define MPR__S_RMAX 3.40282347e+38f

static inline MPR__AI mpr__vf mpr__v_ld(const float *p) { mpr__vf v; memcpy(&v, p, sizeof v); return v; }
static inline MPR__AI void mpr__v_st(float *p, mpr__vf v) { memcpy(p, &v, sizeof v); }
static inline MPR__AI mpr__vf mpr__v_splat(float c) {
    mpr__vf v = {0};
    for (int i = 0; i < MPR__V; i++) v[i] = c;
    return v;
}
static inline MPR__AI mpr__vf mpr__v_sel(mpr__vi m, mpr__vf a, mpr__vf b) {
    return (mpr__vf)(((mpr__vi)a & m) | ((mpr__vi)b & ~m));
}
static inline MPR__AI mpr__vf mpr__v_min(mpr__vf a, mpr__vf b) { return mpr__v_sel(a < b, a, b); }
static inline MPR__AI mpr__vf mpr__v_max(mpr__vf a, mpr__vf b) { return mpr__v_sel(a > b, a, b); }
static inline MPR__AI mpr__vf mpr__v_abs(mpr__vf a) { return (mpr__vf)((mpr__vi)a & 0x7fffffff); }
static inline MPR__AI mpr__vf mpr__v_sqrt(mpr__vf a) {
    mpr__vf r;
    for (int i = 0; i < MPR__V; i++) r[i] = sqrtf(a[i]);
    return r;
}
/* step, wdn, wup, add_dn ... of mpr-math-real.inc, lane by lane. */
static inline MPR__AI mpr__vf mpr__v_step(mpr__vf r) {
    mpr__vf t = mpr__v_abs(r) * MPR__S_STEP2;
    return mpr__v_sel(t < MPR__S_CLAMP, t, mpr__v_splat(MPR__S_CLAMP)) + MPR__S_DENORM;
}
static inline MPR__AI mpr__vf mpr__v_wdn(mpr__vf r) {
    mpr__vf x = r - mpr__v_step(r);
    return mpr__v_sel(x > MPR__S_RMAX, mpr__v_splat(MPR__S_RMAX), x);   /* lmin(RMAX, x) */
}
static inline MPR__AI mpr__vf mpr__v_wup(mpr__vf r) {
    mpr__vf x = r + mpr__v_step(r);
    return mpr__v_sel(x < -MPR__S_RMAX, mpr__v_splat(-MPR__S_RMAX), x); /* lmax(-RMAX, x) */
}
static inline MPR__AI mpr__vf mpr__v_add_dn(mpr__vf a, mpr__vf b, const int s) {
    mpr__vf r = a + b;
    return s ? mpr__v_sel(r != 0.0f, mpr__v_wdn(r), r) : r;
}
static inline MPR__AI mpr__vf mpr__v_add_up(mpr__vf a, mpr__vf b, const int s) {
    mpr__vf r = a + b;
    return s ? mpr__v_sel(r != 0.0f, mpr__v_wup(r), r) : r;
}
/* A zero product or quotient of non-zero operands keeps its exact side. */
static inline MPR__AI mpr__vf mpr__v_mul_dn(mpr__vf a, mpr__vf b, const int s) {
    mpr__vf r = a * b;
    if (!s) return r;
    mpr__vf z = mpr__v_sel((a == 0.0f) | (b == 0.0f) | ((mpr__vi)r >= 0), r, mpr__v_splat(-MPR__S_DENORM));
    return mpr__v_sel(r == 0.0f, z, mpr__v_wdn(r));
}
static inline MPR__AI mpr__vf mpr__v_mul_up(mpr__vf a, mpr__vf b, const int s) {
    mpr__vf r = a * b;
    if (!s) return r;
    mpr__vf z = mpr__v_sel((a == 0.0f) | (b == 0.0f) | ((mpr__vi)r < 0), r, mpr__v_splat(MPR__S_DENORM));
    return mpr__v_sel(r == 0.0f, z, mpr__v_wup(r));
}
static inline MPR__AI mpr__vf mpr__v_div_dn(mpr__vf a, mpr__vf b, const int s) {
    mpr__vf r = a / b;
    if (!s) return r;
    mpr__vf z = mpr__v_sel((a == 0.0f) | ((mpr__vi)r >= 0), r, mpr__v_splat(-MPR__S_DENORM));
    return mpr__v_sel(r == 0.0f, z, mpr__v_wdn(r));
}
static inline MPR__AI mpr__vf mpr__v_div_up(mpr__vf a, mpr__vf b, const int s) {
    mpr__vf r = a / b;
    if (!s) return r;
    mpr__vf z = mpr__v_sel((a == 0.0f) | ((mpr__vi)r < 0), r, mpr__v_splat(MPR__S_DENORM));
    return mpr__v_sel(r == 0.0f, z, mpr__v_wup(r));
}
static inline MPR__AI mpr__vi mpr__v_full(mpr__vf lo, mpr__vf hi) {
    return (lo == -INFINITY) & (hi == INFINITY);
}
static inline MPR__AI void mpr__v_setfull(mpr__vi f, mpr__vf *lo, mpr__vf *hi) {
    *lo = mpr__v_sel(f, mpr__v_splat(-INFINITY), *lo);
    *hi = mpr__v_sel(f, mpr__v_splat(INFINITY), *hi);
}

/* The interval rules: operands (al, ah), (bl, bh) -> (*lo, *hi). */
static inline MPR__AI void mpr__v_iadd(mpr__vf al, mpr__vf ah, mpr__vf bl, mpr__vf bh,
                                      mpr__vf *lo, mpr__vf *hi, const int s) {
    *lo = mpr__v_add_dn(al, bl, s); *hi = mpr__v_add_up(ah, bh, s);
    mpr__v_setfull((*lo != *lo) | (*hi != *hi), lo, hi);
}
static inline MPR__AI void mpr__v_isub(mpr__vf al, mpr__vf ah, mpr__vf bl, mpr__vf bh,
                                      mpr__vf *lo, mpr__vf *hi, const int s) {
    *lo = mpr__v_add_dn(al, -bh, s); *hi = mpr__v_add_up(ah, -bl, s);
    mpr__v_setfull((*lo != *lo) | (*hi != *hi), lo, hi);
}
static inline MPR__AI void mpr__v_imul(mpr__vf al, mpr__vf ah, mpr__vf bl, mpr__vf bh,
                                      mpr__vf *lo, mpr__vf *hi, const int s) {
    mpr__vf l1 = mpr__v_mul_dn(al, bl, s), l2 = mpr__v_mul_dn(al, bh, s);
    mpr__vf l3 = mpr__v_mul_dn(ah, bl, s), l4 = mpr__v_mul_dn(ah, bh, s);
    mpr__vf h1 = mpr__v_mul_up(al, bl, s), h2 = mpr__v_mul_up(al, bh, s);
    mpr__vf h3 = mpr__v_mul_up(ah, bl, s), h4 = mpr__v_mul_up(ah, bh, s);
    mpr__vi f = mpr__v_full(al, ah) | mpr__v_full(bl, bh) | (l1 != l1) | (l2 != l2) | (l3 != l3) | (l4 != l4);
    *lo = mpr__v_min(mpr__v_min(l1, l2), mpr__v_min(l3, l4));
    *hi = mpr__v_max(mpr__v_max(h1, h2), mpr__v_max(h3, h4));
    mpr__v_setfull(f, lo, hi);
}
static inline MPR__AI void mpr__v_idiv(mpr__vf al, mpr__vf ah, mpr__vf bl, mpr__vf bh,
                                      mpr__vf *lo, mpr__vf *hi, const int s) {
    mpr__vf l1 = mpr__v_div_dn(al, bl, s), l2 = mpr__v_div_dn(al, bh, s);
    mpr__vf l3 = mpr__v_div_dn(ah, bl, s), l4 = mpr__v_div_dn(ah, bh, s);
    mpr__vf h1 = mpr__v_div_up(al, bl, s), h2 = mpr__v_div_up(al, bh, s);
    mpr__vf h3 = mpr__v_div_up(ah, bl, s), h4 = mpr__v_div_up(ah, bh, s);
    mpr__vi f = mpr__v_full(al, ah) | mpr__v_full(bl, bh) | ((bl <= 0.0f) & (bh >= 0.0f)) |
                (l1 != l1) | (l2 != l2) | (l3 != l3) | (l4 != l4);
    *lo = mpr__v_min(mpr__v_min(l1, l2), mpr__v_min(l3, l4));
    *hi = mpr__v_max(mpr__v_max(h1, h2), mpr__v_max(h3, h4));
    mpr__v_setfull(f, lo, hi);
}
static inline MPR__AI void mpr__v_isquare(mpr__vf al, mpr__vf ah, mpr__vf *lo, mpr__vf *hi, const int s) {
    mpr__vf m = mpr__v_max(-al, ah);
    mpr__vi full = mpr__v_full(al, ah), pos = al >= 0.0f, neg = ah <= 0.0f;
    mpr__vf l = mpr__v_sel(pos, mpr__v_mul_dn(al, al, s), mpr__v_sel(neg, mpr__v_mul_dn(ah, ah, s), mpr__v_splat(0.0f)));
    mpr__vf h = mpr__v_sel(pos, mpr__v_mul_up(ah, ah, s), mpr__v_sel(neg, mpr__v_mul_up(al, al, s), mpr__v_mul_up(m, m, s)));
    *lo = mpr__v_sel(full, al, l); *hi = mpr__v_sel(full, ah, h);
}
static inline MPR__AI void mpr__v_isqrt(mpr__vf al, mpr__vf ah, mpr__vf *lo, mpr__vf *hi, const int s) {
    mpr__vf rl = mpr__v_sqrt(al), rh = mpr__v_sqrt(ah);
    *lo = s ? mpr__v_sel(rl != 0.0f, mpr__v_wdn(rl), rl) : rl;
    *hi = s ? mpr__v_sel(rh != 0.0f, mpr__v_wup(rh), rh) : rh;
    mpr__v_setfull(al < 0.0f, lo, hi);
}
static inline MPR__AI void mpr__v_iabs(mpr__vf al, mpr__vf ah, mpr__vf *lo, mpr__vf *hi, const int s) {
    (void)s;
    mpr__vi keep = mpr__v_full(al, ah) | (al >= 0.0f), neg = ah <= 0.0f;
    *lo = mpr__v_sel(keep, al, mpr__v_sel(neg, -ah, mpr__v_splat(0.0f)));
    *hi = mpr__v_sel(keep, ah, mpr__v_sel(neg, -al, mpr__v_max(-al, ah)));
}
static inline MPR__AI void mpr__v_ineg(mpr__vf al, mpr__vf ah, mpr__vf *lo, mpr__vf *hi, const int s) {
    (void)s; *lo = -ah; *hi = -al;
}
static inline MPR__AI void mpr__v_icopy(mpr__vf al, mpr__vf ah, mpr__vf *lo, mpr__vf *hi, const int s) {
    (void)s; *lo = al; *hi = ah;
}
/* min / max and their choices (MPR__CHOICE_A = 1, MPR__CHOICE_B = 2). */
static inline MPR__AI void mpr__v_imin(mpr__vf al, mpr__vf ah, mpr__vf bl, mpr__vf bh,
                                      mpr__vf *lo, mpr__vf *hi, mpr__vi *ch) {
    mpr__vi ca = ah < bl, cb = (bh < al) & ~ca;
    *lo = mpr__v_sel(ca, al, mpr__v_sel(cb, bl, mpr__v_min(al, bl)));
    *hi = mpr__v_sel(ca, ah, mpr__v_sel(cb, bh, mpr__v_min(ah, bh)));
    *ch = (ca & MPR__CHOICE_A) | (cb & MPR__CHOICE_B);
}
static inline MPR__AI void mpr__v_imax(mpr__vf al, mpr__vf ah, mpr__vf bl, mpr__vf bh,
                                      mpr__vf *lo, mpr__vf *hi, mpr__vi *ch) {
    mpr__vi ca = al > bh, cb = (bl > ah) & ~ca;
    *lo = mpr__v_sel(ca, al, mpr__v_sel(cb, bl, mpr__v_max(al, bl)));
    *hi = mpr__v_sel(ca, ah, mpr__v_sel(cb, bh, mpr__v_max(ah, bh)));
    *ch = (ca & MPR__CHOICE_A) | (cb & MPR__CHOICE_B);
}

/* The sign-demand choice of min / max (core/demand.c) under "v < t"
 * (lt) or "v > t": the operand whose comparison with t is constant on
 * the box in the way that leaves the other deciding is dropped, unless
 * the one kept is the unknown interval; a min/max choice where the
 * intervals already decide. */
static inline MPR__AI mpr__vi mpr__v_signch(int op, int lt, float th, mpr__vf al, mpr__vf ah,
                                           mpr__vf bl, mpr__vf bh, mpr__vi ch) {
    int is_or = lt == (op == MPR_OP_MIN);
    mpr__vi da, db;     /* a / b leaves the other deciding */
    if (lt) {
        da = is_or ? (al >= th) : (ah < th);
        db = is_or ? (bl >= th) : (bh < th);
    } else {
        da = is_or ? (ah <= th) : (al > th);
        db = is_or ? (bh <= th) : (bl > th);
    }
    mpr__vi kb = da & ~mpr__v_full(bl, bh);
    mpr__vi ka = db & ~mpr__v_full(al, ah) & ~kb;
    mpr__vi sc = (ka & MPR__CHOICE_A) | (kb & MPR__CHOICE_B);
    return (mpr__vi)mpr__v_sel(ch != 0, (mpr__vf)ch, (mpr__vf)sc);
}

/* The 8 choices of a vector (lanes 0..3) as 8 bytes at p. */
typedef uint8_t mpr__vb32 __attribute__((vector_size(32)));
static inline MPR__AI void mpr__v_stch(uint8_t *p, mpr__vi cv) {
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__
    /* (the low byte of each lane: a byte shuffle, not eight extractions) */
    const mpr__vb32 pick = {0, 4, 8, 12, 16, 20, 24, 28, 0, 4, 8, 12, 16, 20, 24, 28,
                            0, 4, 8, 12, 16, 20, 24, 28, 0, 4, 8, 12, 16, 20, 24, 28};
    mpr__vb32 b = __builtin_shuffle((mpr__vb32)cv, pick);
    memcpy(p, &b, 8);
#else
    mpr__vb b = __builtin_convertvector(cv, mpr__vb);
    memcpy(p, &b, sizeof b);
#endif
}

/* ---- exp, log, atan, acos of float points, four lanes at once -------- */

/* The float point rules of these functions are the C library's double
 * function of the (exact) double of the operand, rounded to float
 * (mpr-math-real.inc). Called lane by lane they cost most of the frame on
 * models made of them (bear: exp and log; gears-3d: atan and acos). Here
 * each is computed in double precision, four lanes a vector, to a
 * relative error far below 2^-40 (range reduction and a truncated series;
 * tests/test-eval-simd measures it), and its float rounding is kept only
 * where it is certain: where p (1 - E) and p (1 + E) round to the same
 * float, with E = 2^-36 covering this error, the library's (at most one
 * ulp of double) and the rounding of the two products, every double in
 * between, the library's result among them, rounds to that float too
 * (rounding is monotone). Elsewhere (about one lane in 10^4 near a
 * rounding boundary, and arguments outside each kernel's range: huge,
 * infinite, NaN, out of domain) the lane calls the rule itself. So the
 * result is the rule's, bit for bit, in every clone. */
typedef double mpr__vd __attribute__((vector_size(32)));
typedef int64_t mpr__vl __attribute__((vector_size(32)));
typedef float mpr__v4f __attribute__((vector_size(16)));
typedef int32_t mpr__v4i __attribute__((vector_size(16)));

#define MPR__TR_E 1.4551915228366852e-11   /* 2^-36 */

static inline MPR__AI mpr__vd mpr__d_splat(double c) { mpr__vd v = {c, c, c, c}; return v; }
static inline MPR__AI mpr__vd mpr__d_sel(mpr__vl m, mpr__vd a, mpr__vd b) {
    return (mpr__vd)(((mpr__vl)a & m) | ((mpr__vl)b & ~m));
}
static inline MPR__AI mpr__vd mpr__d_bits(mpr__vl v) { return (mpr__vd)v; }

/* The kernels below work on U vectors at once, every step a loop over
 * them: U independent dependency chains in program order, which the CPU
 * overlaps. Their polynomials are short (tables and argument reductions
 * keep the arguments small: the error they must stay under is 2^-36, not
 * an ulp of double) and evaluated in Estrin's scheme (a tree of products
 * of even powers rather than one Horner chain), and the clones that have
 * FMA fuse their products and sums (mpr__pt_trans below): a kernel's
 * result is checked, never trusted, so its last bits may differ between
 * clones while the floats it returns may not. */
#define MPR__TRU 2
#define MPR__U for (int u = 0; u < MPR__TRU; u++)

/* 2^(j/32), j = 0 .. 31, rounded to double. */
static const double mpr__exp2_32[32] = {
    0x1p+0, 0x1.059b0d3158574p+0, 0x1.0b5586cf9890fp+0, 0x1.11301d0125b51p+0,
    0x1.172b83c7d517bp+0, 0x1.1d4873168b9aap+0, 0x1.2387a6e756238p+0, 0x1.29e9df51fdee1p+0,
    0x1.306fe0a31b715p+0, 0x1.371a7373aa9cbp+0, 0x1.3dea64c123422p+0, 0x1.44e086061892dp+0,
    0x1.4bfdad5362a27p+0, 0x1.5342b569d4f82p+0, 0x1.5ab07dd485429p+0, 0x1.6247eb03a5585p+0,
    0x1.6a09e667f3bcdp+0, 0x1.71f75e8ec5f74p+0, 0x1.7a11473eb0187p+0, 0x1.82589994cce13p+0,
    0x1.8ace5422aa0dbp+0, 0x1.93737b0cdc5e5p+0, 0x1.9c49182a3f09p+0, 0x1.a5503b23e255dp+0,
    0x1.ae89f995ad3adp+0, 0x1.b7f76f2fb5e47p+0, 0x1.c199bdd85529cp+0, 0x1.cb720dcef9069p+0,
    0x1.d5818dcfba487p+0, 0x1.dfc97337b9b5fp+0, 0x1.ea4afa2a490dap+0, 0x1.f50765b6e454p+0,
};

/* exp(x), |x| <= 88: x = (32 e + j) ln2 / 32 + r, |r| <= ln2 / 64 (ln2 / 32
 * in two parts), exp(r) by its Taylor series to r^5 / 5! (truncation
 * < 2.3e-15 relative), times 2^(j/32) from the table and 2^e from the
 * exponent bits. */
static inline MPR__AI void mpr__d_exp(const mpr__vd *x, mpr__vd *p) {
    const double shift = 0x1.8p52;
    MPR__U {
        mpr__vd kd = x[u] * 0x1.71547652b82fep+5 + shift;
        mpr__vd n = kd - shift;
        mpr__vd r = (x[u] - n * 0x1.62e42feep-6) - n * 0x1.a39ef35793c76p-38;
        mpr__vl ni = (mpr__vl)kd - (mpr__vl)mpr__d_splat(shift), j = ni & 31;
        mpr__vd t = {mpr__exp2_32[j[0]], mpr__exp2_32[j[1]], mpr__exp2_32[j[2]], mpr__exp2_32[j[3]]};
        mpr__vd sc = mpr__d_bits((mpr__vl)t + ((ni - j) << 47));      /* times 2^e, e = (ni - j) / 32 */
        mpr__vd r2 = r * r;
        mpr__vd q = (1.0 + r) + r2 * ((0.5 + r * (1.0 / 6.0)) + r2 * ((1.0 / 24.0) + r * (1.0 / 120.0)));
        p[u] = sc * q;
    }
}

/* log(x), x a positive finite float: x = 2^e m, m in [sqrt(1/2), sqrt(2)),
 * log m = 2 atanh(s), s = (m - 1) / (m + 1), |s| <= 0.172, by its series to
 * s^15 (truncation < 4e-14 relative); + e ln2. */
static inline MPR__AI void mpr__d_log(const mpr__vd *x, mpr__vd *p) {
    const double shift = 0x1.8p52;
    MPR__U {
        mpr__vl ix = (mpr__vl)x[u];
        mpr__vl e = (ix - 0x3fe6a09e667f3bcdLL) >> 52;
        mpr__vd m = mpr__d_bits(ix - (e << 52));
        mpr__vd ed = mpr__d_bits((mpr__vl)mpr__d_splat(shift) + e) - shift;
        mpr__vd s = (m - 1.0) / (m + 1.0);
        mpr__vd s2 = s * s, s4 = s2 * s2, s8 = s4 * s4;
        /* 1/3 + s^2/5 + s^4/7 + ... + s^12/15 */
        mpr__vd q = ((1.0 / 3.0) + s2 * (1.0 / 5.0)) + s4 * ((1.0 / 7.0) + s2 * (1.0 / 9.0)) +
                    s8 * (((1.0 / 11.0) + s2 * (1.0 / 13.0)) + s4 * (1.0 / 15.0));
        mpr__vd s2x = s + s;
        p[u] = ed * 0x1.62e42fefa39efp-1 + (s2x + s2x * (s2 * q));
    }
}

/* atan(n / d) for 0 <= n <= d, d > 0 (d may be +Inf): atan(c) + atan(z),
 * z = (n - c d) / (d + c n), with c = 0, 1/2 or 1 picked by comparing n
 * with fractions of d, so that |z| <= 0.2362; atan(z) by its series to
 * z^19 (alternating: truncation < 1.5e-14 relative). One division. */
static inline MPR__AI mpr__vd mpr__d_atan_frac(mpr__vd n, mpr__vd d) {
    mpr__vl c1 = n > d * 0.7208, c5 = (n > d * 0.2361) & ~c1;
    mpr__vd c = mpr__d_sel(c1, mpr__d_splat(1.0), mpr__d_sel(c5, mpr__d_splat(0.5), mpr__d_splat(0.0)));
    mpr__vd ac = mpr__d_sel(c1, mpr__d_splat(0x1.921fb54442d18p-1),
                            mpr__d_sel(c5, mpr__d_splat(0x1.dac670561bb4fp-2), mpr__d_splat(0.0)));
    /* c d and c n only where c is not 0: d may be infinite. */
    mpr__vd cd = mpr__d_sel(c1 | c5, c * d, mpr__d_splat(0.0)), cn = c * n;
    mpr__vd z = (n - cd) / (d + cn);
    mpr__vd z2 = z * z, z4 = z2 * z2, z8 = z4 * z4;
    /* -1/3 + z^2/5 - z^4/7 + ... - z^16/19 */
    mpr__vd q = ((-1.0 / 3.0 + z2 * (1.0 / 5.0)) + z4 * (-1.0 / 7.0 + z2 * (1.0 / 9.0))) +
                z8 * (((-1.0 / 11.0 + z2 * (1.0 / 13.0)) + z4 * (-1.0 / 15.0 + z2 * (1.0 / 17.0))) +
                      z8 * (-1.0 / 19.0));
    return ac + (z + z * (z2 * q));
}
/* atan(y) for y >= 0 (y may be +Inf): y > 1 through pi/2 - atan(1/y). */
static inline MPR__AI void mpr__d_atan_pos(const mpr__vd *a, mpr__vd *p) {
    MPR__U {
        mpr__vl inv = a[u] > 1.0;
        mpr__vd n = mpr__d_sel(inv, mpr__d_splat(1.0), a[u]), d = mpr__d_sel(inv, a[u], mpr__d_splat(1.0));
        mpr__vd r = mpr__d_atan_frac(n, d);
        p[u] = mpr__d_sel(inv, 0x1.921fb54442d18p+0 - r, r);
    }
}
static inline MPR__AI void mpr__d_atan(const mpr__vd *x, mpr__vd *p) {
    mpr__vl sign[MPR__TRU];
    mpr__vd a[MPR__TRU];
    MPR__U { sign[u] = (mpr__vl)x[u] & (mpr__vl)mpr__d_splat(-0.0); a[u] = (mpr__vd)((mpr__vl)x[u] & ~sign[u]); }
    mpr__d_atan_pos(a, p);
    MPR__U p[u] = (mpr__vd)((mpr__vl)p[u] | sign[u]);
}
/* acos(x), |x| <= 1: the angle of (x, y), y = sqrt((1 - x) (1 + x)) >= 0:
 * atan(min / max) of |x| and y, from pi/2 where y > |x|, from pi where
 * x < 0 (every step relative; the factors are exact where they cancel). */
static inline MPR__AI void mpr__d_acos(const mpr__vd *x, mpr__vd *p) {
    MPR__U {
        mpr__vd v = (1.0 - x[u]) * (1.0 + x[u]), y;
        for (int i = 0; i < 4; i++) y[i] = sqrt(v[i]);
        mpr__vl neg = x[u] < 0.0;
        mpr__vd ax = mpr__d_sel(neg, -x[u], x[u]);
        mpr__vl steep = y > ax;
        mpr__vd r = mpr__d_atan_frac(mpr__d_sel(steep, ax, y), mpr__d_sel(steep, y, ax));
        r = mpr__d_sel(steep, 0x1.921fb54442d18p+0 - r, r);
        p[u] = mpr__d_sel(neg, 0x1.921fb54442d18p+1 - r, r);
    }
}

/* sin(x) (cos: is_cos), |x| <= 1e5: x = n pi/2 + r, |r| <= pi/4, with pi/2
 * in three parts (n P1 and n P2 exact for |n| < 2^17, x - n P1 exact by
 * Sterbenz; the parts' sum is pi/2 to 1e-37); sin r and cos r by their
 * Taylor series to r^13 / r^14 (truncation < 3e-14 relative), chosen and
 * signed by n mod 4. */
static inline MPR__AI void mpr__d_sincos(const mpr__vd *x, mpr__vd *p, const int is_cos) {
    const double shift = 0x1.8p52;
    MPR__U {
        mpr__vd kd = x[u] * 0x1.45f306dc9c883p-1 + shift;
        mpr__vd n = kd - shift;
        mpr__vd r = ((x[u] - n * 0x1.921fb54400000p+0) - n * 0x1.0b4611a600000p-34) - n * 0x1.3198a2e037073p-69;
        mpr__vd r2 = r * r, r4 = r2 * r2, r8 = r4 * r4;
        /* sin r = r + r r^2 (-1/3! + r^2/5! - ... + r^10/13!) */
        mpr__vd ps = ((-1.0 / 6.0 + r2 * (1.0 / 120.0)) + r4 * (-1.0 / 5040.0 + r2 * (1.0 / 362880.0))) +
                     r8 * (-1.0 / 39916800.0 + r2 * (1.0 / 6227020800.0));
        /* cos r = 1 + r^2 (-1/2! + r^2/4! - ... - r^12/14!) */
        mpr__vd pc = ((-0.5 + r2 * (1.0 / 24.0)) + r4 * (-1.0 / 720.0 + r2 * (1.0 / 40320.0))) +
                     r8 * ((-1.0 / 3628800.0 + r2 * (1.0 / 479001600.0)) + r4 * (-1.0 / 87178291200.0));
        mpr__vd sr = mpr__d_sel(r == 0.0, r, r + r * (r2 * ps));   /* sin(-0) = -0 */
        mpr__vd cr = 1.0 + r2 * pc;
        mpr__vl q = ((mpr__vl)kd + (is_cos ? 1 : 0)) & 3;
        mpr__vd v = mpr__d_sel(((q & 1) != 0), cr, sr);
        p[u] = mpr__d_sel(((q & 2) != 0), -v, v);
    }
}
static inline MPR__AI void mpr__d_sin(const mpr__vd *x, mpr__vd *p) { mpr__d_sincos(x, p, 0); }
static inline MPR__AI void mpr__d_cos(const mpr__vd *x, mpr__vd *p) { mpr__d_sincos(x, p, 1); }

/* o[k] = the float rule `op` (MPR_OP_EXP, _LOG, _ATAN, _ACOS, _SIN or _COS) of a[k] for
 * k < m, m a multiple of 4 * MPR__TRU; as described above. */
#define MPR__TR_LOOP(KERNEL, OKEXPR, RULE)                                          \
    for (uint32_t k0 = 0; k0 < m; k0 += 4 * MPR__TRU) {                             \
        mpr__v4f af[MPR__TRU];                                                      \
        mpr__vd xs[MPR__TRU], p[MPR__TRU];                                          \
        mpr__vl ok[MPR__TRU];                                                       \
        MPR__U {                                                                    \
            memcpy(&af[u], a + k0 + 4 * u, sizeof af[u]);                           \
            mpr__vd x = __builtin_convertvector(af[u], mpr__vd);                    \
            ok[u] = (OKEXPR);                                                       \
            xs[u] = mpr__d_sel(ok[u], x, mpr__d_splat(0.5));                         \
        }                                                                           \
        KERNEL(xs, p);                                                              \
        MPR__U {                                                                    \
            uint32_t k = k0 + 4 * (uint32_t)u;                                      \
            mpr__v4f f = __builtin_convertvector(p[u], mpr__v4f);                   \
            mpr__v4f fl = __builtin_convertvector(p[u] * (1.0 - MPR__TR_E), mpr__v4f); \
            mpr__v4f fh = __builtin_convertvector(p[u] * (1.0 + MPR__TR_E), mpr__v4f); \
            mpr__v4i good = (fl == fh) & __builtin_convertvector(ok[u], mpr__v4i);  \
            uint64_t g[2];                                                          \
            memcpy(o + k, &f, sizeof f);                                            \
            memcpy(g, &good, sizeof g);                                             \
            if ((g[0] & g[1]) != ~(uint64_t)0)                                      \
                for (int e = 0; e < 4; e++)                                         \
                    if (!good[e]) o[k + e] = RULE(af[u][e]);   /* (a may be o) */   \
        }                                                                           \
    }
/* Clones with FMA (x86-64-v4 and v3) and the baseline, with contraction
 * on: only the kernels have products followed by sums here (the rules
 * called are library calls). No AVX2 clone: a batch's AVX2 clone would
 * call it directly, bypassing the resolver, where it now picks the v3
 * clone (a CPU with AVX2 but no FMA gets the baseline). */
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && defined(__has_attribute)
#  if __has_attribute(target_clones)
#    define MPR__TR_CLONES __attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default"), \
                                          optimize("fp-contract=fast")))
#  endif
#endif
#ifndef MPR__TR_CLONES
#  define MPR__TR_CLONES MPR__CLONES
#endif
MPR__TR_CLONES __attribute__((noinline)) static void mpr__pt_trans(int op, const float *a, float *o, uint32_t m) {
    switch (op) {
    case MPR_OP_EXP: MPR__TR_LOOP(mpr__d_exp, (x >= -87.0) & (x <= 88.0), mpr__pt_exp) break;
    case MPR_OP_LOG: MPR__TR_LOOP(mpr__d_log, (x > 0.0) & (x <= 3.4028234663852886e38), mpr__pt_log) break;
    case MPR_OP_ATAN: MPR__TR_LOOP(mpr__d_atan, x == x, mpr__pt_atan) break;   /* +-Inf: +-pi/2 */
    case MPR_OP_ACOS: MPR__TR_LOOP(mpr__d_acos, (x >= -1.0) & (x <= 1.0), mpr__pt_acos) break;
    case MPR_OP_SIN: MPR__TR_LOOP(mpr__d_sin, (x >= -1e5) & (x <= 1e5), mpr__pt_sin) break;
    case MPR_OP_COS: MPR__TR_LOOP(mpr__d_cos, (x >= -1e5) & (x <= 1e5), mpr__pt_cos) break;
    default: break;
    }
}
static inline MPR__AI int mpr__is_trans(int op) {
    return op == MPR_OP_EXP || op == MPR_OP_LOG || op == MPR_OP_ATAN || op == MPR_OP_ACOS ||
           op == MPR_OP_SIN || op == MPR_OP_COS;
}

/* ---- the interval batch ------------------------------------------- */

#define MPR__LO(s) (slots + (size_t)(s) * (2 * MPR__L))
#define MPR__HI(s) (slots + (size_t)(s) * (2 * MPR__L) + MPR__L)

/* A constant operand as a normalised point interval. */
static inline MPR__AI mpr__iv mpr__soa_const(const mpr__tape *t, uint32_t v) {
    float c = t->consts[v];
    return mpr__iv_norm(mpr__iv_make(c, c));
}

/* The rows of operand x (a or b) of clause c: its slot's lower and upper
 * bounds, or, for a constant, the scratch rows cr filled with it (m
 * lanes, once per clause), so that the lane loops below have no branch. */
/* The lane loop over k = 0, 8, .. m - 8, written out for 16 lanes (the
 * batch of 16 children a 4x step makes): no loop control there. */
#define MPR__KLOOP(...)                                                             \
    if (m == 16) {                                                                  \
        { const uint32_t k = 0; __VA_ARGS__ }                                       \
        { const uint32_t k = 8; __VA_ARGS__ }                                       \
    } else if (m == 8) {                                                            \
        const uint32_t k = 0; __VA_ARGS__                                           \
    } else {                                                                        \
        for (uint32_t k = 0; k < m; k += MPR__V) { __VA_ARGS__ }                    \
    }
#define MPR__ROWS(x, FLAG, cr)                                                      \
    const float *x##L, *x##H;                                                       \
    if (c->flags & FLAG) {                                                          \
        mpr__iv v_ = mpr__soa_const(t, c->x);                                        \
        mpr__vf l_ = mpr__v_splat(v_.lo), h_ = mpr__v_splat(v_.hi);                  \
        MPR__KLOOP(mpr__v_st((cr) + k, l_); mpr__v_st((cr) + MPR__L + k, h_);)      \
        x##L = (cr); x##H = (cr) + MPR__L;                                          \
    } else {                                                                        \
        x##L = MPR__LO(c->x); x##H = MPR__HI(c->x);                                 \
    }
#define MPR__SOA2(F)                                                                \
    do {                                                                            \
        MPR__ROWS(a, MPR__ARG_A_CONST, crow[0]); MPR__ROWS(b, MPR__ARG_B_CONST, crow[1]); \
        MPR__KLOOP(                                                                 \
            mpr__vf l, h;                                                           \
            F(mpr__v_ld(aL + k), mpr__v_ld(aH + k), mpr__v_ld(bL + k), mpr__v_ld(bH + k), &l, &h, s); \
            mpr__v_st(ol + k, l); mpr__v_st(oh + k, h);                              \
        )                                                                           \
    } while (0)
/* min / max: the lane loop for no demand, "< t" and "> t" apart (OP and
 * the demand are constants in each, so mpr__v_signch has no branch). */
#define MPR__SOAC_LOOP(F, OP, SIGN, LT)                                             \
    MPR__KLOOP(                                                                     \
        mpr__vf al = mpr__v_ld(aL + k), ah = mpr__v_ld(aH + k);                     \
        mpr__vf bl = mpr__v_ld(bL + k), bh = mpr__v_ld(bH + k), l, h;               \
        mpr__vi cv;                                                                 \
        F(al, ah, bl, bh, &l, &h, &cv);                                             \
        if (SIGN) cv = mpr__v_signch(OP, LT, dt, al, ah, bl, bh, cv);               \
        mpr__v_st(ol + k, l); mpr__v_st(oh + k, h);                                  \
        mpr__v_stch(ch + k, cv);                                                    \
    )
#define MPR__SOAC(F, OP)                                                            \
    do {                                                                            \
        MPR__ROWS(a, MPR__ARG_A_CONST, crow[0]); MPR__ROWS(b, MPR__ARG_B_CONST, crow[1]); \
        int dk = dkind ? dkind[i] : MPR__DEMAND_VALUE;                              \
        float dt = dk == MPR__DEMAND_LT || dk == MPR__DEMAND_GT ? dthr[i] : 0.0f;   \
        if (dk == MPR__DEMAND_LT) { MPR__SOAC_LOOP(F, OP, 1, 1) }                   \
        else if (dk == MPR__DEMAND_GT) { MPR__SOAC_LOOP(F, OP, 1, 0) }              \
        else { MPR__SOAC_LOOP(F, OP, 0, 0) }                                        \
    } while (0)
#define MPR__SOA1(F)                                                                \
    do {                                                                            \
        MPR__ROWS(a, MPR__ARG_A_CONST, crow[0]);                                    \
        MPR__KLOOP(                                                                 \
            mpr__vf l, h;                                                           \
            F(mpr__v_ld(aL + k), mpr__v_ld(aH + k), &l, &h, s);                     \
            mpr__v_st(ol + k, l); mpr__v_st(oh + k, h);                              \
        )                                                                           \
    } while (0)

/* The rest of the interval rules of exp, log, atan and acos given the op
 * at the bounds (iv_X_of in mpr-math-real.inc: fn_dn / fn_up with
 * MPR__TRANS_ULPS, the clamps, the full cases), eight boxes a vector:
 * the same float operations, so the same bits (tests/test-eval-simd). */
#define MPR__S_STEPT ((float)(MPR__TRANS_ULPS + 1) * 1.1920928955078125e-07f)   /* MPR__STEP_K(k + 1) */
#define MPR__S_KDEN ((float)MPR__TRANS_ULPS * MPR__S_DENORM)
static inline MPR__AI mpr__vf mpr__v_fstep(mpr__vf r) {
    mpr__vf t = mpr__v_abs(r) * MPR__S_STEPT;
    return mpr__v_sel(t < MPR__S_CLAMP, t, mpr__v_splat(MPR__S_CLAMP)) + MPR__S_KDEN;
}
static inline MPR__AI mpr__vf mpr__v_fn_dn(mpr__vf r, const int s) {
    if (!s) return r;
    mpr__vf x = r - mpr__v_fstep(r);
    return mpr__v_sel(MPR__S_RMAX < x, mpr__v_splat(MPR__S_RMAX), x);     /* lmin(RMAX, x) */
}
static inline MPR__AI mpr__vf mpr__v_fn_up(mpr__vf r, const int s) {
    if (!s) return r;
    mpr__vf x = r + mpr__v_fstep(r);
    return mpr__v_sel(-MPR__S_RMAX > x, mpr__v_splat(-MPR__S_RMAX), x);   /* lmax(-RMAX, x) */
}
static inline MPR__AI void mpr__soa_trans_of(int op, const float *Al, const float *Ah, const float *pl,
                                            const float *ph, float *ol, float *oh, uint32_t m, const int s) {
    const mpr__vf inf = mpr__v_splat(MPR__INF), zero = mpr__v_splat(0.0f);
    for (uint32_t k = 0; k < m; k += MPR__V) {
        mpr__vf al = mpr__v_ld(Al + k), ah = mpr__v_ld(Ah + k), lo, hi;
        mpr__vf p = mpr__v_ld(pl + k), q = mpr__v_ld(ph + k);
        mpr__vi full;
        if (op == MPR_OP_EXP || op == MPR_OP_ATAN) {
            full = (al == -inf) & (ah == inf);     /* the rule returns a itself */
            lo = mpr__v_fn_dn(p, s); hi = mpr__v_fn_up(q, s);
            if (op == MPR_OP_EXP) {
                lo = mpr__v_sel(lo > zero, lo, zero);
            } else {
                const mpr__vf hp = mpr__v_splat(MPR__HALFPI_UP);
                lo = mpr__v_sel(lo > -hp, lo, -hp);
                hi = mpr__v_sel(hi < hp, hi, hp);
            }
        } else if (op == MPR_OP_LOG) {
            full = al < zero;
            lo = mpr__v_sel(al == zero, -inf, mpr__v_fn_dn(p, s));
            hi = mpr__v_sel(ah == zero, -inf, mpr__v_fn_up(q, s));
        } else {   /* MPR_OP_ACOS: decreasing */
            full = (al < -1.0f) | (ah > 1.0f);
            lo = mpr__v_fn_dn(q, s); hi = mpr__v_fn_up(p, s);
            lo = mpr__v_sel(lo > zero, lo, zero);
            hi = mpr__v_sel(hi < MPR__PI_UP, hi, mpr__v_splat(MPR__PI_UP));
        }
        if (op == MPR_OP_EXP || op == MPR_OP_ATAN) {
            lo = mpr__v_sel(full, al, lo); hi = mpr__v_sel(full, ah, hi);
        } else {
            lo = mpr__v_sel(full, -inf, lo); hi = mpr__v_sel(full, inf, hi);
        }
        mpr__v_st(ol + k, lo); mpr__v_st(oh + k, hi);
    }
}

static inline MPR__AI void mpr__soa_run(const mpr__tape *t, float *slots, uint32_t m, uint8_t *choices,
                                uint32_t cs, const uint8_t *dkind, const float *dthr, const int s) {
    float crow[2][2 * MPR__L] __attribute__((aligned(32)));   /* constant operands' rows */
    for (uint32_t i = 0; i < t->n_clauses; i++) {
        const mpr__clause *c = &t->clauses[i];
        float *ol = MPR__LO(c->out), *oh = MPR__HI(c->out);
        uint8_t *ch = choices + (size_t)i * cs;
        switch (c->op) {
        case MPR_OP_ADD: MPR__SOA2(mpr__v_iadd); break;
        case MPR_OP_SUB: MPR__SOA2(mpr__v_isub); break;
        case MPR_OP_MUL: MPR__SOA2(mpr__v_imul); break;
        case MPR_OP_DIV: MPR__SOA2(mpr__v_idiv); break;
        case MPR_OP_MIN: MPR__SOAC(mpr__v_imin, MPR_OP_MIN); break;
        case MPR_OP_MAX: MPR__SOAC(mpr__v_imax, MPR_OP_MAX); break;
        case MPR_OP_NEG: MPR__SOA1(mpr__v_ineg); break;
        case MPR_OP_COPY: MPR__SOA1(mpr__v_icopy); break;
        case MPR_OP_ABS: MPR__SOA1(mpr__v_iabs); break;
        case MPR_OP_SQUARE: MPR__SOA1(mpr__v_isquare); break;
        case MPR_OP_SQRT: MPR__SOA1(mpr__v_isqrt); break;
        case MPR_OP_EXP: case MPR_OP_LOG: case MPR_OP_ATAN: case MPR_OP_ACOS: case MPR_OP_SIN:
        case MPR_OP_COS:
            if (!(c->flags & MPR__ARG_A_CONST)) {
                /* The op at both bounds of every box, four at a time, then
                 * the rest of the rule box by box. */
                const float *Al = MPR__LO(c->a), *Ah = MPR__HI(c->a);
                float pl[MPR__L], ph[MPR__L];
                if (c->op == MPR_OP_ACOS) {
                    /* Bounds outside [-1, 1] make the rule full without
                     * reading pl / ph: clamped, they cost no library call. */
                    for (uint32_t k = 0; k < m; k++) {
                        pl[k] = Al[k] < -1.0f ? -1.0f : (Al[k] > 1.0f ? 1.0f : Al[k]);
                        ph[k] = Ah[k] < -1.0f ? -1.0f : (Ah[k] > 1.0f ? 1.0f : Ah[k]);
                    }
                    mpr__pt_trans(c->op, pl, pl, m);
                    mpr__pt_trans(c->op, ph, ph, m);
                } else {
                    mpr__pt_trans(c->op, Al, pl, m);
                    mpr__pt_trans(c->op, Ah, ph, m);
                }
                if (c->op != MPR_OP_SIN && c->op != MPR_OP_COS) {
                    mpr__soa_trans_of(c->op, Al, Ah, pl, ph, ol, oh, m, s);
                    memset(ch, 0, m);
                    break;
                }
                for (uint32_t k = 0; k < m; k++) {
                    mpr__iv a = mpr__iv_make(Al[k], Ah[k]), r;
                    switch (c->op) {
                    case MPR_OP_EXP: r = mpr__iv_exp_of(a, pl[k], ph[k], s); break;
                    case MPR_OP_LOG: r = mpr__iv_log_of(a, pl[k], ph[k], s); break;
                    case MPR_OP_ATAN: r = mpr__iv_atan_of(a, pl[k], ph[k], s); break;
                    case MPR_OP_SIN: r = mpr__iv_sin_of(a, pl[k], ph[k], s); break;
                    case MPR_OP_COS: r = mpr__iv_cos_of(a, pl[k], ph[k], s); break;
                    default: r = mpr__iv_acos_of(a, pl[k], ph[k], s); break;
                    }
                    ol[k] = r.lo; oh[k] = r.hi; ch[k] = 0;
                }
                break;
            }
            /* fall through */
        default: {
            /* Every other op: its rule from mpr-math.h, box by box. */
            int ac = (c->flags & MPR__ARG_A_CONST) != 0, bc = (c->flags & MPR__ARG_B_CONST) != 0;
            int ar = mpr__op_arity(c->op);
            mpr__iv av = ac ? mpr__soa_const(t, c->a) : mpr__iv_full();
            mpr__iv bv = (bc && ar == 2) ? mpr__soa_const(t, c->b) : mpr__iv_full();
            const float *Al = MPR__LO(ac ? 0 : c->a), *Ah = MPR__HI(ac ? 0 : c->a);
            const float *Bl = MPR__LO((bc || ar != 2) ? 0 : c->b), *Bh = MPR__HI((bc || ar != 2) ? 0 : c->b);
            for (uint32_t k = 0; k < m; k++) {
                mpr__iv a = ac ? av : mpr__iv_make(Al[k], Ah[k]);
                mpr__iv b = (bc || ar != 2) ? bv : mpr__iv_make(Bl[k], Bh[k]);
                int chv = 0;
                mpr__iv r = ar < 0 ? mpr__iv_full() : mpr__iv_op(c->op, a, b, s, &chv);
                ol[k] = r.lo; oh[k] = r.hi; ch[k] = (uint8_t)chv;
            }
            break;
        }
        }
    }
}

static inline MPR__AI void mpr__ivb(const mpr__tape *t, float *slots, uint32_t n, const mpr__iv *x,
                                    const mpr__iv *y, const mpr__iv *z, uint8_t *choices, uint32_t cs,
                                    mpr__iv *out, int sound, const uint8_t *dkind, const float *dthr) {
    if (n == 0) return;
    if (t->out_is_const) {
        mpr__iv v = mpr__soa_const(t, t->out);
        for (uint32_t k = 0; k < n; k++) out[k] = v;
        return;
    }
    uint32_t m = MPR__IV_LANES(n);
    const mpr__iv *in[3] = {x, y, z};
    for (int a = 0; a < 3; a++) {
        float *lo = MPR__LO(a), *hi = MPR__HI(a);
        for (uint32_t k = 0; k < m; k++) {
            mpr__iv v = mpr__iv_norm(in[a][k < n ? k : 0]);
            lo[k] = v.lo; hi[k] = v.hi;
        }
    }
    if (sound) mpr__soa_run(t, slots, m, choices, cs, dkind, dthr, 1);
    else mpr__soa_run(t, slots, m, choices, cs, dkind, dthr, 0);
    const float *lo = MPR__LO(t->out), *hi = MPR__HI(t->out);
    for (uint32_t k = 0; k < n; k++) out[k] = mpr__iv_make(lo[k], hi[k]);
}

MPR__CLONES
void mpr__eval_interval_batch_cs(const mpr__tape *t, float *slots, uint32_t n, const mpr__iv *x,
                                 const mpr__iv *y, const mpr__iv *z, uint8_t *choices, uint32_t cs,
                                 mpr__iv *out, int sound, const uint8_t *dkind, const float *dthr) {
    mpr__ivb(t, slots, n, x, y, z, choices, cs, out, sound, dkind, dthr);
}

/* (A call, not a second inlined copy of the interpreter.) */
void mpr__eval_interval_batch(const mpr__tape *t, float *slots, uint32_t n, const mpr__iv *x,
                              const mpr__iv *y, const mpr__iv *z, uint8_t *choices, mpr__iv *out,
                              int sound, const uint8_t *dkind, const float *dthr) {
    mpr__eval_interval_batch_cs(t, slots, n, x, y, z, choices, MPR__L, out, sound, dkind, dthr);
}

/* ---- the point batch ---------------------------------------------- */

#define MPR__P(s) (slots + (size_t)(s) * MPR__L)
#define MPR__PT2(F)                                                                 \
    do {                                                                            \
        if (!(c->flags & (MPR__ARG_A_CONST | MPR__ARG_B_CONST))) {                  \
            const float *A = MPR__P(c->a), *B = MPR__P(c->b);                        \
            _Pragma("GCC ivdep")                                                    \
            for (uint32_t k = 0; k < m; k++) o[k] = F(A[k], B[k]);                  \
        } else if (!(c->flags & MPR__ARG_A_CONST)) {                                \
            const float *A = MPR__P(c->a);                                           \
            float bv = t->consts[c->b];                                              \
            _Pragma("GCC ivdep")                                                    \
            for (uint32_t k = 0; k < m; k++) o[k] = F(A[k], bv);                    \
        } else if (!(c->flags & MPR__ARG_B_CONST)) {                                \
            const float *B = MPR__P(c->b);                                           \
            float av = t->consts[c->a];                                              \
            _Pragma("GCC ivdep")                                                    \
            for (uint32_t k = 0; k < m; k++) o[k] = F(av, B[k]);                    \
        } else {                                                                    \
            float v = F(t->consts[c->a], t->consts[c->b]);                           \
            for (uint32_t k = 0; k < m; k++) o[k] = v;                              \
        }                                                                           \
    } while (0)
#define MPR__PT1(F)                                                                 \
    do {                                                                            \
        if (!(c->flags & MPR__ARG_A_CONST)) {                                       \
            const float *A = MPR__P(c->a);                                           \
            _Pragma("GCC ivdep")                                                    \
            for (uint32_t k = 0; k < m; k++) o[k] = F(A[k]);                        \
        } else {                                                                    \
            float v = F(t->consts[c->a]);                                            \
            for (uint32_t k = 0; k < m; k++) o[k] = v;                              \
        }                                                                           \
    } while (0)
#define MPR__PTCASE(NAME, name, num, arity, kind, sx, vm) MPR__PTCASE_##kind(NAME, mpr__pt_##name, arity)
#define MPR__PTCASE_LEAF(NAME, fn, arity)
#define MPR__PTCASE_PURE(NAME, fn, arity) case MPR_OP_##NAME: MPR__PT##arity(fn); break;
#define MPR__PTCASE_CHOICE MPR__PTCASE_PURE
#define MPR__PTCASE_TAPE MPR__PTCASE_PURE

static inline MPR__AI void mpr__pt_run(const mpr__tape *t, float *slots, uint32_t m);

MPR__CLONES
void mpr__eval_batch(const mpr__tape *t, float *slots, uint32_t n, const float *x,
                     const float *y, const float *z, float *out) {
    if (n == 0) return;
    if (t->out_is_const) {
        for (uint32_t k = 0; k < n; k++) out[k] = t->consts[t->out];
        return;
    }
    uint32_t m = MPR__LANES(n);
    const float *in[3] = {x, y, z};
    for (int a = 0; a < 3; a++) {
        float *o = MPR__P(a);
        memcpy(o, in[a], n * sizeof *o);
        for (uint32_t k = n; k < m; k++) o[k] = in[a][0];
    }
    mpr__pt_run(t, slots, m);
    memcpy(out, MPR__P(t->out), n * sizeof *out);
}

MPR__CLONES
void mpr__eval_leaf8(const mpr__tape *t, float *slots, const float *xs, const float *ys, float z,
                     uint32_t rows, uint8_t *mask, ptrdiff_t stride) {
    /* The samples of row r are (xs[0..7], ys[r], z): slots 0..2 written
     * directly, 8 lanes a row, the rest of 64 lanes padded with row 0. */
    const uint32_t n = rows * 8, m = MPR__LANES(n);
    mpr__vf xv = mpr__v_ld(xs), zv = mpr__v_splat(z);
    float *X = MPR__P(0), *Y = MPR__P(1), *Z = MPR__P(2);
    for (uint32_t r = 0; r < m / 8; r++) {
        mpr__v_st(X + 8 * r, xv);
        mpr__v_st(Y + 8 * r, mpr__v_splat(ys[r < rows ? r : 0]));
        mpr__v_st(Z + 8 * r, zv);
    }
    if (t->out_is_const) {
        const uint64_t v = t->consts[t->out] < 0.0f ? ~(uint64_t)0 : 0;
        for (uint32_t r = 0; r < rows; r++) memcpy(mask - (ptrdiff_t)r * stride, &v, 8);
        return;
    }
    mpr__pt_run(t, slots, m);
    const float *o = MPR__P(t->out);
    for (uint32_t r = 0; r < rows; r++) {
        mpr__vi in = mpr__v_ld(o + 8 * r) < 0.0f;     /* -1 (all bits) inside */
        mpr__v_stch(mask - (ptrdiff_t)r * stride, in);
    }
}

static inline MPR__AI void mpr__pt_run(const mpr__tape *t, float *slots, uint32_t m) {
    for (uint32_t i = 0; i < t->n_clauses; i++) {
        const mpr__clause *c = &t->clauses[i];
        float *o = MPR__P(c->out);
        if (mpr__is_trans(c->op) && !(c->flags & MPR__ARG_A_CONST)) {
            mpr__pt_trans(c->op, MPR__P(c->a), o, m);
            continue;
        }
        switch (c->op) {
        MPR_OPCODES(MPR__PTCASE)
        default:
            for (uint32_t k = 0; k < m; k++) o[k] = NAN;
            break;
        }
    }
}

/* ---- the derivative batch ----------------------------------------- */

/* Slot s: values at slots[4 s MPR__BATCH ...], then d/dx, d/dy, d/dz. Each
 * clause runs its rule from mpr-math.h lane by lane, the dispatch hoisted
 * out of the lane loop: the same operations as mpr__eval_deriv, per lane. */
#define MPR__DV_LD(v, k) mpr__dv_make(D[4 * (size_t)(v) * MPR__L + (k)], D[(4 * (size_t)(v) + 1) * MPR__L + (k)], \
                                      D[(4 * (size_t)(v) + 2) * MPR__L + (k)], D[(4 * (size_t)(v) + 3) * MPR__L + (k)])
#define MPR__DV_OPND(x, FLAG, k) \
    ((c->flags & FLAG) ? mpr__dv_make(t->consts[c->x], 0, 0, 0) : MPR__DV_LD(c->x, k))
#define MPR__DVCASE(NAME, name, num, arity, kind, sx, vm) MPR__DVCASE_##kind(NAME, mpr__dv_##name, arity)
#define MPR__DVCASE_LEAF(NAME, fn, arity)
/* (The operands' rows are read through their own pointers, a constant's
 * from a row of the scratch filled with it, so that the lane loop has no
 * branch and no aliasing question: the compiler vectorises it.) */
#define MPR__DVCASE_PURE(NAME, fn, arity)                                           \
    case MPR_OP_##NAME: {                                                           \
        const float *A = mpr__dv_rows(t, c->a, (c->flags & MPR__ARG_A_CONST) != 0, D, kc, n); \
        const float *B = (arity) == 2 ? mpr__dv_rows(t, c->b, (c->flags & MPR__ARG_B_CONST) != 0, D, kc + 4 * MPR__L, n) : A; \
        (void)B;                                                                    \
        _Pragma("GCC ivdep")                                                        \
        for (uint32_t k = 0; k < n; k++) {                                          \
            mpr__dv a = mpr__dv_make(A[k], A[MPR__L + k], A[2 * MPR__L + k], A[3 * MPR__L + k]); \
            mpr__dv b = mpr__dv_make(B[k], B[MPR__L + k], B[2 * MPR__L + k], B[3 * MPR__L + k]); \
            (void)b;                                                                \
            mpr__dv r = MPR__DVARGS_##arity(fn, a, b);                              \
            o[k] = r.v; o[MPR__L + k] = r.dx; o[2 * MPR__L + k] = r.dy; o[3 * MPR__L + k] = r.dz; \
        }                                                                           \
        break;                                                                      \
    }
#define MPR__DVCASE_CHOICE MPR__DVCASE_PURE
#define MPR__DVCASE_TAPE MPR__DVCASE_PURE
#define MPR__DVARGS_1(f, a, b) f(a)
#define MPR__DVARGS_2(f, a, b) f(a, b)

/* The four rows of operand v: its slot's, or for a constant `kc` filled
 * with (value, 0, 0, 0) for n lanes. */
static inline MPR__AI const float *mpr__dv_rows(const mpr__tape *t, uint32_t v, int is_const, const float *D,
                                               float *kc, uint32_t n) {
    if (!is_const) return D + 4 * (size_t)v * MPR__L;
    for (uint32_t k = 0; k < n; k++) {
        kc[k] = t->consts[v]; kc[MPR__L + k] = 0.0f; kc[2 * MPR__L + k] = 0.0f; kc[3 * MPR__L + k] = 0.0f;
    }
    return kc;
}

/* The common ops on 8 lanes at once, the same expressions as their rules
 * in mpr-math-real.inc (dv_add ... dv_max; dv_scale(a, v, k) is (v, k
 * a.dx, k a.dy, k a.dz)), and exp, log, sin, cos, atan and acos with the
 * point values of mpr__pt_trans; A and B the operands' rows, o the
 * result's, m lanes (a multiple of 8). 0: not one of these ops. */
static inline MPR__AI int mpr__dv_vec(int op, const float *A, const float *B, float *o, uint32_t m,
                                      const int ac, const float ak, const int bc, const float bk) {
    switch (op) {
    case MPR_OP_ADD: case MPR_OP_SUB: case MPR_OP_MUL: case MPR_OP_DIV: case MPR_OP_MIN: case MPR_OP_MAX:
    case MPR_OP_NEG: case MPR_OP_COPY: case MPR_OP_ABS: case MPR_OP_SQUARE: case MPR_OP_SQRT:
    case MPR_OP_EXP: case MPR_OP_LOG: case MPR_OP_SIN: case MPR_OP_COS: case MPR_OP_ATAN: case MPR_OP_ACOS:
        break;
    default:
        return 0;
    }
    float pv[MPR__L], pw[MPR__L];
    if (mpr__is_trans(op)) {
        mpr__pt_trans(op, A, pv, m);
        if (op == MPR_OP_SIN) mpr__pt_trans(MPR_OP_COS, A, pw, m);
        if (op == MPR_OP_COS) mpr__pt_trans(MPR_OP_SIN, A, pw, m);
    }
    const mpr__vf zero = mpr__v_splat(0.0f), akv = mpr__v_splat(ak), bkv = mpr__v_splat(bk);
    for (uint32_t k = 0; k < m; k += MPR__V) {
        mpr__vf av = ac ? akv : mpr__v_ld(A + k), ax = ac ? zero : mpr__v_ld(A + MPR__L + k),
                ay = ac ? zero : mpr__v_ld(A + 2 * MPR__L + k), az = ac ? zero : mpr__v_ld(A + 3 * MPR__L + k);
        mpr__vf bv = bc ? bkv : mpr__v_ld(B + k), bx = bc ? zero : mpr__v_ld(B + MPR__L + k),
                by = bc ? zero : mpr__v_ld(B + 2 * MPR__L + k), bz = bc ? zero : mpr__v_ld(B + 3 * MPR__L + k);
        mpr__vf v, dx, dy, dz, sc = mpr__v_splat(1.0f);
        int scale = 0;
        switch (op) {
        case MPR_OP_ADD: v = av + bv; dx = ax + bx; dy = ay + by; dz = az + bz; break;
        case MPR_OP_SUB: v = av - bv; dx = ax - bx; dy = ay - by; dz = az - bz; break;
        case MPR_OP_MUL: v = av * bv; dx = ax * bv + av * bx; dy = ay * bv + av * by; dz = az * bv + av * bz; break;
        case MPR_OP_DIV: {
            mpr__vf q = av / bv, ib = 1.0f / bv;
            v = q; dx = (ax - q * bx) * ib; dy = (ay - q * by) * ib; dz = (az - q * bz) * ib;
            break;
        }
        case MPR_OP_MIN: case MPR_OP_MAX: {
            mpr__vi ta = (op == MPR_OP_MIN ? av < bv : av > bv) | (bv != bv);
            v = mpr__v_sel(ta, av, bv); dx = mpr__v_sel(ta, ax, bx);
            dy = mpr__v_sel(ta, ay, by); dz = mpr__v_sel(ta, az, bz);
            break;
        }
        case MPR_OP_NEG: v = -av; dx = -ax; dy = -ay; dz = -az; break;
        case MPR_OP_COPY: v = av; dx = ax; dy = ay; dz = az; break;
        case MPR_OP_ABS:
            v = mpr__v_abs(av); sc = mpr__v_sel(av < 0.0f, mpr__v_splat(-1.0f), mpr__v_splat(1.0f)); scale = 1;
            break;
        case MPR_OP_SQUARE: v = av * av; sc = 2.0f * av; scale = 1; break;
        case MPR_OP_SQRT: v = mpr__v_sqrt(av); sc = 0.5f / v; scale = 1; break;
        case MPR_OP_EXP: v = mpr__v_ld(pv + k); sc = v; scale = 1; break;
        case MPR_OP_LOG: v = mpr__v_ld(pv + k); sc = 1.0f / av; scale = 1; break;
        case MPR_OP_SIN: v = mpr__v_ld(pv + k); sc = mpr__v_ld(pw + k); scale = 1; break;
        case MPR_OP_COS: v = mpr__v_ld(pv + k); sc = -mpr__v_ld(pw + k); scale = 1; break;
        case MPR_OP_ATAN: v = mpr__v_ld(pv + k); sc = 1.0f / (1.0f + av * av); scale = 1; break;
        default: /* MPR_OP_ACOS */
            v = mpr__v_ld(pv + k); sc = -1.0f / mpr__v_sqrt(1.0f - av * av); scale = 1; break;
        }
        if (scale) { dx = ax * sc; dy = ay * sc; dz = az * sc; }
        mpr__v_st(o + k, v); mpr__v_st(o + MPR__L + k, dx);
        mpr__v_st(o + 2 * MPR__L + k, dy); mpr__v_st(o + 3 * MPR__L + k, dz);
    }
    return 1;
}

MPR__CLONES
void mpr__eval_deriv_batch(const mpr__tape *t, float *D, uint32_t n, const mpr__dv *x,
                           const mpr__dv *y, const mpr__dv *z, mpr__dv *out) {
    if (n == 0) return;
    if (t->out_is_const) {
        for (uint32_t k = 0; k < n; k++) out[k] = mpr__dv_make(t->consts[t->out], 0.0f, 0.0f, 0.0f);
        return;
    }
    /* Lanes n .. m - 1 copy lane 0 (their results are never read). */
    uint32_t m = MPR__IV_LANES(n);
    const mpr__dv *in[3] = {x, y, z};
    for (int a = 0; a < 3; a++)
        for (uint32_t k = 0; k < m; k++) {
            float *o = D + 4 * (size_t)a * MPR__L;
            uint32_t e = k < n ? k : 0;
            o[k] = in[a][e].v; o[MPR__L + k] = in[a][e].dx;
            o[2 * MPR__L + k] = in[a][e].dy; o[3 * MPR__L + k] = in[a][e].dz;
        }
    float kc[8 * MPR__L];
    for (uint32_t i = 0; i < t->n_clauses; i++) {
        const mpr__clause *c = &t->clauses[i];
        float *o = D + 4 * (size_t)c->out * MPR__L;
        int ar = mpr__op_arity(c->op);
        if (ar >= 1) {
            /* A constant operand of the common ops is (value, 0, 0, 0) in
             * registers (filling rows of kc with it was a third of this
             * batch's time on gears-3d); exp ... acos read a row. */
            int ac = (c->flags & MPR__ARG_A_CONST) != 0, bc = ar == 2 && (c->flags & MPR__ARG_B_CONST) != 0;
            if (ac && mpr__is_trans(c->op)) ac = 0;
            const float *A = ac ? D : mpr__dv_rows(t, c->a, (c->flags & MPR__ARG_A_CONST) != 0, D, kc, m);
            const float *B = ar != 2 ? A : bc ? D : mpr__dv_rows(t, c->b, 0, D, kc + 4 * MPR__L, m);
            if (mpr__dv_vec(c->op, A, B, o, m, ac, ac ? t->consts[c->a] : 0.0f, bc, bc ? t->consts[c->b] : 0.0f))
                continue;
        }
        switch (c->op) {
        MPR_OPCODES(MPR__DVCASE)
        default:
            for (uint32_t k = 0; k < n; k++) o[k] = o[MPR__L + k] = o[2 * MPR__L + k] = o[3 * MPR__L + k] = NAN;
            break;
        }
    }
    for (uint32_t k = 0; k < n; k++) out[k] = MPR__DV_LD(t->out, k);
}
