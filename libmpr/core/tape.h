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
    const float *consts;        /* the root tape's constant table */
    uint32_t n_consts;
    uint32_t out;               /* slot or constant index of the result */
    uint8_t out_is_const;
} mpr__tape;

struct mpr_tape {
    uint32_t magic;             /* MPR__TAPE_MAGIC while alive */
    uint32_t version;           /* MPR__TAPE_VERSION */
    uint64_t serial;            /* unique per compiled tape: backend caches */
    mpr__tape t;
    mpr__clause *clause_mem;
    float *const_mem;
};

#define MPR__TAPE_MAGIC 0x7a9e5eedu

/* Scratch for mpr__tape_shorten, reusable across calls. */
typedef struct mpr__shorten_scratch {
    uint32_t *bind;             /* old slot -> new slot + 1 (0 = dead) */
    uint32_t *free_slots;       /* min-heap of free new slots */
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

/* Makes *tp, whose view tp->t is filled but for its two arrays, a live
 * public tape (magic, version, a new serial) that owns `clauses` and
 * `consts` (freed by mpr_tape_free); tp->t points at them. */
void mpr__tape_own(mpr_tape *tp, mpr__clause *clauses, float *consts);

/* The same with the choice of clause i at choices[i * stride] (the batch
 * interval evaluator stores the choices of 64 boxes interleaved). */
int mpr__tape_shorten_strided(const mpr__tape *in, const uint8_t *choices, uint32_t stride,
                              mpr__shorten_scratch *s, mpr__clause *out_clauses, mpr__tape *out);

/* Validates a public handle; NULL if it is not a live tape. */
const mpr__tape *mpr__tape_get(const mpr_tape *t);

#endif /* MPR_TAPE_H */
