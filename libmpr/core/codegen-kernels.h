/*
 * codegen-kernels.h - the kernels of generated modules (codegen.h, part 5):
 * array evaluation of a tape's functions, for tests, and the brute force
 * (every pixel or voxel runs the whole tape), for benchmarks. Written once
 * for the three dialects; the module defines, before this text:
 *   MPR__CG_NAME(x)      the tape's names (PREFIX_x)
 *   MPR__CG_KERNEL       a kernel's head (`extern "C" __global__ void`,
 *                        `__kernel void`, or `void` in C)
 *   MPR__CG_G            the address space of kernel arrays
 *   MPR__CG_FOR(i, n)    one item i per thread (a grid-stride loop on a
 *                        GPU, a plain loop in C)
 *   MPR__CG_HAVE_PT, _IV, _DV, _GUIDED   which functions exist;
 *   MPR__CG_HAVE_ARRAYS, _BRUTE          which kernels are wanted.
 * Embedded by codegen-embed.sh; never compiled on its own.
 */

#ifdef MPR__CG_HAVE_ARRAYS
#ifdef MPR__CG_HAVE_PT
MPR__CG_KERNEL MPR__CG_NAME(k_pt)(mpr__u32 n, const MPR__CG_G float *xs, const MPR__CG_G float *ys,
                                  const MPR__CG_G float *zs, MPR__CG_G float *out) {
    MPR__CG_FOR(i, n) out[i] = MPR__CG_NAME(pt)(xs[i], ys[i], zs[i]);
}
#endif

#endif /* MPR__CG_HAVE_ARRAYS (continued below) */

#ifdef MPR__CG_HAVE_BRUTE
/* Pixel (i, row r from the top) of a w x h slice. */
MPR__CG_KERNEL MPR__CG_NAME(k_brute2d)(mpr__xform xf, mpr__u32 w, mpr__u32 h,
                                       MPR__CG_G uint8_t *mask) {
    MPR__CG_FOR(p, w * h) {
        mpr__u32 i = p % w, r = p / w;
        float q[3];
        mpr__point(&xf, mpr__world(&xf, 0, (double)i), mpr__world(&xf, 1, (double)(h - 1 - r)),
                   xf.z2d, q);
        mask[p] = MPR__CG_NAME(pt)(q[0], q[1], q[2]) < 0.0f ? (uint8_t)255 : (uint8_t)0;
    }
}

/* The column of pixel (i, r), from the nearest layer down to the first
 * filled voxel. */
MPR__CG_KERNEL MPR__CG_NAME(k_brute3d)(mpr__xform xf, mpr__u32 w, mpr__u32 h, mpr__u32 d,
                                       MPR__CG_G uint16_t *depth) {
    MPR__CG_FOR(p, w * h) {
        mpr__u32 i = p % w, r = p / w;
        double sx = mpr__world(&xf, 0, (double)i), sy = mpr__world(&xf, 1, (double)(h - 1 - r));
        mpr__u32 hit = 0;
        for (mpr__u32 k = d; k > 0; k--) {
            float q[3];
            mpr__point(&xf, sx, sy, mpr__world(&xf, 2, (double)(k - 1)), q);
            if (MPR__CG_NAME(pt)(q[0], q[1], q[2]) < 0.0f) { hit = k; break; }
        }
        depth[p] = (uint16_t)hit;
    }
}
#endif

#ifdef MPR__CG_HAVE_ARRAYS

#ifdef MPR__CG_HAVE_IV
MPR__CG_KERNEL MPR__CG_NAME(k_iv)(mpr__u32 n, const MPR__CG_G float *box, MPR__CG_G float *out,
                                  MPR__CG_G mpr__u32 *cout) {
    MPR__CG_FOR(i, n) {
        const MPR__CG_G float *b = box + 6 * (size_t)i;
        mpr__iv r = MPR__CG_NAME(iv)(mpr__iv_make(b[0], b[1]), mpr__iv_make(b[2], b[3]),
                                     mpr__iv_make(b[4], b[5]), cout + i, n);
        out[2 * (size_t)i] = r.lo;
        out[2 * (size_t)i + 1] = r.hi;
    }
}
#endif

#ifdef MPR__CG_HAVE_DV
MPR__CG_KERNEL MPR__CG_NAME(k_dv)(mpr__u32 n, const MPR__CG_G float *xs, const MPR__CG_G float *ys,
                                  const MPR__CG_G float *zs, MPR__CG_G float *out) {
    MPR__CG_FOR(i, n) {
        mpr__dv r = MPR__CG_NAME(dv)(mpr__dv_make(xs[i], 1.0f, 0.0f, 0.0f),
                                     mpr__dv_make(ys[i], 0.0f, 1.0f, 0.0f),
                                     mpr__dv_make(zs[i], 0.0f, 0.0f, 1.0f));
        MPR__CG_G float *o = out + 4 * (size_t)i;
        o[0] = r.v; o[1] = r.dx; o[2] = r.dy; o[3] = r.dz;
    }
}
#endif

#ifdef MPR__CG_HAVE_GUIDED
#ifdef MPR__CG_HAVE_PT
MPR__CG_KERNEL MPR__CG_NAME(k_pt_g)(mpr__u32 n, const MPR__CG_G float *xs, const MPR__CG_G float *ys,
                                    const MPR__CG_G float *zs, MPR__CG_G float *out,
                                    const MPR__CG_G mpr__u32 *cin) {
    MPR__CG_FOR(i, n) out[i] = MPR__CG_NAME(pt_g)(xs[i], ys[i], zs[i], cin + i, n);
}
#endif
#ifdef MPR__CG_HAVE_IV
MPR__CG_KERNEL MPR__CG_NAME(k_iv_g)(mpr__u32 n, const MPR__CG_G float *box, MPR__CG_G float *out,
                                    const MPR__CG_G mpr__u32 *cin, MPR__CG_G mpr__u32 *cout) {
    MPR__CG_FOR(i, n) {
        const MPR__CG_G float *b = box + 6 * (size_t)i;
        mpr__iv r = MPR__CG_NAME(iv_g)(mpr__iv_make(b[0], b[1]), mpr__iv_make(b[2], b[3]),
                                       mpr__iv_make(b[4], b[5]), cin + i, cout + i, n);
        out[2 * (size_t)i] = r.lo;
        out[2 * (size_t)i + 1] = r.hi;
    }
}
#endif
#ifdef MPR__CG_HAVE_DV
MPR__CG_KERNEL MPR__CG_NAME(k_dv_g)(mpr__u32 n, const MPR__CG_G float *xs, const MPR__CG_G float *ys,
                                    const MPR__CG_G float *zs, MPR__CG_G float *out,
                                    const MPR__CG_G mpr__u32 *cin) {
    MPR__CG_FOR(i, n) {
        mpr__dv r = MPR__CG_NAME(dv_g)(mpr__dv_make(xs[i], 1.0f, 0.0f, 0.0f),
                                       mpr__dv_make(ys[i], 0.0f, 1.0f, 0.0f),
                                       mpr__dv_make(zs[i], 0.0f, 0.0f, 1.0f), cin + i, n);
        MPR__CG_G float *o = out + 4 * (size_t)i;
        o[0] = r.v; o[1] = r.dx; o[2] = r.dy; o[3] = r.dz;
    }
}
#endif
#endif
#endif /* MPR__CG_HAVE_ARRAYS */
