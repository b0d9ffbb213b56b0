/*
 * tree.c - hash-consed, reference-counted expression nodes.
 *
 * Every live node is in one global table keyed by (op, value, children), so
 * structurally equal expressions share one node. Children are compared by
 * identity, which hash-consing makes equivalent to structural equality.
 * Nothing here depends on the numeric value of an address except the
 * table's bucket placement, so tapes compiled from the same input are the
 * same on every run.
 *
 * Reference counts are atomic. The 1 -> 0 transition only happens under
 * the table lock, and lookups take their new reference under the same
 * lock, so a node is never found while it is being freed.
 *
 * Constants hold a double; the f32 precision modes use it rounded to float.
 * Folding keeps both precisions exact (mpr__fold_ok). Free variables
 * (MPR_OP_VAR) are never merged: each is allocated on its own, with a
 * process-unique id, and never enters the table.
 */
#include "config.h"
#include "core/errors.h"
#include "core/util.h"
#include "math/mpr-math.h"

#include <math.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>

struct mpr_tree {
    atomic_uint rc;
    uint8_t op;
    double value;               /* CONST: the value; VAR: its default value */
    uint64_t hash;
    struct mpr_tree *a, *b;
    struct mpr_tree *next;      /* bucket chain; free list while dying */
};

/* A free variable: the node, its id and its name (stored behind it). */
typedef struct mpr__var_node {
    struct mpr_tree t;
    uint64_t id;
    const char *name;           /* NULL when it has none */
    char buf[];
} mpr__var_node;

static atomic_ullong mpr__var_ids = 1;

static pthread_mutex_t mpr__table_lock = PTHREAD_MUTEX_INITIALIZER;
static struct mpr_tree **mpr__buckets;
static size_t mpr__nbuckets, mpr__nnodes;

/* The table's rows, checked once at compile time: numbers in 1 ..
 * MPR_OP_LIMIT - 1 (tables indexed by opcode have MPR_OP_LIMIT entries; 0
 * is MPR_OP_INVALID), arities 0 .. 2, leaves of arity 0 and nothing else.
 * (A number used twice is a duplicate case in the switches below.) */
#define MPR__IS_LEAF_KIND_LEAF 1
#define MPR__IS_LEAF_KIND_PURE 0
#define MPR__IS_LEAF_KIND_CHOICE 0
#define MPR__IS_LEAF_KIND_TAPE 0
#define MPR__OP_CHECK(NAME, name, num, arity, kind, sx, vm)                                       \
    _Static_assert(num > 0 && num < MPR_OP_LIMIT && arity >= 0 && arity <= 2 &&                    \
                       (arity == 0) == MPR__IS_LEAF_KIND_##kind,                                   \
                   "mpr-ops.def: opcode " #NAME ": number outside 1 .. MPR_OP_LIMIT - 1, or arity " \
                   "outside 0 .. 2, or a leaf that is not of arity 0");
MPR_OPCODES(MPR__OP_CHECK)
#undef MPR__OP_CHECK

MPR_API int mpr_op_arity(int op) {
    switch (op) {
#define MPR__AR(NAME, name, num, arity, kind, sx, vm) case num: return arity;
    MPR_OPCODES(MPR__AR)
#undef MPR__AR
    default: return -1;
    }
}

MPR_API const char *mpr_op_name(int op) {
    switch (op) {
#define MPR__NM(NAME, name, num, arity, kind, sx, vm) case num: return sx;
    MPR_OPCODES(MPR__NM)
#undef MPR__NM
    default: return NULL;
    }
}

MPR_API const char *mpr_op_vm_name(int op) {
    switch (op) {
#define MPR__VN(NAME, name, num, arity, kind, sx, vm) case num: return vm;
    MPR_OPCODES(MPR__VN)
#undef MPR__VN
    default: return NULL;
    }
}

static uint64_t mpr__dbits(double d) { uint64_t u; memcpy(&u, &d, 8); return u; }

static uint64_t mpr__hash(int op, double value, const mpr_tree *a, const mpr_tree *b) {
    uint64_t h = 0x9e3779b97f4a7c15ULL * (uint64_t)(op + 1);
    h ^= mpr__dbits(value) + 0x632be59bd9b4e019ULL + (h << 6) + (h >> 2);
    h ^= (uint64_t)(uintptr_t)a * 0xff51afd7ed558ccdULL + (h << 6) + (h >> 2);
    h ^= (uint64_t)(uintptr_t)b * 0xc4ceb9fe1a85ec53ULL + (h << 6) + (h >> 2);
    h ^= h >> 29;
    return h;
}

/* Called with the lock held. Failure to grow is harmless. */
static void mpr__table_grow(void) {
    size_t n = mpr__nbuckets ? mpr__nbuckets * 2 : 4096;
    struct mpr_tree **nb = mpr__calloc(n, sizeof *nb);
    if (!nb) return;
    for (size_t i = 0; i < mpr__nbuckets; i++) {
        struct mpr_tree *t = mpr__buckets[i];
        while (t) {
            struct mpr_tree *next = t->next;
            size_t j = t->hash & (n - 1);
            t->next = nb[j]; nb[j] = t;
            t = next;
        }
    }
    mpr__free(mpr__buckets);
    mpr__buckets = nb;
    mpr__nbuckets = n;
}

/* Finds or creates the node; consumes the references to a and b. */
static mpr_tree *mpr__intern(int op, double value, mpr_tree *a, mpr_tree *b) {
    uint64_t h = mpr__hash(op, value, a, b);
    uint64_t vb = mpr__dbits(value);
    pthread_mutex_lock(&mpr__table_lock);
    if (mpr__nbuckets == 0 || mpr__nnodes > mpr__nbuckets) mpr__table_grow();
    if (mpr__nbuckets == 0) {
        pthread_mutex_unlock(&mpr__table_lock);
        mpr_tree_unref(a); mpr_tree_unref(b);
        mpr__fail(MPR_ERR_NOMEM, "out of memory building a tree");
        return NULL;
    }
    size_t i = h & (mpr__nbuckets - 1);
    for (mpr_tree *t = mpr__buckets[i]; t; t = t->next) {
        if (t->hash == h && t->op == op && t->a == a && t->b == b &&
            mpr__dbits(t->value) == vb) {
            atomic_fetch_add(&t->rc, 1);
            pthread_mutex_unlock(&mpr__table_lock);
            /* The existing node already holds its children. */
            mpr_tree_unref(a); mpr_tree_unref(b);
            return t;
        }
    }
    mpr_tree *t = mpr__malloc(sizeof *t);
    if (!t) {
        pthread_mutex_unlock(&mpr__table_lock);
        mpr_tree_unref(a); mpr_tree_unref(b);
        mpr__fail(MPR_ERR_NOMEM, "out of memory building a tree");
        return NULL;
    }
    atomic_init(&t->rc, 1);
    t->op = (uint8_t)op;
    t->value = value;
    t->hash = h;
    t->a = a; t->b = b;
    t->next = mpr__buckets[i];
    mpr__buckets[i] = t;
    mpr__nnodes++;
    pthread_mutex_unlock(&mpr__table_lock);
    return t;
}

static void mpr__table_remove(mpr_tree *t) {
    mpr_tree **p = &mpr__buckets[t->hash & (mpr__nbuckets - 1)];
    while (*p && *p != t) p = &(*p)->next;
    if (*p) *p = t->next;
    mpr__nnodes--;
}

MPR_API mpr_tree *mpr_tree_ref(mpr_tree *t) {
    if (t) atomic_fetch_add(&t->rc, 1);
    return t;
}

MPR_API void mpr_tree_unref(mpr_tree *t) {
    if (!t) return;
    unsigned old = atomic_load(&t->rc);
    while (old > 1)
        if (atomic_compare_exchange_weak(&t->rc, &old, old - 1)) return;
    pthread_mutex_lock(&mpr__table_lock);
    if (atomic_fetch_sub(&t->rc, 1) != 1) {
        pthread_mutex_unlock(&mpr__table_lock);
        return;
    }
    /* Free iteratively: dying nodes are chained through `next`, so even a
     * chain of millions of nodes uses no stack. Variables are not in the
     * table. */
    if (t->op != MPR_OP_VAR) mpr__table_remove(t);
    t->next = NULL;
    mpr_tree *dying = t;
    while (dying) {
        mpr_tree *n = dying;
        dying = n->next;
        /* a == b holds two references, dropped one at a time. */
        mpr_tree *kids[2] = {n->a, n->b};
        for (int k = 0; k < 2; k++) {
            mpr_tree *c = kids[k];
            if (c && atomic_fetch_sub(&c->rc, 1) == 1) {
                if (c->op != MPR_OP_VAR) mpr__table_remove(c);
                c->next = dying;
                dying = c;
            }
        }
        mpr__free(n);
    }
    pthread_mutex_unlock(&mpr__table_lock);
}

MPR_API mpr_tree *mpr_tree_x(void) { return mpr__intern(MPR_OP_VAR_X, 0.0, NULL, NULL); }
MPR_API mpr_tree *mpr_tree_y(void) { return mpr__intern(MPR_OP_VAR_Y, 0.0, NULL, NULL); }
MPR_API mpr_tree *mpr_tree_z(void) { return mpr__intern(MPR_OP_VAR_Z, 0.0, NULL, NULL); }
MPR_API mpr_tree *mpr_tree_const(float v) { return mpr__intern(MPR_OP_CONST, (double)v, NULL, NULL); }
MPR_API mpr_tree *mpr_tree_const_d(double v) { return mpr__intern(MPR_OP_CONST, v, NULL, NULL); }

MPR_API mpr_tree *mpr_tree_var_named(const char *name, double value) {
    size_t n = name ? strlen(name) + 1 : 0;
    mpr__var_node *v = mpr__malloc(sizeof *v + n);
    if (!v) {
        mpr__fail(MPR_ERR_NOMEM, "out of memory building a variable");
        return NULL;
    }
    memset(&v->t, 0, sizeof v->t);
    atomic_init(&v->t.rc, 1);
    v->t.op = MPR_OP_VAR;
    v->t.value = value;
    v->id = atomic_fetch_add(&mpr__var_ids, 1);
    v->t.hash = v->id;
    if (name) memcpy(v->buf, name, n);
    v->name = name ? v->buf : NULL;
    return &v->t;
}

MPR_API mpr_tree *mpr_tree_var(void) { return mpr_tree_var_named(NULL, 0.0); }

MPR_API uint64_t mpr_tree_var_id(const mpr_tree *t) {
    return t && t->op == MPR_OP_VAR ? ((const mpr__var_node *)t)->id : 0;
}

MPR_API const char *mpr_tree_var_name(const mpr_tree *t) {
    return t && t->op == MPR_OP_VAR ? ((const mpr__var_node *)t)->name : NULL;
}

static int mpr__is_const(const mpr_tree *t, double v) {
    return t->op == MPR_OP_CONST && t->value == v;
}

/* Whether an op on constants may fold to the constant d: the float
 * evaluation gave f, and the folded node stands for (float)d in the f32
 * modes, so (float)d must be f bit for bit (NaN: of the same sign).
 * Otherwise the clause is kept, and each precision evaluates it as a
 * naive evaluation of the model in that precision would. */
static int mpr__fold_ok(float f, double d) {
    float g = (float)d;
    if (f != f || g != g) return f != f && g != g && !signbit(f) == !signbit(g);
    return memcmp(&f, &g, sizeof f) == 0;
}

/* Does a constant decide "is zero" alike in both precisions (a double
 * that rounds to a float 0 does not)? *zero gets the answer. */
static int mpr__zero_alike(const mpr_tree *c, int *zero) {
    *zero = c->value == 0.0;
    return *zero == ((float)c->value == 0.0f);
}

/* Returns `keep` after dropping `drop` (both consumed references). */
static mpr_tree *mpr__pick(mpr_tree *keep, mpr_tree *drop) {
    mpr_tree_unref(drop);
    return keep;
}

MPR_API mpr_tree *mpr_tree_unary(int op, mpr_tree *a) {
    if (!a) return NULL;
    if (mpr_op_arity(op) != 1 || op == MPR_OP_COPY) {
        mpr_tree_unref(a);
        mpr__fail(MPR_ERR_INVALID, "opcode %d is not a unary operation", op);
        return NULL;
    }
    if (a->op == MPR_OP_CONST) {
        double d = mpr__d_pt_op(op, a->value, 0.0);
        if (mpr__fold_ok(mpr__pt_op(op, (float)a->value, 0.0f), d)) {
            mpr_tree_unref(a);
            return mpr_tree_const_d(d);
        }
        return mpr__intern(op, 0.0, a, NULL);
    }
    switch (op) {
    case MPR_OP_NEG:
        if (a->op == MPR_OP_NEG) return mpr__pick(mpr_tree_ref(a->a), a);
        break;
    case MPR_OP_ABS:
        if (a->op == MPR_OP_NEG) return mpr__pick(mpr_tree_unary(MPR_OP_ABS, mpr_tree_ref(a->a)), a);
        if (a->op == MPR_OP_ABS) return a;
        break;
    case MPR_OP_SQUARE:
        if (a->op == MPR_OP_NEG) return mpr__pick(mpr_tree_unary(MPR_OP_SQUARE, mpr_tree_ref(a->a)), a);
        break;
    default:
        break;
    }
    return mpr__intern(op, 0.0f, a, NULL);
}

MPR_API mpr_tree *mpr_tree_binary(int op, mpr_tree *a, mpr_tree *b) {
    if (!a || !b) {
        mpr_tree_unref(a); mpr_tree_unref(b);
        return NULL;
    }
    if (mpr_op_arity(op) != 2) {
        mpr_tree_unref(a); mpr_tree_unref(b);
        mpr__fail(MPR_ERR_INVALID, "opcode %d is not a binary operation", op);
        return NULL;
    }
    if (a->op == MPR_OP_CONST && b->op == MPR_OP_CONST) {
        double d = mpr__d_pt_op(op, a->value, b->value);
        if (mpr__fold_ok(mpr__pt_op(op, (float)a->value, (float)b->value), d)) {
            mpr_tree_unref(a); mpr_tree_unref(b);
            return mpr_tree_const_d(d);
        }
        return mpr__intern(op, 0.0, a, b);
    }
    /* Identities that hold for every float (NaN and -0 included, except
     * x + 0, which maps -0 to +0; see mpr.h). */
    switch (op) {
    case MPR_OP_ADD:
        if (mpr__is_const(b, 0.0)) return mpr__pick(a, b);
        if (mpr__is_const(a, 0.0)) return mpr__pick(b, a);
        break;
    case MPR_OP_SUB:
        if (mpr__is_const(b, 0.0) && !signbit(b->value)) return mpr__pick(a, b);
        break;
    case MPR_OP_MUL:
        if (mpr__is_const(b, 1.0)) return mpr__pick(a, b);
        if (mpr__is_const(a, 1.0)) return mpr__pick(b, a);
        if (mpr__is_const(b, -1.0)) return mpr__pick(mpr_tree_unary(MPR_OP_NEG, a), b);
        if (mpr__is_const(a, -1.0)) return mpr__pick(mpr_tree_unary(MPR_OP_NEG, b), a);
        break;
    case MPR_OP_DIV:
        if (mpr__is_const(b, 1.0)) return mpr__pick(a, b);
        break;
    case MPR_OP_MIN:
    case MPR_OP_MAX:
    case MPR_OP_NANFILL:
        if (a == b) return mpr__pick(a, b);
        /* a constant first operand decides nanfill (NaN in both
         * precisions or in neither) */
        if (op == MPR_OP_NANFILL && a->op == MPR_OP_CONST)
            return a->value != a->value ? mpr__pick(b, a) : mpr__pick(a, b);
        break;
    case MPR_OP_AND:
    case MPR_OP_OR: {
        if (a == b) return mpr__pick(a, b);
        int zero;
        if (a->op == MPR_OP_CONST && mpr__zero_alike(a, &zero))
            return (zero == (op == MPR_OP_AND)) ? mpr__pick(a, b) : mpr__pick(b, a);
        break;
    }
    default:
        break;
    }
    return mpr__intern(op, 0.0f, a, b);
}

/* The per-op constructors declared in mpr.h, from the opcode table (named
 * by MPR__TREE_FN, as there). */
#define MPR__DEF_CTOR(NAME, name, num, arity, kind, sx, vm) MPR__DEF_CTOR_##kind##_##arity(MPR__TREE_FN(name), NAME)
#define MPR__DEF_CTOR_LEAF_0(fn, NAME)
#define MPR__DEF_CTOR_TAPE_1(fn, NAME)
#define MPR__DEF_CTOR_PURE_1(fn, NAME) \
    MPR_API mpr_tree *fn(mpr_tree *a) { return mpr_tree_unary(MPR_OP_##NAME, a); }
#define MPR__DEF_CTOR_PURE_2(fn, NAME) \
    MPR_API mpr_tree *fn(mpr_tree *a, mpr_tree *b) { return mpr_tree_binary(MPR_OP_##NAME, a, b); }
#define MPR__DEF_CTOR_CHOICE_2 MPR__DEF_CTOR_PURE_2
MPR_OPCODES(MPR__DEF_CTOR)

MPR_API int mpr_tree_op(const mpr_tree *t) { return t ? t->op : MPR_OP_INVALID; }
MPR_API float mpr_tree_value(const mpr_tree *t) {
    return (t && (t->op == MPR_OP_CONST || t->op == MPR_OP_VAR)) ? (float)t->value : NAN;
}
MPR_API double mpr_tree_value_d(const mpr_tree *t) {
    return (t && (t->op == MPR_OP_CONST || t->op == MPR_OP_VAR)) ? t->value : NAN;
}
MPR_API const mpr_tree *mpr_tree_lhs(const mpr_tree *t) { return t ? t->a : NULL; }
MPR_API const mpr_tree *mpr_tree_rhs(const mpr_tree *t) { return t ? t->b : NULL; }

MPR_API size_t mpr_tree_size(const mpr_tree *t) {
    if (!t) return 0;
    mpr__pmap seen;
    if (mpr__pmap_init(&seen, 1024) != 0) return 0;
    size_t cap = 1024, n = 0, count = 0;
    const mpr_tree **stack = mpr__malloc(cap * sizeof *stack);
    if (!stack) { mpr__pmap_free(&seen); return 0; }
    stack[n++] = t;
    while (n) {
        const mpr_tree *u = stack[--n];
        if (mpr__pmap_get(&seen, u)) continue;
        if (mpr__pmap_put(&seen, u, 0) != 0) { count = 0; break; }
        count++;
        if (n + 2 > cap) {
            const mpr_tree **ns = mpr__realloc(stack, 2 * cap * sizeof *stack);
            if (!ns) { count = 0; break; }
            stack = ns; cap *= 2;
        }
        if (u->a) stack[n++] = u->a;
        if (u->b) stack[n++] = u->b;
    }
    mpr__free(stack);
    mpr__pmap_free(&seen);
    return count;
}
