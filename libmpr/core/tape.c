/*
 * tape.c - tape handles, and compiling a tree to a tape.
 *
 * Compilation: an iterative post-order walk gives a topological order
 * (children before parents, left before right; deterministic for a given
 * DAG). Free variables (in id order) and then constants become entries of
 * the constant table, x/y/z the fixed slots 0..2, every other node a
 * clause. Slots are allocated greedily: a
 * slot is released right after the last clause that reads it and the
 * smallest free slot is taken first, so a clause may write the slot of an
 * operand it reads last.
 *
 * Shortening is in shorten.c. Binding (mpr_tape_bind) makes a new tape
 * object that shares the clauses and owns a new constant table.
 */
#include "config.h"
#include "core/errors.h"
#include "core/tape.h"
#include "core/util.h"

#include <math.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>

static atomic_ullong mpr__tape_serials = 1;

uint64_t mpr__tape_new_serial(void) { return atomic_fetch_add(&mpr__tape_serials, 1); }

struct mpr__tape_code {
    atomic_uint rc;
    mpr__clause *clauses;
    uint64_t *var_ids;          /* n_vars ids, increasing (NULL if none) */
};

const mpr__tape *mpr__tape_get(const mpr_tape *t) {
    if (!t || t->magic != MPR__TAPE_MAGIC || t->version != MPR__TAPE_VERSION) return NULL;
    return &t->t;
}

static void mpr__code_unref(struct mpr__tape_code *c) {
    if (!c || atomic_fetch_sub(&c->rc, 1) != 1) return;
    mpr__free(c->clauses);
    mpr__free(c->var_ids);
    mpr__free(c);
}

MPR_API void mpr_tape_free(mpr_tape *t) {
    if (!t || t->magic != MPR__TAPE_MAGIC) return;
    t->magic = 0;
    mpr__code_unref(t->code);
    mpr__free(t->const_mem);
    mpr__free(t->const_d_mem);
    mpr__free(t);
}

/* A tape object around `view` with copies of the constant tables of
 * `consts`, `consts_d` (n entries each, at least one allocated) and the
 * shared `code` (its reference is taken over). NULL when memory runs out;
 * the code's reference is dropped then. */
static mpr_tape *mpr__tape_make(const mpr__tape *view, struct mpr__tape_code *code,
                                const float *consts, const double *consts_d, uint32_t n) {
    mpr_tape *t = mpr__calloc(1, sizeof *t);
    float *cf = mpr__malloc((n ? n : 1) * sizeof *cf);
    double *cd = mpr__malloc((n ? n : 1) * sizeof *cd);
    if (!t || !cf || !cd) {
        mpr__free(t); mpr__free(cf); mpr__free(cd);
        mpr__code_unref(code);
        return NULL;
    }
    if (n) {
        memcpy(cf, consts, n * sizeof *cf);
        memcpy(cd, consts_d, n * sizeof *cd);
    }
    t->magic = MPR__TAPE_MAGIC;
    t->version = MPR__TAPE_VERSION;
    t->serial = t->code_serial = mpr__tape_new_serial();
    t->t = *view;
    t->t.consts = cf;
    t->t.consts_d = cd;
    t->code = code;
    t->const_mem = cf;
    t->const_d_mem = cd;
    return t;
}

mpr_tape *mpr__tape_adopt(const mpr_tape *from, mpr__clause *clauses, const mpr__tape *view) {
    struct mpr__tape_code *code = mpr__calloc(1, sizeof *code);
    uint32_t nv = from->t.n_vars;
    uint64_t *ids = nv ? mpr__malloc(nv * sizeof *ids) : NULL;
    if (!code || (nv && !ids)) {
        mpr__free(code); mpr__free(ids); mpr__free(clauses);
        return NULL;
    }
    if (nv) memcpy(ids, from->code->var_ids, nv * sizeof *ids);
    atomic_init(&code->rc, 1);
    code->clauses = clauses;
    code->var_ids = ids;
    mpr__tape v = *view;
    v.clauses = clauses;
    return mpr__tape_make(&v, code, from->t.consts, from->t.consts_d, from->t.n_consts);
}

MPR_API size_t mpr_tape_var_count(const mpr_tape *t) {
    const mpr__tape *tp = mpr__tape_get(t);
    return tp ? tp->n_vars : 0;
}

MPR_API uint64_t mpr_tape_var_id(const mpr_tape *t, size_t i) {
    const mpr__tape *tp = mpr__tape_get(t);
    return tp && i < tp->n_vars ? t->code->var_ids[i] : 0;
}

MPR_API double mpr_tape_var_value(const mpr_tape *t, size_t i) {
    const mpr__tape *tp = mpr__tape_get(t);
    return tp && i < tp->n_vars ? tp->consts_d[i] : NAN;
}

MPR_API mpr_status mpr_tape_var_find(const mpr_tape *t, const mpr_tree *var, size_t *index) {
    if (index) *index = 0;
    const mpr__tape *tp = mpr__tape_get(t);
    if (!tp || !index) return mpr__fail(MPR_ERR_INVALID, "mpr_tape_var_find: bad argument");
    uint64_t id = mpr_tree_var_id(var);
    if (!id) return mpr__fail(MPR_ERR_INVALID, "mpr_tape_var_find: not a variable");
    /* The ids are sorted. */
    size_t lo = 0, hi = tp->n_vars;
    while (lo < hi) {
        size_t mid = lo + (hi - lo) / 2;
        uint64_t m = t->code->var_ids[mid];
        if (m == id) { *index = mid; return MPR_OK; }
        if (m < id) lo = mid + 1; else hi = mid;
    }
    return mpr__fail(MPR_ERR_INVALID, "mpr_tape_var_find: the variable is not in the tape");
}

MPR_API mpr_status mpr_tape_bind(const mpr_tape *t, const double *values, size_t n,
                                 mpr_tape **out) {
    if (out) *out = NULL;
    const mpr__tape *tp = mpr__tape_get(t);
    if (!tp || !out) return mpr__fail(MPR_ERR_INVALID, "mpr_tape_bind: bad argument");
    if (n != tp->n_vars)
        return mpr__fail(MPR_ERR_INVALID, "mpr_tape_bind: the tape has %u variables, %zu values given",
                         tp->n_vars, n);
    if (n && !values) return mpr__fail(MPR_ERR_INVALID, "mpr_tape_bind: values is NULL");
    atomic_fetch_add(&t->code->rc, 1);
    mpr_tape *b = mpr__tape_make(tp, t->code, tp->consts, tp->consts_d, tp->n_consts);
    if (!b) return mpr__fail(MPR_ERR_NOMEM, "out of memory binding a tape");
    b->code_serial = t->code_serial;
    for (size_t i = 0; i < n; i++) {
        b->const_d_mem[i] = values[i];
        b->const_mem[i] = (float)values[i];
    }
    *out = b;
    return MPR_OK;
}

MPR_API size_t mpr_tape_clause_count(const mpr_tape *t) {
    const mpr__tape *tp = mpr__tape_get(t);
    return tp ? tp->n_clauses : 0;
}

MPR_API size_t mpr_tape_slot_count(const mpr_tape *t) {
    const mpr__tape *tp = mpr__tape_get(t);
    return tp ? tp->n_slots : 0;
}

/* Per-node compile record. */
typedef struct {
    const mpr_tree *node;
    uint32_t last_use;
} mpr__cnode;

/* What a node became: a clause, a constant, x/y/z, a free variable. */
enum { MPR__K_CLAUSE = 0, MPR__K_CONST = 1, MPR__K_VAR = 2, MPR__K_FREE = 3 };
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
    uint32_t *slot_of = NULL, *heap = NULL, *rank = NULL;
    const mpr_tree **consts = NULL, **vars = NULL;
    float *cf = NULL;
    double *cd = NULL;
    uint64_t *ids = NULL;
    struct mpr__tape_code *code = NULL;
    mpr__clause *clauses = NULL;
    mpr_tape *tape = NULL;
    size_t ncap = 1024, nn = 0, ccap = 64, nc = 0, vcap = 16, nv = 0, scap = 1024, sn = 0;

    if (mpr__pmap_init(&map, 1024) != 0) goto fail;
    stack = mpr__malloc(scap * sizeof *stack);
    state = mpr__malloc(scap);
    nodes = mpr__malloc(ncap * sizeof *nodes);
    consts = mpr__malloc(ccap * sizeof *consts);
    vars = mpr__malloc(vcap * sizeof *vars);
    if (!stack || !state || !nodes || !consts || !vars) goto fail;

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
        if (op == MPR_OP_CONST || op == MPR_OP_VAR) {
            if (nc + nv >= 0x3fffffffu) {
                st = mpr__fail(MPR_ERR_LIMIT, "tree has more than 2^30 constants and variables");
                goto fail;
            }
            const mpr_tree ***tab = op == MPR_OP_CONST ? &consts : &vars;
            size_t *cnt = op == MPR_OP_CONST ? &nc : &nv, *cap = op == MPR_OP_CONST ? &ccap : &vcap;
            if (*cnt == *cap) {
                const mpr_tree **n2 = mpr__realloc(*tab, 2 * *cap * sizeof **tab);
                if (!n2) goto fail;
                *tab = n2; *cap *= 2;
            }
            (*tab)[*cnt] = t;
            val = MPR__VAL(op == MPR_OP_CONST ? MPR__K_CONST : MPR__K_FREE, (*cnt)++);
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

    /* The constant table: the variables by id, then the constants. */
    clauses = mpr__malloc((nn ? nn : 1) * sizeof *clauses);
    slot_of = mpr__malloc((nn ? nn : 1) * sizeof *slot_of);
    heap = mpr__malloc((nn ? nn : 1) * sizeof *heap);
    rank = mpr__malloc((nv ? nv : 1) * sizeof *rank);
    cf = mpr__malloc((nc + nv ? nc + nv : 1) * sizeof *cf);
    cd = mpr__malloc((nc + nv ? nc + nv : 1) * sizeof *cd);
    ids = nv ? mpr__malloc(nv * sizeof *ids) : NULL;
    code = mpr__calloc(1, sizeof *code);
    if (!clauses || !slot_of || !heap || !rank || !cf || !cd || (nv && !ids) || !code) goto fail;
    {
        /* Insertion sort by id: walk order is close to creation order,
         * and trees rarely hold many variables. */
        for (size_t i = 1; i < nv; i++) {
            const mpr_tree *v = vars[i];
            size_t j = i;
            for (; j > 0 && mpr_tree_var_id(vars[j - 1]) > mpr_tree_var_id(v); j--) vars[j] = vars[j - 1];
            vars[j] = v;
        }
        for (size_t i = 0; i < nv; i++) {
            /* The walk's index of each variable was kept in the map. */
            rank[MPR__IDX(*mpr__pmap_get(&map, vars[i]))] = (uint32_t)i;
            ids[i] = mpr_tree_var_id(vars[i]);
            cd[i] = mpr_tree_value_d(vars[i]);
            cf[i] = (float)cd[i];
        }
        for (size_t i = 0; i < nc; i++) {
            cd[nv + i] = mpr_tree_value_d(consts[i]);
            cf[nv + i] = (float)cd[nv + i];
        }
    }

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
            case MPR__K_FREE:
                args[k] = MPR__KIND(v) == MPR__K_CONST ? (uint32_t)nv + MPR__IDX(v) : rank[MPR__IDX(v)];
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
    atomic_init(&code->rc, 1);
    code->clauses = clauses;
    code->var_ids = ids;
    tape->magic = MPR__TAPE_MAGIC;
    tape->version = MPR__TAPE_VERSION;
    tape->serial = tape->code_serial = mpr__tape_new_serial();
    tape->code = code;
    tape->const_mem = cf;
    tape->const_d_mem = cd;
    tape->t.clauses = clauses;
    tape->t.n_clauses = (uint32_t)nn;
    tape->t.n_slots = next_slot;
    tape->t.consts = cf;
    tape->t.consts_d = cd;
    tape->t.n_consts = (uint32_t)(nc + nv);
    tape->t.n_vars = (uint32_t)nv;
    {
        uint32_t v = *mpr__pmap_get(&map, root);
        uint32_t k = MPR__KIND(v), i = MPR__IDX(v);
        tape->t.out_is_const = k == MPR__K_CONST || k == MPR__K_FREE;
        tape->t.out = k == MPR__K_CLAUSE ? slot_of[i] : k == MPR__K_CONST ? (uint32_t)nv + i
                    : k == MPR__K_FREE ? rank[i] : i;
    }
    clauses = NULL; cf = NULL; cd = NULL; ids = NULL; code = NULL;
    *out = tape;
    st = MPR_OK;
fail:
    if (st == MPR_ERR_NOMEM) mpr__fail(st, "out of memory compiling a tape");
    mpr__pmap_free(&map);
    mpr__free(stack); mpr__free(state); mpr__free(nodes); mpr__free(slot_of); mpr__free(heap);
    mpr__free(rank); mpr__free(consts); mpr__free(vars); mpr__free(cf); mpr__free(cd);
    mpr__free(ids); mpr__free(code); mpr__free(clauses);
    return st;
}
