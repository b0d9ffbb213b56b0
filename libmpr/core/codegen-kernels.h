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
 *   MPR__CG_HAVE_ARRAYS, _BRUTE2D, _BRUTE3D, _TILED2D, _TILED3D
 *                        which kernels are wanted.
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

#if defined(MPR__CG_HAVE_BRUTE2D) && defined(MPR__CG_HAVE_PT)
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
#endif

#if defined(MPR__CG_HAVE_BRUTE3D) && defined(MPR__CG_HAVE_PT)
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
                                       mpr__iv_make(b[4], b[5]), cin + i, n, cout + i, n);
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

#if defined(MPR__CG_HAVE_PT) && defined(MPR__CG_HAVE_IV) && defined(MPR__CG_HAVE_GUIDED)
/* A one-level hierarchy of compiled code: k_tiles* evaluates the interval
 * of every T x T (x T) tile with PREFIX_iv and records its choice words
 * (word w of tile t at ch[w * ntiles + t]); k_guided* decides each pixel
 * from its tile's interval when it can (hi < 0 filled, lo >= 0 empty) and
 * else runs PREFIX_pt_g guided by the tile's choices. Tiles are numbered
 * x fastest, then y counted from the bottom, then z from the far side. The
 * images equal the brute force's bit for bit. */
#ifdef MPR__CG_HAVE_TILED2D
MPR__CG_KERNEL MPR__CG_NAME(k_tiles2d)(mpr__xform xf, mpr__u32 w, mpr__u32 h, mpr__u32 T,
                                       MPR__CG_G float *iv, MPR__CG_G mpr__u32 *ch) {
    mpr__u32 tw = (w + T - 1) / T, th = (h + T - 1) / T;
    MPR__CG_FOR(t, tw * th) {
        mpr__u32 tx = t % tw, ty = t / tw;
        mpr__u32 i1 = (tx + 1) * T < w ? (tx + 1) * T : w, j1 = (ty + 1) * T < h ? (ty + 1) * T : h;
        mpr__iv b[3];
        mpr__box(&xf, 1, (double)(tx * T), (double)(i1 - 1), (double)(ty * T), (double)(j1 - 1), 0.0, 0.0, b);
        mpr__iv r = MPR__CG_NAME(iv)(b[0], b[1], b[2], ch + t, tw * th);
        iv[2 * (size_t)t] = r.lo;
        iv[2 * (size_t)t + 1] = r.hi;
    }
}

/* Level 2: T-tiles inside the P-tiles of a level given by piv / pch (P a
 * multiple of T). A tile of a decided parent takes the parent's interval,
 * so k_guided2d decides its samples; the others run PREFIX_iv_g guided by
 * the parent's words and record their own (a decided parent's children
 * write no words: nothing reads them). */
MPR__CG_KERNEL MPR__CG_NAME(k_subtiles2d)(mpr__xform xf, mpr__u32 w, mpr__u32 h, mpr__u32 P, mpr__u32 T,
                                          const MPR__CG_G float *piv, const MPR__CG_G mpr__u32 *pch,
                                          MPR__CG_G float *iv, MPR__CG_G mpr__u32 *ch) {
    mpr__u32 tw = (w + T - 1) / T, th = (h + T - 1) / T, pw = (w + P - 1) / P, ph = (h + P - 1) / P;
    MPR__CG_FOR(t, tw * th) {
        mpr__u32 tx = t % tw, ty = t / tw, pt = ((ty * T) / P) * pw + (tx * T) / P;
        float plo = piv[2 * (size_t)pt], phi = piv[2 * (size_t)pt + 1];
        mpr__iv r;
        if (phi < 0.0f || plo >= 0.0f) {
            r = mpr__iv_make(plo, phi);
        } else {
            mpr__u32 i1 = (tx + 1) * T < w ? (tx + 1) * T : w, j1 = (ty + 1) * T < h ? (ty + 1) * T : h;
            mpr__iv b[3];
            mpr__box(&xf, 1, (double)(tx * T), (double)(i1 - 1), (double)(ty * T), (double)(j1 - 1), 0.0, 0.0, b);
            r = MPR__CG_NAME(iv_g)(b[0], b[1], b[2], pch + pt, pw * ph, ch + t, tw * th);
        }
        iv[2 * (size_t)t] = r.lo;
        iv[2 * (size_t)t + 1] = r.hi;
    }
}

MPR__CG_KERNEL MPR__CG_NAME(k_guided2d)(mpr__xform xf, mpr__u32 w, mpr__u32 h, mpr__u32 T,
                                        const MPR__CG_G float *iv, const MPR__CG_G mpr__u32 *ch,
                                        MPR__CG_G uint8_t *mask) {
    mpr__u32 tw = (w + T - 1) / T, th = (h + T - 1) / T;
    MPR__CG_FOR(p, w * h) {
        mpr__u32 i = p % w, r = p / w, j = h - 1 - r;
        mpr__u32 t = (j / T) * tw + i / T;
        float lo = iv[2 * (size_t)t], hi = iv[2 * (size_t)t + 1];
        uint8_t v;
        if (hi < 0.0f) v = 255;
        else if (lo >= 0.0f) v = 0;
        else {
            float q[3];
            mpr__point(&xf, mpr__world(&xf, 0, (double)i), mpr__world(&xf, 1, (double)j), xf.z2d, q);
            v = MPR__CG_NAME(pt_g)(q[0], q[1], q[2], ch + t, tw * th) < 0.0f ? (uint8_t)255 : (uint8_t)0;
        }
        mask[p] = v;
    }
}

#endif

#ifdef MPR__CG_HAVE_TILED3D
MPR__CG_KERNEL MPR__CG_NAME(k_tiles3d)(mpr__xform xf, mpr__u32 w, mpr__u32 h, mpr__u32 d, mpr__u32 T,
                                       MPR__CG_G float *iv, MPR__CG_G mpr__u32 *ch) {
    mpr__u32 tw = (w + T - 1) / T, th = (h + T - 1) / T, td = (d + T - 1) / T;
    MPR__CG_FOR(t, tw * th * td) {
        mpr__u32 tx = t % tw, ty = (t / tw) % th, tz = t / (tw * th);
        mpr__u32 i1 = (tx + 1) * T < w ? (tx + 1) * T : w, j1 = (ty + 1) * T < h ? (ty + 1) * T : h;
        mpr__u32 k1 = (tz + 1) * T < d ? (tz + 1) * T : d;
        mpr__iv b[3];
        mpr__box(&xf, 0, (double)(tx * T), (double)(i1 - 1), (double)(ty * T), (double)(j1 - 1),
                 (double)(tz * T), (double)(k1 - 1), b);
        mpr__iv r = MPR__CG_NAME(iv)(b[0], b[1], b[2], ch + t, tw * th * td);
        iv[2 * (size_t)t] = r.lo;
        iv[2 * (size_t)t + 1] = r.hi;
    }
}

/* Level 2 in 3D, as k_subtiles2d. */
MPR__CG_KERNEL MPR__CG_NAME(k_subtiles3d)(mpr__xform xf, mpr__u32 w, mpr__u32 h, mpr__u32 d, mpr__u32 P,
                                          mpr__u32 T, const MPR__CG_G float *piv, const MPR__CG_G mpr__u32 *pch,
                                          MPR__CG_G float *iv, MPR__CG_G mpr__u32 *ch) {
    mpr__u32 tw = (w + T - 1) / T, th = (h + T - 1) / T, td = (d + T - 1) / T;
    mpr__u32 pw = (w + P - 1) / P, ph = (h + P - 1) / P, pd = (d + P - 1) / P;
    MPR__CG_FOR(t, tw * th * td) {
        mpr__u32 tx = t % tw, ty = (t / tw) % th, tz = t / (tw * th);
        mpr__u32 pt = (((tz * T) / P) * ph + (ty * T) / P) * pw + (tx * T) / P;
        float plo = piv[2 * (size_t)pt], phi = piv[2 * (size_t)pt + 1];
        mpr__iv r;
        if (phi < 0.0f || plo >= 0.0f) {
            r = mpr__iv_make(plo, phi);
        } else {
            mpr__u32 i1 = (tx + 1) * T < w ? (tx + 1) * T : w, j1 = (ty + 1) * T < h ? (ty + 1) * T : h;
            mpr__u32 k1 = (tz + 1) * T < d ? (tz + 1) * T : d;
            mpr__iv b[3];
            mpr__box(&xf, 0, (double)(tx * T), (double)(i1 - 1), (double)(ty * T), (double)(j1 - 1),
                     (double)(tz * T), (double)(k1 - 1), b);
            r = MPR__CG_NAME(iv_g)(b[0], b[1], b[2], pch + pt, pw * ph * pd, ch + t, tw * th * td);
        }
        iv[2 * (size_t)t] = r.lo;
        iv[2 * (size_t)t + 1] = r.hi;
    }
}

/* The column of pixel (i, r), tile by tile from the nearest: an empty tile
 * is skipped whole, a filled one ends the march at its top voxel, an
 * ambiguous one is marched voxel by voxel with guided code. */
MPR__CG_KERNEL MPR__CG_NAME(k_guided3d)(mpr__xform xf, mpr__u32 w, mpr__u32 h, mpr__u32 d, mpr__u32 T,
                                        const MPR__CG_G float *iv, const MPR__CG_G mpr__u32 *ch,
                                        MPR__CG_G uint16_t *depth) {
    mpr__u32 tw = (w + T - 1) / T, th = (h + T - 1) / T, td = (d + T - 1) / T, nt = tw * th * td;
    MPR__CG_FOR(p, w * h) {
        mpr__u32 i = p % w, r = p / w, j = h - 1 - r;
        double sx = mpr__world(&xf, 0, (double)i), sy = mpr__world(&xf, 1, (double)j);
        mpr__u32 hit = 0;
        for (mpr__u32 tz = td; tz > 0 && !hit; tz--) {
            mpr__u32 t = ((tz - 1) * th + j / T) * tw + i / T;
            float lo = iv[2 * (size_t)t], hi = iv[2 * (size_t)t + 1];
            mpr__u32 k0 = (tz - 1) * T, k1 = tz * T < d ? tz * T : d;
            if (lo >= 0.0f) continue;
            if (hi < 0.0f) { hit = k1; break; }
            for (mpr__u32 k = k1; k > k0; k--) {
                float q[3];
                mpr__point(&xf, sx, sy, mpr__world(&xf, 2, (double)(k - 1)), q);
                if (MPR__CG_NAME(pt_g)(q[0], q[1], q[2], ch + t, nt) < 0.0f) { hit = k; break; }
            }
        }
        depth[p] = (uint16_t)hit;
    }
}
#endif
#endif
