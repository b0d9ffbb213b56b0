/*
 * mpr-math-rules.h - interval and derivative rules (included by mpr-math.h;
 * not for direct use). The rules themselves are in mpr-math-real.inc,
 * instantiated here for float (every backend) and for double (the CPU's
 * f64 mode; CUDA and OpenCL get it only with MPR__WANT_F64). Each interval
 * rule takes `s`: 1 = sound (outward rounding), 0 = fast; callers pass a
 * constant, so inlining removes the branch.
 *
 * Per op `name` of the opcode table (mpr-ops.def) the template defines
 *   mpr__pt_<name>(a[, b])                 point value
 *   mpr__iv_<name>(a[, b], s[, &choice])   interval (choice: kind CHOICE)
 *   mpr__dv_<name>(a[, b])                 value and gradient
 * (double: mpr__d_pt_*, mpr__d_iv_*, mpr__d_dv_*) and, generated from the
 * table, the dispatchers mpr__pt_op, mpr__iv_op and mpr__dv_op.
 */
#ifndef MPR_MATH_RULES_H
#define MPR_MATH_RULES_H

/* Cases of the generated dispatchers, one per kind of op (token-pasted on
 * the table's `kind` and `arity` columns). The rule's stem (pt_add, ...) is
 * pasted at the first level: OpenCL compilers define some function names
 * (sqrt, abs, ...) as macros, which must not expand inside the stems. */
#define MPR__ARGS_1(f, a, b) f(a)
#define MPR__ARGS_2(f, a, b) f(a, b)
#define MPR__IVARGS_1(f, a, b, s) f(a, s)
#define MPR__IVARGS_2(f, a, b, s) f(a, b, s)
#define MPR__PT_CASE(NAME, name, num, arity, kind, sx, vm) MPR__PT_CASE_##kind(pt_##name, num, arity)
#define MPR__PT_CASE_LEAF(stem, num, arity)
#define MPR__PT_CASE_PURE(stem, num, arity) case num: return MPR__ARGS_##arity(MPR__N(stem), a, b);
#define MPR__PT_CASE_CHOICE MPR__PT_CASE_PURE
#define MPR__PT_CASE_TAPE MPR__PT_CASE_PURE
#define MPR__DV_CASE(NAME, name, num, arity, kind, sx, vm) MPR__DV_CASE_##kind(dv_##name, num, arity)
#define MPR__DV_CASE_LEAF(stem, num, arity)
#define MPR__DV_CASE_PURE(stem, num, arity) case num: return MPR__ARGS_##arity(MPR__N(stem), a, b);
#define MPR__DV_CASE_CHOICE MPR__DV_CASE_PURE
#define MPR__DV_CASE_TAPE MPR__DV_CASE_PURE
#define MPR__IV_CASE(NAME, name, num, arity, kind, sx, vm) MPR__IV_CASE_##kind(iv_##name, num, arity)
#define MPR__IV_CASE_LEAF(stem, num, arity)
#define MPR__IV_CASE_PURE(stem, num, arity) case num: return MPR__IVARGS_##arity(MPR__N(stem), a, b, s);
#define MPR__IV_CASE_CHOICE(stem, num, arity) case num: return MPR__N(stem)(a, b, s, choice);
#define MPR__IV_CASE_TAPE MPR__IV_CASE_PURE

/* ---- float ---------------------------------------------------------- */
#define MPR__R float
#define MPR__IVT mpr__iv
#define MPR__DVT mpr__dv
#define MPR__N(x) mpr__##x
#define MPR__K(c) c##f
#define MPR__RDENORM 1.40129846e-45f
#define MPR__RMAX 3.40282347e+38f
#define MPR__RSTEPCLAMP 8.2e31f                    /* >= FLT_MAX * 2^-22 */
#define MPR__STEP_K(k) ((float)(k) * 1.1920928955078125e-07f)   /* k * 2^-23 */
#define MPR__RPI 3.14159265358979323846f
#define MPR__RPI_UP 3.1415927410125732421875f      /* float(pi) rounds up */
#define MPR__RHALFPI_UP 1.57079637050628662109375f
#define MPR__CU(x) __f##x
#include "mpr-math-real.inc"

/* ---- double --------------------------------------------------------- */
#if (!defined(__OPENCL_VERSION__) && !defined(__CUDACC__)) || defined(MPR__WANT_F64)
#define MPR__HAVE_F64_RULES 1
typedef struct mpr__ivd { double lo, hi; } mpr__ivd;
typedef struct mpr__dvd { double v, dx, dy, dz; } mpr__dvd;
#define MPR__R double
#define MPR__IVT mpr__ivd
#define MPR__DVT mpr__dvd
#define MPR__N(x) mpr__d_##x
#define MPR__K(c) c
#define MPR__RDENORM 4.9406564584124654e-324
#define MPR__RMAX 1.7976931348623157e308
#define MPR__RSTEPCLAMP 8e292                      /* >= DBL_MAX * 2^-51 */
#define MPR__STEP_K(k) ((double)(k) * 2.220446049250313e-16)    /* k * 2^-52 */
#define MPR__RPI 3.14159265358979323846
#define MPR__RPI_UP 3.1415926535897936             /* next double above pi */
#define MPR__RHALFPI_UP 1.5707963267948968
#define MPR__CU(x) __d##x
#include "mpr-math-real.inc"
#endif

/* ---- helpers ---------------------------------------------------------- */

/* Arity of an opcode (device code too), or -1. */
MPR__HD int mpr__op_arity(int op) {
    switch (op) {
#define MPR__AR_CASE(NAME, name, num, arity, kind, sx, vm) case num: return arity;
    MPR_OPCODES(MPR__AR_CASE)
#undef MPR__AR_CASE
    default: return -1;
    }
}

#define MPR__IS_LEAF 0
#define MPR__IS_PURE 0
#define MPR__IS_TAPE 0
#define MPR__IS_CHOICE 1
/* Does the op's interval rule report a choice (kind CHOICE: min, max)? */
MPR__HD int mpr__op_is_choice(int op) {
    switch (op) {
#define MPR__CH_CASE(NAME, name, num, arity, kind, sx, vm) case num: return MPR__IS_##kind;
    MPR_OPCODES(MPR__CH_CASE)
#undef MPR__CH_CASE
    default: return 0;
    }
}

/* A unit normal from a gradient; (0, 0, 1) when the gradient is zero,
 * infinite or NaN, so images never hold NaN. */
MPR__HD void mpr__normal(float gx, float gy, float gz, MPR__PRIVATE float *n) {
    float l2 = gx * gx + gy * gy + gz * gz;
    if (!(l2 > 0.0f) || l2 == MPR__INF || gx != gx || gy != gy || gz != gz) {
        /* Try a rescaled gradient before giving up (huge components). */
        float m = mpr__lmax(mpr__lmax(fabs(gx), fabs(gy)), fabs(gz));
        if (m > 0.0f && m < MPR__INF) {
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
