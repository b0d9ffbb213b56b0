/*
 * eval.h - the CPU evaluators (internal). All take caller-provided scratch
 * so a renderer allocates once per thread, never per tile.
 */
#ifndef MPR_EVAL_H
#define MPR_EVAL_H

#include "core/errors.h"
#include "core/tape.h"
#include "math/mpr-math.h"

/* Lanes of the batch evaluator: one 8x8 subtile or one 4x4x4 block. */
#define MPR__BATCH 64

/* Point value. `slots` holds at least t->n_slots floats. */
float mpr__eval_point(const mpr__tape *t, float *slots, float x, float y, float z);

/* n <= MPR__BATCH points; `slots` holds t->n_slots * MPR__BATCH floats. */
void mpr__eval_batch(const mpr__tape *t, float *slots, uint32_t n,
                     const float *x, const float *y, const float *z, float *out);

/* A leaf of 8 x rows (rows <= 8) 2D samples at once, the inside mask
 * written: sample (i, r) is (xs[i], ys[r], z); mask[i - r * stride] =
 * 255 where the value is below 0, else 0 (a render's rows run upwards).
 * The same values as mpr__eval_batch of those points. */
void mpr__eval_leaf8(const mpr__tape *t, float *slots, const float *xs, const float *ys, float z,
                     uint32_t rows, uint8_t *mask, ptrdiff_t stride);

/* Interval value over a box; records one choice per clause into `choices`
 * (may be NULL). `sound` selects the sound (1) or fast (0) rules. */
mpr__iv mpr__eval_interval(const mpr__tape *t, mpr__iv *slots, mpr__iv x, mpr__iv y,
                          mpr__iv z, uint8_t *choices, int sound);

/* Interval values of n <= MPR__BATCH boxes at once, all with tape t: one
 * vectorised loop per clause over the boxes (eval-simd.c), bit-equal to
 * mpr__eval_interval box by box. slots: t->n_slots * 2 * MPR__BATCH
 * floats (lower and upper bounds as separate arrays); choices: the choice
 * of clause i for box k at choices[i * MPR__BATCH + k]. dkind, dthr: the
 * sign demand of each clause (mpr__tape_demand; NULL: values throughout),
 * which lets min/max choose by sign where their intervals overlap; the
 * intervals themselves do not depend on it. */
void mpr__eval_interval_batch(const mpr__tape *t, float *slots, uint32_t n, const mpr__iv *x,
                              const mpr__iv *y, const mpr__iv *z, uint8_t *choices, mpr__iv *out,
                              int sound, const uint8_t *dkind, const float *dthr);
/* The same with the choices of clause i at choices[i * cs .. + n - 1]: cs
 * at least n rounded up to 8 (MPR__CSTRIDE(n): the densest, for a batch
 * of n boxes over a long tape). */
#define MPR__CSTRIDE(n) (((n) + 7u) & ~7u)
void mpr__eval_interval_batch_cs(const mpr__tape *t, float *slots, uint32_t n, const mpr__iv *x,
                                 const mpr__iv *y, const mpr__iv *z, uint8_t *choices, uint32_t cs,
                                 mpr__iv *out, int sound, const uint8_t *dkind, const float *dthr);

/* Value and gradient (dx, dy, dz seeds given by the caller, so a view's
 * Jacobian can be folded in). */
mpr__dv mpr__eval_deriv(const mpr__tape *t, mpr__dv *slots, mpr__dv x, mpr__dv y, mpr__dv z);

/* Values and gradients at n <= MPR__BATCH points at once (eval-simd.c),
 * each lane exactly as mpr__eval_deriv. slots: t->n_slots * 4 *
 * MPR__BATCH floats. */
void mpr__eval_deriv_batch(const mpr__tape *t, float *slots, uint32_t n, const mpr__dv *x,
                           const mpr__dv *y, const mpr__dv *z, mpr__dv *out);

/* Double-precision twins (the f64 mode): constants from the tape's double
 * table (consts_d); rules from the double instance of mpr-math-real.inc. */
double mpr__eval_point_d(const mpr__tape *t, double *slots, double x, double y, double z);
void mpr__eval_batch_d(const mpr__tape *t, double *slots, uint32_t n,
                       const double *x, const double *y, const double *z, double *out);
mpr__ivd mpr__eval_interval_d(const mpr__tape *t, mpr__ivd *slots, mpr__ivd x, mpr__ivd y,
                             mpr__ivd z, uint8_t *choices);
mpr__dvd mpr__eval_deriv_d(const mpr__tape *t, mpr__dvd *slots, mpr__dvd x, mpr__dvd y, mpr__dvd z);

#endif /* MPR_EVAL_H */
