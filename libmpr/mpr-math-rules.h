/*
 * mpr-math-rules.h - interval and derivative rules (included by mpr-math.h;
 * not for direct use). Each interval rule takes `s`: 1 = sound (outward
 * rounding), 0 = fast. Callers pass a constant, so inlining removes the
 * branch.
 */
#ifndef MPR_MATH_RULES_H
#define MPR_MATH_RULES_H

/* ---- directed rounding ------------------------------------------- */

/* Outward steps without branches: |r| * 2^-22 is at least two ulps of a
 * normal r, and the added denormal covers subnormal results, so r - d
 * rounded to nearest lies below r by more than the half ulp that a
 * correctly rounded operation can be off. The clamp keeps Inf finite-free
 * (Inf - d = Inf). k-ulp variants scale the step for library functions. */
#define MPR__STEP_K(k) ((float)(k) * 1.1920928955078125e-07f)   /* k * 2^-23 */
MPR_HD float mpr__step(float r, float rel, float k) {
    return mpr__lmin(fabs(r) * rel, 8.2e31f) + k * MPR_DENORM_MIN;
}
/* An overflowed bound (lower +Inf, upper -Inf) steps back to the largest
 * finite float: the real value is beyond it, the float result is Inf. */
#define MPR_FLT_MAX 3.40282347e+38f
/* (Argument order matters: a NaN in the second argument passes through.) */
MPR_HD float mpr__wdn(float r) { return mpr__lmin(MPR_FLT_MAX, r - mpr__step(r, MPR__STEP_K(2), 1.0f)); }
MPR_HD float mpr__wup(float r) { return mpr__lmax(-MPR_FLT_MAX, r + mpr__step(r, MPR__STEP_K(2), 1.0f)); }

MPR_HD float mpr__add_dn(float a, float b, int s) {
#if defined(__CUDA_ARCH__)
    return s ? __fadd_rd(a, b) : a + b;
#else
    float r = a + b;              /* a zero sum is exact in IEEE arithmetic */
    return (s && r != 0.0f) ? mpr__wdn(r) : r;
#endif
}
MPR_HD float mpr__add_up(float a, float b, int s) {
#if defined(__CUDA_ARCH__)
    return s ? __fadd_ru(a, b) : a + b;
#else
    float r = a + b;
    return (s && r != 0.0f) ? mpr__wup(r) : r;
#endif
}
MPR_HD float mpr__sub_dn(float a, float b, int s) { return mpr__add_dn(a, -b, s); }
MPR_HD float mpr__sub_up(float a, float b, int s) { return mpr__add_up(a, -b, s); }

/* A zero product or quotient of non-zero operands is an underflow whose
 * sign is that of the true value, so only one side needs a step. */
MPR_HD float mpr__mul_dn(float a, float b, int s) {
#if defined(__CUDA_ARCH__)
    return s ? __fmul_rd(a, b) : a * b;
#else
    float r = a * b;
    if (!s) return r;
    if (r == 0.0f) return (a == 0.0f || b == 0.0f || !signbit(r)) ? r : -MPR_DENORM_MIN;
    return mpr__wdn(r);
#endif
}
MPR_HD float mpr__mul_up(float a, float b, int s) {
#if defined(__CUDA_ARCH__)
    return s ? __fmul_ru(a, b) : a * b;
#else
    float r = a * b;
    if (!s) return r;
    if (r == 0.0f) return (a == 0.0f || b == 0.0f || signbit(r)) ? r : MPR_DENORM_MIN;
    return mpr__wup(r);
#endif
}
MPR_HD float mpr__div_dn(float a, float b, int s) {
#if defined(__CUDA_ARCH__)
    return s ? __fdiv_rd(a, b) : a / b;
#else
    float r = a / b;
    if (!s) return r;
    if (r == 0.0f) return (a == 0.0f || !signbit(r)) ? r : -MPR_DENORM_MIN;
    return mpr__wdn(r);
#endif
}
MPR_HD float mpr__div_up(float a, float b, int s) {
#if defined(__CUDA_ARCH__)
    return s ? __fdiv_ru(a, b) : a / b;
#else
    float r = a / b;
    if (!s) return r;
    if (r == 0.0f) return (a == 0.0f || signbit(r)) ? r : MPR_DENORM_MIN;
    return mpr__wup(r);
#endif
}
MPR_HD float mpr__sqrt_dn(float a, int s) {
#if defined(__CUDA_ARCH__)
    return s ? __fsqrt_rd(a) : sqrtf(a);
#else
    float r = mpr_pt_sqrt(a);
    return (s && r != 0.0f) ? mpr__wdn(r) : r;   /* sqrt(x) == 0 iff x == 0 */
#endif
}
MPR_HD float mpr__sqrt_up(float a, int s) {
#if defined(__CUDA_ARCH__)
    return s ? __fsqrt_ru(a) : sqrtf(a);
#else
    float r = mpr_pt_sqrt(a);
    return (s && r != 0.0f) ? mpr__wup(r) : r;
#endif
}
/* Bounds from a library function with at most `k` ulps of error. */
MPR_HD float mpr__fn_dn(float r, int s, int k) {
    return s ? mpr__lmin(MPR_FLT_MAX, r - mpr__step(r, MPR__STEP_K(k + 1), (float)k)) : r;
}
MPR_HD float mpr__fn_up(float r, int s, int k) {
    return s ? mpr__lmax(-MPR_FLT_MAX, r + mpr__step(r, MPR__STEP_K(k + 1), (float)k)) : r;
}

/* Does [t(lo), t(hi)] possibly contain an integer, where t(x) = (x - off) /
 * period? Errs on the side of yes, which only widens intervals. */
MPR_HD int mpr__hits_lattice(float lo, float hi, float off, float period) {
    float m = mpr__lmax(fabs(lo), fabs(hi));
    float eps = 1e-4f + 4e-7f * m;
    float tl = (lo - off) / period - eps;
    float th = (hi - off) / period + eps;
    return ceil(tl) <= floor(th);
}

/* ---- interval rules ------------------------------------------------ */

MPR_HD mpr_iv mpr__iv_neg(mpr_iv a, int s) { (void)s; return mpr_iv_make(-a.hi, -a.lo); }

MPR_HD mpr_iv mpr__iv_abs(mpr_iv a, int s) {
    (void)s;
    if (mpr_iv_is_full(a)) return a;
    if (a.lo >= 0.0f) return a;
    if (a.hi <= 0.0f) return mpr_iv_make(-a.hi, -a.lo);
    return mpr_iv_make(0.0f, mpr__lmax(-a.lo, a.hi));
}

MPR_HD mpr_iv mpr__iv_square(mpr_iv a, int s) {
    if (mpr_iv_is_full(a)) return a;
    if (a.lo >= 0.0f) return mpr_iv_make(mpr__mul_dn(a.lo, a.lo, s), mpr__mul_up(a.hi, a.hi, s));
    if (a.hi <= 0.0f) return mpr_iv_make(mpr__mul_dn(a.hi, a.hi, s), mpr__mul_up(a.lo, a.lo, s));
    float m = mpr__lmax(-a.lo, a.hi);
    return mpr_iv_make(0.0f, mpr__mul_up(m, m, s));
}

MPR_HD mpr_iv mpr__iv_sqrt(mpr_iv a, int s) {
    if (a.lo < 0.0f) return mpr_iv_full();     /* NaN somewhere (or full) */
    return mpr_iv_make(mpr__sqrt_dn(a.lo, s), mpr__sqrt_up(a.hi, s));
}

MPR_HD mpr_iv mpr__iv_sin(mpr_iv a, int s) {
    if (a.lo == -MPR_INF || a.hi == MPR_INF) return mpr_iv_full();
    if (fabs(a.lo) > 1e4f || fabs(a.hi) > 1e4f || a.hi - a.lo >= 6.283f)
        return mpr_iv_make(-1.0f, 1.0f);
    float p = mpr_pt_sin(a.lo), q = mpr_pt_sin(a.hi);
    float lo = mpr__fn_dn(mpr__lmin(p, q), s, MPR_TRANS_ULPS);
    float hi = mpr__fn_up(mpr__lmax(p, q), s, MPR_TRANS_ULPS);
    if (mpr__hits_lattice(a.lo, a.hi, 0.5f * MPR_PI_F, 2.0f * MPR_PI_F)) hi = 1.0f;
    if (mpr__hits_lattice(a.lo, a.hi, -0.5f * MPR_PI_F, 2.0f * MPR_PI_F)) lo = -1.0f;
    return mpr_iv_make(mpr__lmax(lo, -1.0f), mpr__lmin(hi, 1.0f));
}

MPR_HD mpr_iv mpr__iv_cos(mpr_iv a, int s) {
    if (a.lo == -MPR_INF || a.hi == MPR_INF) return mpr_iv_full();
    if (fabs(a.lo) > 1e4f || fabs(a.hi) > 1e4f || a.hi - a.lo >= 6.283f)
        return mpr_iv_make(-1.0f, 1.0f);
    float p = mpr_pt_cos(a.lo), q = mpr_pt_cos(a.hi);
    float lo = mpr__fn_dn(mpr__lmin(p, q), s, MPR_TRANS_ULPS);
    float hi = mpr__fn_up(mpr__lmax(p, q), s, MPR_TRANS_ULPS);
    if (mpr__hits_lattice(a.lo, a.hi, 0.0f, 2.0f * MPR_PI_F)) hi = 1.0f;
    if (mpr__hits_lattice(a.lo, a.hi, MPR_PI_F, 2.0f * MPR_PI_F)) lo = -1.0f;
    return mpr_iv_make(mpr__lmax(lo, -1.0f), mpr__lmin(hi, 1.0f));
}

MPR_HD mpr_iv mpr__iv_tan(mpr_iv a, int s) {
    if (a.lo == -MPR_INF || a.hi == MPR_INF) return mpr_iv_full();
    if (fabs(a.lo) > 1e4f || fabs(a.hi) > 1e4f || a.hi - a.lo >= 3.1415f)
        return mpr_iv_full();
    if (mpr__hits_lattice(a.lo, a.hi, 0.5f * MPR_PI_F, MPR_PI_F)) return mpr_iv_full();
    return mpr_iv_make(mpr__fn_dn(mpr_pt_tan(a.lo), s, MPR_TRANS_ULPS),
                       mpr__fn_up(mpr_pt_tan(a.hi), s, MPR_TRANS_ULPS));
}

MPR_HD mpr_iv mpr__iv_asin(mpr_iv a, int s) {
    if (a.lo < -1.0f || a.hi > 1.0f) return mpr_iv_full();
    float lo = mpr__fn_dn(mpr_pt_asin(a.lo), s, MPR_TRANS_ULPS);
    float hi = mpr__fn_up(mpr_pt_asin(a.hi), s, MPR_TRANS_ULPS);
    return mpr_iv_make(mpr__lmax(lo, -MPR_HALFPI_UP), mpr__lmin(hi, MPR_HALFPI_UP));
}

MPR_HD mpr_iv mpr__iv_acos(mpr_iv a, int s) {
    if (a.lo < -1.0f || a.hi > 1.0f) return mpr_iv_full();
    float lo = mpr__fn_dn(mpr_pt_acos(a.hi), s, MPR_TRANS_ULPS);
    float hi = mpr__fn_up(mpr_pt_acos(a.lo), s, MPR_TRANS_ULPS);
    return mpr_iv_make(mpr__lmax(lo, 0.0f), mpr__lmin(hi, MPR_PI_UP));
}

MPR_HD mpr_iv mpr__iv_atan(mpr_iv a, int s) {
    if (mpr_iv_is_full(a)) return a;
    float lo = mpr__fn_dn(mpr_pt_atan(a.lo), s, MPR_TRANS_ULPS);
    float hi = mpr__fn_up(mpr_pt_atan(a.hi), s, MPR_TRANS_ULPS);
    return mpr_iv_make(mpr__lmax(lo, -MPR_HALFPI_UP), mpr__lmin(hi, MPR_HALFPI_UP));
}

MPR_HD mpr_iv mpr__iv_exp(mpr_iv a, int s) {
    if (mpr_iv_is_full(a)) return a;
    float lo = mpr__fn_dn(mpr_pt_exp(a.lo), s, MPR_TRANS_ULPS);
    float hi = mpr__fn_up(mpr_pt_exp(a.hi), s, MPR_TRANS_ULPS);
    return mpr_iv_make(mpr__lmax(lo, 0.0f), hi);
}

MPR_HD mpr_iv mpr__iv_log(mpr_iv a, int s) {
    if (a.lo < 0.0f) return mpr_iv_full();
    float lo = a.lo == 0.0f ? -MPR_INF : mpr__fn_dn(mpr_pt_log(a.lo), s, MPR_TRANS_ULPS);
    float hi = a.hi == 0.0f ? -MPR_INF : mpr__fn_up(mpr_pt_log(a.hi), s, MPR_TRANS_ULPS);
    return mpr_iv_make(lo, hi);
}

MPR_HD mpr_iv mpr__iv_add(mpr_iv a, mpr_iv b, int s) {
    return mpr_iv_norm(mpr_iv_make(mpr__add_dn(a.lo, b.lo, s), mpr__add_up(a.hi, b.hi, s)));
}

MPR_HD mpr_iv mpr__iv_sub(mpr_iv a, mpr_iv b, int s) {
    return mpr_iv_norm(mpr_iv_make(mpr__sub_dn(a.lo, b.hi, s), mpr__sub_up(a.hi, b.lo, s)));
}

MPR_HD mpr_iv mpr__iv_mul(mpr_iv a, mpr_iv b, int s) {
    if (mpr_iv_is_full(a) || mpr_iv_is_full(b)) return mpr_iv_full();
    float l1 = mpr__mul_dn(a.lo, b.lo, s), l2 = mpr__mul_dn(a.lo, b.hi, s);
    float l3 = mpr__mul_dn(a.hi, b.lo, s), l4 = mpr__mul_dn(a.hi, b.hi, s);
    float h1 = mpr__mul_up(a.lo, b.lo, s), h2 = mpr__mul_up(a.lo, b.hi, s);
    float h3 = mpr__mul_up(a.hi, b.lo, s), h4 = mpr__mul_up(a.hi, b.hi, s);
    /* 0 * Inf at a corner gives NaN: unknown. */
    if (l1 != l1 || l2 != l2 || l3 != l3 || l4 != l4) return mpr_iv_full();
    return mpr_iv_make(mpr__lmin(mpr__lmin(l1, l2), mpr__lmin(l3, l4)),
                       mpr__lmax(mpr__lmax(h1, h2), mpr__lmax(h3, h4)));
}

MPR_HD mpr_iv mpr__iv_div(mpr_iv a, mpr_iv b, int s) {
    if (mpr_iv_is_full(a) || mpr_iv_is_full(b)) return mpr_iv_full();
    if (b.lo <= 0.0f && b.hi >= 0.0f) return mpr_iv_full();
    float l1 = mpr__div_dn(a.lo, b.lo, s), l2 = mpr__div_dn(a.lo, b.hi, s);
    float l3 = mpr__div_dn(a.hi, b.lo, s), l4 = mpr__div_dn(a.hi, b.hi, s);
    float h1 = mpr__div_up(a.lo, b.lo, s), h2 = mpr__div_up(a.lo, b.hi, s);
    float h3 = mpr__div_up(a.hi, b.lo, s), h4 = mpr__div_up(a.hi, b.hi, s);
    if (l1 != l1 || l2 != l2 || l3 != l3 || l4 != l4) return mpr_iv_full();  /* Inf / Inf */
    return mpr_iv_make(mpr__lmin(mpr__lmin(l1, l2), mpr__lmin(l3, l4)),
                       mpr__lmax(mpr__lmax(h1, h2), mpr__lmax(h3, h4)));
}

/* min/max also report which operand always wins (MPR_CHOICE_* values:
 * 0 both, 1 a, 2 b). fmin ignores NaN, so a full operand never wins alone
 * and the other bounds the result. */
MPR_HD mpr_iv mpr__iv_min(mpr_iv a, mpr_iv b, int s, MPR_PRIVATE int *choice) {
    (void)s;
    if (a.hi < b.lo) { *choice = 1; return a; }
    if (b.hi < a.lo) { *choice = 2; return b; }
    *choice = 0;
    return mpr_iv_make(mpr__lmin(a.lo, b.lo), mpr__lmin(a.hi, b.hi));
}

MPR_HD mpr_iv mpr__iv_max(mpr_iv a, mpr_iv b, int s, MPR_PRIVATE int *choice) {
    (void)s;
    if (a.lo > b.hi) { *choice = 1; return a; }
    if (b.lo > a.hi) { *choice = 2; return b; }
    *choice = 0;
    return mpr_iv_make(mpr__lmax(a.lo, b.lo), mpr__lmax(a.hi, b.hi));
}

/* atan2(a, b) = the angle of the point (x = b, y = a). */
MPR_HD mpr_iv mpr__iv_atan2(mpr_iv a, mpr_iv b, int s) {
    if (mpr_iv_is_full(a) || mpr_iv_is_full(b)) return mpr_iv_full();
    if (b.lo <= 0.0f && a.lo <= 0.0f && a.hi >= 0.0f)      /* origin or cut */
        return mpr_iv_make(-MPR_PI_UP, MPR_PI_UP);
    float c1 = mpr_pt_atan2(a.lo, b.lo), c2 = mpr_pt_atan2(a.lo, b.hi);
    float c3 = mpr_pt_atan2(a.hi, b.lo), c4 = mpr_pt_atan2(a.hi, b.hi);
    float lo = mpr__lmin(mpr__lmin(c1, c2), mpr__lmin(c3, c4));
    float hi = mpr__lmax(mpr__lmax(c1, c2), mpr__lmax(c3, c4));
    lo = mpr__fn_dn(lo, s, MPR_TRANS_ULPS);
    hi = mpr__fn_up(hi, s, MPR_TRANS_ULPS);
    return mpr_iv_make(mpr__lmax(lo, -MPR_PI_UP), mpr__lmin(hi, MPR_PI_UP));
}

MPR_HD mpr_iv mpr__iv_pow(mpr_iv a, mpr_iv b, int s) {
    if (mpr_iv_is_full(a) || mpr_iv_is_full(b)) return mpr_iv_full();
    if (b.lo == b.hi && b.lo == floor(b.lo) && fabs(b.lo) < 16777216.0f) {
        /* An exact integer exponent: defined for negative bases too. */
        float n = b.lo;
        if (n == 0.0f) return mpr_iv_make(1.0f, 1.0f);
        int odd = fmod(n, 2.0f) != 0.0f;
        if (n < 0.0f && a.lo <= 0.0f && a.hi >= 0.0f) return mpr_iv_full();
        float p = mpr_pt_pow(a.lo, n), q = mpr_pt_pow(a.hi, n);
        float lo, hi;
        if (odd || a.lo >= 0.0f || a.hi <= 0.0f) {
            lo = mpr__lmin(p, q); hi = mpr__lmax(p, q);
        } else {                                   /* even power across 0 */
            lo = 0.0f; hi = mpr__lmax(p, q);
        }
        lo = mpr__fn_dn(lo, s, MPR_POW_ULPS);
        hi = mpr__fn_up(hi, s, MPR_POW_ULPS);
        if (!odd) lo = mpr__lmax(lo, 0.0f);
        return mpr_iv_norm(mpr_iv_make(lo, hi));
    }
    if (a.lo < 0.0f) return mpr_iv_full();          /* NaN for some points */
    /* For a >= 0, pow is monotone in each argument: corners bound it. */
    float c1 = mpr_pt_pow(a.lo, b.lo), c2 = mpr_pt_pow(a.lo, b.hi);
    float c3 = mpr_pt_pow(a.hi, b.lo), c4 = mpr_pt_pow(a.hi, b.hi);
    float lo = mpr__lmin(mpr__lmin(c1, c2), mpr__lmin(c3, c4));
    float hi = mpr__lmax(mpr__lmax(c1, c2), mpr__lmax(c3, c4));
    lo = mpr__lmax(mpr__fn_dn(lo, s, MPR_POW_ULPS), 0.0f);
    hi = mpr__fn_up(hi, s, MPR_POW_ULPS);
    return mpr_iv_norm(mpr_iv_make(lo, hi));
}

MPR_HD mpr_iv mpr__iv_mod(mpr_iv a, mpr_iv b, int s) {
    if (mpr_iv_is_full(a) || mpr_iv_is_full(b)) return mpr_iv_full();
    if (a.lo == -MPR_INF || a.hi == MPR_INF) return mpr_iv_full();   /* fmod(Inf) */
    if (b.lo == -MPR_INF || b.hi == MPR_INF) return mpr_iv_full();
    if (b.lo <= 0.0f && b.hi >= 0.0f) return mpr_iv_full();
    if (b.lo == b.hi && b.lo > 0.0f && a.hi - a.lo < b.lo) {
        float p = mpr_pt_mod(a.lo, b.lo), q = mpr_pt_mod(a.hi, b.lo);
        if (p <= q)       /* no wrap inside [a.lo, a.hi] (see README) */
            return mpr_iv_make(mpr__lmax(mpr__fn_dn(p, s, 1), 0.0f),
                               mpr__lmin(mpr__fn_up(q, s, 1), b.lo));
    }
    if (b.lo > 0.0f) return mpr_iv_make(0.0f, b.hi);
    return mpr_iv_make(b.lo, 0.0f);
}

MPR_HD mpr_iv mpr__iv_copy(mpr_iv a, int s) { (void)s; return a; }

/* Sound and fast entry points. */
#define MPR__IV_PAIR1(op)                                                        \
    MPR_HD mpr_iv mpr_iv_##op(mpr_iv a) { return mpr__iv_##op(a, 1); }           \
    MPR_HD mpr_iv mpr_ivf_##op(mpr_iv a) { return mpr__iv_##op(a, 0); }
#define MPR__IV_PAIR2(op)                                                        \
    MPR_HD mpr_iv mpr_iv_##op(mpr_iv a, mpr_iv b) { return mpr__iv_##op(a, b, 1); } \
    MPR_HD mpr_iv mpr_ivf_##op(mpr_iv a, mpr_iv b) { return mpr__iv_##op(a, b, 0); }
MPR__IV_PAIR1(neg) MPR__IV_PAIR1(abs) MPR__IV_PAIR1(square) MPR__IV_PAIR1(sqrt)
MPR__IV_PAIR1(sin) MPR__IV_PAIR1(cos) MPR__IV_PAIR1(tan) MPR__IV_PAIR1(asin)
MPR__IV_PAIR1(acos) MPR__IV_PAIR1(atan) MPR__IV_PAIR1(exp) MPR__IV_PAIR1(log)
MPR__IV_PAIR1(copy)
MPR__IV_PAIR2(add) MPR__IV_PAIR2(sub) MPR__IV_PAIR2(mul) MPR__IV_PAIR2(div)
MPR__IV_PAIR2(atan2) MPR__IV_PAIR2(pow) MPR__IV_PAIR2(mod)
MPR_HD mpr_iv mpr_iv_min(mpr_iv a, mpr_iv b, MPR_PRIVATE int *c) { return mpr__iv_min(a, b, 1, c); }
MPR_HD mpr_iv mpr_iv_max(mpr_iv a, mpr_iv b, MPR_PRIVATE int *c) { return mpr__iv_max(a, b, 1, c); }
MPR_HD mpr_iv mpr_ivf_min(mpr_iv a, mpr_iv b, MPR_PRIVATE int *c) { return mpr__iv_min(a, b, 0, c); }
MPR_HD mpr_iv mpr_ivf_max(mpr_iv a, mpr_iv b, MPR_PRIVATE int *c) { return mpr__iv_max(a, b, 0, c); }

/* Generic dispatch by opcode (numbers from mpr.h's MPR_OPCODES). */
MPR_HD mpr_iv mpr__iv_op(int op, mpr_iv a, mpr_iv b, int s, MPR_PRIVATE int *choice) {
    switch (op) {
    case 10: return mpr__iv_neg(a, s);
    case 11: return mpr__iv_abs(a, s);
    case 12: return mpr__iv_square(a, s);
    case 13: return mpr__iv_sqrt(a, s);
    case 14: return mpr__iv_sin(a, s);
    case 15: return mpr__iv_cos(a, s);
    case 16: return mpr__iv_tan(a, s);
    case 17: return mpr__iv_asin(a, s);
    case 18: return mpr__iv_acos(a, s);
    case 19: return mpr__iv_atan(a, s);
    case 20: return mpr__iv_exp(a, s);
    case 21: return mpr__iv_log(a, s);
    case 30: return a;
    case 40: return mpr__iv_add(a, b, s);
    case 41: return mpr__iv_sub(a, b, s);
    case 42: return mpr__iv_mul(a, b, s);
    case 43: return mpr__iv_div(a, b, s);
    case 44: return mpr__iv_min(a, b, s, choice);
    case 45: return mpr__iv_max(a, b, s, choice);
    case 46: return mpr__iv_atan2(a, b, s);
    case 47: return mpr__iv_pow(a, b, s);
    case 48: return mpr__iv_mod(a, b, s);
    default: return mpr_iv_full();
    }
}

MPR_HD float mpr__pt_op(int op, float a, float b) {
    switch (op) {
    case 10: return mpr_pt_neg(a);
    case 11: return mpr_pt_abs(a);
    case 12: return mpr_pt_square(a);
    case 13: return mpr_pt_sqrt(a);
    case 14: return mpr_pt_sin(a);
    case 15: return mpr_pt_cos(a);
    case 16: return mpr_pt_tan(a);
    case 17: return mpr_pt_asin(a);
    case 18: return mpr_pt_acos(a);
    case 19: return mpr_pt_atan(a);
    case 20: return mpr_pt_exp(a);
    case 21: return mpr_pt_log(a);
    case 30: return a;
    case 40: return mpr_pt_add(a, b);
    case 41: return mpr_pt_sub(a, b);
    case 42: return mpr_pt_mul(a, b);
    case 43: return mpr_pt_div(a, b);
    case 44: return mpr_pt_min(a, b);
    case 45: return mpr_pt_max(a, b);
    case 46: return mpr_pt_atan2(a, b);
    case 47: return mpr_pt_pow(a, b);
    case 48: return mpr_pt_mod(a, b);
    default: return a - a + (0.0f / 0.0f);
    }
}

/* ---- forward-mode derivatives -------------------------------------- */

MPR_HD mpr_dv mpr__dv(float v, float dx, float dy, float dz) {
    mpr_dv r; r.v = v; r.dx = dx; r.dy = dy; r.dz = dz; return r;
}
MPR_HD mpr_dv mpr__dv_scale(mpr_dv a, float v, float k) {
    return mpr__dv(v, a.dx * k, a.dy * k, a.dz * k);
}

MPR_HD mpr_dv mpr__dv_op(int op, mpr_dv a, mpr_dv b) {
    float v;
    switch (op) {
    case 10: return mpr__dv(-a.v, -a.dx, -a.dy, -a.dz);
    case 11: return mpr__dv_scale(a, fabs(a.v), a.v < 0.0f ? -1.0f : 1.0f);
    case 12: return mpr__dv_scale(a, a.v * a.v, 2.0f * a.v);
    case 13: v = mpr_pt_sqrt(a.v); return mpr__dv_scale(a, v, 0.5f / v);
    case 14: return mpr__dv_scale(a, mpr_pt_sin(a.v), mpr_pt_cos(a.v));
    case 15: return mpr__dv_scale(a, mpr_pt_cos(a.v), -mpr_pt_sin(a.v));
    case 16: v = mpr_pt_tan(a.v); return mpr__dv_scale(a, v, 1.0f + v * v);
    case 17: return mpr__dv_scale(a, mpr_pt_asin(a.v), 1.0f / mpr_pt_sqrt(1.0f - a.v * a.v));
    case 18: return mpr__dv_scale(a, mpr_pt_acos(a.v), -1.0f / mpr_pt_sqrt(1.0f - a.v * a.v));
    case 19: return mpr__dv_scale(a, mpr_pt_atan(a.v), 1.0f / (1.0f + a.v * a.v));
    case 20: v = mpr_pt_exp(a.v); return mpr__dv_scale(a, v, v);
    case 21: return mpr__dv_scale(a, mpr_pt_log(a.v), 1.0f / a.v);
    case 30: return a;
    case 40: return mpr__dv(a.v + b.v, a.dx + b.dx, a.dy + b.dy, a.dz + b.dz);
    case 41: return mpr__dv(a.v - b.v, a.dx - b.dx, a.dy - b.dy, a.dz - b.dz);
    case 42: return mpr__dv(a.v * b.v, a.dx * b.v + a.v * b.dx,
                            a.dy * b.v + a.v * b.dy, a.dz * b.v + a.v * b.dz);
    case 43: {
        float q = a.v / b.v, ib = 1.0f / b.v;
        return mpr__dv(q, (a.dx - q * b.dx) * ib, (a.dy - q * b.dy) * ib,
                       (a.dz - q * b.dz) * ib);
    }
    /* The branch taken by the value decides the derivative, as fmin does. */
    case 44: return (a.v < b.v || b.v != b.v) ? a : b;
    case 45: return (a.v > b.v || b.v != b.v) ? a : b;
    case 46: {   /* d atan2(y, x) = (x dy - y dx) / (x^2 + y^2) */
        float d = a.v * a.v + b.v * b.v, id = 1.0f / d;
        return mpr__dv(mpr_pt_atan2(a.v, b.v),
                       (b.v * a.dx - a.v * b.dx) * id, (b.v * a.dy - a.v * b.dy) * id,
                       (b.v * a.dz - a.v * b.dz) * id);
    }
    case 47: {   /* d a^b = b a^(b-1) da + a^b ln(a) db */
        v = mpr_pt_pow(a.v, b.v);
        float ka = b.v * mpr_pt_pow(a.v, b.v - 1.0f);
        float kb = (b.dx == 0.0f && b.dy == 0.0f && b.dz == 0.0f) ? 0.0f : v * mpr_pt_log(a.v);
        return mpr__dv(v, ka * a.dx + kb * b.dx, ka * a.dy + kb * b.dy, ka * a.dz + kb * b.dz);
    }
    case 48: {
        float k = floor(a.v / b.v);
        return mpr__dv(mpr_pt_mod(a.v, b.v), a.dx - k * b.dx, a.dy - k * b.dy, a.dz - k * b.dz);
    }
    default: return mpr__dv(0.0f / 0.0f, 0.0f, 0.0f, 0.0f);
    }
}

/* A unit normal from a gradient; (0, 0, 1) when the gradient is zero,
 * infinite or NaN, so images never hold NaN. */
MPR_HD void mpr__normal(float gx, float gy, float gz, MPR_PRIVATE float *n) {
    float l2 = gx * gx + gy * gy + gz * gz;
    if (!(l2 > 0.0f) || l2 == MPR_INF || gx != gx || gy != gy || gz != gz) {
        /* Try a rescaled gradient before giving up (huge components). */
        float m = mpr__lmax(mpr__lmax(fabs(gx), fabs(gy)), fabs(gz));
        if (m > 0.0f && m < MPR_INF) {
            gx /= m; gy /= m; gz /= m;
            l2 = gx * gx + gy * gy + gz * gz;
        } else {
            l2 = 0.0f;
        }
        if (!(l2 > 0.0f) || l2 != l2) { n[0] = 0.0f; n[1] = 0.0f; n[2] = 1.0f; return; }
    }
    float il = 1.0f / sqrt(l2);
    n[0] = gx * il; n[1] = gy * il; n[2] = gz * il;
}

#endif /* MPR_MATH_RULES_H */
