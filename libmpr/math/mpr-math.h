/*
 * mpr-math.h - the semantics of every opcode, written once for all backends.
 *
 * This header compiles as C11 (the CPU backend), as CUDA (nvcc defines
 * __CUDACC__) and as OpenCL C (__OPENCL_VERSION__). For every op of the
 * opcode table (mpr-ops.def, included here) it defines
 *   - point evaluation            mpr__pt_<op>(a[, b])             float
 *   - interval evaluation         mpr__iv_<op>(a[, b], s[, &choice]) s: 1 sound, 0 fast
 *   - forward-mode derivatives    mpr__dv_<op>(a[, b])             value + grad
 * with generated dispatchers mpr__pt_op, mpr__iv_op, mpr__dv_op (and their
 * double twins mpr__d_* on the CPU); libmpr/math/mpr-sample.h has the
 * sample-coordinate rule every backend uses.
 *
 * POINT SEMANTICS are IEEE single precision with C's functions (sqrt of a
 * negative number is NaN, x/0 is +-Inf, ...), except min and max, which
 * follow fmin/fmax: a NaN operand is ignored. A sample is "filled" iff
 * f < 0, so NaN samples are empty.
 *
 * INTERVAL SEMANTICS. An interval [lo, hi] returned by a rule contains the
 * value of the op at every point of the input box. The interval
 * [-Inf, +Inf] ("full") is also the UNKNOWN interval: it is returned
 * whenever the op may produce NaN somewhere in the box, and every rule
 * maps a full input to a full output (min/max excepted: fmin ignores NaN).
 * Hence a non-full interval never hides a NaN, which is what lets the
 * renderer call a tile filled (hi < 0) or prune a min/max. Per-op rules at
 * the domain edges (README "Interval rules" lists them):
 *   +, -, *      endpoints; a NaN endpoint (Inf - Inf, 0 * Inf) -> full
 *   /            divisor containing 0 -> full
 *   sqrt, log    lower bound < 0 -> full; log(0) = -Inf
 *   asin, acos   outside [-1, 1] -> full
 *   sin, cos     exact extrema via the critical points k*pi/2, judged with
 *                a margin (|x| > 1e4 or width >= 2 pi -> [-1, 1]);
 *                an infinite endpoint -> full
 *   tan          a pole possibly inside -> full
 *   exp, atan    monotone; exp >= 0
 *   atan2        the box touches the origin or the negative x axis
 *                (the branch cut) -> [-pi, pi]; else the corners
 *   pow          base >= 0: corners (monotone in each argument);
 *                negative base: exact integer exponent handled, else full
 *   mod          divisor containing 0 or Inf -> full; a point divisor
 *                c > 0 within one period -> exact; else [0, c] / [c, 0]
 * SOUND mode rounds every bound outward: + - * / sqrt by one ulp (zero
 * results of + and - are exact and kept; the sign of a zero product tells
 * the side), other functions by MPR__TRANS_ULPS ulps of the platform's
 * documented error (CUDA uses its directed-rounding intrinsics instead for
 * + - * / sqrt). FAST mode skips all rounding (round-to-nearest bounds).
 */
#ifndef MPR_MATH_H
#define MPR_MATH_H

/* ---- platform layer ---------------------------------------------- */

#if defined(__OPENCL_VERSION__)
#  define MPR__HD static inline
#  define MPR__PRIVATE __private
#  define MPR__INF INFINITY
typedef uint mpr__u32;
MPR__HD float mpr__bits_to_float(mpr__u32 u) { return as_float(u); }
MPR__HD mpr__u32 mpr__float_to_bits(float f) { return as_uint(f); }
#  define MPR__TRANS_ULPS 6
#  define MPR__POW_ULPS 16
#elif defined(__CUDACC__)
#  define MPR__HD static __host__ __device__ __forceinline__
#  define MPR__PRIVATE
#  define MPR__INF INFINITY
#  include <stdint.h>
#  include <math.h>
typedef uint32_t mpr__u32;
MPR__HD float mpr__bits_to_float(mpr__u32 u) {
#  ifdef __CUDA_ARCH__
    return __uint_as_float(u);
#  else
    float f; memcpy(&f, &u, 4); return f;
#  endif
}
MPR__HD mpr__u32 mpr__float_to_bits(float f) {
#  ifdef __CUDA_ARCH__
    return __float_as_uint(f);
#  else
    mpr__u32 u; memcpy(&u, &f, 4); return u;
#  endif
}
#  define MPR__TRANS_ULPS 4
#  define MPR__POW_ULPS 8
#else
#  include <math.h>
#  include <stdint.h>
#  include <string.h>
#  define MPR__HD static inline
#  define MPR__PRIVATE
#  define MPR__INF INFINITY
typedef uint32_t mpr__u32;
MPR__HD float mpr__bits_to_float(mpr__u32 u) { float f; memcpy(&f, &u, 4); return f; }
MPR__HD mpr__u32 mpr__float_to_bits(float f) { mpr__u32 u; memcpy(&u, &f, 4); return u; }
/* glibc documents <= 1 ulp for the float functions used here (libm's
 * "known maximum errors" table for x86_64 and aarch64); 4 leaves margin
 * for other C libraries of similar quality. */
#  define MPR__TRANS_ULPS 4
#  define MPR__POW_ULPS 8
#endif

#define MPR__PI_F     3.14159265358979323846f
#define MPR__HALFPI_UP 1.57079637050628662109375f   /* float(pi/2) rounds up */
#define MPR__PI_UP     3.1415927410125732421875f    /* float(pi) rounds up */
#define MPR__DENORM_MIN 1.40129846e-45f
#define MPR__FLT_MAX 3.40282347e+38f

typedef struct mpr__iv { float lo, hi; } mpr__iv;
typedef struct mpr__dv { float v, dx, dy, dz; } mpr__dv;

/* The next float towards +Inf / -Inf (NaN and the infinity in that
 * direction are kept; +-0 step to the smallest denormal). */
MPR__HD float mpr__next_up(float x) {
    if (x != x || x == MPR__INF) return x;
    if (x == 0.0f) return MPR__DENORM_MIN;
    mpr__u32 u = mpr__float_to_bits(x);
    return mpr__bits_to_float(x > 0.0f ? u + 1u : u - 1u);
}
MPR__HD float mpr__next_dn(float x) { return -mpr__next_up(-x); }
MPR__HD float mpr__ulps_up(float x, int k) { for (int i = 0; i < k; i++) x = mpr__next_up(x); return x; }
MPR__HD float mpr__ulps_dn(float x, int k) { for (int i = 0; i < k; i++) x = mpr__next_dn(x); return x; }

#include "mpr-ops.def"

/* Device code that cannot include mpr.h (OpenCL C) gets the opcode names
 * from the same table. */
#ifndef MPR_H
enum mpr_op {
#define MPR__OP_ENUM(NAME, name, num, arity, kind, sx, vm) MPR_OP_##NAME = num,
    MPR_OPCODES(MPR__OP_ENUM)
#undef MPR__OP_ENUM
    MPR_OP__MAX = MPR_OP_LIMIT
};
#endif

#include "mpr-math-rules.h"

#endif /* MPR_MATH_H */
