/*
 * cpu-sample.c - the model points of a block of samples, many at once.
 *
 * The same rule as one sample at a time (mpr__world, mpr__point of
 * mpr-sample.h, called here), in loops the compiler vectorises: under a
 * projective view every sample costs a 4x4 product and three divisions in
 * double, which dominated 3D renders with the benchmark camera before.
 * Built for several instruction sets (core/simd.h); IEEE double
 * operations in the same order, so every clone gives the same floats.
 */
#include "config.h"
#include "cpu-sample.h"
#include "core/simd.h"

MPR__CLONES
void mpr__cpu_sample_block(const mpr__xform *xf, int is3d, uint32_t i0, uint32_t ni, uint32_t j0,
                           uint32_t nj, uint32_t k0, uint32_t nk, float *x, float *y, float *z) {
    double wx[MPR__SAMPLE_BLOCK], wy[MPR__SAMPLE_BLOCK], wz[MPR__SAMPLE_BLOCK];
    double sx[MPR__SAMPLE_BLOCK], sy[MPR__SAMPLE_BLOCK], sz[MPR__SAMPLE_BLOCK];
    for (uint32_t i = 0; i < ni; i++) wx[i] = mpr__world(xf, 0, i0 + i);
    for (uint32_t j = 0; j < nj; j++) wy[j] = mpr__world(xf, 1, j0 + j);
    for (uint32_t k = 0; k < nk; k++) wz[k] = is3d ? mpr__world(xf, 2, k0 + k) : xf->z2d;
    uint32_t n = 0;
    for (uint32_t k = 0; k < nk; k++)
        for (uint32_t j = 0; j < nj; j++)
            for (uint32_t i = 0; i < ni; i++, n++) { sx[n] = wx[i]; sy[n] = wy[j]; sz[n] = wz[k]; }
    if (xf->identity) {
        for (uint32_t q = 0; q < n; q++) { x[q] = (float)sx[q]; y[q] = (float)sy[q]; z[q] = (float)sz[q]; }
        return;
    }
    for (uint32_t q = 0; q < n; q++) {
        float p[3];
        mpr__point(xf, sx[q], sy[q], sz[q], p);
        x[q] = p[0]; y[q] = p[1]; z[q] = p[2];
    }
}

/* Boxes in chunks of this many blocks (8 corners each). */
#define MPR__BOX_CHUNK 16

MPR__CLONES
void mpr__cpu_box_batch(const mpr__xform *xf, int is2d, uint32_t n, const uint32_t (*blk)[6],
                        mpr__iv *bx, mpr__iv *by, mpr__iv *bz) {
    if (xf->identity) {
        for (uint32_t q = 0; q < n; q++) {
            mpr__iv box[3];
            mpr__box(xf, is2d, blk[q][0], blk[q][1], blk[q][2], blk[q][3], blk[q][4], blk[q][5], box);
            bx[q] = box[0]; by[q] = box[1]; bz[q] = box[2];
        }
        return;
    }
    enum { N = 8 * MPR__BOX_CHUNK };
    double sx[N], sy[N], sz[N], qx[N], qy[N], qz[N], qw[N];
    for (uint32_t q0 = 0; q0 < n; q0 += MPR__BOX_CHUNK) {
        uint32_t nq = n - q0 < MPR__BOX_CHUNK ? n - q0 : MPR__BOX_CHUNK, nc = 8 * nq;
        /* The corners of each block, in mpr__box's order. */
        for (uint32_t q = 0; q < nq; q++) {
            const uint32_t *b = blk[q0 + q];
            double x0 = mpr__world(xf, 0, b[0]), x1 = mpr__world(xf, 0, b[1]);
            double y0 = mpr__world(xf, 1, b[2]), y1 = mpr__world(xf, 1, b[3]);
            double z0 = is2d ? xf->z2d : mpr__world(xf, 2, b[4]);
            double z1 = is2d ? xf->z2d : mpr__world(xf, 2, b[5]);
            for (int c = 0; c < 8; c++) {
                sx[8 * q + c] = (c & 1) ? x1 : x0;
                sy[8 * q + c] = (c & 2) ? y1 : y0;
                sz[8 * q + c] = (c & 4) ? z1 : z0;
            }
        }
        for (uint32_t c = 0; c < nc; c++) {
            double p[4];
            mpr__project(xf, sx[c], sy[c], sz[c], p);
            qx[c] = p[0] / p[3]; qy[c] = p[1] / p[3]; qz[c] = p[2] / p[3]; qw[c] = p[3];
        }
        for (uint32_t q = 0; q < nq; q++) {
            mpr__iv box[3];
            double lo[3] = {1e308, 1e308, 1e308}, hi[3] = {-1e308, -1e308, -1e308};
            int behind = 0;
            for (int c = 0; c < 8; c++) {
                uint32_t k = 8 * q + (uint32_t)c;
                double v[3] = {qx[k], qy[k], qz[k]};
                behind |= !(qw[k] > 0.0);
                for (int a = 0; a < 3; a++) {
                    lo[a] = v[a] < lo[a] ? v[a] : lo[a];
                    hi[a] = v[a] > hi[a] ? v[a] : hi[a];
                }
            }
            if (behind) box[0] = box[1] = box[2] = mpr__iv_full();
            else mpr__box_round(lo, hi, box);
            bx[q0 + q] = box[0]; by[q0 + q] = box[1]; bz[q0 + q] = box[2];
        }
    }
}
