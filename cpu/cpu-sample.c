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
#include "core/errors.h"
#include "cpu-sample.h"
#include "core/simd.h"

#include <string.h>

int mpr__cpu_proj_init(mpr__cpu_proj *p, const mpr__xform *xf, int is3d, uint32_t w, uint32_t h,
                       uint32_t d) {
    uint32_t n[3] = {w, h, is3d ? d : 1};
    memset(p, 0, sizeof *p);
    for (int a = 0; a < 3; a++)
        for (int r = 0; r < 4; r++) {
            /* (3 spare entries: vector loads may run past the end.) */
            if (!(p->t[a][r] = mpr__malloc(((n[a] ? n[a] : 1) + 3) * sizeof(double)))) {
                mpr__cpu_proj_release(p);
                return -1;
            }
            for (uint32_t v = 0; v < n[a] + 3; v++) {
                uint32_t u = v < n[a] ? v : 0;
                double s = (a == 2 && !is3d) ? xf->z2d : mpr__world(xf, a, u);
                p->t[a][r][v] = MPR__DMUL(xf->m[4 * r + a], s);
            }
        }
    for (int r = 0; r < 4; r++) p->m3[r] = xf->m[4 * r + 3];
    return 0;
}

void mpr__cpu_proj_release(mpr__cpu_proj *p) {
    for (int a = 0; a < 3; a++)
        for (int r = 0; r < 4; r++) mpr__free(p->t[a][r]);
    memset(p, 0, sizeof *p);
}

/* (GCC's generic vectors: four doubles in one register where there is
 * one that wide; only inlined, so no ABI is involved.) */
#pragma GCC diagnostic ignored "-Wpsabi"
typedef double mpr__v4d __attribute__((vector_size(32)));
typedef int64_t mpr__v4l __attribute__((vector_size(32)));
typedef float mpr__v4f __attribute__((vector_size(16)));
typedef int32_t mpr__v4i __attribute__((vector_size(16)));

static inline MPR__AI mpr__v4d mpr__v4_sel(mpr__v4l m, mpr__v4d a, mpr__v4d b) {
    return (mpr__v4d)(((mpr__v4l)a & m) | ((mpr__v4l)b & ~m));
}
static inline MPR__AI mpr__v4d mpr__v4_splat(double c) { mpr__v4d v = {c, c, c, c}; return v; }
static inline MPR__AI mpr__v4d mpr__v4_abs(mpr__v4d a) {
    return (mpr__v4d)((mpr__v4l)a & ~(mpr__v4l)mpr__v4_splat(-0.0));
}
/* mpr__d2f_dn (up = 0) / mpr__d2f_up of mpr-sample.h on four lanes: the
 * nearest float, stepped one float down (up) where it lies above (below)
 * d, as mpr__next_dn / mpr__next_up step (+-0 to the smallest denormal of
 * that sign; an infinity towards the finite floats; NaN never steps). */
static inline MPR__AI mpr__v4f mpr__v4_d2f(mpr__v4d d, const int up) {
    mpr__v4f f = __builtin_convertvector(d, mpr__v4f);
    mpr__v4d back = __builtin_convertvector(f, mpr__v4d);
    mpr__v4i need = __builtin_convertvector(up ? (back < d) : (back > d), mpr__v4i);
    mpr__v4i u = (mpr__v4i)f, pos = f > 0.0f, zero = f == 0.0f;
    mpr__v4i step = up ? ((pos & 1) | (~pos & -1)) : ((pos & -1) | (~pos & 1));
    mpr__v4i tiny = {0, 0, 0, 0};
    tiny += up ? 1 : (int32_t)0x80000001u;
    mpr__v4i r = (zero & tiny) | (~zero & (u + step));
    return (mpr__v4f)((need & r) | (~need & u));
}

/* Row r of M (s, 1) for four samples: xr = their t[0][r] entries. */
static inline MPR__AI mpr__v4d mpr__v4_row(const mpr__cpu_proj *p, int r, mpr__v4d xr, mpr__v4d yr,
                                          uint32_t k) {
    return ((xr + yr) + mpr__v4_splat(p->t[2][r][k])) + mpr__v4_splat(p->m3[r]);
}

/* The table form of mpr__cpu_sample_block: four samples along i at once. */
static inline MPR__AI void mpr__cpu_sample_proj(const mpr__cpu_proj *pj, int is3d, uint32_t i0,
                                               uint32_t ni, uint32_t j0, uint32_t nj, uint32_t k0,
                                               uint32_t nk, float *x, float *y, float *z) {
    uint32_t n = 0;
    for (uint32_t k = 0; k < nk; k++) {
        uint32_t kk = is3d ? k0 + k : 0;
        for (uint32_t j = 0; j < nj; j++) {
            mpr__v4d y0 = mpr__v4_splat(pj->t[1][0][j0 + j]), y1 = mpr__v4_splat(pj->t[1][1][j0 + j]);
            mpr__v4d y2 = mpr__v4_splat(pj->t[1][2][j0 + j]), y3 = mpr__v4_splat(pj->t[1][3][j0 + j]);
            for (uint32_t i = 0; i < ni; i += 4) {
                mpr__v4d x0, x1, x2, x3;
                memcpy(&x0, pj->t[0][0] + i0 + i, sizeof x0);
                memcpy(&x1, pj->t[0][1] + i0 + i, sizeof x1);
                memcpy(&x2, pj->t[0][2] + i0 + i, sizeof x2);
                memcpy(&x3, pj->t[0][3] + i0 + i, sizeof x3);
                mpr__v4d w = mpr__v4_row(pj, 3, x3, y3, kk);
                mpr__v4f fx = __builtin_convertvector(mpr__v4_row(pj, 0, x0, y0, kk) / w, mpr__v4f);
                mpr__v4f fy = __builtin_convertvector(mpr__v4_row(pj, 1, x1, y1, kk) / w, mpr__v4f);
                mpr__v4f fz = __builtin_convertvector(mpr__v4_row(pj, 2, x2, y2, kk) / w, mpr__v4f);
                if (ni - i >= 4) {
                    memcpy(x + n, &fx, sizeof fx); memcpy(y + n, &fy, sizeof fy); memcpy(z + n, &fz, sizeof fz);
                    n += 4;
                } else {
                    for (uint32_t e = 0; e < ni - i; e++, n++) { x[n] = fx[e]; y[n] = fy[e]; z[n] = fz[e]; }
                }
            }
        }
    }
}

MPR__CLONES
void mpr__cpu_sample_block(const mpr__xform *xf, const mpr__cpu_proj *pj, int is3d, uint32_t i0,
                           uint32_t ni, uint32_t j0, uint32_t nj, uint32_t k0, uint32_t nk, float *x,
                           float *y, float *z) {
    if (pj && !xf->identity) {
        mpr__cpu_sample_proj(pj, is3d, i0, ni, j0, nj, k0, nk, x, y, z);
        return;
    }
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
void mpr__cpu_box_batch(const mpr__xform *xf, const mpr__cpu_proj *pj, int is2d, uint32_t n,
                        const uint32_t (*blk)[6], mpr__iv *bx, mpr__iv *by, mpr__iv *bz) {
    if (pj && !xf->identity) {
        /* The hull of the corners, as below, four blocks at a time (one a
         * lane), corner by corner; min / max ignore a NaN as the
         * comparisons below do, and the order of the corners does not
         * matter. Then mpr__box_round, on the four at once. */
        for (uint32_t q0 = 0; q0 < n; q0 += 4) {
            const uint32_t *b[4];
            for (uint32_t e = 0; e < 4; e++) b[e] = blk[q0 + e < n ? q0 + e : q0];
            mpr__v4d xs[2][4], ys[2][4], lo[3], hi[3];
            for (int r = 0; r < 4; r++) {
                const double *X = pj->t[0][r], *Y = pj->t[1][r];
                for (int c = 0; c < 2; c++) {
                    mpr__v4d xv = {X[b[0][c]], X[b[1][c]], X[b[2][c]], X[b[3][c]]};
                    mpr__v4d yv = {Y[b[0][2 + c]], Y[b[1][2 + c]], Y[b[2][2 + c]], Y[b[3][2 + c]]};
                    xs[c][r] = xv; ys[c][r] = yv;
                }
            }
            for (int a = 0; a < 3; a++) { lo[a] = mpr__v4_splat(1e308); hi[a] = mpr__v4_splat(-1e308); }
            mpr__v4l behind = {0, 0, 0, 0};
            for (int kc = 0; kc < (is2d ? 1 : 2); kc++) {
                mpr__v4d zs[4];
                for (int r = 0; r < 4; r++) {
                    const double *Z = pj->t[2][r];
                    mpr__v4d zv = {Z[is2d ? 0 : b[0][4 + kc]], Z[is2d ? 0 : b[1][4 + kc]],
                                   Z[is2d ? 0 : b[2][4 + kc]], Z[is2d ? 0 : b[3][4 + kc]]};
                    zs[r] = zv;
                }
                for (int c = 0; c < 4; c++) {
                    const int ci = c & 1, cj = c >> 1;
                    mpr__v4d w = ((xs[ci][3] + ys[cj][3]) + zs[3]) + mpr__v4_splat(pj->m3[3]);
                    behind |= ~(w > 0.0);
                    for (int a = 0; a < 3; a++) {
                        mpr__v4d v = (((xs[ci][a] + ys[cj][a]) + zs[a]) + mpr__v4_splat(pj->m3[a])) / w;
                        lo[a] = mpr__v4_sel(v < lo[a], v, lo[a]);
                        hi[a] = mpr__v4_sel(v > hi[a], v, hi[a]);
                    }
                }
            }
            mpr__v4f fl[3], fh[3];
            for (int a = 0; a < 3; a++) {
                /* mpr__box_round: the margin for the double rounding of
                 * interior points, then outward to float. */
                mpr__v4d ml = 1e-9 * (1.0 + mpr__v4_abs(lo[a])), mh = 1e-9 * (1.0 + mpr__v4_abs(hi[a]));
                fl[a] = mpr__v4_d2f(lo[a] - ml, 0);
                fh[a] = mpr__v4_d2f(hi[a] + mh, 1);
            }
            for (uint32_t e = 0; e < 4 && q0 + e < n; e++) {
                mpr__iv box[3];
                if (behind[e]) box[0] = box[1] = box[2] = mpr__iv_full();
                else
                    for (int a = 0; a < 3; a++) box[a] = mpr__iv_norm(mpr__iv_make(fl[a][e], fh[a][e]));
                bx[q0 + e] = box[0]; by[q0 + e] = box[1]; bz[q0 + e] = box[2];
            }
        }
        return;
    }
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

MPR__CLONES
void mpr__cpu_seed_batch(const mpr__xform *xf, const mpr__cpu_proj *pj, uint32_t n,
                         const uint32_t (*hit)[3], mpr__dv *dx, mpr__dv *dy, mpr__dv *dz) {
    /* Per hit: q = M (s, 1) from the tables (mpr__project's doubles), the
     * point q_a / q_3 (mpr__point) and J_rc = (m_rc - q_r / q_3 m_3c) / q_3
     * (mpr__jacobian), four hits a vector; the same operations in the
     * same order, so the same floats. */
    for (uint32_t q0 = 0; q0 < n; q0 += 4) {
        const uint32_t *h[4];
        for (uint32_t e = 0; e < 4; e++) h[e] = hit[q0 + e < n ? q0 + e : q0];
        mpr__v4d qr[4], pr[3];
        for (int r = 0; r < 4; r++) {
            const double *X = pj->t[0][r], *Y = pj->t[1][r], *Z = pj->t[2][r];
            mpr__v4d xv = {X[h[0][0]], X[h[1][0]], X[h[2][0]], X[h[3][0]]};
            mpr__v4d yv = {Y[h[0][1]], Y[h[1][1]], Y[h[2][1]], Y[h[3][1]]};
            mpr__v4d zv = {Z[h[0][2]], Z[h[1][2]], Z[h[2][2]], Z[h[3][2]]};
            qr[r] = ((xv + yv) + zv) + mpr__v4_splat(pj->m3[r]);
        }
        for (int r = 0; r < 3; r++) pr[r] = qr[r] / qr[3];
        mpr__v4f p[3], J[9];
        for (int r = 0; r < 3; r++) {
            p[r] = __builtin_convertvector(pr[r], mpr__v4f);
            for (int c = 0; c < 3; c++)
                J[3 * r + c] = __builtin_convertvector(
                    (mpr__v4_splat(xf->m[4 * r + c]) - pr[r] * mpr__v4_splat(xf->m[12 + c])) / qr[3], mpr__v4f);
        }
        for (uint32_t e = 0; e < 4 && q0 + e < n; e++) {
            dx[q0 + e] = mpr__dv_make(p[0][e], J[0][e], J[1][e], J[2][e]);
            dy[q0 + e] = mpr__dv_make(p[1][e], J[3][e], J[4][e], J[5][e]);
            dz[q0 + e] = mpr__dv_make(p[2][e], J[6][e], J[7][e], J[8][e]);
        }
    }
}
