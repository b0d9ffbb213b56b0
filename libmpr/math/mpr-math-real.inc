/*
 * mpr-math-real.inc - the op rules, written once for any real type.
 *
 * Included by mpr-math-rules.h (only) with these macros set: MPR__R (the
 * real type), MPR__IVT / MPR__DVT (interval and dual types), MPR__N(x) (the
 * name of internal function x of this type: mpr__x for float, mpr__d_x for
 * double), MPR__K(c) (a literal), MPR__RDENORM, MPR__RMAX, MPR__RSTEPCLAMP,
 * MPR__STEP_K(k), MPR__RPI, MPR__RPI_UP, MPR__RHALFPI_UP and MPR__CU(x)
 * (CUDA's directed-rounding intrinsics). Each op `name` of the opcode table
 * (mpr-ops.def) has its rules here: MPR__N(pt_name) (point),
 * MPR__N(iv_name) (interval) and MPR__N(dv_name) (derivatives); the
 * dispatchers at the end of each section are generated from the table.
 * No include guard: it is meant to be included once per type, and it
 * undefines its parameters at its end.
 */

MPR__HD MPR__IVT MPR__N(iv_make)(MPR__R lo, MPR__R hi) { MPR__IVT r; r.lo = lo; r.hi = hi; return r; }
MPR__HD MPR__IVT MPR__N(iv_full)(void) { return MPR__N(iv_make)(-MPR__INF, MPR__INF); }
MPR__HD int MPR__N(iv_is_full)(MPR__IVT a) { return a.lo == -MPR__INF && a.hi == MPR__INF; }
/* Any NaN bound means "unknown". */
MPR__HD MPR__IVT MPR__N(iv_norm)(MPR__IVT a) {
    if (a.lo != a.lo || a.hi != a.hi) return MPR__N(iv_full)();
    return a;
}

MPR__HD MPR__R MPR__N(min)(MPR__R a, MPR__R b) { return (a < b || b != b) ? a : b; }
MPR__HD MPR__R MPR__N(max)(MPR__R a, MPR__R b) { return (a > b || b != b) ? a : b; }
/* Plain comparisons for interval bounds, which are never NaN. */
MPR__HD MPR__R MPR__N(lmin)(MPR__R a, MPR__R b) { return a < b ? a : b; }
MPR__HD MPR__R MPR__N(lmax)(MPR__R a, MPR__R b) { return a > b ? a : b; }

/* ---- point rules --------------------------------------------------- */

MPR__HD MPR__R MPR__N(pt_neg)(MPR__R a)    { return -a; }
MPR__HD MPR__R MPR__N(pt_abs)(MPR__R a)    { return fabs(a); }
MPR__HD MPR__R MPR__N(pt_square)(MPR__R a) { return a * a; }
MPR__HD MPR__R MPR__N(pt_sqrt)(MPR__R a)   { return sqrt(a); }
MPR__HD MPR__R MPR__N(pt_sin)(MPR__R a)    { return sin(a); }
MPR__HD MPR__R MPR__N(pt_cos)(MPR__R a)    { return cos(a); }
MPR__HD MPR__R MPR__N(pt_tan)(MPR__R a)    { return tan(a); }
MPR__HD MPR__R MPR__N(pt_asin)(MPR__R a)   { return asin(a); }
MPR__HD MPR__R MPR__N(pt_acos)(MPR__R a)   { return acos(a); }
MPR__HD MPR__R MPR__N(pt_atan)(MPR__R a)   { return atan(a); }
MPR__HD MPR__R MPR__N(pt_exp)(MPR__R a)    { return exp(a); }
MPR__HD MPR__R MPR__N(pt_log)(MPR__R a)    { return log(a); }
MPR__HD MPR__R MPR__N(pt_copy)(MPR__R a)   { return a; }
MPR__HD MPR__R MPR__N(pt_add)(MPR__R a, MPR__R b) { return a + b; }
MPR__HD MPR__R MPR__N(pt_sub)(MPR__R a, MPR__R b) { return a - b; }
MPR__HD MPR__R MPR__N(pt_mul)(MPR__R a, MPR__R b) { return a * b; }
MPR__HD MPR__R MPR__N(pt_div)(MPR__R a, MPR__R b) { return a / b; }
MPR__HD MPR__R MPR__N(pt_min)(MPR__R a, MPR__R b) { return MPR__N(min)(a, b); }
MPR__HD MPR__R MPR__N(pt_max)(MPR__R a, MPR__R b) { return MPR__N(max)(a, b); }
MPR__HD MPR__R MPR__N(pt_atan2)(MPR__R a, MPR__R b) { return atan2(a, b); }
MPR__HD MPR__R MPR__N(pt_pow)(MPR__R a, MPR__R b) { return pow(a, b); }
MPR__HD MPR__R MPR__N(pt_mod)(MPR__R a, MPR__R b) {
    MPR__R r = fmod(a, b);
    if (r != MPR__K(0.0) && ((r < MPR__K(0.0)) != (b < MPR__K(0.0)))) r += b;
    return r;
}
MPR__HD MPR__R MPR__N(pt_floor)(MPR__R a) { return floor(a); }
MPR__HD MPR__R MPR__N(pt_ceil)(MPR__R a)  { return ceil(a); }
/* Halfway cases away from zero, as C's round. */
MPR__HD MPR__R MPR__N(pt_round)(MPR__R a) { return round(a); }
/* Logic on numbers, 0 being false (fidget's and / or / not): not(a) is 1
 * where a is 0 and 0 elsewhere (NaN included); and(a, b) is a where a is
 * 0, else b; or(a, b) is a where a is not 0 (NaN included), else b. */
MPR__HD MPR__R MPR__N(pt_lnot)(MPR__R a) { return a == MPR__K(0.0) ? MPR__K(1.0) : MPR__K(0.0); }
MPR__HD MPR__R MPR__N(pt_land)(MPR__R a, MPR__R b) { return a == MPR__K(0.0) ? a : b; }
MPR__HD MPR__R MPR__N(pt_lor)(MPR__R a, MPR__R b) { return a != MPR__K(0.0) ? a : b; }
/* -1, 0 or 1 as a < b, a = b or a > b; 0 when either is NaN (libfive's
 * COMPARE). */
MPR__HD MPR__R MPR__N(pt_compare)(MPR__R a, MPR__R b) {
    return a < b ? -MPR__K(1.0) : (a > b ? MPR__K(1.0) : MPR__K(0.0));
}
/* b where a is NaN, else a (libfive's NANFILL). */
MPR__HD MPR__R MPR__N(pt_nanfill)(MPR__R a, MPR__R b) { return a != a ? b : a; }
/* Is n an integer exponent that nth-root takes: not 0, |n| < 2^24? */
MPR__HD int MPR__N(root_index)(MPR__R n) {
    return n == floor(n) && fabs(n) < MPR__K(16777216.0) && n != MPR__K(0.0);
}
/* The real n-th root (libfive's NTH_ROOT, what (expt a 1/n) becomes):
 * pow(a, 1/n) for a >= 0 (-0 as +0); for a < 0, -pow(-a, 1/n) when n is
 * odd and NaN when it is even. NaN unless n is an integer index
 * (root_index). */
MPR__HD MPR__R MPR__N(pt_nth_root)(MPR__R a, MPR__R n) {
    if (!MPR__N(root_index)(n)) return MPR__K(0.0) / MPR__K(0.0);
    MPR__R e = MPR__K(1.0) / n;
    if (a < MPR__K(0.0))
        return fmod(n, MPR__K(2.0)) != MPR__K(0.0) ? -pow(-a, e) : MPR__K(0.0) / MPR__K(0.0);
    return pow(fabs(a), e);     /* fabs: -0 is 0 (pow(-0, -1) would be -Inf) */
}

/* ---- directed rounding ------------------------------------------- */

/* Outward steps without branches: |r| * 2^-22 is at least two ulps of a
 * normal r, and the added denormal covers subnormal results, so r - d
 * rounded to nearest lies below r by more than the half ulp that a
 * correctly rounded operation can be off. The clamp keeps Inf finite-free
 * (Inf - d = Inf). k-ulp variants scale the step for library functions. */
MPR__HD MPR__R MPR__N(step)(MPR__R r, MPR__R rel, MPR__R k) {
    return MPR__N(lmin)(fabs(r) * rel, MPR__RSTEPCLAMP) + k * MPR__RDENORM;
}
/* An overflowed bound (lower +Inf, upper -Inf) steps back to the largest
 * finite MPR__R: the real value is beyond it, the MPR__R result is Inf. */
/* (Argument order matters: a NaN in the second argument passes through.) */
MPR__HD MPR__R MPR__N(wdn)(MPR__R r) { return MPR__N(lmin)(MPR__RMAX, r - MPR__N(step)(r, MPR__STEP_K(2), MPR__K(1.0))); }
MPR__HD MPR__R MPR__N(wup)(MPR__R r) { return MPR__N(lmax)(-MPR__RMAX, r + MPR__N(step)(r, MPR__STEP_K(2), MPR__K(1.0))); }

MPR__HD MPR__R MPR__N(add_dn)(MPR__R a, MPR__R b, int s) {
#if defined(__CUDA_ARCH__)
    return s ? MPR__CU(add_rd)(a, b) : a + b;
#else
    MPR__R r = a + b;              /* a zero sum is exact in IEEE arithmetic */
    return (s && r != MPR__K(0.0)) ? MPR__N(wdn)(r) : r;
#endif
}
MPR__HD MPR__R MPR__N(add_up)(MPR__R a, MPR__R b, int s) {
#if defined(__CUDA_ARCH__)
    return s ? MPR__CU(add_ru)(a, b) : a + b;
#else
    MPR__R r = a + b;
    return (s && r != MPR__K(0.0)) ? MPR__N(wup)(r) : r;
#endif
}
MPR__HD MPR__R MPR__N(sub_dn)(MPR__R a, MPR__R b, int s) { return MPR__N(add_dn)(a, -b, s); }
MPR__HD MPR__R MPR__N(sub_up)(MPR__R a, MPR__R b, int s) { return MPR__N(add_up)(a, -b, s); }

/* A zero product or quotient of non-zero operands is an underflow whose
 * sign is that of the true value, so only one side needs a step. */
MPR__HD MPR__R MPR__N(mul_dn)(MPR__R a, MPR__R b, int s) {
#if defined(__CUDA_ARCH__)
    return s ? MPR__CU(mul_rd)(a, b) : a * b;
#else
    MPR__R r = a * b;
    if (!s) return r;
    if (r == MPR__K(0.0)) return (a == MPR__K(0.0) || b == MPR__K(0.0) || !signbit(r)) ? r : -MPR__RDENORM;
    return MPR__N(wdn)(r);
#endif
}
MPR__HD MPR__R MPR__N(mul_up)(MPR__R a, MPR__R b, int s) {
#if defined(__CUDA_ARCH__)
    return s ? MPR__CU(mul_ru)(a, b) : a * b;
#else
    MPR__R r = a * b;
    if (!s) return r;
    if (r == MPR__K(0.0)) return (a == MPR__K(0.0) || b == MPR__K(0.0) || signbit(r)) ? r : MPR__RDENORM;
    return MPR__N(wup)(r);
#endif
}
MPR__HD MPR__R MPR__N(div_dn)(MPR__R a, MPR__R b, int s) {
#if defined(__CUDA_ARCH__)
    return s ? MPR__CU(div_rd)(a, b) : a / b;
#else
    MPR__R r = a / b;
    if (!s) return r;
    if (r == MPR__K(0.0)) return (a == MPR__K(0.0) || !signbit(r)) ? r : -MPR__RDENORM;
    return MPR__N(wdn)(r);
#endif
}
MPR__HD MPR__R MPR__N(div_up)(MPR__R a, MPR__R b, int s) {
#if defined(__CUDA_ARCH__)
    return s ? MPR__CU(div_ru)(a, b) : a / b;
#else
    MPR__R r = a / b;
    if (!s) return r;
    if (r == MPR__K(0.0)) return (a == MPR__K(0.0) || signbit(r)) ? r : MPR__RDENORM;
    return MPR__N(wup)(r);
#endif
}
MPR__HD MPR__R MPR__N(sqrt_dn)(MPR__R a, int s) {
#if defined(__CUDA_ARCH__)
    return s ? MPR__CU(sqrt_rd)(a) : sqrt(a);
#else
    MPR__R r = MPR__N(pt_sqrt)(a);
    return (s && r != MPR__K(0.0)) ? MPR__N(wdn)(r) : r;   /* sqrt(x) == 0 iff x == 0 */
#endif
}
MPR__HD MPR__R MPR__N(sqrt_up)(MPR__R a, int s) {
#if defined(__CUDA_ARCH__)
    return s ? MPR__CU(sqrt_ru)(a) : sqrt(a);
#else
    MPR__R r = MPR__N(pt_sqrt)(a);
    return (s && r != MPR__K(0.0)) ? MPR__N(wup)(r) : r;
#endif
}
/* Bounds from a library function with at most `k` ulps of error. */
MPR__HD MPR__R MPR__N(fn_dn)(MPR__R r, int s, int k) {
    return s ? MPR__N(lmin)(MPR__RMAX, r - MPR__N(step)(r, MPR__STEP_K(k + 1), (MPR__R)k)) : r;
}
MPR__HD MPR__R MPR__N(fn_up)(MPR__R r, int s, int k) {
    return s ? MPR__N(lmax)(-MPR__RMAX, r + MPR__N(step)(r, MPR__STEP_K(k + 1), (MPR__R)k)) : r;
}

/* Does [t(lo), t(hi)] possibly contain an integer, where t(x) = (x - off) /
 * period? Errs on the side of yes, which only widens intervals. */
MPR__HD int MPR__N(hits_lattice)(MPR__R lo, MPR__R hi, MPR__R off, MPR__R period) {
    MPR__R m = MPR__N(lmax)(fabs(lo), fabs(hi));
    MPR__R eps = MPR__K(1e-4) + MPR__K(4e-7) * m;
    MPR__R tl = (lo - off) / period - eps;
    MPR__R th = (hi - off) / period + eps;
    return ceil(tl) <= floor(th);
}

/* ---- interval rules ------------------------------------------------ */

MPR__HD MPR__IVT MPR__N(iv_neg)(MPR__IVT a, int s) { (void)s; return MPR__N(iv_make)(-a.hi, -a.lo); }

MPR__HD MPR__IVT MPR__N(iv_abs)(MPR__IVT a, int s) {
    (void)s;
    if (MPR__N(iv_is_full)(a)) return a;
    if (a.lo >= MPR__K(0.0)) return a;
    if (a.hi <= MPR__K(0.0)) return MPR__N(iv_make)(-a.hi, -a.lo);
    return MPR__N(iv_make)(MPR__K(0.0), MPR__N(lmax)(-a.lo, a.hi));
}

MPR__HD MPR__IVT MPR__N(iv_square)(MPR__IVT a, int s) {
    if (MPR__N(iv_is_full)(a)) return a;
    if (a.lo >= MPR__K(0.0)) return MPR__N(iv_make)(MPR__N(mul_dn)(a.lo, a.lo, s), MPR__N(mul_up)(a.hi, a.hi, s));
    if (a.hi <= MPR__K(0.0)) return MPR__N(iv_make)(MPR__N(mul_dn)(a.hi, a.hi, s), MPR__N(mul_up)(a.lo, a.lo, s));
    MPR__R m = MPR__N(lmax)(-a.lo, a.hi);
    return MPR__N(iv_make)(MPR__K(0.0), MPR__N(mul_up)(m, m, s));
}

MPR__HD MPR__IVT MPR__N(iv_sqrt)(MPR__IVT a, int s) {
    if (a.lo < MPR__K(0.0)) return MPR__N(iv_full)();     /* NaN somewhere (or full) */
    return MPR__N(iv_make)(MPR__N(sqrt_dn)(a.lo, s), MPR__N(sqrt_up)(a.hi, s));
}

/* sin and cos in two parts as acos, atan, exp and log below: the rule given
 * p = the op at a.lo and q = the op at a.hi (read only where it uses them). */
MPR__HD MPR__IVT MPR__N(iv_sin_of)(MPR__IVT a, MPR__R p, MPR__R q, int s) {
    if (a.lo == -MPR__INF || a.hi == MPR__INF) return MPR__N(iv_full)();
    if (fabs(a.lo) > MPR__K(1e4) || fabs(a.hi) > MPR__K(1e4) || a.hi - a.lo >= MPR__K(6.283))
        return MPR__N(iv_make)(-MPR__K(1.0), MPR__K(1.0));
    MPR__R lo = MPR__N(fn_dn)(MPR__N(lmin)(p, q), s, MPR__TRANS_ULPS);
    MPR__R hi = MPR__N(fn_up)(MPR__N(lmax)(p, q), s, MPR__TRANS_ULPS);
    if (MPR__N(hits_lattice)(a.lo, a.hi, MPR__K(0.5) * MPR__RPI, MPR__K(2.0) * MPR__RPI)) hi = MPR__K(1.0);
    if (MPR__N(hits_lattice)(a.lo, a.hi, -MPR__K(0.5) * MPR__RPI, MPR__K(2.0) * MPR__RPI)) lo = -MPR__K(1.0);
    return MPR__N(iv_make)(MPR__N(lmax)(lo, -MPR__K(1.0)), MPR__N(lmin)(hi, MPR__K(1.0)));
}
MPR__HD MPR__IVT MPR__N(iv_sin)(MPR__IVT a, int s) {
    return MPR__N(iv_sin_of)(a, MPR__N(pt_sin)(a.lo), MPR__N(pt_sin)(a.hi), s);
}

MPR__HD MPR__IVT MPR__N(iv_cos_of)(MPR__IVT a, MPR__R p, MPR__R q, int s) {
    if (a.lo == -MPR__INF || a.hi == MPR__INF) return MPR__N(iv_full)();
    if (fabs(a.lo) > MPR__K(1e4) || fabs(a.hi) > MPR__K(1e4) || a.hi - a.lo >= MPR__K(6.283))
        return MPR__N(iv_make)(-MPR__K(1.0), MPR__K(1.0));
    MPR__R lo = MPR__N(fn_dn)(MPR__N(lmin)(p, q), s, MPR__TRANS_ULPS);
    MPR__R hi = MPR__N(fn_up)(MPR__N(lmax)(p, q), s, MPR__TRANS_ULPS);
    if (MPR__N(hits_lattice)(a.lo, a.hi, MPR__K(0.0), MPR__K(2.0) * MPR__RPI)) hi = MPR__K(1.0);
    if (MPR__N(hits_lattice)(a.lo, a.hi, MPR__RPI, MPR__K(2.0) * MPR__RPI)) lo = -MPR__K(1.0);
    return MPR__N(iv_make)(MPR__N(lmax)(lo, -MPR__K(1.0)), MPR__N(lmin)(hi, MPR__K(1.0)));
}
MPR__HD MPR__IVT MPR__N(iv_cos)(MPR__IVT a, int s) {
    return MPR__N(iv_cos_of)(a, MPR__N(pt_cos)(a.lo), MPR__N(pt_cos)(a.hi), s);
}

MPR__HD MPR__IVT MPR__N(iv_tan)(MPR__IVT a, int s) {
    if (a.lo == -MPR__INF || a.hi == MPR__INF) return MPR__N(iv_full)();
    if (fabs(a.lo) > MPR__K(1e4) || fabs(a.hi) > MPR__K(1e4) || a.hi - a.lo >= MPR__K(3.1415))
        return MPR__N(iv_full)();
    if (MPR__N(hits_lattice)(a.lo, a.hi, MPR__K(0.5) * MPR__RPI, MPR__RPI)) return MPR__N(iv_full)();
    return MPR__N(iv_make)(MPR__N(fn_dn)(MPR__N(pt_tan)(a.lo), s, MPR__TRANS_ULPS),
                       MPR__N(fn_up)(MPR__N(pt_tan)(a.hi), s, MPR__TRANS_ULPS));
}

MPR__HD MPR__IVT MPR__N(iv_asin)(MPR__IVT a, int s) {
    if (a.lo < -MPR__K(1.0) || a.hi > MPR__K(1.0)) return MPR__N(iv_full)();
    MPR__R lo = MPR__N(fn_dn)(MPR__N(pt_asin)(a.lo), s, MPR__TRANS_ULPS);
    MPR__R hi = MPR__N(fn_up)(MPR__N(pt_asin)(a.hi), s, MPR__TRANS_ULPS);
    return MPR__N(iv_make)(MPR__N(lmax)(lo, -MPR__RHALFPI_UP), MPR__N(lmin)(hi, MPR__RHALFPI_UP));
}

/* acos, atan, exp and log in two parts too: the rule given the point values
 * pl and ph of the op at a.lo and a.hi (read only where the rule uses
 * them), so that the CPU's batches can compute those for many intervals
 * at once (core/eval-simd.c), and the rule itself. */
MPR__HD MPR__IVT MPR__N(iv_acos_of)(MPR__IVT a, MPR__R pl, MPR__R ph, int s) {
    if (a.lo < -MPR__K(1.0) || a.hi > MPR__K(1.0)) return MPR__N(iv_full)();
    MPR__R lo = MPR__N(fn_dn)(ph, s, MPR__TRANS_ULPS);
    MPR__R hi = MPR__N(fn_up)(pl, s, MPR__TRANS_ULPS);
    return MPR__N(iv_make)(MPR__N(lmax)(lo, MPR__K(0.0)), MPR__N(lmin)(hi, MPR__RPI_UP));
}
MPR__HD MPR__IVT MPR__N(iv_acos)(MPR__IVT a, int s) {
    return MPR__N(iv_acos_of)(a, MPR__N(pt_acos)(a.lo), MPR__N(pt_acos)(a.hi), s);
}

MPR__HD MPR__IVT MPR__N(iv_atan_of)(MPR__IVT a, MPR__R pl, MPR__R ph, int s) {
    if (MPR__N(iv_is_full)(a)) return a;
    MPR__R lo = MPR__N(fn_dn)(pl, s, MPR__TRANS_ULPS);
    MPR__R hi = MPR__N(fn_up)(ph, s, MPR__TRANS_ULPS);
    return MPR__N(iv_make)(MPR__N(lmax)(lo, -MPR__RHALFPI_UP), MPR__N(lmin)(hi, MPR__RHALFPI_UP));
}
MPR__HD MPR__IVT MPR__N(iv_atan)(MPR__IVT a, int s) {
    return MPR__N(iv_atan_of)(a, MPR__N(pt_atan)(a.lo), MPR__N(pt_atan)(a.hi), s);
}

MPR__HD MPR__IVT MPR__N(iv_exp_of)(MPR__IVT a, MPR__R pl, MPR__R ph, int s) {
    if (MPR__N(iv_is_full)(a)) return a;
    MPR__R lo = MPR__N(fn_dn)(pl, s, MPR__TRANS_ULPS);
    MPR__R hi = MPR__N(fn_up)(ph, s, MPR__TRANS_ULPS);
    return MPR__N(iv_make)(MPR__N(lmax)(lo, MPR__K(0.0)), hi);
}
MPR__HD MPR__IVT MPR__N(iv_exp)(MPR__IVT a, int s) {
    return MPR__N(iv_exp_of)(a, MPR__N(pt_exp)(a.lo), MPR__N(pt_exp)(a.hi), s);
}

MPR__HD MPR__IVT MPR__N(iv_log_of)(MPR__IVT a, MPR__R pl, MPR__R ph, int s) {
    if (a.lo < MPR__K(0.0)) return MPR__N(iv_full)();
    MPR__R lo = a.lo == MPR__K(0.0) ? -MPR__INF : MPR__N(fn_dn)(pl, s, MPR__TRANS_ULPS);
    MPR__R hi = a.hi == MPR__K(0.0) ? -MPR__INF : MPR__N(fn_up)(ph, s, MPR__TRANS_ULPS);
    return MPR__N(iv_make)(lo, hi);
}
MPR__HD MPR__IVT MPR__N(iv_log)(MPR__IVT a, int s) {
    return MPR__N(iv_log_of)(a, MPR__N(pt_log)(a.lo), MPR__N(pt_log)(a.hi), s);
}

MPR__HD MPR__IVT MPR__N(iv_add)(MPR__IVT a, MPR__IVT b, int s) {
    return MPR__N(iv_norm)(MPR__N(iv_make)(MPR__N(add_dn)(a.lo, b.lo, s), MPR__N(add_up)(a.hi, b.hi, s)));
}

MPR__HD MPR__IVT MPR__N(iv_sub)(MPR__IVT a, MPR__IVT b, int s) {
    return MPR__N(iv_norm)(MPR__N(iv_make)(MPR__N(sub_dn)(a.lo, b.hi, s), MPR__N(sub_up)(a.hi, b.lo, s)));
}

MPR__HD MPR__IVT MPR__N(iv_mul)(MPR__IVT a, MPR__IVT b, int s) {
    if (MPR__N(iv_is_full)(a) || MPR__N(iv_is_full)(b)) return MPR__N(iv_full)();
    MPR__R l1 = MPR__N(mul_dn)(a.lo, b.lo, s), l2 = MPR__N(mul_dn)(a.lo, b.hi, s);
    MPR__R l3 = MPR__N(mul_dn)(a.hi, b.lo, s), l4 = MPR__N(mul_dn)(a.hi, b.hi, s);
    MPR__R h1 = MPR__N(mul_up)(a.lo, b.lo, s), h2 = MPR__N(mul_up)(a.lo, b.hi, s);
    MPR__R h3 = MPR__N(mul_up)(a.hi, b.lo, s), h4 = MPR__N(mul_up)(a.hi, b.hi, s);
    /* 0 * Inf at a corner gives NaN: unknown. */
    if (l1 != l1 || l2 != l2 || l3 != l3 || l4 != l4) return MPR__N(iv_full)();
    return MPR__N(iv_make)(MPR__N(lmin)(MPR__N(lmin)(l1, l2), MPR__N(lmin)(l3, l4)),
                       MPR__N(lmax)(MPR__N(lmax)(h1, h2), MPR__N(lmax)(h3, h4)));
}

MPR__HD MPR__IVT MPR__N(iv_div)(MPR__IVT a, MPR__IVT b, int s) {
    if (MPR__N(iv_is_full)(a) || MPR__N(iv_is_full)(b)) return MPR__N(iv_full)();
    if (b.lo <= MPR__K(0.0) && b.hi >= MPR__K(0.0)) return MPR__N(iv_full)();
    MPR__R l1 = MPR__N(div_dn)(a.lo, b.lo, s), l2 = MPR__N(div_dn)(a.lo, b.hi, s);
    MPR__R l3 = MPR__N(div_dn)(a.hi, b.lo, s), l4 = MPR__N(div_dn)(a.hi, b.hi, s);
    MPR__R h1 = MPR__N(div_up)(a.lo, b.lo, s), h2 = MPR__N(div_up)(a.lo, b.hi, s);
    MPR__R h3 = MPR__N(div_up)(a.hi, b.lo, s), h4 = MPR__N(div_up)(a.hi, b.hi, s);
    if (l1 != l1 || l2 != l2 || l3 != l3 || l4 != l4) return MPR__N(iv_full)();  /* Inf / Inf */
    return MPR__N(iv_make)(MPR__N(lmin)(MPR__N(lmin)(l1, l2), MPR__N(lmin)(l3, l4)),
                       MPR__N(lmax)(MPR__N(lmax)(h1, h2), MPR__N(lmax)(h3, h4)));
}

/* min/max also report which operand always wins (MPR_CHOICE_* values:
 * 0 both, 1 a, 2 b). fmin ignores NaN, so a full operand never wins alone
 * and the other bounds the result. */
MPR__HD MPR__IVT MPR__N(iv_min)(MPR__IVT a, MPR__IVT b, int s, MPR__PRIVATE int *choice) {
    (void)s;
    if (a.hi < b.lo) { *choice = 1; return a; }
    if (b.hi < a.lo) { *choice = 2; return b; }
    *choice = 0;
    return MPR__N(iv_make)(MPR__N(lmin)(a.lo, b.lo), MPR__N(lmin)(a.hi, b.hi));
}

MPR__HD MPR__IVT MPR__N(iv_max)(MPR__IVT a, MPR__IVT b, int s, MPR__PRIVATE int *choice) {
    (void)s;
    if (a.lo > b.hi) { *choice = 1; return a; }
    if (b.lo > a.hi) { *choice = 2; return b; }
    *choice = 0;
    return MPR__N(iv_make)(MPR__N(lmax)(a.lo, b.lo), MPR__N(lmax)(a.hi, b.hi));
}

/* The sign demand's choice at min (is_min) or max (libmpr/core/demand.c)
 * whose value matters only through "v < t" (lt) or "v > t": where the
 * intervals left it undecided (choice 0), the operand whose comparison
 * with t is the same on the whole box in the way that leaves the other
 * deciding is dropped (1 keeps a, 2 keeps b), unless the one kept is the
 * full interval, which may hide a NaN that fmin / fmax would skip. The
 * CPU's vector form of the same rule is mpr__v_signch (core/eval-simd.c). */
MPR__HD int MPR__N(iv_signch)(int is_min, int lt, MPR__R t, MPR__IVT a, MPR__IVT b, int choice) {
    if (choice) return choice;
    const int is_or = lt == is_min;
    int da, db;
    if (lt) {
        da = is_or ? a.lo >= t : a.hi < t;
        db = is_or ? b.lo >= t : b.hi < t;
    } else {
        da = is_or ? a.hi <= t : a.lo > t;
        db = is_or ? b.hi <= t : b.lo > t;
    }
    if (da && !MPR__N(iv_is_full)(b)) return 2;
    if (db && !MPR__N(iv_is_full)(a)) return 1;
    return 0;
}

/* atan2(a, b) = the angle of the point (x = b, y = a). */
MPR__HD MPR__IVT MPR__N(iv_atan2)(MPR__IVT a, MPR__IVT b, int s) {
    if (MPR__N(iv_is_full)(a) || MPR__N(iv_is_full)(b)) return MPR__N(iv_full)();
    if (b.lo <= MPR__K(0.0) && a.lo <= MPR__K(0.0) && a.hi >= MPR__K(0.0))      /* origin or cut */
        return MPR__N(iv_make)(-MPR__RPI_UP, MPR__RPI_UP);
    MPR__R c1 = MPR__N(pt_atan2)(a.lo, b.lo), c2 = MPR__N(pt_atan2)(a.lo, b.hi);
    MPR__R c3 = MPR__N(pt_atan2)(a.hi, b.lo), c4 = MPR__N(pt_atan2)(a.hi, b.hi);
    MPR__R lo = MPR__N(lmin)(MPR__N(lmin)(c1, c2), MPR__N(lmin)(c3, c4));
    MPR__R hi = MPR__N(lmax)(MPR__N(lmax)(c1, c2), MPR__N(lmax)(c3, c4));
    lo = MPR__N(fn_dn)(lo, s, MPR__TRANS_ULPS);
    hi = MPR__N(fn_up)(hi, s, MPR__TRANS_ULPS);
    return MPR__N(iv_make)(MPR__N(lmax)(lo, -MPR__RPI_UP), MPR__N(lmin)(hi, MPR__RPI_UP));
}

MPR__HD MPR__IVT MPR__N(iv_pow)(MPR__IVT a, MPR__IVT b, int s) {
    if (MPR__N(iv_is_full)(a) || MPR__N(iv_is_full)(b)) return MPR__N(iv_full)();
    if (b.lo == b.hi && b.lo == floor(b.lo) && fabs(b.lo) < MPR__K(16777216.0)) {
        /* An exact integer exponent: defined for negative bases too. */
        MPR__R n = b.lo;
        if (n == MPR__K(0.0)) return MPR__N(iv_make)(MPR__K(1.0), MPR__K(1.0));
        int odd = fmod(n, MPR__K(2.0)) != MPR__K(0.0);
        if (n < MPR__K(0.0) && a.lo <= MPR__K(0.0) && a.hi >= MPR__K(0.0)) return MPR__N(iv_full)();
        MPR__R p = MPR__N(pt_pow)(a.lo, n), q = MPR__N(pt_pow)(a.hi, n);
        MPR__R lo, hi;
        if (odd || a.lo >= MPR__K(0.0) || a.hi <= MPR__K(0.0)) {
            lo = MPR__N(lmin)(p, q); hi = MPR__N(lmax)(p, q);
        } else {                                   /* even power across 0 */
            lo = MPR__K(0.0); hi = MPR__N(lmax)(p, q);
        }
        lo = MPR__N(fn_dn)(lo, s, MPR__POW_ULPS);
        hi = MPR__N(fn_up)(hi, s, MPR__POW_ULPS);
        if (!odd) lo = MPR__N(lmax)(lo, MPR__K(0.0));
        return MPR__N(iv_norm)(MPR__N(iv_make)(lo, hi));
    }
    if (a.lo < MPR__K(0.0)) return MPR__N(iv_full)();          /* NaN for some points */
    /* A base touching 0 (possibly -0) with a negative exponent reaches
     * +Inf and, for odd integer exponents at -0, -Inf. */
    if (a.lo == MPR__K(0.0) && b.lo < MPR__K(0.0)) return MPR__N(iv_full)();
    /* For a >= 0, pow is monotone in each argument: corners bound it. */
    MPR__R c1 = MPR__N(pt_pow)(a.lo, b.lo), c2 = MPR__N(pt_pow)(a.lo, b.hi);
    MPR__R c3 = MPR__N(pt_pow)(a.hi, b.lo), c4 = MPR__N(pt_pow)(a.hi, b.hi);
    MPR__R lo = MPR__N(lmin)(MPR__N(lmin)(c1, c2), MPR__N(lmin)(c3, c4));
    MPR__R hi = MPR__N(lmax)(MPR__N(lmax)(c1, c2), MPR__N(lmax)(c3, c4));
    lo = MPR__N(lmax)(MPR__N(fn_dn)(lo, s, MPR__POW_ULPS), MPR__K(0.0));
    hi = MPR__N(fn_up)(hi, s, MPR__POW_ULPS);
    return MPR__N(iv_norm)(MPR__N(iv_make)(lo, hi));
}

MPR__HD MPR__IVT MPR__N(iv_mod)(MPR__IVT a, MPR__IVT b, int s) {
    if (MPR__N(iv_is_full)(a) || MPR__N(iv_is_full)(b)) return MPR__N(iv_full)();
    if (a.lo == -MPR__INF || a.hi == MPR__INF) return MPR__N(iv_full)();   /* fmod(Inf) */
    if (b.lo == -MPR__INF || b.hi == MPR__INF) return MPR__N(iv_full)();
    if (b.lo <= MPR__K(0.0) && b.hi >= MPR__K(0.0)) return MPR__N(iv_full)();
    if (b.lo == b.hi && b.lo > MPR__K(0.0) && a.hi - a.lo < b.lo) {
        MPR__R p = MPR__N(pt_mod)(a.lo, b.lo), q = MPR__N(pt_mod)(a.hi, b.lo);
        if (p <= q)       /* no wrap inside [a.lo, a.hi] (see README) */
            return MPR__N(iv_make)(MPR__N(lmax)(MPR__N(fn_dn)(p, s, 1), MPR__K(0.0)),
                               MPR__N(lmin)(MPR__N(fn_up)(q, s, 1), b.lo));
    }
    if (b.lo > MPR__K(0.0)) return MPR__N(iv_make)(MPR__K(0.0), b.hi);
    return MPR__N(iv_make)(b.lo, MPR__K(0.0));
}

/* floor, ceil and round are monotone and exact on every float: no
 * rounding step, and a full input stays full. */
MPR__HD MPR__IVT MPR__N(iv_floor)(MPR__IVT a, int s) { (void)s; return MPR__N(iv_make)(floor(a.lo), floor(a.hi)); }
MPR__HD MPR__IVT MPR__N(iv_ceil)(MPR__IVT a, int s) { (void)s; return MPR__N(iv_make)(ceil(a.lo), ceil(a.hi)); }
MPR__HD MPR__IVT MPR__N(iv_round)(MPR__IVT a, int s) { (void)s; return MPR__N(iv_make)(round(a.lo), round(a.hi)); }

/* Does a hold only zeros / no zero? (A full a, which may be NaN, holds
 * zero: neither.) */
MPR__HD int MPR__N(iv_zero)(MPR__IVT a) { return a.lo == MPR__K(0.0) && a.hi == MPR__K(0.0); }
MPR__HD int MPR__N(iv_nonzero)(MPR__IVT a) { return a.lo > MPR__K(0.0) || a.hi < MPR__K(0.0); }

/* not, compare: never NaN (NaN gives 0), so never unknown. */
MPR__HD MPR__IVT MPR__N(iv_lnot)(MPR__IVT a, int s) {
    (void)s;
    if (MPR__N(iv_zero)(a)) return MPR__N(iv_make)(MPR__K(1.0), MPR__K(1.0));
    if (MPR__N(iv_nonzero)(a)) return MPR__N(iv_make)(MPR__K(0.0), MPR__K(0.0));
    return MPR__N(iv_make)(MPR__K(0.0), MPR__K(1.0));
}

MPR__HD MPR__IVT MPR__N(iv_compare)(MPR__IVT a, MPR__IVT b, int s) {
    (void)s;
    /* A full operand has infinite ends, so only the last case applies to
     * it (a NaN point gives 0, inside every answer but -1 and 1). */
    if (a.hi < b.lo) return MPR__N(iv_make)(-MPR__K(1.0), -MPR__K(1.0));
    if (a.lo > b.hi) return MPR__N(iv_make)(MPR__K(1.0), MPR__K(1.0));
    MPR__R lo = a.hi <= b.lo ? -MPR__K(1.0) : (a.lo >= b.hi ? MPR__K(0.0) : -MPR__K(1.0));
    MPR__R hi = a.lo >= b.hi ? MPR__K(1.0) : (a.hi <= b.lo ? MPR__K(0.0) : MPR__K(1.0));
    if (a.lo == a.hi && b.lo == b.hi && a.lo == b.lo) lo = hi = MPR__K(0.0);
    return MPR__N(iv_make)(lo, hi);
}

/* and, or, nanfill choose an operand, so they are choice ops: where the
 * condition is decided the tape shortens to the chosen operand. and: a
 * only zeros -> a; a no zero -> b; else b or 0. or: a no zero -> a (never
 * NaN then); a only zeros -> b; else the hull. nanfill: a not full (never
 * NaN) -> a; else unknown (a may be anything there). */
MPR__HD MPR__IVT MPR__N(iv_land)(MPR__IVT a, MPR__IVT b, int s, MPR__PRIVATE int *choice) {
    (void)s;
    if (MPR__N(iv_zero)(a)) { *choice = 1; return a; }
    if (MPR__N(iv_nonzero)(a)) { *choice = 2; return b; }
    *choice = 0;
    return MPR__N(iv_make)(MPR__N(lmin)(b.lo, MPR__K(0.0)), MPR__N(lmax)(b.hi, MPR__K(0.0)));
}

MPR__HD MPR__IVT MPR__N(iv_lor)(MPR__IVT a, MPR__IVT b, int s, MPR__PRIVATE int *choice) {
    (void)s;
    if (MPR__N(iv_nonzero)(a)) { *choice = 1; return a; }
    if (MPR__N(iv_zero)(a)) { *choice = 2; return b; }
    *choice = 0;
    return MPR__N(iv_make)(MPR__N(lmin)(a.lo, b.lo), MPR__N(lmax)(a.hi, b.hi));
}

MPR__HD MPR__IVT MPR__N(iv_nanfill)(MPR__IVT a, MPR__IVT b, int s, MPR__PRIVATE int *choice) {
    (void)s; (void)b;
    *choice = MPR__N(iv_is_full)(a) ? 0 : 1;
    return a;
}

/* A bound of the real n-th root of x (pt_nth_root with e = 1/n rounded),
 * downwards or upwards: pow's error, plus the rounding of e, which moves
 * |x|^e off |x|^(1/n) by a factor exp(ln|x| (1/n - e)), i.e. by at most
 * |ln x| dl relative with dl = |1/n - e| (twice that is allowed). Zero and
 * infinite x give exact results; an overflowed bound comes back as the
 * largest finite value on its inner side. */
MPR__HD MPR__R MPR__N(root_bound)(MPR__R x, MPR__R e, MPR__R dl, int s, int up) {
    MPR__R m = fabs(x), r = pow(m, e), v = x < MPR__K(0.0) ? -r : r;
    if (!s || m == MPR__K(0.0) || m == MPR__INF) return v;
    MPR__R rel = MPR__STEP_K(MPR__POW_ULPS + 1) + MPR__K(2.0) * fabs(log(m)) * dl;
    MPR__R st = MPR__N(lmin)(fabs(r) * rel, MPR__RSTEPCLAMP) + (MPR__R)MPR__POW_ULPS * MPR__RDENORM;
    return up ? MPR__N(lmax)(-MPR__RMAX, v + st) : MPR__N(lmin)(MPR__RMAX, v - st);
}

/* The root is increasing for n > 0 (over all reals for odd n, from 0 for
 * even n: a below 0 is NaN), decreasing on each side of 0 for n < 0, with
 * a pole at 0 (+Inf from above and at +-0, -Inf from below). */
MPR__HD MPR__IVT MPR__N(iv_nth_root)(MPR__IVT a, MPR__IVT b, int s) {
    if (MPR__N(iv_is_full)(a) || MPR__N(iv_is_full)(b)) return MPR__N(iv_full)();
    MPR__R n = b.lo;
    if (b.lo != b.hi || !MPR__N(root_index)(n)) return MPR__N(iv_full)();
    MPR__R e = MPR__K(1.0) / n, dl = fabs(fma(-e, n, MPR__K(1.0))) / fabs(n);
    int odd = fmod(n, MPR__K(2.0)) != MPR__K(0.0);
    if (!odd && a.lo < MPR__K(0.0)) return MPR__N(iv_full)();
    if (n > MPR__K(0.0))
        return MPR__N(iv_make)(MPR__N(root_bound)(a.lo, e, dl, s, 0), MPR__N(root_bound)(a.hi, e, dl, s, 1));
    if (a.lo <= MPR__K(0.0) && a.hi >= MPR__K(0.0)) {
        if (a.lo < MPR__K(0.0)) return MPR__N(iv_full)();
        return MPR__N(iv_make)(MPR__N(root_bound)(a.hi, e, dl, s, 0), MPR__INF);
    }
    return MPR__N(iv_make)(MPR__N(root_bound)(a.hi, e, dl, s, 0), MPR__N(root_bound)(a.lo, e, dl, s, 1));
}

MPR__HD MPR__IVT MPR__N(iv_copy)(MPR__IVT a, int s) { (void)s; return a; }

/* Dispatch by opcode, generated from the opcode table (mpr-ops.def). */
MPR__HD MPR__IVT MPR__N(iv_op)(int op, MPR__IVT a, MPR__IVT b, int s, MPR__PRIVATE int *choice) {
    switch (op) {
    MPR_OPCODES(MPR__IV_CASE)
    default: return MPR__N(iv_full)();
    }
}

MPR__HD MPR__R MPR__N(pt_op)(int op, MPR__R a, MPR__R b) {
    switch (op) {
    MPR_OPCODES(MPR__PT_CASE)
    default: return a - a + (MPR__K(0.0) / MPR__K(0.0));
    }
}

/* ---- forward-mode derivatives -------------------------------------- */

MPR__HD MPR__DVT MPR__N(dv_make)(MPR__R v, MPR__R dx, MPR__R dy, MPR__R dz) {
    MPR__DVT r; r.v = v; r.dx = dx; r.dy = dy; r.dz = dz; return r;
}
MPR__HD MPR__DVT MPR__N(dv_scale)(MPR__DVT a, MPR__R v, MPR__R k) {
    return MPR__N(dv_make)(v, a.dx * k, a.dy * k, a.dz * k);
}

/* One rule per op; the dual number a carries the value and d/dx, d/dy,
 * d/dz. */
MPR__HD MPR__DVT MPR__N(dv_neg)(MPR__DVT a) { return MPR__N(dv_make)(-a.v, -a.dx, -a.dy, -a.dz); }
MPR__HD MPR__DVT MPR__N(dv_abs)(MPR__DVT a) {
    return MPR__N(dv_scale)(a, fabs(a.v), a.v < MPR__K(0.0) ? -MPR__K(1.0) : MPR__K(1.0));
}
MPR__HD MPR__DVT MPR__N(dv_square)(MPR__DVT a) { return MPR__N(dv_scale)(a, a.v * a.v, MPR__K(2.0) * a.v); }
MPR__HD MPR__DVT MPR__N(dv_sqrt)(MPR__DVT a) {
    MPR__R v = MPR__N(pt_sqrt)(a.v);
    return MPR__N(dv_scale)(a, v, MPR__K(0.5) / v);
}
MPR__HD MPR__DVT MPR__N(dv_sin)(MPR__DVT a) { return MPR__N(dv_scale)(a, MPR__N(pt_sin)(a.v), MPR__N(pt_cos)(a.v)); }
MPR__HD MPR__DVT MPR__N(dv_cos)(MPR__DVT a) { return MPR__N(dv_scale)(a, MPR__N(pt_cos)(a.v), -MPR__N(pt_sin)(a.v)); }
MPR__HD MPR__DVT MPR__N(dv_tan)(MPR__DVT a) {
    MPR__R v = MPR__N(pt_tan)(a.v);
    return MPR__N(dv_scale)(a, v, MPR__K(1.0) + v * v);
}
MPR__HD MPR__DVT MPR__N(dv_asin)(MPR__DVT a) {
    return MPR__N(dv_scale)(a, MPR__N(pt_asin)(a.v), MPR__K(1.0) / MPR__N(pt_sqrt)(MPR__K(1.0) - a.v * a.v));
}
MPR__HD MPR__DVT MPR__N(dv_acos)(MPR__DVT a) {
    return MPR__N(dv_scale)(a, MPR__N(pt_acos)(a.v), -MPR__K(1.0) / MPR__N(pt_sqrt)(MPR__K(1.0) - a.v * a.v));
}
MPR__HD MPR__DVT MPR__N(dv_atan)(MPR__DVT a) {
    return MPR__N(dv_scale)(a, MPR__N(pt_atan)(a.v), MPR__K(1.0) / (MPR__K(1.0) + a.v * a.v));
}
MPR__HD MPR__DVT MPR__N(dv_exp)(MPR__DVT a) {
    MPR__R v = MPR__N(pt_exp)(a.v);
    return MPR__N(dv_scale)(a, v, v);
}
MPR__HD MPR__DVT MPR__N(dv_log)(MPR__DVT a) { return MPR__N(dv_scale)(a, MPR__N(pt_log)(a.v), MPR__K(1.0) / a.v); }
MPR__HD MPR__DVT MPR__N(dv_copy)(MPR__DVT a) { return a; }
MPR__HD MPR__DVT MPR__N(dv_add)(MPR__DVT a, MPR__DVT b) {
    return MPR__N(dv_make)(a.v + b.v, a.dx + b.dx, a.dy + b.dy, a.dz + b.dz);
}
MPR__HD MPR__DVT MPR__N(dv_sub)(MPR__DVT a, MPR__DVT b) {
    return MPR__N(dv_make)(a.v - b.v, a.dx - b.dx, a.dy - b.dy, a.dz - b.dz);
}
MPR__HD MPR__DVT MPR__N(dv_mul)(MPR__DVT a, MPR__DVT b) {
    return MPR__N(dv_make)(a.v * b.v, a.dx * b.v + a.v * b.dx, a.dy * b.v + a.v * b.dy,
                           a.dz * b.v + a.v * b.dz);
}
MPR__HD MPR__DVT MPR__N(dv_div)(MPR__DVT a, MPR__DVT b) {
    MPR__R q = a.v / b.v, ib = MPR__K(1.0) / b.v;
    return MPR__N(dv_make)(q, (a.dx - q * b.dx) * ib, (a.dy - q * b.dy) * ib, (a.dz - q * b.dz) * ib);
}
/* The branch taken by the value decides the derivative, as fmin does. */
MPR__HD MPR__DVT MPR__N(dv_min)(MPR__DVT a, MPR__DVT b) { return (a.v < b.v || b.v != b.v) ? a : b; }
MPR__HD MPR__DVT MPR__N(dv_max)(MPR__DVT a, MPR__DVT b) { return (a.v > b.v || b.v != b.v) ? a : b; }
/* d atan2(y, x) = (x dy - y dx) / (x^2 + y^2) */
MPR__HD MPR__DVT MPR__N(dv_atan2)(MPR__DVT a, MPR__DVT b) {
    MPR__R d = a.v * a.v + b.v * b.v, id = MPR__K(1.0) / d;
    return MPR__N(dv_make)(MPR__N(pt_atan2)(a.v, b.v), (b.v * a.dx - a.v * b.dx) * id,
                           (b.v * a.dy - a.v * b.dy) * id, (b.v * a.dz - a.v * b.dz) * id);
}
/* d a^b = b a^(b-1) da + a^b ln(a) db */
MPR__HD MPR__DVT MPR__N(dv_pow)(MPR__DVT a, MPR__DVT b) {
    MPR__R v = MPR__N(pt_pow)(a.v, b.v);
    MPR__R ka = b.v * MPR__N(pt_pow)(a.v, b.v - MPR__K(1.0));
    MPR__R kb = (b.dx == MPR__K(0.0) && b.dy == MPR__K(0.0) && b.dz == MPR__K(0.0))
        ? MPR__K(0.0) : v * MPR__N(pt_log)(a.v);
    return MPR__N(dv_make)(v, ka * a.dx + kb * b.dx, ka * a.dy + kb * b.dy, ka * a.dz + kb * b.dz);
}
MPR__HD MPR__DVT MPR__N(dv_mod)(MPR__DVT a, MPR__DVT b) {
    MPR__R k = floor(a.v / b.v);
    return MPR__N(dv_make)(MPR__N(pt_mod)(a.v, b.v), a.dx - k * b.dx, a.dy - k * b.dy, a.dz - k * b.dz);
}

/* Piecewise constant ops have zero derivatives (jumps aside). */
MPR__HD MPR__DVT MPR__N(dv_floor)(MPR__DVT a) { return MPR__N(dv_make)(MPR__N(pt_floor)(a.v), MPR__K(0.0), MPR__K(0.0), MPR__K(0.0)); }
MPR__HD MPR__DVT MPR__N(dv_ceil)(MPR__DVT a) { return MPR__N(dv_make)(MPR__N(pt_ceil)(a.v), MPR__K(0.0), MPR__K(0.0), MPR__K(0.0)); }
MPR__HD MPR__DVT MPR__N(dv_round)(MPR__DVT a) { return MPR__N(dv_make)(MPR__N(pt_round)(a.v), MPR__K(0.0), MPR__K(0.0), MPR__K(0.0)); }
MPR__HD MPR__DVT MPR__N(dv_lnot)(MPR__DVT a) { return MPR__N(dv_make)(MPR__N(pt_lnot)(a.v), MPR__K(0.0), MPR__K(0.0), MPR__K(0.0)); }
MPR__HD MPR__DVT MPR__N(dv_compare)(MPR__DVT a, MPR__DVT b) {
    return MPR__N(dv_make)(MPR__N(pt_compare)(a.v, b.v), MPR__K(0.0), MPR__K(0.0), MPR__K(0.0));
}
/* The chosen operand carries its derivatives. */
MPR__HD MPR__DVT MPR__N(dv_land)(MPR__DVT a, MPR__DVT b) { return a.v == MPR__K(0.0) ? a : b; }
MPR__HD MPR__DVT MPR__N(dv_lor)(MPR__DVT a, MPR__DVT b) { return a.v != MPR__K(0.0) ? a : b; }
MPR__HD MPR__DVT MPR__N(dv_nanfill)(MPR__DVT a, MPR__DVT b) { return a.v != a.v ? b : a; }
/* d root(a, n) = (1/n) |a|^(1/n - 1) da (both signs; +Inf at 0 for n > 0),
 * and -root ln|a| / n^2 dn when n varies (as pow). */
MPR__HD MPR__DVT MPR__N(dv_nth_root)(MPR__DVT a, MPR__DVT b) {
    MPR__R v = MPR__N(pt_nth_root)(a.v, b.v), e = MPR__K(1.0) / b.v;
    MPR__R ka = e * pow(fabs(a.v), e - MPR__K(1.0));
    MPR__R kb = (b.dx == MPR__K(0.0) && b.dy == MPR__K(0.0) && b.dz == MPR__K(0.0))
        ? MPR__K(0.0) : -v * log(fabs(a.v)) * e * e;
    return MPR__N(dv_make)(v, ka * a.dx + kb * b.dx, ka * a.dy + kb * b.dy, ka * a.dz + kb * b.dz);
}

MPR__HD MPR__DVT MPR__N(dv_op)(int op, MPR__DVT a, MPR__DVT b) {
    switch (op) {
    MPR_OPCODES(MPR__DV_CASE)
    default: return MPR__N(dv_make)(MPR__K(0.0) / MPR__K(0.0), MPR__K(0.0), MPR__K(0.0), MPR__K(0.0));
    }
}

/* Its parameters end with it, ready for the next instance. */
#undef MPR__R
#undef MPR__IVT
#undef MPR__DVT
#undef MPR__N
#undef MPR__K
#undef MPR__RDENORM
#undef MPR__RMAX
#undef MPR__RSTEPCLAMP
#undef MPR__STEP_K
#undef MPR__RPI
#undef MPR__RPI_UP
#undef MPR__RHALFPI_UP
#undef MPR__CU
