/*
 * tape.h - the tape format (internal; shared by every backend).
 *
 * TAPE FORMAT, version 1 (MPR__TAPE_VERSION).
 *
 * A tape is a straight-line program over numbered value slots. Slots 0, 1
 * and 2 always hold x, y and z; the compiler never writes them. Every clause
 * reads up to two operands and writes one slot:
 *
 *    byte:  0       1       2       3       4 .. 7     8 .. 11    12 .. 15
 *         +-------+-------+---------------+----------+----------+----------+
 *         |  op   | flags |    (zero)     |   out    |    a     |    b     |
 *         +-------+-------+---------------+----------+----------+----------+
 *
 *   op     an MPR_OP_* number (mpr.h), never CONST or VAR_*; COPY copies a.
 *   flags  MPR__ARG_A_CONST / MPR__ARG_B_CONST: the operand is an index into
 *          the tape's constant table instead of a slot.
 *   out    the slot written.
 *   a, b   slot or constant index; b is 0 and unused for unary ops.
 *
 * All fields are 32-bit, so no model runs out of slots (the compact 8-bit
 * encoding of the paper holds 255; GPU backends that pack clauses tighter
 * check the slot count and report MPR_ERR_LIMIT rather than misrender).
 * Clauses run in order; a clause may write a slot that it also reads
 * (evaluators read both operands before writing). The tape's result is the
 * operand `out` (a slot, or a constant when the whole tree folded).
 *
 * A shortened tape has the same format; its constant indices refer to the
 * root tape's constant table, so the table is shared, not copied.
 *
 * CONSTANTS AND VARIABLES. The constant table holds every value that does
 * not depend on x, y, z, twice: `consts` (float, for the f32 modes) and
 * `consts_d` (double, for the f64 mode; consts[i] is (float)consts_d[i]).
 * Its first n_vars entries are the tree's free variables, in increasing
 * order of their ids (mpr_tree_var_id), then come the constants. A clause
 * reads a variable exactly as a constant (MPR__ARG_*_CONST), so every
 * evaluator treats it as one: a point interval, zero derivatives. The
 * values of the variables are the only part of a tape that differs between
 * a tape and its bindings (mpr_tape_bind): the clauses are shared (same
 * code_serial), each binding has its own constant table. A backend that
 * keeps a tape on a device therefore re-sends the constant table (at least
 * its first n_vars entries) when the serial changes but code_serial does
 * not; code generators must load constants 0 .. n_vars - 1 from the table
 * at run time instead of inlining them.
 */
#ifndef MPR_TAPE_H
#define MPR_TAPE_H

#include "mpr.h"

#include <stdint.h>

#define MPR__TAPE_VERSION 1u

#define MPR__ARG_A_CONST 1u
#define MPR__ARG_B_CONST 2u

/* The first slot that clauses may write; 0..2 hold x, y, z. */
#define MPR__FIRST_SLOT 3u

typedef struct mpr__clause {
    uint8_t op;
    uint8_t flags;
    uint16_t pad;
    uint32_t out, a, b;
} mpr__clause;

/* Interval evaluation records a choice for every min/max clause. */
enum {
    MPR__CHOICE_BOTH = 0,
    MPR__CHOICE_A = 1,    /* the result is always operand a */
    MPR__CHOICE_B = 2     /* the result is always operand b */
};

/* A view of a tape: the root tape and every shortened tape are one. */
typedef struct mpr__tape {
    const mpr__clause *clauses;
    uint32_t n_clauses;
    uint32_t n_slots;           /* including the three variable slots */
    const float *consts;        /* the root tape's constant table, float */
    const double *consts_d;     /* the same in double (the f64 mode) */
    uint32_t n_consts;          /* entries of each, variables included */
    uint32_t n_vars;            /* entries 0 .. n_vars - 1 are variables */
    uint32_t out;               /* slot or constant index of the result */
    uint8_t out_is_const;
} mpr__tape;

/* The clauses and variable ids of a tape, shared (reference-counted) by the
 * tape and its bindings; defined in tape.c. */
struct mpr__tape_code;

struct mpr_tape {
    uint32_t magic;             /* MPR__TAPE_MAGIC while alive */
    uint32_t version;           /* MPR__TAPE_VERSION */
    uint64_t serial;            /* unique per tape object: backend caches */
    uint64_t code_serial;       /* the serial of the tape whose clauses these
                                   are: equal for a tape and its bindings */
    mpr__tape t;
    struct mpr__tape_code *code;
    float *const_mem;
    double *const_d_mem;
};

#define MPR__TAPE_MAGIC 0x7a9e5eedu

/* Scratch for mpr__tape_shorten, reusable across calls. */
typedef struct mpr__shorten_scratch {
    uint32_t *bind;             /* old slot -> new slot + 1 (0 = dead) */
    uint32_t *free_slots;       /* stack of free new slots */
    uint32_t n_free, cap_slots;
} mpr__shorten_scratch;

/* Ensures scratch for tapes of up to n_slots slots. */
int  mpr__shorten_scratch_reserve(mpr__shorten_scratch *s, uint32_t n_slots);
void mpr__shorten_scratch_release(mpr__shorten_scratch *s);

/*
 * Builds the shortened tape of `in` given one choice byte per clause of `in`
 * (MPR_CHOICE_*; ignored for ops other than min/max). Writes at most
 * in->n_clauses clauses into out_clauses and fills *out (which shares the
 * constant table). The result evaluates exactly like `in` wherever the
 * choices hold. Returns 0, or -1 if scratch is too small.
 */
int mpr__tape_shorten(const mpr__tape *in, const uint8_t *choices,
                      mpr__shorten_scratch *s, mpr__clause *out_clauses,
                      mpr__tape *out);

/* A fresh, process-unique tape serial (never 0). */
uint64_t mpr__tape_new_serial(void);

/* The same with the choice of clause i at choices[i * stride] (the batch
 * interval evaluator stores the choices of 64 boxes interleaved). */
int mpr__tape_shorten_strided(const mpr__tape *in, const uint8_t *choices, uint32_t stride,
                              mpr__shorten_scratch *s, mpr__clause *out_clauses, mpr__tape *out);

/* The same, carrying the sign demand of `in` (dkind, dthr: one entry per
 * clause of `in`) over to the clauses written (out_dkind, out_dthr: room
 * for in->n_clauses entries). */
int mpr__tape_shorten_demand(const mpr__tape *in, const uint8_t *choices, uint32_t stride,
                             mpr__shorten_scratch *s, mpr__clause *out_clauses, mpr__tape *out,
                             const uint8_t *dkind, const float *dthr, uint8_t *out_dkind,
                             float *out_dthr);

/* The liveness of n <= 64 shortenings of `in` at once: lists[q * N ..]
 * (N = in->n_clauses; room for n * N entries) gets the clauses the tape
 * shortened with the choices at choices[i * stride + q] keeps (as a
 * clause, or as the operand a decided min/max hands its register to), in
 * decreasing order, counts[q] of them. need: in->n_slots words of
 * scratch. Reads the choices 8 bytes at a time: room for n rounded up to
 * 8 at each clause (the batch evaluator's lanes). */
void mpr__tape_live_batch(const mpr__tape *in, const uint8_t *choices, uint32_t stride, uint32_t n,
                          uint64_t *need, uint32_t *lists, uint32_t *counts);

/* mpr__tape_shorten_demand for one tape of such a batch: the same result,
 * visiting only its list (nlist clauses). */
int mpr__tape_shorten_live(const mpr__tape *in, const uint8_t *choices, uint32_t stride,
                           mpr__shorten_scratch *s, mpr__clause *out_clauses, mpr__tape *out,
                           const uint8_t *dkind, const float *dthr, uint8_t *out_dkind,
                           float *out_dthr, const uint32_t *list, uint32_t nlist);

/* SIGN DEMAND (demand.c). What the result needs of clause i's value:
 * dkind[i] = MPR__DEMAND_VALUE, or only whether it is below (LT) or above
 * (GT) dthr[i]; from the result's "f < 0" back through min, max, neg,
 * copy and the addition or subtraction of a constant. sk, st: n_slots
 * scratch. Holds for every tape shortened from t (carry it over with
 * mpr__tape_shorten_demand). */
enum { MPR__DEMAND_NONE = 0, MPR__DEMAND_VALUE = 1, MPR__DEMAND_LT = 2, MPR__DEMAND_GT = 3 };
void mpr__tape_demand(const mpr__tape *t, uint8_t *sk, float *st, uint8_t *dkind, float *dthr);
/* The same with every threshold 0: "< 0" or "> 0" through min, max, neg
 * and copy only (a constant added or subtracted demands the value). It
 * depends on no constant's value, so it holds for every binding of the
 * tape's variables (mpr_tape_bind): the GPU pipeline uploads it once. */
void mpr__tape_demand_zero(const mpr__tape *t, uint8_t *sk, float *st, uint8_t *dkind, float *dthr);

/* Validates a public handle; NULL if it is not a live tape. */
const mpr__tape *mpr__tape_get(const mpr_tape *t);

/* A new tape object for `view`, a tape shortened from `from`: it takes
 * over `clauses` (view->clauses, from mpr__malloc) and copies the constant
 * table and the variable ids of `from`. NULL when memory runs out (the
 * clauses are freed then). */
mpr_tape *mpr__tape_adopt(const mpr_tape *from, mpr__clause *clauses, const mpr__tape *view);

#endif /* MPR_TAPE_H */
