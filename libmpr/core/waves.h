/*
 * waves.h - a tape as a DAG (SSA form), its min/max chains rebalanced, and
 * the wave schedule that lets a group of GPU threads evaluate one tape
 * together (internal; used by the GPU backends, tested on the CPU by
 * tests/test-waves.c).
 *
 * SSA REFERENCES. In SSA form every clause i defines value i; an operand
 * refers to x, y, z (0, 1, 2), to constant k (MPR__REF_CONST | k) or to the
 * value of clause i (3 + i). MPR__REF_NONE is "no operand" (b of a unary
 * op). The encoding is the one the device code reads (gpu/gp-format.h).
 *
 * REBALANCING. min and max (NaN-ignoring, like fmin/fmax) are associative
 * and commutative, so a chain min(a, min(b, min(c, ...))) whose inner nodes
 * have no other reader can be regrouped freely: point values do not change
 * (up to the sign of a zero result: min(-0, +0) is whichever operand comes
 * second), interval values do not change, only the tree's depth. A model
 * built as a long union (prospero.vm: 675 dependent levels) becomes a
 * balanced one (17 levels), which is what a wave-parallel evaluator needs.
 * Only chains whose depth drops are rebuilt; + and * are never regrouped
 * (they are not associative in floating point).
 *
 * WAVES. The depth of a clause is 0 if it reads only x, y, z and
 * constants, else 1 + the largest depth of the clauses it reads; clauses of
 * equal depth (a wave) are independent. A schedule for T threads lists,
 * step by step, which clause each thread evaluates; the steps of a wave
 * follow each other without a barrier, and a barrier ends each wave. Within
 * a wave the clauses come by opcode and constant operands (then in tape
 * order): a warp of the device's interpreter runs one case of its switch
 * per distinct kind among its 32 entries, so a wave in tape order (min,
 * mul, sub, square ... interleaved) made most warps run several. Values
 * live in "wave slots" allocated over the waves (a slot freed by a value's
 * last reader in wave u is reused from wave u + 1 on, so no thread writes a
 * slot that another reads in the same step).
 */
#ifndef MPR_WAVES_H
#define MPR_WAVES_H

#include "core/tape.h"

#include <stdint.h>

#define MPR__REF_CONST 0x80000000u
#define MPR__REF_NONE 0xffffffffu
/* Is r the value of a clause (not a variable, constant or nothing)? */
#define MPR__REF_IS_CLAUSE(r) ((r) >= 3u && !((r) & MPR__REF_CONST))

/* A tape in SSA form. */
typedef struct mpr__ssa {
    uint32_t n;             /* clauses */
    uint32_t *a, *b;        /* operand references per clause */
    uint32_t *uses;         /* readers of each value (the result counts as one) */
    uint32_t *depth;        /* per clause */
    uint32_t result;        /* reference of the tape's result */
    uint32_t n_waves;       /* 1 + the largest depth (0 without clauses) */
} mpr__ssa;

/* Builds the SSA form of a valid tape. Returns MPR_OK, MPR_ERR_NOMEM, or
 * MPR_ERR_INVALID for a tape that reads a slot nothing wrote (message
 * set). */
mpr_status mpr__ssa_build(const mpr__tape *t, mpr__ssa *s);
void mpr__ssa_release(mpr__ssa *s);

/*
 * The tape with its min/max chains balanced, as a new tape (*out, a new
 * handle with its own serial; free with mpr_tape_free). It evaluates to the
 * same values as `in` at every point and over every box (see above); its
 * clauses come in a topological order with slots allocated as
 * mpr_tape_compile allocates them. depth_in / depth_out (may be NULL) get
 * the number of waves before and after. When no chain gets shallower *out
 * is a copy of `in`.
 */
mpr_status mpr__tape_rebalance(const mpr_tape *in, mpr_tape **out, uint32_t *depth_in,
                               uint32_t *depth_out);

/*
 * A wave schedule for `threads` threads. Entry (step s, thread t) is
 * fwd[(s * threads + t) * 4 + 0..3] and bwd[...] likewise:
 *   fwd  op | flags << 8 | wave slot written << 16;  a;  b;  clause index
 *        (a and b are references in wave-slot space: 0..2 x y z,
 *        MPR__REF_CONST | k, 3 + wave slot; flags as in tape.h)
 *   bwd  clause index;  live bit of the clause;  live bit of a's producer;
 *        of b's (MPR__REF_NONE where the operand is no clause)
 * Live bits number the clauses wave by wave, each wave's run padded to a
 * multiple of 32 (n_livebits in all), so a 32-bit word of live bits never
 * holds clauses of two waves: the backward pass, which runs a wave's
 * entries at once, reads its own bits while setting bits of earlier waves.
 * An idle entry has clause index MPR__REF_NONE. barrier[s] is 1 when a
 * barrier must follow step s (the last step of a wave). result_w is the
 * result in wave-slot space, result the SSA reference.
 */
typedef struct mpr__waves {
    uint32_t threads, n_steps, n_waves, n_wslots, n_clauses, widest, n_livebits;
    uint32_t *fwd, *bwd;
    uint8_t *barrier;
    uint32_t result, result_w;
} mpr__waves;

mpr_status mpr__waves_build(const mpr__tape *t, uint32_t threads, mpr__waves *w);
void mpr__waves_release(mpr__waves *w);

#endif /* MPR_WAVES_H */
