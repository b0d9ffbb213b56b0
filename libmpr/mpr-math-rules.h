/*
 * mpr-math-rules.h - interval and derivative rules (included by mpr-math.h;
 * not for direct use). The rules themselves are in mpr-math-real.inc,
 * instantiated here for float (every backend) and for double (the CPU's
 * f64 mode; CUDA and OpenCL get it only with MPR_WANT_F64). Each interval
 * rule takes `s`: 1 = sound (outward rounding), 0 = fast; callers pass a
 * constant, so inlining removes the branch.
 */
#ifndef MPR_MATH_RULES_H
#define MPR_MATH_RULES_H

/* ---- float ---------------------------------------------------------- */
#define MPR_R float
#define MPR_IVT mpr_iv
#define MPR_DVT mpr_dv
#define MPR_N(x) mpr__##x
#define MPR_PT(x) mpr_pt_##x
#define MPR_IVF(x) mpr_iv_##x
#define MPR_K(c) c##f
#define MPR_RDENORM 1.40129846e-45f
#define MPR_RMAX 3.40282347e+38f
#define MPR_RSTEPCLAMP 8.2e31f                    /* >= FLT_MAX * 2^-22 */
#define MPR__STEP_K(k) ((float)(k) * 1.1920928955078125e-07f)   /* k * 2^-23 */
#define MPR_RPI 3.14159265358979323846f
#define MPR_RPI_UP 3.1415927410125732421875f      /* float(pi) rounds up */
#define MPR_RHALFPI_UP 1.57079637050628662109375f
#define MPR_CU(x) __f##x
#include "mpr-math-real.inc"

/* ---- double --------------------------------------------------------- */
#if (!defined(__OPENCL_VERSION__) && !defined(__CUDACC__)) || defined(MPR_WANT_F64)
#define MPR_HAVE_F64_RULES 1
typedef struct mpr_ivd { double lo, hi; } mpr_ivd;
typedef struct mpr_dvd { double v, dx, dy, dz; } mpr_dvd;
#define MPR_R double
#define MPR_IVT mpr_ivd
#define MPR_DVT mpr_dvd
#define MPR_N(x) mpr__d_##x
#define MPR_PT(x) mpr_dpt_##x
#define MPR_IVF(x) mpr_ivd_##x
#define MPR_K(c) c
#define MPR_RDENORM 4.9406564584124654e-324
#define MPR_RMAX 1.7976931348623157e308
#define MPR_RSTEPCLAMP 8e292                      /* >= DBL_MAX * 2^-51 */
#define MPR__STEP_K(k) ((double)(k) * 2.220446049250313e-16)    /* k * 2^-52 */
#define MPR_RPI 3.14159265358979323846
#define MPR_RPI_UP 3.1415926535897936             /* next double above pi */
#define MPR_RHALFPI_UP 1.5707963267948968
#define MPR_CU(x) __d##x
#include "mpr-math-real.inc"
#endif

/* ---- float entry points and helpers ----------------------------------- */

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
