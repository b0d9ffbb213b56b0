/*
 * gp-kernels.inc - the pipeline's kernels for one real type (included by
 * gp-pipeline.h: float, then double when MPR__GP_DOUBLE is set), each in
 * two memory spaces for its slot arrays (gp-space.inc, included twice).
 * No include guard: one inclusion per real type.
 */

#ifdef MPR__GP_DOUBLE
#  define MPR__GR double
#  define MPR__GR2 double2
#  define MPR__GR2M(a, b) MPR__D2(a, b)
#  define MPR__GR4 MPR__GP_DOUBLE4
#  define MPR__GR4M(a, b, c, d) MPR__D4(a, b, c, d)
#  define MPR__GIV mpr__ivd
#  define MPR__GDV mpr__dvd
#  define MPR__GM(x) mpr__d_##x
#  define MPR__GRS d
#  define MPR__GOFF_CONSTS off_consts_d
#else
#  define MPR__GR float
#  define MPR__GR2 float2
#  define MPR__GR2M(a, b) MPR__F2(a, b)
#  define MPR__GR4 float4
#  define MPR__GR4M(a, b, c, d) MPR__F4(a, b, c, d)
#  define MPR__GIV mpr__iv
#  define MPR__GDV mpr__dv
#  define MPR__GM(x) mpr__##x
#  define MPR__GRS f
#  define MPR__GOFF_CONSTS off_consts
#endif

/* Names of this real type's helpers. */
#define MPR__GRN(x) MPR__GP_XCAT3(mpr__gp_, x, MPR__GRS)

/* The interval of box axis values, of a constant, of a slot value. */
MPR__DEV MPR__GIV MPR__GRN(civ_)(MPR__GR c) { return MPR__GM(iv_norm)(MPR__GM(iv_make)(c, c)); }
MPR__DEV MPR__GIV MPR__GRN(iv2_)(MPR__GR2 v) { return MPR__GM(iv_make)(v.x, v.y); }
MPR__DEV MPR__GR2 MPR__GRN(v2_)(MPR__GIV v) { return MPR__GR2M(v.lo, v.hi); }

/* A min/max's choice `ch` from its intervals a, b, with the sign demand
 * of its first word x when `on` (gp-format.h, mpr__gp_params.demand). */
MPR__DEV int MPR__GRN(dem_)(int on, uint32_t x, MPR__GIV a, MPR__GIV b, int ch) {
    const uint32_t d = (x >> 8) & (MPR__GP_FL_LT | MPR__GP_FL_GT), op = x & 0xffu;
    /* (only min and max are marked; a decided one's COPY keeps its flags) */
    if (ch || !d || !on || (op != (uint32_t)MPR_OP_MIN && op != (uint32_t)MPR_OP_MAX)) return ch;
    return MPR__GM(iv_signch)((int)(op == (uint32_t)MPR_OP_MIN), d == MPR__GP_FL_LT, (MPR__GR)0, a, b, 0);
}

MPR__DEV MPR__G const MPR__GR *MPR__GRN(consts_)(MPR__G uint8_t *arena, MPR__PC mpr__gp_params *P) {
    return (MPR__G const MPR__GR *)(arena + P->MPR__GOFF_CONSTS);
}

#ifdef MPR__GP_DOUBLE
/* The f64 box: exact for an affine view; under a projective one the
 * hull of the corners, widened for the rounding of interior points (the
 * CPU backend's f64 rule). */
MPR__DEV void mpr__gp_dbox(const MPR__PRIVATE mpr__xform *x, int is2d, double i0, double i1,
                            double j0, double j1, double k0, double k1, MPR__PRIVATE mpr__ivd *box) {
    double s0[3], s1[3];
    s0[0] = mpr__world(x, 0, i0); s1[0] = mpr__world(x, 0, i1);
    s0[1] = mpr__world(x, 1, j0); s1[1] = mpr__world(x, 1, j1);
    if (is2d) { s0[2] = x->z2d; s1[2] = x->z2d; }
    else { s0[2] = mpr__world(x, 2, k0); s1[2] = mpr__world(x, 2, k1); }
    if (x->identity) {
        for (int a = 0; a < 3; a++) box[a] = mpr__d_iv_make(s0[a], s1[a]);
        return;
    }
    double lo[3] = {1e308, 1e308, 1e308}, hi[3] = {-1e308, -1e308, -1e308};
    for (int c = 0; c < 8; c++) {
        double q[4];
        mpr__project(x, (c & 1) ? s1[0] : s0[0], (c & 2) ? s1[1] : s0[1], (c & 4) ? s1[2] : s0[2], q);
        if (!(q[3] > 0.0)) {
            box[0] = box[1] = box[2] = mpr__d_iv_full();
            return;
        }
        for (int a = 0; a < 3; a++) {
            const double v = q[a] / q[3];
            lo[a] = v < lo[a] ? v : lo[a];
            hi[a] = v > hi[a] ? v : hi[a];
        }
    }
    for (int a = 0; a < 3; a++)
        box[a] = mpr__d_iv_make(lo[a] - 1e-13 * (1.0 + fabs(lo[a])), hi[a] + 1e-13 * (1.0 + fabs(hi[a])));
}
/* The f64 normal: scaled before narrowing, so huge or tiny gradients
 * survive (the CPU backend's rule). */
MPR__DEV void mpr__gp_dnormal(double gx, double gy, double gz, MPR__PRIVATE float *n) {
    double m = fabs(gx) > fabs(gy) ? fabs(gx) : fabs(gy);
    m = fabs(gz) > m ? fabs(gz) : m;
    if (!(m > 0.0) || m != m || m > 1e308) m = 1.0;
    mpr__normal((float)(gx / m), (float)(gy / m), (float)(gz / m), n);
}
#  define MPR__GBOX mpr__gp_dbox
#  define MPR__GPOINT mpr__point_d
#  define MPR__GNORMAL mpr__gp_dnormal
#else
#  define MPR__GBOX mpr__box
#  define MPR__GPOINT mpr__point
#  define MPR__GNORMAL mpr__normal
#endif

/* Sample coordinates of (i, j, k) (k ignored in 2D). */
MPR__DEV void MPR__GRN(point_)(const MPR__PRIVATE mpr__xform *xf, int is3d, uint32_t i, uint32_t j,
                               uint32_t k, MPR__PRIVATE MPR__GR *p) {
    const double sz = is3d ? mpr__world(xf, 2, k) : xf->z2d;
    MPR__GPOINT(xf, mpr__world(xf, 0, i), mpr__world(xf, 1, j), sz, p);
}

/* The box of samples [i0, i1] x [j0, j1] x [k0, k1]. */
MPR__DEV void MPR__GRN(box_)(const MPR__PRIVATE mpr__xform *xf, int is3d, uint32_t i0, uint32_t i1,
                             uint32_t j0, uint32_t j1, uint32_t k0, uint32_t k1,
                             MPR__PRIVATE MPR__GIV *b) {
    MPR__GBOX(xf, !is3d, i0, i1, j0, j1, k0, k1, b);
    for (int a = 0; a < 3; a++) b[a] = MPR__GM(iv_norm)(b[a]);
}

#define MPR__GS MPR__L
#define MPR__GSS l
#include "gp-space.inc"
#undef MPR__GS
#undef MPR__GSS
#define MPR__GS MPR__G
#define MPR__GSS g
#define MPR__GS_GLOBAL 1
#include "gp-space.inc"
#undef MPR__GS
#undef MPR__GSS
#undef MPR__GS_GLOBAL

#undef MPR__GR
#undef MPR__GR2
#undef MPR__GR2M
#undef MPR__GR4
#undef MPR__GR4M
#undef MPR__GIV
#undef MPR__GDV
#undef MPR__GM
#undef MPR__GRS
#undef MPR__GOFF_CONSTS
#undef MPR__GRN
#undef MPR__GBOX
#undef MPR__GPOINT
#undef MPR__GNORMAL
