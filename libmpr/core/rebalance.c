/*
 * rebalance.c - min/max chains of a tape regrouped into balanced trees
 * (see waves.h for why this is exact and what it is for).
 *
 * A chain is a maximal tree of clauses of one op (min or max) whose inner
 * clauses are read only by their parent in the chain. Its leaves (the
 * operands that are not inner clauses) are combined shallowest first, two
 * at a time, Huffman style, which gives the smallest possible depth over
 * the leaves' depths; ties keep the leaves' order, so neighbouring operands
 * (often neighbouring shapes of a union) stay together, which keeps
 * interval pruning as effective as in the chain. A chain is rebuilt only
 * when that makes it shallower, and not when it has more than one constant
 * leaf (pairing two would give a clause with two constant operands).
 *
 * The new clause list is emitted in a topological order (each chain at its
 * root's place) and its slots are allocated as mpr_tape_compile does: a
 * slot is released after its value's last reader, the smallest free slot is
 * taken first.
 */
#include "config.h"
#include "core/errors.h"
#include "core/util.h"
#include "core/waves.h"

#include <stdlib.h>
#include <string.h>

/* A new clause in SSA form: operands are references (waves.h) into the
 * new list. */
typedef struct {
    uint8_t op;
    uint32_t a, b;
    uint32_t orig;      /* the old clause it replaces, or MPR__REF_NONE (a chain node) */
} mpr__rb_node;

/* Emission order key: (position, depth, creation). */
typedef struct {
    uint64_t key;
    uint32_t node;
} mpr__rb_key;

static int mpr__rb_cmp(const void *x, const void *y) {
    const mpr__rb_key *a = x, *b = y;
    if (a->key != b->key) return a->key < b->key ? -1 : 1;
    return a->node < b->node ? -1 : a->node > b->node;
}

/* Min-heap of (depth, sequence) keys packed in 64 bits. */
static void mpr__rb_push(uint64_t *h, uint32_t *n, uint64_t v) {
    uint32_t i = (*n)++;
    while (i > 0) {
        uint32_t p = (i - 1) / 2;
        if (h[p] <= v) break;
        h[i] = h[p];
        i = p;
    }
    h[i] = v;
}

static uint64_t mpr__rb_pop(uint64_t *h, uint32_t *n) {
    uint64_t top = h[0], v = h[--(*n)];
    uint32_t i = 0;
    for (;;) {
        uint32_t c = 2 * i + 1;
        if (c >= *n) break;
        if (c + 1 < *n && h[c + 1] < h[c]) c++;
        if (v <= h[c]) break;
        h[i] = h[c];
        i = c;
    }
    if (*n) h[i] = v;
    return top;
}

static int mpr__rb_is_mm(int op) { return op == MPR_OP_MIN || op == MPR_OP_MAX; }

mpr_status mpr__tape_rebalance(const mpr_tape *in, mpr_tape **out, uint32_t *depth_in,
                               uint32_t *depth_out) {
    if (!out) return mpr__fail(MPR_ERR_INVALID, "mpr__tape_rebalance: out is NULL");
    *out = NULL;
    const mpr__tape *t = mpr__tape_get(in);
    if (!t) return mpr__fail(MPR_ERR_INVALID, "not a live tape");
    mpr__ssa s;
    mpr_status st = mpr__ssa_build(t, &s);
    if (st) return st;
    const uint32_t n = s.n;
    const size_t nn = n ? n : 1;
    st = MPR_ERR_NOMEM;
    uint32_t *user = mpr__malloc(nn * sizeof *user);         /* a reader of each value */
    uint8_t *inner = mpr__calloc(nn, 1);                    /* an inner node of a chain */
    uint32_t *newref = mpr__malloc(nn * sizeof *newref);     /* old clause -> new reference */
    uint32_t *ndepth = mpr__malloc((2 * nn) * sizeof *ndepth);
    mpr__rb_node *nodes = mpr__malloc((2 * nn) * sizeof *nodes);
    uint32_t *leaves = mpr__malloc((nn + 1) * sizeof *leaves);
    uint32_t *stack = mpr__malloc((nn + 1) * sizeof *stack);
    uint64_t *heap = mpr__malloc((nn + 1) * sizeof *heap);
    uint32_t *keyref = mpr__malloc((2 * nn + 1) * sizeof *keyref);
    uint32_t *lastuse = NULL, *slot = NULL, *fheap = NULL;
    mpr__clause *clauses = NULL;
    mpr_tape *tape = NULL;
    uint32_t m = 0, maxd_out = 0;
    if (!user || !inner || !newref || !ndepth || !nodes || !leaves || !stack || !heap || !keyref) goto fail;
    for (uint32_t i = 0; i < n; i++) user[i] = newref[i] = MPR__REF_NONE;
    for (uint32_t i = 0; i < n; i++) {
        const uint32_t r[2] = {s.a[i], s.b[i]};
        for (int k = 0; k < 2; k++)
            if (MPR__REF_IS_CLAUSE(r[k])) user[r[k] - 3] = i;
    }
    /* Inner chain nodes: min/max read once, by the same op. */
    for (uint32_t i = 0; i < n; i++) {
        const int op = t->clauses[i].op;
        if (mpr__rb_is_mm(op) && s.uses[i] == 1 && user[i] != MPR__REF_NONE &&
            t->clauses[user[i]].op == op && !(MPR__REF_IS_CLAUSE(s.result) && s.result - 3 == i))
            inner[i] = 1;
    }
#define MPR__RB_DEPTH(r) (MPR__REF_IS_CLAUSE(r) ? ndepth[(r) - 3] + 1 : 0u)
#define MPR__RB_MAP(r) (MPR__REF_IS_CLAUSE(r) ? newref[(r) - 3] : (r))
/* Is operand r an inner node of the chain of `op` being walked? */
#define MPR__RB_INNER(r) (MPR__REF_IS_CLAUSE(r) && inner[(r) - 3] && t->clauses[(r) - 3].op == op)
    for (uint32_t i = 0; i < n; i++) {
        if (inner[i]) continue;
        const int op = t->clauses[i].op;
        if (!mpr__rb_is_mm(op)) {
            const uint32_t a = MPR__RB_MAP(s.a[i]);
            const uint32_t b = s.b[i] == MPR__REF_NONE ? MPR__REF_NONE : MPR__RB_MAP(s.b[i]);
            uint32_t d = MPR__RB_DEPTH(a);
            if (b != MPR__REF_NONE && MPR__RB_DEPTH(b) > d) d = MPR__RB_DEPTH(b);
            nodes[m].op = (uint8_t)op; nodes[m].a = a; nodes[m].b = b; nodes[m].orig = i;
            ndepth[m] = d;
            newref[i] = 3 + m++;
            continue;
        }
        /* A chain root: its leaves, left to right. */
        uint32_t nl = 0, sp = 0, old_d = 0;
        stack[sp++] = 3 + i;
        while (sp) {
            const uint32_t q = stack[--sp] - 3;
            const uint32_t ops[2] = {s.b[q], s.a[q]};      /* b pushed first: a comes out first */
            for (int k = 0; k < 2; k++) {
                if (MPR__RB_INNER(ops[k])) stack[sp++] = ops[k];
                else leaves[nl++] = MPR__RB_MAP(ops[k]);
            }
        }
        /* The chain's depth in its old shape over the (new) leaves: a
         * post-order walk; inner nodes keep theirs in ndepth[n + q]. */
        sp = 0;
        stack[sp++] = 3 + i;
        while (sp) {
            const uint32_t top = stack[sp - 1], q = (top & 0x7fffffffu) - 3;
            const uint32_t ops[2] = {s.a[q], s.b[q]};
            if (!(top & 0x80000000u)) {
                stack[sp - 1] = top | 0x80000000u;
                for (int k = 0; k < 2; k++)
                    if (MPR__RB_INNER(ops[k])) stack[sp++] = ops[k];
                continue;
            }
            sp--;
            uint32_t d = 0;
            for (int k = 0; k < 2; k++) {
                const uint32_t dk = MPR__RB_INNER(ops[k]) ? ndepth[n + ops[k] - 3] + 1
                                                          : MPR__RB_DEPTH(MPR__RB_MAP(ops[k]));
                if (dk > d) d = dk;
            }
            if (q == i) old_d = d;
            else ndepth[n + q] = d;
        }
        /* Two constant leaves could be paired into a clause with two
         * constant operands, which the compiler never emits (it folds
         * them): such chains keep their shape. */
        {
            uint32_t nconst = 0;
            for (uint32_t k = 0; k < nl; k++) nconst += (leaves[k] & MPR__REF_CONST) != 0;
            if (nl < 3 || nconst > 1) goto keep_shape;
        }
        {
            /* Huffman: combine the two shallowest, ties by sequence. */
            uint32_t nh = 0, seq = 0;
            for (uint32_t k = 0; k < nl; k++) {
                keyref[seq] = leaves[k];
                mpr__rb_push(heap, &nh, ((uint64_t)MPR__RB_DEPTH(leaves[k]) << 32) | seq++);
            }
            uint32_t mark = m, new_d = 0;
            while (nh > 1) {
                const uint64_t x = mpr__rb_pop(heap, &nh), y = mpr__rb_pop(heap, &nh);
                const uint32_t dx = (uint32_t)(x >> 32), dy = (uint32_t)(y >> 32);
                nodes[m].op = (uint8_t)op;
                nodes[m].orig = MPR__REF_NONE;
                nodes[m].a = keyref[(uint32_t)x];
                nodes[m].b = keyref[(uint32_t)y];
                ndepth[m] = dx > dy ? dx : dy;
                new_d = ndepth[m];
                keyref[seq] = 3 + m++;
                mpr__rb_push(heap, &nh, ((uint64_t)(new_d + 1) << 32) | seq++);
            }
            if (new_d < old_d) {
                newref[i] = 3 + (m - 1);
                continue;
            }
            m = mark;       /* no gain: emit the chain as it was */
        }
    keep_shape:
        /* Re-emit the chain as it was, in post-order (a valid order). */
        sp = 0;
        stack[sp++] = 3 + i;
        while (sp) {
            const uint32_t top = stack[sp - 1], q = (top & 0x7fffffffu) - 3;
            const uint32_t ops[2] = {s.a[q], s.b[q]};
            if (!(top & 0x80000000u)) {
                stack[sp - 1] = top | 0x80000000u;
                for (int k = 1; k >= 0; k--)
                    if (MPR__RB_INNER(ops[k])) stack[sp++] = ops[k];
                continue;
            }
            sp--;
            uint32_t r[2];
            for (int k = 0; k < 2; k++) r[k] = MPR__RB_INNER(ops[k]) ? newref[ops[k] - 3] : MPR__RB_MAP(ops[k]);
            nodes[m].op = (uint8_t)op; nodes[m].a = r[0]; nodes[m].b = r[1];
            nodes[m].orig = MPR__REF_NONE;
            ndepth[m] = MPR__RB_DEPTH(r[0]) > MPR__RB_DEPTH(r[1]) ? MPR__RB_DEPTH(r[0]) : MPR__RB_DEPTH(r[1]);
            newref[q] = 3 + m++;
        }
    }
    for (uint32_t j = 0; j < m; j++)
        if (ndepth[j] + 1 > maxd_out) maxd_out = ndepth[j] + 1;
    if (depth_in) *depth_in = s.n_waves;
    if (depth_out) *depth_out = m ? maxd_out : 0;

    /* Order: every clause of the old tape at its old place; a chain node
     * right after the later of its operands (deeper nodes after shallower
     * ones), so a balanced union combines its shapes as they are computed
     * instead of keeping them all alive until the chain's root. */
    {
        mpr__rb_key *keys = mpr__malloc((m ? m : 1) * sizeof *keys);
        uint32_t *pos = mpr__malloc((m ? m : 1) * sizeof *pos);   /* node -> position in the order */
        uint64_t *prio = (uint64_t *)heap;                         /* node -> priority (reused) */
        if (!keys || !pos) { mpr__free(keys); mpr__free(pos); goto fail; }
        if (m > nn + 1) { mpr__free(keys); mpr__free(pos); st = mpr__fail(MPR_ERR_INTERNAL, "rebalancing grew the tape"); goto fail; }
        for (uint32_t j = 0; j < m; j++) {
            uint64_t p;
            if (nodes[j].orig != MPR__REF_NONE) {
                p = 2 * (uint64_t)nodes[j].orig;
            } else {
                p = 0;
                const uint32_t r[2] = {nodes[j].a, nodes[j].b};
                for (int k = 0; k < 2; k++)
                    if (MPR__REF_IS_CLAUSE(r[k]) && prio[r[k] - 3] > p) p = prio[r[k] - 3];
                p |= 1;
            }
            prio[j] = p;
            keys[j].key = (p << 24) | (ndepth[j] & 0xffffffu);
            keys[j].node = j;
        }
        qsort(keys, m, sizeof *keys, mpr__rb_cmp);
        for (uint32_t q = 0; q < m; q++) pos[keys[q].node] = q;
        mpr__rb_node *sorted = (mpr__rb_node *)mpr__malloc((m ? m : 1) * sizeof *sorted);
        if (!sorted) { mpr__free(keys); mpr__free(pos); goto fail; }
#define MPR__RB_POS(r) (MPR__REF_IS_CLAUSE(r) ? 3 + pos[(r) - 3] : (r))
        for (uint32_t q = 0; q < m; q++) {
            sorted[q] = nodes[keys[q].node];
            sorted[q].a = MPR__RB_POS(sorted[q].a);
            if (sorted[q].b != MPR__REF_NONE) sorted[q].b = MPR__RB_POS(sorted[q].b);
        }
        for (uint32_t i = 0; i < n; i++) newref[i] = MPR__RB_POS(newref[i]);
#undef MPR__RB_POS
        memcpy(nodes, sorted, m * sizeof *nodes);
        mpr__free(sorted); mpr__free(keys); mpr__free(pos);
    }

    /* Slots, as mpr_tape_compile allocates them. */
    {
        const uint32_t res = MPR__RB_MAP(s.result);
        const size_t mm = m ? m : 1;
        lastuse = mpr__malloc(mm * sizeof *lastuse);
        slot = mpr__malloc(mm * sizeof *slot);
        fheap = mpr__malloc(mm * sizeof *fheap);
        clauses = mpr__malloc(mm * sizeof *clauses);
        if (!lastuse || !slot || !fheap || !clauses) goto fail;
        for (uint32_t j = 0; j < m; j++) lastuse[j] = MPR__REF_NONE;
        for (uint32_t j = 0; j < m; j++) {
            if (MPR__REF_IS_CLAUSE(nodes[j].a)) lastuse[nodes[j].a - 3] = j;
            if (nodes[j].b != MPR__REF_NONE && MPR__REF_IS_CLAUSE(nodes[j].b)) lastuse[nodes[j].b - 3] = j;
        }
        uint32_t nheap = 0, next = MPR__FIRST_SLOT;
        for (uint32_t j = 0; j < m; j++) {
            mpr__clause c;
            memset(&c, 0, sizeof c);
            c.op = nodes[j].op;
            const uint32_t r[2] = {nodes[j].a, nodes[j].b};
            uint32_t arg[2] = {0, 0};
            for (int k = 0; k < 2; k++) {
                if (r[k] == MPR__REF_NONE) continue;
                if (r[k] & MPR__REF_CONST) {
                    arg[k] = r[k] & ~MPR__REF_CONST;
                    c.flags |= (uint8_t)(k ? MPR__ARG_B_CONST : MPR__ARG_A_CONST);
                } else if (r[k] < 3) {
                    arg[k] = r[k];
                } else {
                    const uint32_t p = r[k] - 3;
                    arg[k] = slot[p];
                    if (lastuse[p] == j && !(k == 1 && r[0] == r[1]) && r[k] != res)
                        mpr__heap_push(fheap, &nheap, slot[p]);
                }
            }
            c.a = arg[0];
            c.b = arg[1];
            slot[j] = nheap ? mpr__heap_pop(fheap, &nheap) : next++;
            c.out = slot[j];
            /* A value nobody reads (only the result) is never released. */
            clauses[j] = c;
        }
        mpr__tape view = *t;
        view.clauses = clauses;
        view.n_clauses = m;
        view.n_slots = m ? next : t->n_slots;
        view.out = MPR__REF_IS_CLAUSE(res) ? slot[res - 3] : (res & ~MPR__REF_CONST);
        if (!m && !t->out_is_const) view.out = t->out;
        tape = mpr__tape_adopt(in, clauses, &view);      /* takes the clauses, even on failure */
        clauses = NULL;
        if (!tape) goto fail;
    }
#undef MPR__RB_DEPTH
#undef MPR__RB_MAP
#undef MPR__RB_INNER
    *out = tape;
    st = MPR_OK;
fail:
    if (st == MPR_ERR_NOMEM) mpr__fail(st, "out of memory rebalancing a tape");
    mpr__free(user); mpr__free(inner); mpr__free(newref); mpr__free(ndepth); mpr__free(nodes);
    mpr__free(leaves); mpr__free(stack); mpr__free(heap); mpr__free(keyref);
    mpr__free(lastuse); mpr__free(slot); mpr__free(fheap); mpr__free(clauses);
    mpr__ssa_release(&s);
    return st;
}
