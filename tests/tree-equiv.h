/*
 * tree-equiv.h - are two trees the same expression up to the identity of
 * their free variables? Reading a printed tree gives back the very same
 * node (hash-consing) unless it holds variables: every read makes new
 * ones. tree_equiv(a, b) is 1 when a and b have the same shape, ops and
 * constants (bit for bit) and their variables correspond one to one with
 * equal values (names may differ: printers rename variables whose names
 * cannot be written). Iterative, so deep chains are fine.
 * tree_equiv_float(a, b) also accepts constants that differ in double
 * but agree rounded to float: the same model in the f32 modes (a .frep
 * archive holds floats, its text form the decimals that read to them).
 * tree_equiv_named(a, b) also wants corresponding variables to have the
 * same names: two reads of one input (whole and streamed, say).
 */
#ifndef MPR_TREE_EQUIV_H
#define MPR_TREE_EQUIV_H

#include "mpr.h"

#include <stdint.h>
#include <stdlib.h>
#include <string.h>

typedef struct te_map {
    const mpr_tree **key, **val;
    size_t cap, n;
} te_map;

static size_t te_hash(const mpr_tree *p, size_t cap) {
    uint64_t x = (uint64_t)(uintptr_t)p;
    x ^= x >> 33; x *= 0xff51afd7ed558ccdULL; x ^= x >> 33;
    return (size_t)x & (cap - 1);
}

/* The value of k, NULL if absent. */
static const mpr_tree *te_get(const te_map *m, const mpr_tree *k) {
    if (!m->cap) return NULL;
    for (size_t i = te_hash(k, m->cap);; i = (i + 1) & (m->cap - 1)) {
        if (!m->key[i]) return NULL;
        if (m->key[i] == k) return m->val[i];
    }
}

static int te_put(te_map *m, const mpr_tree *k, const mpr_tree *v) {
    if ((m->n + 1) * 2 > m->cap) {
        te_map g = {NULL, NULL, m->cap ? m->cap * 2 : 1024, 0};
        g.key = calloc(g.cap, sizeof *g.key);
        g.val = calloc(g.cap, sizeof *g.val);
        if (!g.key || !g.val) { free(g.key); free(g.val); return -1; }
        for (size_t i = 0; i < m->cap; i++)
            if (m->key[i]) {
                size_t j = te_hash(m->key[i], g.cap);
                while (g.key[j]) j = (j + 1) & (g.cap - 1);
                g.key[j] = m->key[i]; g.val[j] = m->val[i]; g.n++;
            }
        free(m->key); free(m->val);
        *m = g;
    }
    size_t i = te_hash(k, m->cap);
    while (m->key[i]) i = (i + 1) & (m->cap - 1);
    m->key[i] = k; m->val[i] = v; m->n++;
    return 0;
}

static int te_same_name(const mpr_tree *x, const mpr_tree *y) {
    const char *nx = mpr_tree_var_name(x), *ny = mpr_tree_var_name(y);
    return nx == ny || (nx && ny && strcmp(nx, ny) == 0);
}

static int tree_equiv_mode(const mpr_tree *a, const mpr_tree *b, int in_float, int named) {
    te_map fwd = {NULL, NULL, 0, 0}, back = {NULL, NULL, 0, 0};
    size_t cap = 256, n = 0;
    const mpr_tree **st = malloc(2 * cap * sizeof *st);
    int good = st != NULL;
    if (good) { st[0] = a; st[1] = b; n = 1; }
    while (good && n) {
        n--;
        const mpr_tree *x = st[2 * n], *y = st[2 * n + 1];
        if (x == y && mpr_tree_op(x) != MPR_OP_VAR) continue;
        if (!x || !y) { good = 0; break; }
        const mpr_tree *seen = te_get(&fwd, x);
        if (seen) { good = seen == y; continue; }
        if (te_get(&back, y)) { good = 0; break; }
        int op = mpr_tree_op(x);
        double dx = mpr_tree_value_d(x), dy = mpr_tree_value_d(y);
        float fx = (float)dx, fy = (float)dy;
        int same = in_float ? memcmp(&fx, &fy, sizeof fx) == 0 : memcmp(&dx, &dy, sizeof dx) == 0;
        if (op != mpr_tree_op(y) || ((op == MPR_OP_CONST || op == MPR_OP_VAR) && !same) ||
            (named && op == MPR_OP_VAR && !te_same_name(x, y))) {
            good = 0;
            break;
        }
        if (te_put(&fwd, x, y) || te_put(&back, y, x)) { good = 0; break; }
        if (n + 2 > cap) {
            const mpr_tree **ns = realloc(st, 4 * cap * sizeof *st);
            if (!ns) { good = 0; break; }
            st = ns;
            cap *= 2;
        }
        if (mpr_tree_lhs(x)) { st[2 * n] = mpr_tree_lhs(x); st[2 * n + 1] = mpr_tree_lhs(y); n++; }
        if (mpr_tree_rhs(x)) { st[2 * n] = mpr_tree_rhs(x); st[2 * n + 1] = mpr_tree_rhs(y); n++; }
    }
    free(st);
    free(fwd.key); free(fwd.val); free(back.key); free(back.val);
    return good;
}

static inline int tree_equiv(const mpr_tree *a, const mpr_tree *b) { return tree_equiv_mode(a, b, 0, 0); }
static inline int tree_equiv_float(const mpr_tree *a, const mpr_tree *b) {
    return tree_equiv_mode(a, b, 1, 0);
}
static inline int tree_equiv_named(const mpr_tree *a, const mpr_tree *b) {
    return tree_equiv_mode(a, b, 0, 1);
}

#endif /* MPR_TREE_EQUIV_H */
