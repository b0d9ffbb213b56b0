/*
 * shorten.c - shortening tapes: the tape that is valid in a region, given
 * the min/max choices interval evaluation recorded there.
 *
 * Shortening walks a tape backwards, keeping only clauses whose result is
 * needed, turning decided min/max into copies (or into nothing, when the
 * chosen operand can simply take over the result's register), and
 * allocating new slots in the same greedy way, in reverse.
 */
#include "config.h"
#include "core/errors.h"
#include "core/tape.h"
#include "core/util.h"
#include "math/mpr-math.h"

#include <stdlib.h>
#include <string.h>

/* ---- shortening ---------------------------------------------------- */

int mpr__shorten_scratch_reserve(mpr__shorten_scratch *s, uint32_t n_slots) {
    if (s->cap_slots >= n_slots) return 0;
    uint32_t *b = mpr__realloc(s->bind, n_slots * sizeof *b);
    if (!b) return -1;
    s->bind = b;
    uint32_t *f = mpr__realloc(s->free_slots, n_slots * sizeof *f);
    if (!f) return -1;
    s->free_slots = f;
    s->cap_slots = n_slots;
    return 0;
}

void mpr__shorten_scratch_release(mpr__shorten_scratch *s) {
    mpr__free(s->bind); mpr__free(s->free_slots);
    memset(s, 0, sizeof *s);
}

/*
 * Backwards pass. bind[old] = new register + 1 for values still needed
 * "later" (i.e. by clauses already emitted), 0 when dead. New registers
 * start at MPR__FIRST_SLOT; variables keep slots 0..2.
 *
 * Free registers are kept on a stack (last freed, first reused). Any
 * policy that takes a new register only when none is free uses the same
 * number of registers (the most values live at once), so the choice of
 * which free one to take changes only the numbering; a stack makes it
 * O(1) (a min-heap, smallest first, cost a third of all shortening on
 * prospero, bench/RESULTS.md "CPU engine").
 *
 * dki/dti -> dko/dto (NULL: none): the sign demand of `in` carried over to
 * the clauses written (what mpr__tape_demand computed on the root tape
 * holds for every tape shortened from it). Inlined into each entry point,
 * so that without them it costs nothing.
 */
static inline __attribute__((always_inline)) int
mpr__shorten_core(const mpr__tape *in, const uint8_t *choices, uint32_t stride, mpr__shorten_scratch *s,
                  mpr__clause *out_clauses, mpr__tape *out, const uint8_t *dki,
                  const float *dti, uint8_t *dko, float *dto, const uint32_t *list, uint32_t nlist) {
    if (s->cap_slots < in->n_slots) return -1;
    uint32_t *bind = s->bind, *stack = s->free_slots;
    uint32_t nfree = 0, next = MPR__FIRST_SLOT;
    memset(bind, 0, in->n_slots * sizeof *bind);
    for (uint32_t v = 0; v < MPR__FIRST_SLOT && v < in->n_slots; v++) bind[v] = v + 1;

    *out = *in;
    if (in->out_is_const) { out->n_clauses = 0; out->n_slots = MPR__FIRST_SLOT; return 0; }
    if (in->out >= MPR__FIRST_SLOT) bind[in->out] = (next++) + 1;

    const uint32_t N = in->n_clauses;
    uint32_t n = 0;      /* clauses emitted, in reverse at the end of out_clauses */
    mpr__clause *w = out_clauses + N;
    const mpr__clause *cl = in->clauses;
    uint32_t k = 0;
    for (uint32_t i = N; list ? k < nlist : i > 0;) {
        uint32_t r;
        if (list) {
            /* The live clauses are listed (mpr__tape_live_batch). */
            i = list[k++];
            r = bind[cl[i].out];
            if (r == 0) continue;
        } else {
            /* Most clauses are dead in a shortened region: skip them in a
             * loop of their own (one load of out, one of bind, a test).
             * (Four at a time was tried: no fewer instructions at 4096^2.) */
            do r = bind[cl[--i].out]; while (r == 0 && i > 0);
            if (r == 0) break;                   /* result never read */
        }
        const mpr__clause *c = &cl[i];
        r -= 1;
        bind[c->out] = 0;
        int op = c->op;
        int ch = mpr__op_is_choice(op) ? choices[(size_t)i * stride] : MPR__CHOICE_BOTH;
        mpr__clause nc = *c;
        if (ch != MPR__CHOICE_BOTH) {
            uint32_t arg = ch == MPR__CHOICE_A ? c->a : c->b;
            int is_const = (c->flags & (ch == MPR__CHOICE_A ? MPR__ARG_A_CONST : MPR__ARG_B_CONST)) != 0;
            /* The chosen operand takes over register r, unless it is a
             * variable, a constant, or already live in another register:
             * then a copy is needed. */
            if (!is_const && arg >= MPR__FIRST_SLOT && bind[arg] == 0) {
                bind[arg] = r + 1;
                continue;
            }
            nc.op = MPR_OP_COPY;
            nc.flags = is_const ? MPR__ARG_A_CONST : 0;
            nc.a = arg;
            nc.b = 0;
        }
        stack[nfree++] = r;                      /* r is free before this clause */
        /* Operands: bind those not yet live. */
        int arity = mpr__op_arity(nc.op);
        if (arity >= 1 && !(nc.flags & MPR__ARG_A_CONST)) {
            if (bind[nc.a] == 0) bind[nc.a] = (nfree ? stack[--nfree] : next++) + 1;
            nc.a = bind[nc.a] - 1;
        }
        if (arity >= 2 && !(nc.flags & MPR__ARG_B_CONST)) {
            if (bind[nc.b] == 0) bind[nc.b] = (nfree ? stack[--nfree] : next++) + 1;
            nc.b = bind[nc.b] - 1;
        }
        nc.out = r;
        *--w = nc;
        n++;
        if (dko) { dko[N - n] = dki[i]; dto[N - n] = dti[i]; }
    }
    memmove(out_clauses, w, n * sizeof *out_clauses);
    if (dko) { memmove(dko, dko + N - n, n); memmove(dto, dto + N - n, n * sizeof *dto); }
    out->clauses = out_clauses;
    out->n_clauses = n;
    out->n_slots = next;
    out->out = in->out < MPR__FIRST_SLOT ? in->out : MPR__FIRST_SLOT;
    return 0;
}

int mpr__tape_shorten(const mpr__tape *in, const uint8_t *choices,
                      mpr__shorten_scratch *s, mpr__clause *out_clauses,
                      mpr__tape *out) {
    return mpr__shorten_core(in, choices, 1, s, out_clauses, out, NULL, NULL, NULL, NULL, NULL, 0);
}

int mpr__tape_shorten_strided(const mpr__tape *in, const uint8_t *choices, uint32_t stride,
                              mpr__shorten_scratch *s, mpr__clause *out_clauses, mpr__tape *out) {
    return mpr__shorten_core(in, choices, stride, s, out_clauses, out, NULL, NULL, NULL, NULL, NULL, 0);
}

int mpr__tape_shorten_demand(const mpr__tape *in, const uint8_t *choices, uint32_t stride,
                             mpr__shorten_scratch *s, mpr__clause *out_clauses, mpr__tape *out,
                             const uint8_t *dkind, const float *dthr, uint8_t *out_dkind,
                             float *out_dthr) {
    return mpr__shorten_core(in, choices, stride, s, out_clauses, out, dkind, dthr, out_dkind, out_dthr,
                             NULL, 0);
}

int mpr__tape_shorten_live(const mpr__tape *in, const uint8_t *choices, uint32_t stride,
                           mpr__shorten_scratch *s, mpr__clause *out_clauses, mpr__tape *out,
                           const uint8_t *dkind, const float *dthr, uint8_t *out_dkind,
                           float *out_dthr, const uint32_t *list, uint32_t nlist) {
    return mpr__shorten_core(in, choices, stride, s, out_clauses, out, dkind, dthr, out_dkind, out_dthr,
                             list, nlist);
}

/* Bit k of the result: the low bit of byte k of x. */
static inline uint32_t mpr__lsb8(uint64_t x) {
    return (uint32_t)(((x & 0x0101010101010101ull) * 0x0102040810204080ull) >> 56);
}

/*
 * The liveness of n <= 64 shortenings of `in` at once, one bit a tape:
 * need[s] holds the tapes that need the value slot s has at this point of
 * the backward walk, exactly as bind[s] != 0 in mpr__shorten_core. A
 * clause's readers-to-be get its `need`; a min/max decided for A (B)
 * passes it on to a (b) alone, as the shortening's copy or register
 * hand-over reads only the chosen operand. One walk for all n, a few word
 * operations a clause, and the clauses each tape keeps listed, where n
 * dense walks would visit every clause n times.
 */
void mpr__tape_live_batch(const mpr__tape *in, const uint8_t *choices, uint32_t stride, uint32_t n,
                          uint64_t *need, uint32_t *lists, uint32_t *counts) {
    const uint64_t all = n >= 64 ? ~(uint64_t)0 : (((uint64_t)1 << n) - 1);
    const uint32_t N = in->n_clauses;
    memset(counts, 0, n * sizeof *counts);
    if (in->out_is_const) return;
    memset(need, 0, in->n_slots * sizeof *need);
    need[in->out] = all;
    for (uint32_t i = N; i-- > 0;) {
        const mpr__clause *c = &in->clauses[i];
        uint64_t m = need[c->out];
        if (!m) continue;
        need[c->out] = 0;
        for (uint64_t b = m; b; b &= b - 1) {
            uint32_t q = (uint32_t)__builtin_ctzll(b);
            lists[(size_t)q * N + counts[q]++] = i;
        }
        int ar = mpr__op_arity(c->op);
        uint64_t ma = m, mb = m;
        if (mpr__op_is_choice(c->op)) {
            /* Choices are 0 (both), 1 (a) or 2 (b): their two low bits. */
            const uint8_t *ch = choices + (size_t)i * stride;
            uint64_t ca = 0, cb = 0;
            for (uint32_t k = 0; k < n; k += 8) {
                uint64_t x;
                memcpy(&x, ch + k, 8);
                ca |= (uint64_t)mpr__lsb8(x) << k;
                cb |= (uint64_t)mpr__lsb8(x >> 1) << k;
            }
            ma = m & ~cb;
            mb = m & ~ca;
        }
        if (ar >= 1 && !(c->flags & MPR__ARG_A_CONST)) need[c->a] |= ma;
        if (ar >= 2 && !(c->flags & MPR__ARG_B_CONST)) need[c->b] |= mb;
    }
}
