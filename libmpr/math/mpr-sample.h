/*
 * mpr-sample.h - where samples are, computed identically by every backend.
 *
 * For sample index (i, j, k) (j counted from the bottom, k from the far
 * side) the world coordinate on axis a is
 *       s_a = lower_a + (idx + 0.5) * step_a,   step_a = (upper_a - lower_a) / n_a
 * evaluated in double as one multiply and one add (never fused: build with
 * -ffp-contract=off / FP_CONTRACT OFF / __dmul_rn), then the model point is
 * M (s, 1) with x, y, z divided by w, rounded to float once. In 2D,
 * s_z = (lower_z + upper_z) / 2.
 *
 * Needs double precision (OpenCL: cl_khr_fp64).
 */
#ifndef MPR_SAMPLE_H
#define MPR_SAMPLE_H

#if defined(__CUDA_ARCH__)
#  define MPR__DMUL(a, b) __dmul_rn(a, b)
#  define MPR__DADD(a, b) __dadd_rn(a, b)
#else
#  define MPR__DMUL(a, b) ((a) * (b))
#  define MPR__DADD(a, b) ((a) + (b))
#endif

typedef struct mpr__xform {
    double m[16];          /* row-major 4x4 */
    double lo[3];          /* world lower bounds */
    double step[3];        /* world distance between samples */
    double z2d;            /* world z of a 2D slice */
    int identity;          /* m is the identity: skip the product */
    int pad;
} mpr__xform;

MPR__HD double mpr__world(const MPR__PRIVATE mpr__xform *x, int axis, double idx) {
    return MPR__DADD(x->lo[axis], MPR__DMUL(idx + 0.5, x->step[axis]));
}

MPR__HD void mpr__project(const MPR__PRIVATE mpr__xform *x, double sx, double sy, double sz,
                         MPR__PRIVATE double *q) {
    for (int r = 0; r < 4; r++) {
        const double *m = x->m + 4 * r;
        q[r] = MPR__DADD(MPR__DADD(MPR__DADD(MPR__DMUL(m[0], sx), MPR__DMUL(m[1], sy)),
                                   MPR__DMUL(m[2], sz)), m[3]);
    }
}

/* The float model point of a world point. */
MPR__HD void mpr__point(const MPR__PRIVATE mpr__xform *x, double sx, double sy, double sz,
                       MPR__PRIVATE float *p) {
    if (x->identity) { p[0] = (float)sx; p[1] = (float)sy; p[2] = (float)sz; return; }
    double q[4];
    mpr__project(x, sx, sy, sz, q);
    p[0] = (float)(q[0] / q[3]);
    p[1] = (float)(q[1] / q[3]);
    p[2] = (float)(q[2] / q[3]);
}

/* The double model point of a world point (the f64 mode: never rounded to
 * float). */
MPR__HD void mpr__point_d(const MPR__PRIVATE mpr__xform *x, double sx, double sy, double sz,
                          MPR__PRIVATE double *p) {
    if (x->identity) { p[0] = sx; p[1] = sy; p[2] = sz; return; }
    double q[4];
    mpr__project(x, sx, sy, sz, q);
    p[0] = q[0] / q[3];
    p[1] = q[1] / q[3];
    p[2] = q[2] / q[3];
}

MPR__HD float mpr__d2f_dn(double d) {
    float f = (float)d;
    return ((double)f > d) ? mpr__next_dn(f) : f;
}
MPR__HD float mpr__d2f_up(double d) {
    float f = (float)d;
    return ((double)f < d) ? mpr__next_up(f) : f;
}

/* Intervals holding the model points of every sample with indices in
 * [i0, i1] x [j0, j1] x [k0, k1] (inclusive; k ignored when is2d). The
 * projective image of a box lies in the hull of its corners while w keeps
 * its sign; if w may be <= 0 the result is full. */
/* The float box of a projective block from the hull [lo, hi] of its
 * projected corners (mpr__box; the CPU's batched boxes share it). */
MPR__HD void mpr__box_round(const MPR__PRIVATE double *lo, const MPR__PRIVATE double *hi,
                           MPR__PRIVATE mpr__iv *out) {
    for (int a = 0; a < 3; a++) {
        /* Margin for the double rounding of interior points. */
        double ml = 1e-9 * (1.0 + fabs(lo[a])), mh = 1e-9 * (1.0 + fabs(hi[a]));
        out[a] = mpr__iv_norm(mpr__iv_make(mpr__d2f_dn(lo[a] - ml), mpr__d2f_up(hi[a] + mh)));
    }
}

MPR__HD void mpr__box(const MPR__PRIVATE mpr__xform *x, int is2d, double i0, double i1,
                     double j0, double j1, double k0, double k1, MPR__PRIVATE mpr__iv *out) {
    double s0[3], s1[3];
    s0[0] = mpr__world(x, 0, i0); s1[0] = mpr__world(x, 0, i1);
    s0[1] = mpr__world(x, 1, j0); s1[1] = mpr__world(x, 1, j1);
    if (is2d) { s0[2] = x->z2d; s1[2] = x->z2d; }
    else { s0[2] = mpr__world(x, 2, k0); s1[2] = mpr__world(x, 2, k1); }
    if (x->identity) {
        /* Rounding to float is monotone: the sample floats lie between
         * the rounded ends, exactly. */
        for (int a = 0; a < 3; a++) {
            float u = (float)s0[a], v = (float)s1[a];
            out[a] = mpr__iv_make(mpr__lmin(u, v), mpr__lmax(u, v));
        }
        return;
    }
    double lo[3] = {1e308, 1e308, 1e308}, hi[3] = {-1e308, -1e308, -1e308};
    for (int c = 0; c < 8; c++) {
        double q[4];
        mpr__project(x, (c & 1) ? s1[0] : s0[0], (c & 2) ? s1[1] : s0[1],
                     (c & 4) ? s1[2] : s0[2], q);
        if (!(q[3] > 0.0)) {
            out[0] = out[1] = out[2] = mpr__iv_full();
            return;
        }
        for (int a = 0; a < 3; a++) {
            double v = q[a] / q[3];
            lo[a] = v < lo[a] ? v : lo[a];
            hi[a] = v > hi[a] ? v : hi[a];
        }
    }
    mpr__box_round(lo, hi, out);
}

/* Jacobian of model point with respect to world coordinates at a world
 * point: J[r][c] = d p_r / d s_c. For the identity it is the identity. */
MPR__HD void mpr__jacobian(const MPR__PRIVATE mpr__xform *x, double sx, double sy, double sz,
                          MPR__PRIVATE float *J) {
    if (x->identity) {
        for (int r = 0; r < 9; r++) J[r] = (r % 4 == 0) ? 1.0f : 0.0f;
        return;
    }
    double q[4];
    mpr__project(x, sx, sy, sz, q);
    for (int r = 0; r < 3; r++)
        for (int c = 0; c < 3; c++)
            J[3 * r + c] = (float)((x->m[4 * r + c] - q[r] / q[3] * x->m[12 + c]) / q[3]);
}

#endif /* MPR_SAMPLE_H */
