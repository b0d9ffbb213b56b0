/*
 * eval.h - the CPU evaluators (internal). All take caller-provided scratch
 * so a renderer allocates once per thread, never per tile.
 */
#ifndef MPR_EVAL_H
#define MPR_EVAL_H

#include "backend.h"

/* Lanes of the batch evaluator: one 8x8 subtile or one 4x4x4 block. */
#define MPR_BATCH 64

/* Point value. `slots` holds at least t->n_slots floats. */
float mpr__eval_point(const mpr__tape *t, float *slots, float x, float y, float z);

/* n <= MPR_BATCH points; `slots` holds t->n_slots * MPR_BATCH floats. */
void mpr__eval_batch(const mpr__tape *t, float *slots, uint32_t n,
                     const float *x, const float *y, const float *z, float *out);

/* Interval value over a box; records one choice per clause into `choices`
 * (may be NULL). `sound` selects the sound (1) or fast (0) rules. */
mpr_iv mpr__eval_interval(const mpr__tape *t, mpr_iv *slots, mpr_iv x, mpr_iv y,
                          mpr_iv z, uint8_t *choices, int sound);

/* Interval values of n <= MPR_BATCH boxes at once, all with tape t: one
 * loop per clause over the boxes instead of one dispatch per box and
 * clause. slots: t->n_slots * MPR_BATCH intervals; choices: the choice of
 * clause i for box k at choices[i * MPR_BATCH + k]. */
void mpr__eval_interval_batch(const mpr__tape *t, mpr_iv *slots, uint32_t n, const mpr_iv *x,
                              const mpr_iv *y, const mpr_iv *z, uint8_t *choices, mpr_iv *out,
                              int sound);

/* Value and gradient (dx, dy, dz seeds given by the caller, so a view's
 * Jacobian can be folded in). */
mpr_dv mpr__eval_deriv(const mpr__tape *t, mpr_dv *slots, mpr_dv x, mpr_dv y, mpr_dv z);

/* Double-precision twins (the f64 mode): constants are the tape's floats
 * widened to double; rules from the double instance of mpr-math-real.inc. */
void mpr__eval_batch_d(const mpr__tape *t, double *slots, uint32_t n,
                       const double *x, const double *y, const double *z, double *out);
mpr_ivd mpr__eval_interval_d(const mpr__tape *t, mpr_ivd *slots, mpr_ivd x, mpr_ivd y,
                             mpr_ivd z, uint8_t *choices);
mpr_dvd mpr__eval_deriv_d(const mpr__tape *t, mpr_dvd *slots, mpr_dvd x, mpr_dvd y, mpr_dvd z);

#endif /* MPR_EVAL_H */
