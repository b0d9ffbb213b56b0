/*
 * mpr-math-real.inc - the op rules, written once for any real type.
 *
 * Included by mpr-math-rules.h (only) with these macros set: MPR_R (the
 * real type), MPR_IVT / MPR_DVT (interval and dual types), MPR_N(x) (name
 * of an internal function), MPR_PT(x) (name of a point rule), MPR_IVF(x)
 * (interval helpers), MPR_K(c) (a literal), MPR_RDENORM, MPR_RMAX,
 * MPR_RSTEPCLAMP, MPR__STEP_K(k), MPR_RPI, MPR_RPI_UP, MPR_RHALFPI_UP and
 * MPR_CU(x) (CUDA's directed-rounding intrinsics). The float instance
 * gives the names the backends use (mpr_pt_add, mpr__iv_add, ...); the
 * double instance prefixes them with d (mpr_dpt_add, mpr__d_iv_add, ...).
 * No include guard: it is meant to be included once per type, and it
 * undefines its parameters at its end.
 */

MPR_HD MPR_IVT MPR_IVF(make)(MPR_R lo, MPR_R hi) { MPR_IVT r; r.lo = lo; r.hi = hi; return r; }
MPR_HD MPR_IVT MPR_IVF(full)(void) { return MPR_IVF(make)(-MPR_INF, MPR_INF); }
MPR_HD int MPR_IVF(is_full)(MPR_IVT a) { return a.lo == -MPR_INF && a.hi == MPR_INF; }
/* Any NaN bound means "unknown". */
MPR_HD MPR_IVT MPR_IVF(norm)(MPR_IVT a) {
    if (a.lo != a.lo || a.hi != a.hi) return MPR_IVF(full)();
    return a;
}

MPR_HD MPR_R MPR_N(min)(MPR_R a, MPR_R b) { return (a < b || b != b) ? a : b; }
MPR_HD MPR_R MPR_N(max)(MPR_R a, MPR_R b) { return (a > b || b != b) ? a : b; }
/* Plain comparisons for interval bounds, which are never NaN. */
MPR_HD MPR_R MPR_N(lmin)(MPR_R a, MPR_R b) { return a < b ? a : b; }
MPR_HD MPR_R MPR_N(lmax)(MPR_R a, MPR_R b) { return a > b ? a : b; }

/* ---- point rules --------------------------------------------------- */

MPR_HD MPR_R MPR_PT(neg)(MPR_R a)    { return -a; }
MPR_HD MPR_R MPR_PT(abs)(MPR_R a)    { return fabs(a); }
MPR_HD MPR_R MPR_PT(square)(MPR_R a) { return a * a; }
MPR_HD MPR_R MPR_PT(sqrt)(MPR_R a)   { return sqrt(a); }
MPR_HD MPR_R MPR_PT(sin)(MPR_R a)    { return sin(a); }
MPR_HD MPR_R MPR_PT(cos)(MPR_R a)    { return cos(a); }
MPR_HD MPR_R MPR_PT(tan)(MPR_R a)    { return tan(a); }
MPR_HD MPR_R MPR_PT(asin)(MPR_R a)   { return asin(a); }
MPR_HD MPR_R MPR_PT(acos)(MPR_R a)   { return acos(a); }
MPR_HD MPR_R MPR_PT(atan)(MPR_R a)   { return atan(a); }
MPR_HD MPR_R MPR_PT(exp)(MPR_R a)    { return exp(a); }
MPR_HD MPR_R MPR_PT(log)(MPR_R a)    { return log(a); }
MPR_HD MPR_R MPR_PT(copy)(MPR_R a)   { return a; }
MPR_HD MPR_R MPR_PT(add)(MPR_R a, MPR_R b) { return a + b; }
MPR_HD MPR_R MPR_PT(sub)(MPR_R a, MPR_R b) { return a - b; }
MPR_HD MPR_R MPR_PT(mul)(MPR_R a, MPR_R b) { return a * b; }
MPR_HD MPR_R MPR_PT(div)(MPR_R a, MPR_R b) { return a / b; }
MPR_HD MPR_R MPR_PT(min)(MPR_R a, MPR_R b) { return MPR_N(min)(a, b); }
MPR_HD MPR_R MPR_PT(max)(MPR_R a, MPR_R b) { return MPR_N(max)(a, b); }
MPR_HD MPR_R MPR_PT(atan2)(MPR_R a, MPR_R b) { return atan2(a, b); }
MPR_HD MPR_R MPR_PT(pow)(MPR_R a, MPR_R b) { return pow(a, b); }
MPR_HD MPR_R MPR_PT(mod)(MPR_R a, MPR_R b) {
    MPR_R r = fmod(a, b);
    if (r != MPR_K(0.0) && ((r < MPR_K(0.0)) != (b < MPR_K(0.0)))) r += b;
    return r;
}

/* ---- directed rounding ------------------------------------------- */

/* Outward steps without branches: |r| * 2^-22 is at least two ulps of a
 * normal r, and the added denormal covers subnormal results, so r - d
 * rounded to nearest lies below r by more than the half ulp that a
 * correctly rounded operation can be off. The clamp keeps Inf finite-free
 * (Inf - d = Inf). k-ulp variants scale the step for library functions. */
MPR_HD MPR_R MPR_N(step)(MPR_R r, MPR_R rel, MPR_R k) {
    return MPR_N(lmin)(fabs(r) * rel, MPR_RSTEPCLAMP) + k * MPR_RDENORM;
}
/* An overflowed bound (lower +Inf, upper -Inf) steps back to the largest
 * finite MPR_R: the real value is beyond it, the MPR_R result is Inf. */
/* (Argument order matters: a NaN in the second argument passes through.) */
MPR_HD MPR_R MPR_N(wdn)(MPR_R r) { return MPR_N(lmin)(MPR_RMAX, r - MPR_N(step)(r, MPR__STEP_K(2), MPR_K(1.0))); }
MPR_HD MPR_R MPR_N(wup)(MPR_R r) { return MPR_N(lmax)(-MPR_RMAX, r + MPR_N(step)(r, MPR__STEP_K(2), MPR_K(1.0))); }

MPR_HD MPR_R MPR_N(add_dn)(MPR_R a, MPR_R b, int s) {
#if defined(__CUDA_ARCH__)
    return s ? MPR_CU(add_rd)(a, b) : a + b;
#else
    MPR_R r = a + b;              /* a zero sum is exact in IEEE arithmetic */
    return (s && r != MPR_K(0.0)) ? MPR_N(wdn)(r) : r;
#endif
}
MPR_HD MPR_R MPR_N(add_up)(MPR_R a, MPR_R b, int s) {
#if defined(__CUDA_ARCH__)
    return s ? MPR_CU(add_ru)(a, b) : a + b;
#else
    MPR_R r = a + b;
    return (s && r != MPR_K(0.0)) ? MPR_N(wup)(r) : r;
#endif
}
MPR_HD MPR_R MPR_N(sub_dn)(MPR_R a, MPR_R b, int s) { return MPR_N(add_dn)(a, -b, s); }
MPR_HD MPR_R MPR_N(sub_up)(MPR_R a, MPR_R b, int s) { return MPR_N(add_up)(a, -b, s); }

/* A zero product or quotient of non-zero operands is an underflow whose
 * sign is that of the true value, so only one side needs a step. */
MPR_HD MPR_R MPR_N(mul_dn)(MPR_R a, MPR_R b, int s) {
#if defined(__CUDA_ARCH__)
    return s ? MPR_CU(mul_rd)(a, b) : a * b;
#else
    MPR_R r = a * b;
    if (!s) return r;
    if (r == MPR_K(0.0)) return (a == MPR_K(0.0) || b == MPR_K(0.0) || !signbit(r)) ? r : -MPR_RDENORM;
    return MPR_N(wdn)(r);
#endif
}
MPR_HD MPR_R MPR_N(mul_up)(MPR_R a, MPR_R b, int s) {
#if defined(__CUDA_ARCH__)
    return s ? MPR_CU(mul_ru)(a, b) : a * b;
#else
    MPR_R r = a * b;
    if (!s) return r;
    if (r == MPR_K(0.0)) return (a == MPR_K(0.0) || b == MPR_K(0.0) || signbit(r)) ? r : MPR_RDENORM;
    return MPR_N(wup)(r);
#endif
}
MPR_HD MPR_R MPR_N(div_dn)(MPR_R a, MPR_R b, int s) {
#if defined(__CUDA_ARCH__)
    return s ? MPR_CU(div_rd)(a, b) : a / b;
#else
    MPR_R r = a / b;
    if (!s) return r;
    if (r == MPR_K(0.0)) return (a == MPR_K(0.0) || !signbit(r)) ? r : -MPR_RDENORM;
    return MPR_N(wdn)(r);
#endif
}
MPR_HD MPR_R MPR_N(div_up)(MPR_R a, MPR_R b, int s) {
#if defined(__CUDA_ARCH__)
    return s ? MPR_CU(div_ru)(a, b) : a / b;
#else
    MPR_R r = a / b;
    if (!s) return r;
    if (r == MPR_K(0.0)) return (a == MPR_K(0.0) || signbit(r)) ? r : MPR_RDENORM;
    return MPR_N(wup)(r);
#endif
}
MPR_HD MPR_R MPR_N(sqrt_dn)(MPR_R a, int s) {
#if defined(__CUDA_ARCH__)
    return s ? MPR_CU(sqrt_rd)(a) : sqrt(a);
#else
    MPR_R r = MPR_PT(sqrt)(a);
    return (s && r != MPR_K(0.0)) ? MPR_N(wdn)(r) : r;   /* sqrt(x) == 0 iff x == 0 */
#endif
}
MPR_HD MPR_R MPR_N(sqrt_up)(MPR_R a, int s) {
#if defined(__CUDA_ARCH__)
    return s ? MPR_CU(sqrt_ru)(a) : sqrt(a);
#else
    MPR_R r = MPR_PT(sqrt)(a);
    return (s && r != MPR_K(0.0)) ? MPR_N(wup)(r) : r;
#endif
}
/* Bounds from a library function with at most `k` ulps of error. */
MPR_HD MPR_R MPR_N(fn_dn)(MPR_R r, int s, int k) {
    return s ? MPR_N(lmin)(MPR_RMAX, r - MPR_N(step)(r, MPR__STEP_K(k + 1), (MPR_R)k)) : r;
}
MPR_HD MPR_R MPR_N(fn_up)(MPR_R r, int s, int k) {
    return s ? MPR_N(lmax)(-MPR_RMAX, r + MPR_N(step)(r, MPR__STEP_K(k + 1), (MPR_R)k)) : r;
}

/* Does [t(lo), t(hi)] possibly contain an integer, where t(x) = (x - off) /
 * period? Errs on the side of yes, which only widens intervals. */
MPR_HD int MPR_N(hits_lattice)(MPR_R lo, MPR_R hi, MPR_R off, MPR_R period) {
    MPR_R m = MPR_N(lmax)(fabs(lo), fabs(hi));
    MPR_R eps = MPR_K(1e-4) + MPR_K(4e-7) * m;
    MPR_R tl = (lo - off) / period - eps;
    MPR_R th = (hi - off) / period + eps;
    return ceil(tl) <= floor(th);
}

/* ---- interval rules ------------------------------------------------ */

MPR_HD MPR_IVT MPR_N(iv_neg)(MPR_IVT a, int s) { (void)s; return MPR_IVF(make)(-a.hi, -a.lo); }

MPR_HD MPR_IVT MPR_N(iv_abs)(MPR_IVT a, int s) {
    (void)s;
    if (MPR_IVF(is_full)(a)) return a;
    if (a.lo >= MPR_K(0.0)) return a;
    if (a.hi <= MPR_K(0.0)) return MPR_IVF(make)(-a.hi, -a.lo);
    return MPR_IVF(make)(MPR_K(0.0), MPR_N(lmax)(-a.lo, a.hi));
}

MPR_HD MPR_IVT MPR_N(iv_square)(MPR_IVT a, int s) {
    if (MPR_IVF(is_full)(a)) return a;
    if (a.lo >= MPR_K(0.0)) return MPR_IVF(make)(MPR_N(mul_dn)(a.lo, a.lo, s), MPR_N(mul_up)(a.hi, a.hi, s));
    if (a.hi <= MPR_K(0.0)) return MPR_IVF(make)(MPR_N(mul_dn)(a.hi, a.hi, s), MPR_N(mul_up)(a.lo, a.lo, s));
    MPR_R m = MPR_N(lmax)(-a.lo, a.hi);
    return MPR_IVF(make)(MPR_K(0.0), MPR_N(mul_up)(m, m, s));
}

MPR_HD MPR_IVT MPR_N(iv_sqrt)(MPR_IVT a, int s) {
    if (a.lo < MPR_K(0.0)) return MPR_IVF(full)();     /* NaN somewhere (or full) */
    return MPR_IVF(make)(MPR_N(sqrt_dn)(a.lo, s), MPR_N(sqrt_up)(a.hi, s));
}

MPR_HD MPR_IVT MPR_N(iv_sin)(MPR_IVT a, int s) {
    if (a.lo == -MPR_INF || a.hi == MPR_INF) return MPR_IVF(full)();
    if (fabs(a.lo) > MPR_K(1e4) || fabs(a.hi) > MPR_K(1e4) || a.hi - a.lo >= MPR_K(6.283))
        return MPR_IVF(make)(-MPR_K(1.0), MPR_K(1.0));
    MPR_R p = MPR_PT(sin)(a.lo), q = MPR_PT(sin)(a.hi);
    MPR_R lo = MPR_N(fn_dn)(MPR_N(lmin)(p, q), s, MPR_TRANS_ULPS);
    MPR_R hi = MPR_N(fn_up)(MPR_N(lmax)(p, q), s, MPR_TRANS_ULPS);
    if (MPR_N(hits_lattice)(a.lo, a.hi, MPR_K(0.5) * MPR_RPI, MPR_K(2.0) * MPR_RPI)) hi = MPR_K(1.0);
    if (MPR_N(hits_lattice)(a.lo, a.hi, -MPR_K(0.5) * MPR_RPI, MPR_K(2.0) * MPR_RPI)) lo = -MPR_K(1.0);
    return MPR_IVF(make)(MPR_N(lmax)(lo, -MPR_K(1.0)), MPR_N(lmin)(hi, MPR_K(1.0)));
}

MPR_HD MPR_IVT MPR_N(iv_cos)(MPR_IVT a, int s) {
    if (a.lo == -MPR_INF || a.hi == MPR_INF) return MPR_IVF(full)();
    if (fabs(a.lo) > MPR_K(1e4) || fabs(a.hi) > MPR_K(1e4) || a.hi - a.lo >= MPR_K(6.283))
        return MPR_IVF(make)(-MPR_K(1.0), MPR_K(1.0));
    MPR_R p = MPR_PT(cos)(a.lo), q = MPR_PT(cos)(a.hi);
    MPR_R lo = MPR_N(fn_dn)(MPR_N(lmin)(p, q), s, MPR_TRANS_ULPS);
    MPR_R hi = MPR_N(fn_up)(MPR_N(lmax)(p, q), s, MPR_TRANS_ULPS);
    if (MPR_N(hits_lattice)(a.lo, a.hi, MPR_K(0.0), MPR_K(2.0) * MPR_RPI)) hi = MPR_K(1.0);
    if (MPR_N(hits_lattice)(a.lo, a.hi, MPR_RPI, MPR_K(2.0) * MPR_RPI)) lo = -MPR_K(1.0);
    return MPR_IVF(make)(MPR_N(lmax)(lo, -MPR_K(1.0)), MPR_N(lmin)(hi, MPR_K(1.0)));
}

MPR_HD MPR_IVT MPR_N(iv_tan)(MPR_IVT a, int s) {
    if (a.lo == -MPR_INF || a.hi == MPR_INF) return MPR_IVF(full)();
    if (fabs(a.lo) > MPR_K(1e4) || fabs(a.hi) > MPR_K(1e4) || a.hi - a.lo >= MPR_K(3.1415))
        return MPR_IVF(full)();
    if (MPR_N(hits_lattice)(a.lo, a.hi, MPR_K(0.5) * MPR_RPI, MPR_RPI)) return MPR_IVF(full)();
    return MPR_IVF(make)(MPR_N(fn_dn)(MPR_PT(tan)(a.lo), s, MPR_TRANS_ULPS),
                       MPR_N(fn_up)(MPR_PT(tan)(a.hi), s, MPR_TRANS_ULPS));
}

MPR_HD MPR_IVT MPR_N(iv_asin)(MPR_IVT a, int s) {
    if (a.lo < -MPR_K(1.0) || a.hi > MPR_K(1.0)) return MPR_IVF(full)();
    MPR_R lo = MPR_N(fn_dn)(MPR_PT(asin)(a.lo), s, MPR_TRANS_ULPS);
    MPR_R hi = MPR_N(fn_up)(MPR_PT(asin)(a.hi), s, MPR_TRANS_ULPS);
    return MPR_IVF(make)(MPR_N(lmax)(lo, -MPR_RHALFPI_UP), MPR_N(lmin)(hi, MPR_RHALFPI_UP));
}

MPR_HD MPR_IVT MPR_N(iv_acos)(MPR_IVT a, int s) {
    if (a.lo < -MPR_K(1.0) || a.hi > MPR_K(1.0)) return MPR_IVF(full)();
    MPR_R lo = MPR_N(fn_dn)(MPR_PT(acos)(a.hi), s, MPR_TRANS_ULPS);
    MPR_R hi = MPR_N(fn_up)(MPR_PT(acos)(a.lo), s, MPR_TRANS_ULPS);
    return MPR_IVF(make)(MPR_N(lmax)(lo, MPR_K(0.0)), MPR_N(lmin)(hi, MPR_RPI_UP));
}

MPR_HD MPR_IVT MPR_N(iv_atan)(MPR_IVT a, int s) {
    if (MPR_IVF(is_full)(a)) return a;
    MPR_R lo = MPR_N(fn_dn)(MPR_PT(atan)(a.lo), s, MPR_TRANS_ULPS);
    MPR_R hi = MPR_N(fn_up)(MPR_PT(atan)(a.hi), s, MPR_TRANS_ULPS);
    return MPR_IVF(make)(MPR_N(lmax)(lo, -MPR_RHALFPI_UP), MPR_N(lmin)(hi, MPR_RHALFPI_UP));
}

MPR_HD MPR_IVT MPR_N(iv_exp)(MPR_IVT a, int s) {
    if (MPR_IVF(is_full)(a)) return a;
    MPR_R lo = MPR_N(fn_dn)(MPR_PT(exp)(a.lo), s, MPR_TRANS_ULPS);
    MPR_R hi = MPR_N(fn_up)(MPR_PT(exp)(a.hi), s, MPR_TRANS_ULPS);
    return MPR_IVF(make)(MPR_N(lmax)(lo, MPR_K(0.0)), hi);
}

MPR_HD MPR_IVT MPR_N(iv_log)(MPR_IVT a, int s) {
    if (a.lo < MPR_K(0.0)) return MPR_IVF(full)();
    MPR_R lo = a.lo == MPR_K(0.0) ? -MPR_INF : MPR_N(fn_dn)(MPR_PT(log)(a.lo), s, MPR_TRANS_ULPS);
    MPR_R hi = a.hi == MPR_K(0.0) ? -MPR_INF : MPR_N(fn_up)(MPR_PT(log)(a.hi), s, MPR_TRANS_ULPS);
    return MPR_IVF(make)(lo, hi);
}

MPR_HD MPR_IVT MPR_N(iv_add)(MPR_IVT a, MPR_IVT b, int s) {
    return MPR_IVF(norm)(MPR_IVF(make)(MPR_N(add_dn)(a.lo, b.lo, s), MPR_N(add_up)(a.hi, b.hi, s)));
}

MPR_HD MPR_IVT MPR_N(iv_sub)(MPR_IVT a, MPR_IVT b, int s) {
    return MPR_IVF(norm)(MPR_IVF(make)(MPR_N(sub_dn)(a.lo, b.hi, s), MPR_N(sub_up)(a.hi, b.lo, s)));
}

MPR_HD MPR_IVT MPR_N(iv_mul)(MPR_IVT a, MPR_IVT b, int s) {
    if (MPR_IVF(is_full)(a) || MPR_IVF(is_full)(b)) return MPR_IVF(full)();
    MPR_R l1 = MPR_N(mul_dn)(a.lo, b.lo, s), l2 = MPR_N(mul_dn)(a.lo, b.hi, s);
    MPR_R l3 = MPR_N(mul_dn)(a.hi, b.lo, s), l4 = MPR_N(mul_dn)(a.hi, b.hi, s);
    MPR_R h1 = MPR_N(mul_up)(a.lo, b.lo, s), h2 = MPR_N(mul_up)(a.lo, b.hi, s);
    MPR_R h3 = MPR_N(mul_up)(a.hi, b.lo, s), h4 = MPR_N(mul_up)(a.hi, b.hi, s);
    /* 0 * Inf at a corner gives NaN: unknown. */
    if (l1 != l1 || l2 != l2 || l3 != l3 || l4 != l4) return MPR_IVF(full)();
    return MPR_IVF(make)(MPR_N(lmin)(MPR_N(lmin)(l1, l2), MPR_N(lmin)(l3, l4)),
                       MPR_N(lmax)(MPR_N(lmax)(h1, h2), MPR_N(lmax)(h3, h4)));
}

MPR_HD MPR_IVT MPR_N(iv_div)(MPR_IVT a, MPR_IVT b, int s) {
    if (MPR_IVF(is_full)(a) || MPR_IVF(is_full)(b)) return MPR_IVF(full)();
    if (b.lo <= MPR_K(0.0) && b.hi >= MPR_K(0.0)) return MPR_IVF(full)();
    MPR_R l1 = MPR_N(div_dn)(a.lo, b.lo, s), l2 = MPR_N(div_dn)(a.lo, b.hi, s);
    MPR_R l3 = MPR_N(div_dn)(a.hi, b.lo, s), l4 = MPR_N(div_dn)(a.hi, b.hi, s);
    MPR_R h1 = MPR_N(div_up)(a.lo, b.lo, s), h2 = MPR_N(div_up)(a.lo, b.hi, s);
    MPR_R h3 = MPR_N(div_up)(a.hi, b.lo, s), h4 = MPR_N(div_up)(a.hi, b.hi, s);
    if (l1 != l1 || l2 != l2 || l3 != l3 || l4 != l4) return MPR_IVF(full)();  /* Inf / Inf */
    return MPR_IVF(make)(MPR_N(lmin)(MPR_N(lmin)(l1, l2), MPR_N(lmin)(l3, l4)),
                       MPR_N(lmax)(MPR_N(lmax)(h1, h2), MPR_N(lmax)(h3, h4)));
}

/* min/max also report which operand always wins (MPR_CHOICE_* values:
 * 0 both, 1 a, 2 b). fmin ignores NaN, so a full operand never wins alone
 * and the other bounds the result. */
MPR_HD MPR_IVT MPR_N(iv_min)(MPR_IVT a, MPR_IVT b, int s, MPR_PRIVATE int *choice) {
    (void)s;
    if (a.hi < b.lo) { *choice = 1; return a; }
    if (b.hi < a.lo) { *choice = 2; return b; }
    *choice = 0;
    return MPR_IVF(make)(MPR_N(lmin)(a.lo, b.lo), MPR_N(lmin)(a.hi, b.hi));
}

MPR_HD MPR_IVT MPR_N(iv_max)(MPR_IVT a, MPR_IVT b, int s, MPR_PRIVATE int *choice) {
    (void)s;
    if (a.lo > b.hi) { *choice = 1; return a; }
    if (b.lo > a.hi) { *choice = 2; return b; }
    *choice = 0;
    return MPR_IVF(make)(MPR_N(lmax)(a.lo, b.lo), MPR_N(lmax)(a.hi, b.hi));
}

/* atan2(a, b) = the angle of the point (x = b, y = a). */
MPR_HD MPR_IVT MPR_N(iv_atan2)(MPR_IVT a, MPR_IVT b, int s) {
    if (MPR_IVF(is_full)(a) || MPR_IVF(is_full)(b)) return MPR_IVF(full)();
    if (b.lo <= MPR_K(0.0) && a.lo <= MPR_K(0.0) && a.hi >= MPR_K(0.0))      /* origin or cut */
        return MPR_IVF(make)(-MPR_RPI_UP, MPR_RPI_UP);
    MPR_R c1 = MPR_PT(atan2)(a.lo, b.lo), c2 = MPR_PT(atan2)(a.lo, b.hi);
    MPR_R c3 = MPR_PT(atan2)(a.hi, b.lo), c4 = MPR_PT(atan2)(a.hi, b.hi);
    MPR_R lo = MPR_N(lmin)(MPR_N(lmin)(c1, c2), MPR_N(lmin)(c3, c4));
    MPR_R hi = MPR_N(lmax)(MPR_N(lmax)(c1, c2), MPR_N(lmax)(c3, c4));
    lo = MPR_N(fn_dn)(lo, s, MPR_TRANS_ULPS);
    hi = MPR_N(fn_up)(hi, s, MPR_TRANS_ULPS);
    return MPR_IVF(make)(MPR_N(lmax)(lo, -MPR_RPI_UP), MPR_N(lmin)(hi, MPR_RPI_UP));
}

MPR_HD MPR_IVT MPR_N(iv_pow)(MPR_IVT a, MPR_IVT b, int s) {
    if (MPR_IVF(is_full)(a) || MPR_IVF(is_full)(b)) return MPR_IVF(full)();
    if (b.lo == b.hi && b.lo == floor(b.lo) && fabs(b.lo) < MPR_K(16777216.0)) {
        /* An exact integer exponent: defined for negative bases too. */
        MPR_R n = b.lo;
        if (n == MPR_K(0.0)) return MPR_IVF(make)(MPR_K(1.0), MPR_K(1.0));
        int odd = fmod(n, MPR_K(2.0)) != MPR_K(0.0);
        if (n < MPR_K(0.0) && a.lo <= MPR_K(0.0) && a.hi >= MPR_K(0.0)) return MPR_IVF(full)();
        MPR_R p = MPR_PT(pow)(a.lo, n), q = MPR_PT(pow)(a.hi, n);
        MPR_R lo, hi;
        if (odd || a.lo >= MPR_K(0.0) || a.hi <= MPR_K(0.0)) {
            lo = MPR_N(lmin)(p, q); hi = MPR_N(lmax)(p, q);
        } else {                                   /* even power across 0 */
            lo = MPR_K(0.0); hi = MPR_N(lmax)(p, q);
        }
        lo = MPR_N(fn_dn)(lo, s, MPR_POW_ULPS);
        hi = MPR_N(fn_up)(hi, s, MPR_POW_ULPS);
        if (!odd) lo = MPR_N(lmax)(lo, MPR_K(0.0));
        return MPR_IVF(norm)(MPR_IVF(make)(lo, hi));
    }
    if (a.lo < MPR_K(0.0)) return MPR_IVF(full)();          /* NaN for some points */
    /* A base touching 0 (possibly -0) with a negative exponent reaches
     * +Inf and, for odd integer exponents at -0, -Inf. */
    if (a.lo == MPR_K(0.0) && b.lo < MPR_K(0.0)) return MPR_IVF(full)();
    /* For a >= 0, pow is monotone in each argument: corners bound it. */
    MPR_R c1 = MPR_PT(pow)(a.lo, b.lo), c2 = MPR_PT(pow)(a.lo, b.hi);
    MPR_R c3 = MPR_PT(pow)(a.hi, b.lo), c4 = MPR_PT(pow)(a.hi, b.hi);
    MPR_R lo = MPR_N(lmin)(MPR_N(lmin)(c1, c2), MPR_N(lmin)(c3, c4));
    MPR_R hi = MPR_N(lmax)(MPR_N(lmax)(c1, c2), MPR_N(lmax)(c3, c4));
    lo = MPR_N(lmax)(MPR_N(fn_dn)(lo, s, MPR_POW_ULPS), MPR_K(0.0));
    hi = MPR_N(fn_up)(hi, s, MPR_POW_ULPS);
    return MPR_IVF(norm)(MPR_IVF(make)(lo, hi));
}

MPR_HD MPR_IVT MPR_N(iv_mod)(MPR_IVT a, MPR_IVT b, int s) {
    if (MPR_IVF(is_full)(a) || MPR_IVF(is_full)(b)) return MPR_IVF(full)();
    if (a.lo == -MPR_INF || a.hi == MPR_INF) return MPR_IVF(full)();   /* fmod(Inf) */
    if (b.lo == -MPR_INF || b.hi == MPR_INF) return MPR_IVF(full)();
    if (b.lo <= MPR_K(0.0) && b.hi >= MPR_K(0.0)) return MPR_IVF(full)();
    if (b.lo == b.hi && b.lo > MPR_K(0.0) && a.hi - a.lo < b.lo) {
        MPR_R p = MPR_PT(mod)(a.lo, b.lo), q = MPR_PT(mod)(a.hi, b.lo);
        if (p <= q)       /* no wrap inside [a.lo, a.hi] (see README) */
            return MPR_IVF(make)(MPR_N(lmax)(MPR_N(fn_dn)(p, s, 1), MPR_K(0.0)),
                               MPR_N(lmin)(MPR_N(fn_up)(q, s, 1), b.lo));
    }
    if (b.lo > MPR_K(0.0)) return MPR_IVF(make)(MPR_K(0.0), b.hi);
    return MPR_IVF(make)(b.lo, MPR_K(0.0));
}

MPR_HD MPR_IVT MPR_N(iv_copy)(MPR_IVT a, int s) { (void)s; return a; }

/* Generic dispatch by opcode (numbers from mpr.h's MPR_OPCODES). */
MPR_HD MPR_IVT MPR_N(iv_op)(int op, MPR_IVT a, MPR_IVT b, int s, MPR_PRIVATE int *choice) {
    switch (op) {
    case 10: return MPR_N(iv_neg)(a, s);
    case 11: return MPR_N(iv_abs)(a, s);
    case 12: return MPR_N(iv_square)(a, s);
    case 13: return MPR_N(iv_sqrt)(a, s);
    case 14: return MPR_N(iv_sin)(a, s);
    case 15: return MPR_N(iv_cos)(a, s);
    case 16: return MPR_N(iv_tan)(a, s);
    case 17: return MPR_N(iv_asin)(a, s);
    case 18: return MPR_N(iv_acos)(a, s);
    case 19: return MPR_N(iv_atan)(a, s);
    case 20: return MPR_N(iv_exp)(a, s);
    case 21: return MPR_N(iv_log)(a, s);
    case 30: return a;
    case 40: return MPR_N(iv_add)(a, b, s);
    case 41: return MPR_N(iv_sub)(a, b, s);
    case 42: return MPR_N(iv_mul)(a, b, s);
    case 43: return MPR_N(iv_div)(a, b, s);
    case 44: return MPR_N(iv_min)(a, b, s, choice);
    case 45: return MPR_N(iv_max)(a, b, s, choice);
    case 46: return MPR_N(iv_atan2)(a, b, s);
    case 47: return MPR_N(iv_pow)(a, b, s);
    case 48: return MPR_N(iv_mod)(a, b, s);
    default: return MPR_IVF(full)();
    }
}

MPR_HD MPR_R MPR_N(pt_op)(int op, MPR_R a, MPR_R b) {
    switch (op) {
    case 10: return MPR_PT(neg)(a);
    case 11: return MPR_PT(abs)(a);
    case 12: return MPR_PT(square)(a);
    case 13: return MPR_PT(sqrt)(a);
    case 14: return MPR_PT(sin)(a);
    case 15: return MPR_PT(cos)(a);
    case 16: return MPR_PT(tan)(a);
    case 17: return MPR_PT(asin)(a);
    case 18: return MPR_PT(acos)(a);
    case 19: return MPR_PT(atan)(a);
    case 20: return MPR_PT(exp)(a);
    case 21: return MPR_PT(log)(a);
    case 30: return a;
    case 40: return MPR_PT(add)(a, b);
    case 41: return MPR_PT(sub)(a, b);
    case 42: return MPR_PT(mul)(a, b);
    case 43: return MPR_PT(div)(a, b);
    case 44: return MPR_PT(min)(a, b);
    case 45: return MPR_PT(max)(a, b);
    case 46: return MPR_PT(atan2)(a, b);
    case 47: return MPR_PT(pow)(a, b);
    case 48: return MPR_PT(mod)(a, b);
    default: return a - a + (MPR_K(0.0) / MPR_K(0.0));
    }
}

/* ---- forward-mode derivatives -------------------------------------- */

MPR_HD MPR_DVT MPR_N(dv)(MPR_R v, MPR_R dx, MPR_R dy, MPR_R dz) {
    MPR_DVT r; r.v = v; r.dx = dx; r.dy = dy; r.dz = dz; return r;
}
MPR_HD MPR_DVT MPR_N(dv_scale)(MPR_DVT a, MPR_R v, MPR_R k) {
    return MPR_N(dv)(v, a.dx * k, a.dy * k, a.dz * k);
}

MPR_HD MPR_DVT MPR_N(dv_op)(int op, MPR_DVT a, MPR_DVT b) {
    MPR_R v;
    switch (op) {
    case 10: return MPR_N(dv)(-a.v, -a.dx, -a.dy, -a.dz);
    case 11: return MPR_N(dv_scale)(a, fabs(a.v), a.v < MPR_K(0.0) ? -MPR_K(1.0) : MPR_K(1.0));
    case 12: return MPR_N(dv_scale)(a, a.v * a.v, MPR_K(2.0) * a.v);
    case 13: v = MPR_PT(sqrt)(a.v); return MPR_N(dv_scale)(a, v, MPR_K(0.5) / v);
    case 14: return MPR_N(dv_scale)(a, MPR_PT(sin)(a.v), MPR_PT(cos)(a.v));
    case 15: return MPR_N(dv_scale)(a, MPR_PT(cos)(a.v), -MPR_PT(sin)(a.v));
    case 16: v = MPR_PT(tan)(a.v); return MPR_N(dv_scale)(a, v, MPR_K(1.0) + v * v);
    case 17: return MPR_N(dv_scale)(a, MPR_PT(asin)(a.v), MPR_K(1.0) / MPR_PT(sqrt)(MPR_K(1.0) - a.v * a.v));
    case 18: return MPR_N(dv_scale)(a, MPR_PT(acos)(a.v), -MPR_K(1.0) / MPR_PT(sqrt)(MPR_K(1.0) - a.v * a.v));
    case 19: return MPR_N(dv_scale)(a, MPR_PT(atan)(a.v), MPR_K(1.0) / (MPR_K(1.0) + a.v * a.v));
    case 20: v = MPR_PT(exp)(a.v); return MPR_N(dv_scale)(a, v, v);
    case 21: return MPR_N(dv_scale)(a, MPR_PT(log)(a.v), MPR_K(1.0) / a.v);
    case 30: return a;
    case 40: return MPR_N(dv)(a.v + b.v, a.dx + b.dx, a.dy + b.dy, a.dz + b.dz);
    case 41: return MPR_N(dv)(a.v - b.v, a.dx - b.dx, a.dy - b.dy, a.dz - b.dz);
    case 42: return MPR_N(dv)(a.v * b.v, a.dx * b.v + a.v * b.dx,
                            a.dy * b.v + a.v * b.dy, a.dz * b.v + a.v * b.dz);
    case 43: {
        MPR_R q = a.v / b.v, ib = MPR_K(1.0) / b.v;
        return MPR_N(dv)(q, (a.dx - q * b.dx) * ib, (a.dy - q * b.dy) * ib,
                       (a.dz - q * b.dz) * ib);
    }
    /* The branch taken by the value decides the derivative, as fmin does. */
    case 44: return (a.v < b.v || b.v != b.v) ? a : b;
    case 45: return (a.v > b.v || b.v != b.v) ? a : b;
    case 46: {   /* d atan2(y, x) = (x dy - y dx) / (x^2 + y^2) */
        MPR_R d = a.v * a.v + b.v * b.v, id = MPR_K(1.0) / d;
        return MPR_N(dv)(MPR_PT(atan2)(a.v, b.v),
                       (b.v * a.dx - a.v * b.dx) * id, (b.v * a.dy - a.v * b.dy) * id,
                       (b.v * a.dz - a.v * b.dz) * id);
    }
    case 47: {   /* d a^b = b a^(b-1) da + a^b ln(a) db */
        v = MPR_PT(pow)(a.v, b.v);
        MPR_R ka = b.v * MPR_PT(pow)(a.v, b.v - MPR_K(1.0));
        MPR_R kb = (b.dx == MPR_K(0.0) && b.dy == MPR_K(0.0) && b.dz == MPR_K(0.0)) ? MPR_K(0.0) : v * MPR_PT(log)(a.v);
        return MPR_N(dv)(v, ka * a.dx + kb * b.dx, ka * a.dy + kb * b.dy, ka * a.dz + kb * b.dz);
    }
    case 48: {
        MPR_R k = floor(a.v / b.v);
        return MPR_N(dv)(MPR_PT(mod)(a.v, b.v), a.dx - k * b.dx, a.dy - k * b.dy, a.dz - k * b.dz);
    }
    default: return MPR_N(dv)(MPR_K(0.0) / MPR_K(0.0), MPR_K(0.0), MPR_K(0.0), MPR_K(0.0));
    }
}

/* Its parameters end with it, ready for the next instance. */
#undef MPR_R
#undef MPR_IVT
#undef MPR_DVT
#undef MPR_N
#undef MPR_PT
#undef MPR_IVF
#undef MPR_K
#undef MPR_RDENORM
#undef MPR_RMAX
#undef MPR_RSTEPCLAMP
#undef MPR__STEP_K
#undef MPR_RPI
#undef MPR_RPI_UP
#undef MPR_RHALFPI_UP
#undef MPR_CU
