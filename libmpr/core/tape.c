/*
 * tape.c - tape handles, and compiling a tree to a tape.
 *
 * Compilation: an iterative post-order walk gives a topological order
 * (children before parents, left before right; deterministic for a given
 * DAG). Constants become entries of the constant table, x/y/z the fixed
 * slots 0..2, every other node a clause. Slots are allocated greedily: a
 * slot is released right after the last clause that reads it and the
 * smallest free slot is taken first, so a clause may write the slot of an
 * operand it reads last.
 *
 * Shortening is in shorten.c.
 */
#include "config.h"
#include "core/errors.h"
#include "core/tape.h"
#include "core/util.h"

#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>

static atomic_ullong mpr__tape_serials = 1;

uint64_t mpr__tape_new_serial(void) { return atomic_fetch_add(&mpr__tape_serials, 1); }

const mpr__tape *mpr__tape_get(const mpr_tape *t) {
    if (!t || t->magic != MPR__TAPE_MAGIC || t->version != MPR__TAPE_VERSION) return NULL;
    return &t->t;
}

void mpr__tape_own(mpr_tape *tp, mpr__clause *clauses, float *consts) {
    tp->magic = MPR__TAPE_MAGIC;
    tp->version = MPR__TAPE_VERSION;
    tp->serial = mpr__tape_new_serial();
    tp->clause_mem = clauses;
    tp->const_mem = consts;
    tp->t.clauses = clauses;
    tp->t.consts = consts;
}

MPR_API void mpr_tape_free(mpr_tape *t) {
    if (!t || t->magic != MPR__TAPE_MAGIC) return;
    t->magic = 0;
    mpr__free(t->clause_mem);
    mpr__free(t->const_mem);
    mpr__free(t);
}

MPR_API size_t mpr_tape_clause_count(const mpr_tape *t) {
    const mpr__tape *tp = mpr__tape_get(t);
    return tp ? tp->n_clauses : 0;
}

MPR_API size_t mpr_tape_slot_count(const mpr_tape *t) {
    const mpr__tape *tp = mpr__tape_get(t);
    return tp ? tp->n_slots : 0;
}

/* Per-node compile record. kind: 0 clause, 1 const, 2 var. */
typedef struct {
    const mpr_tree *node;
    uint32_t last_use;
} mpr__cnode;

enum { MPR__K_CLAUSE = 0, MPR__K_CONST = 1, MPR__K_VAR = 2 };
#define MPR__VAL(kind, idx) (((uint32_t)(kind) << 30) | (idx))
#define MPR__KIND(v) ((v) >> 30)
#define MPR__IDX(v) ((v) & 0x3fffffffu)

MPR_API mpr_status mpr_tape_compile(const mpr_tree *root, mpr_tape **out) {
    if (!out) return mpr__fail(MPR_ERR_INVALID, "mpr_tape_compile: out is NULL");
    *out = NULL;
    if (!root) return mpr__fail(MPR_ERR_INVALID, "mpr_tape_compile: tree is NULL");

    mpr_status st = MPR_ERR_NOMEM;
    mpr__pmap map = {0};
    const mpr_tree **stack = NULL;
    uint8_t *state = NULL;
    mpr__cnode *nodes = NULL;
    uint32_t *slot_of = NULL, *heap = NULL;
    float *consts = NULL;
    mpr__clause *clauses = NULL;
    mpr_tape *tape = NULL;
    size_t ncap = 1024, nn = 0, ccap = 64, nc = 0, scap = 1024, sn = 0;

    if (mpr__pmap_init(&map, 1024) != 0) goto fail;
    stack = mpr__malloc(scap * sizeof *stack);
    state = mpr__malloc(scap);
    nodes = mpr__malloc(ncap * sizeof *nodes);
    consts = mpr__malloc(ccap * sizeof *consts);
    if (!stack || !state || !nodes || !consts) goto fail;

    /* Post-order walk with an explicit stack: state 0 = children not yet
     * pushed, 1 = children done. */
    stack[sn] = root; state[sn] = 0; sn++;
    while (sn) {
        const mpr_tree *t = stack[sn - 1];
        if (state[sn - 1] == 0) {
            if (mpr__pmap_get(&map, t)) { sn--; continue; }
            state[sn - 1] = 1;
            const mpr_tree *kids[2] = {mpr_tree_rhs(t), mpr_tree_lhs(t)};
            for (int k = 0; k < 2; k++) {
                if (!kids[k] || mpr__pmap_get(&map, kids[k])) continue;
                if (sn + 1 > scap) {
                    size_t nc2 = scap * 2;
                    const mpr_tree **ns = mpr__realloc(stack, nc2 * sizeof *stack);
                    if (!ns) goto fail;
                    stack = ns;
                    uint8_t *nst = mpr__realloc(state, nc2);
                    if (!nst) goto fail;
                    state = nst;
                    scap = nc2;
                }
                stack[sn] = kids[k]; state[sn] = 0; sn++;
            }
            continue;
        }
        sn--;
        if (mpr__pmap_get(&map, t)) continue;   /* reached twice on the stack */
        int op = mpr_tree_op(t);
        uint32_t val;
        if (op == MPR_OP_CONST) {
            if (nc == ccap) {
                float *n2 = mpr__realloc(consts, 2 * ccap * sizeof *consts);
                if (!n2) goto fail;
                consts = n2; ccap *= 2;
            }
            consts[nc] = mpr_tree_value(t);
            val = MPR__VAL(MPR__K_CONST, nc++);
        } else if (op == MPR_OP_VAR_X || op == MPR_OP_VAR_Y || op == MPR_OP_VAR_Z) {
            val = MPR__VAL(MPR__K_VAR, (uint32_t)(op - MPR_OP_VAR_X));
        } else {
            if (nn == ncap) {
                mpr__cnode *n2 = mpr__realloc(nodes, 2 * ncap * sizeof *nodes);
                if (!n2) goto fail;
                nodes = n2; ncap *= 2;
            }
            if (nn >= 0x3fffffffu) {
                st = mpr__fail(MPR_ERR_LIMIT, "tree has more than 2^30 operations");
                goto fail;
            }
            nodes[nn].node = t;
            nodes[nn].last_use = UINT32_MAX;
            val = MPR__VAL(MPR__K_CLAUSE, nn++);
        }
        if (mpr__pmap_put(&map, t, val) != 0) goto fail;
    }

    /* Last use of every clause's result. */
    for (size_t i = 0; i < nn; i++) {
        const mpr_tree *kids[2] = {mpr_tree_lhs(nodes[i].node), mpr_tree_rhs(nodes[i].node)};
        for (int k = 0; k < 2; k++) {
            if (!kids[k]) continue;
            uint32_t v = *mpr__pmap_get(&map, kids[k]);
            if (MPR__KIND(v) == MPR__K_CLAUSE) nodes[MPR__IDX(v)].last_use = (uint32_t)i;
        }
    }

    clauses = mpr__malloc((nn ? nn : 1) * sizeof *clauses);
    slot_of = mpr__malloc((nn ? nn : 1) * sizeof *slot_of);
    heap = mpr__malloc((nn ? nn : 1) * sizeof *heap);
    if (!clauses || !slot_of || !heap) goto fail;

    uint32_t nheap = 0, next_slot = MPR__FIRST_SLOT;
    for (size_t i = 0; i < nn; i++) {
        const mpr_tree *t = nodes[i].node;
        mpr__clause c = {0};
        c.op = (uint8_t)mpr_tree_op(t);
        const mpr_tree *kids[2] = {mpr_tree_lhs(t), mpr_tree_rhs(t)};
        uint32_t args[2] = {0, 0};
        for (int k = 0; k < 2; k++) {
            if (!kids[k]) continue;
            uint32_t v = *mpr__pmap_get(&map, kids[k]);
            switch (MPR__KIND(v)) {
            case MPR__K_CONST:
                args[k] = MPR__IDX(v);
                c.flags |= (uint8_t)(k == 0 ? MPR__ARG_A_CONST : MPR__ARG_B_CONST);
                break;
            case MPR__K_VAR:
                args[k] = MPR__IDX(v);
                break;
            default: {
                uint32_t ci = MPR__IDX(v);
                args[k] = slot_of[ci];
                /* Release after its last reader (once, if read twice). */
                if (nodes[ci].last_use == i && !(k == 1 && kids[0] == kids[1]))
                    mpr__heap_push(heap, &nheap, slot_of[ci]);
                break;
            }
            }
        }
        c.a = args[0];
        c.b = args[1];
        uint32_t s = nheap ? mpr__heap_pop(heap, &nheap) : next_slot++;
        c.out = s;
        slot_of[i] = s;
        /* A result nobody reads (only the root) is never released. */
        clauses[i] = c;
    }

    tape = mpr__calloc(1, sizeof *tape);
    if (!tape) goto fail;
    tape->t.n_clauses = (uint32_t)nn;
    tape->t.n_slots = next_slot;
    tape->t.n_consts = (uint32_t)nc;
    mpr__tape_own(tape, clauses, consts);
    {
        uint32_t v = *mpr__pmap_get(&map, root);
        tape->t.out_is_const = MPR__KIND(v) == MPR__K_CONST;
        tape->t.out = MPR__KIND(v) == MPR__K_CLAUSE ? slot_of[MPR__IDX(v)] : MPR__IDX(v);
    }
    clauses = NULL;
    consts = NULL;
    *out = tape;
    st = MPR_OK;
fail:
    if (st == MPR_ERR_NOMEM) mpr__fail(st, "out of memory compiling a tape");
    mpr__pmap_free(&map);
    mpr__free(stack); mpr__free(state); mpr__free(nodes); mpr__free(slot_of); mpr__free(heap);
    mpr__free(consts); mpr__free(clauses);
    return st;
}
