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

/* The float model points of the samples i0 .. i0 + ni - 1, j0 .., k0 ..
 * (k ignored in 2D: the slice's z), i fastest, then j, then k, as
 * mpr__point computes each one. ni * nj * nk <= MPR__SAMPLE_BLOCK, and
 * ni, nj, nk each at most that too. */
void mpr__cpu_sample_block(const mpr__xform *xf, int is3d, uint32_t i0, uint32_t ni, uint32_t j0,
                           uint32_t nj, uint32_t k0, uint32_t nk, float *x, float *y, float *z);

/* The interval boxes of n blocks of samples, blk[q] = {i0, i1, j0, j1,
 * k0, k1} (inclusive; k ignored in 2D), exactly as mpr__box gives each. */
void mpr__cpu_box_batch(const mpr__xform *xf, int is2d, uint32_t n, const uint32_t (*blk)[6],
                        mpr__iv *bx, mpr__iv *by, mpr__iv *bz);

#endif /* MPR_CPU_SAMPLE_H */
