/*
 * cpu-sample.h - batched sample coordinates for the CPU backend (internal).
 */
#ifndef MPR_CPU_SAMPLE_H
#define MPR_CPU_SAMPLE_H

#include "math/mpr-math.h"
#include "math/mpr-sample.h"

#include <stdint.h>

/* Most samples of one block (8 x 8 pixels or 4 x 4 x 4 voxels). */
#define MPR__SAMPLE_BLOCK 64

/* Per-axis tables of a projective view (not the identity), built once a
 * render: t[a][r][idx] = m[4 r + a] * world(a, idx) (in 2D, axis 2 has one
 * entry, the slice's z), m3[r] = m[4 r + 3]. Row r of M (s, 1) is then
 * ((t[0][r][i] + t[1][r][j]) + t[2][r][k]) + m3[r]: the very products and
 * sums of mpr__project, in its order, so the same doubles, with three
 * additions a row instead of three products and three additions. */
typedef struct mpr__cpu_proj {
    double *t[3][4];
    double m3[4];
} mpr__cpu_proj;

/* Builds the tables for a view of w x h (x d in 3D) samples; 0, or -1
 * out of memory (p then holds nothing to free). */
int mpr__cpu_proj_init(mpr__cpu_proj *p, const mpr__xform *xf, int is3d, uint32_t w, uint32_t h,
                       uint32_t d);
void mpr__cpu_proj_release(mpr__cpu_proj *p);

/* The float model points of the samples i0 .. i0 + ni - 1, j0 .., k0 ..
 * (k ignored in 2D: the slice's z), i fastest, then j, then k, as
 * mpr__point computes each one (from the tables pj when not NULL). ni * nj * nk <= MPR__SAMPLE_BLOCK, and
 * ni, nj, nk each at most that too. */
void mpr__cpu_sample_block(const mpr__xform *xf, const mpr__cpu_proj *pj, int is3d, uint32_t i0, uint32_t ni, uint32_t j0,
                           uint32_t nj, uint32_t k0, uint32_t nk, float *x, float *y, float *z);

/* The interval boxes of n blocks of samples, blk[q] = {i0, i1, j0, j1,
 * k0, k1} (inclusive; k ignored in 2D), exactly as mpr__box gives each
 * (from the tables pj when not NULL). */
void mpr__cpu_box_batch(const mpr__xform *xf, const mpr__cpu_proj *pj, int is2d, uint32_t n, const uint32_t (*blk)[6],
                        mpr__iv *bx, mpr__iv *by, mpr__iv *bz);

/* The derivative seeds of n 3D samples hit[q] = (i, j, k) under a
 * projective view: dx[q] = (x, dx/dsx, dx/dsy, dx/dsz) etc., the model
 * point of mpr__point and the rows of mpr__jacobian at the sample's world
 * point, exactly as those give them (from the tables pj). */
void mpr__cpu_seed_batch(const mpr__xform *xf, const mpr__cpu_proj *pj, uint32_t n, const uint32_t (*hit)[3],
                         mpr__dv *dx, mpr__dv *dy, mpr__dv *dz);

#endif /* MPR_CPU_SAMPLE_H */
