/*
 * test-mesh-check.h - checks of a mesh against its shape, shared by the
 * mesh tests and bench/mesh-bench.c.
 *
 *   mesh_topology   every triangle has three distinct vertices and a
 *                   nonzero area; every directed edge a -> b occurs once
 *                   and its reverse b -> a once, so every edge lies in
 *                   exactly two triangles wound oppositely (closed and
 *                   consistently oriented); no vertex is pinched (the
 *                   triangles around it form one fan); the signed volume.
 *   dd_*            the tree's value and gradient in double: the tree is
 *                   flattened through the public inspection API and each
 *                   node is evaluated with the library's own double rules
 *                   (mpr__d_dv_op of math/mpr-math.h), so the op semantics
 *                   exist once; constants in double, free variables at
 *                   their defaults or at a tape's values (dd_bind).
 */
#ifndef MPR_TEST_MESH_CHECK_H
#define MPR_TEST_MESH_CHECK_H

#include "mpr.h"
#include "math/mpr-math.h"

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

typedef struct mesh_report {
    size_t bad_tris;            /* repeated vertex or index out of range */
    size_t zero_area;           /* area below 1e-12 of the bounding box's */
    size_t unpaired;            /* directed edges without exactly one reverse */
    size_t pinched;             /* vertices whose triangles form several fans */
    size_t unused;              /* vertices no triangle uses */
    double volume;              /* signed, > 0 when normals face out */
} mesh_report;

typedef struct mc__edge { uint64_t key; uint32_t count, tri; } mc__edge;

/* Shapes both mesh tests build: a constant, a sphere. */
static inline mpr_tree *cst(double v) { return mpr_tree_const((float)v); }

static inline mpr_tree *sphere(double r, double cx, double cy, double cz) {
    return mpr_tree_sub(mpr_tree_sqrt(mpr_tree_add(mpr_tree_add(
                            mpr_tree_square(mpr_tree_sub(mpr_tree_x(), cst(cx))),
                            mpr_tree_square(mpr_tree_sub(mpr_tree_y(), cst(cy)))),
                            mpr_tree_square(mpr_tree_sub(mpr_tree_z(), cst(cz))))),
                        cst(r));
}

static inline uint64_t mc__key(uint32_t a, uint32_t b) { return ((uint64_t)a << 32) | b; }

static inline size_t mc__slot(uint64_t k, size_t cap) {
    k ^= k >> 33; k *= 0xff51afd7ed558ccdULL; k ^= k >> 33;
    return (size_t)k & (cap - 1);
}

static inline mc__edge *mc__find(mc__edge *t, size_t cap, uint64_t k, int insert) {
    size_t i = mc__slot(k, cap);
    while (t[i].key != UINT64_MAX) {
        if (t[i].key == k) return &t[i];
        i = (i + 1) & (cap - 1);
    }
    if (!insert) return NULL;
    t[i].key = k;
    t[i].count = 0;
    return &t[i];
}

static inline int mesh_topology(const mpr_mesh *m, mesh_report *r) {
    memset(r, 0, sizeof *r);
    size_t nt = m->triangle_count, nv = m->vertex_count;
    size_t cap = 64;
    while (cap < 6 * nt + 2) cap *= 2;
    mc__edge *tab = malloc(cap * sizeof *tab);
    uint32_t *uses = calloc(nv + 1, sizeof *uses);
    if (!tab || !uses) { free(tab); free(uses); return -1; }
    for (size_t i = 0; i < cap; i++) tab[i].key = UINT64_MAX;
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (size_t v = 0; v < nv; v++)
        for (int d = 0; d < 3; d++) {
            lo[d] = fmin(lo[d], m->vertices[3 * v + d]);
            hi[d] = fmax(hi[d], m->vertices[3 * v + d]);
        }
    double diag2 = 0.0;
    for (int d = 0; d < 3; d++) diag2 += nv ? (hi[d] - lo[d]) * (hi[d] - lo[d]) : 0.0;
    double vol = 0.0;
    for (size_t t = 0; t < nt; t++) {
        const uint32_t *x = m->triangles + 3 * t;
        if (x[0] >= nv || x[1] >= nv || x[2] >= nv || x[0] == x[1] || x[1] == x[2] || x[0] == x[2]) {
            r->bad_tris++;
            continue;
        }
        const float *p = m->vertices + 3 * (size_t)x[0], *q = m->vertices + 3 * (size_t)x[1],
                    *s = m->vertices + 3 * (size_t)x[2];
        double u[3], w[3], c[3];
        for (int d = 0; d < 3; d++) { u[d] = (double)q[d] - p[d]; w[d] = (double)s[d] - p[d]; }
        c[0] = u[1] * w[2] - u[2] * w[1];
        c[1] = u[2] * w[0] - u[0] * w[2];
        c[2] = u[0] * w[1] - u[1] * w[0];
        if (c[0] * c[0] + c[1] * c[1] + c[2] * c[2] <= 1e-24 * diag2 * diag2) r->zero_area++;
        vol += (p[0] * ((double)q[1] * s[2] - (double)q[2] * s[1]) -
                p[1] * ((double)q[0] * s[2] - (double)q[2] * s[0]) +
                p[2] * ((double)q[0] * s[1] - (double)q[1] * s[0])) / 6.0;
        for (int j = 0; j < 3; j++) {
            uses[x[j]]++;
            mc__edge *e = mc__find(tab, cap, mc__key(x[j], x[(j + 1) % 3]), 1);
            e->count++;
            e->tri = (uint32_t)t;
        }
    }
    for (size_t t = 0; t < nt; t++) {
        const uint32_t *x = m->triangles + 3 * t;
        if (x[0] >= nv || x[1] >= nv || x[2] >= nv || x[0] == x[1] || x[1] == x[2] || x[0] == x[2]) continue;
        for (int j = 0; j < 3; j++) {
            mc__edge *e = mc__find(tab, cap, mc__key(x[j], x[(j + 1) % 3]), 0);
            mc__edge *f = mc__find(tab, cap, mc__key(x[(j + 1) % 3], x[j]), 0);
            if (!e || e->count != 1 || !f || f->count != 1) r->unpaired++;
        }
    }
    /* Fans: walk around each vertex v from one of its triangles through the
     * edge v -> next; the walk must visit all of v's triangles. */
    if (!r->unpaired && !r->bad_tris) {
        uint32_t *first = malloc((nv + 1) * sizeof *first);
        if (!first) { free(tab); free(uses); return -1; }
        for (size_t v = 0; v < nv; v++) first[v] = UINT32_MAX;
        for (size_t t = 0; t < nt; t++)
            for (int j = 0; j < 3; j++) first[m->triangles[3 * t + j]] = (uint32_t)t;
        for (size_t v = 0; v < nv; v++) {
            if (!uses[v]) { r->unused++; continue; }
            uint32_t t = first[v], steps = 0;
            do {
                const uint32_t *x = m->triangles + 3 * (size_t)t;
                int j = x[0] == v ? 0 : (x[1] == v ? 1 : 2);
                /* The triangle across the edge (prev -> v) is the next one
                 * around v: it holds v -> prev. */
                uint32_t prev = x[(j + 2) % 3];
                mc__edge *e = mc__find(tab, cap, mc__key((uint32_t)v, prev), 0);
                t = e->tri;
                steps++;
            } while (t != first[v] && steps <= uses[v]);
            if (steps != uses[v]) r->pinched++;
        }
        free(first);
    }
    r->volume = vol;
    free(tab);
    free(uses);
    return 0;
}

static inline int mesh_report_ok(const mesh_report *r) {
    return !r->bad_tris && !r->zero_area && !r->unpaired && !r->pinched && !r->unused;
}

/* ---- the tree in double ------------------------------------------------ */

typedef struct dd_prog {
    int n;
    int *op, *a, *b;
    double *val;
    const mpr_tree **node;
    mpr__dvd *slot;
} dd_prog;

static inline void dd_free(dd_prog *p) {
    free(p->op); free(p->a); free(p->b); free(p->val); free(p->node); free(p->slot);
    memset(p, 0, sizeof *p);
}

/* Flattens t (post-order, shared nodes once). */
static inline int dd_build(dd_prog *p, const mpr_tree *t) {
    memset(p, 0, sizeof *p);
    size_t cap = mpr_tree_size(t) + 1;
    p->op = malloc(cap * sizeof *p->op); p->a = malloc(cap * sizeof *p->a);
    p->b = malloc(cap * sizeof *p->b); p->val = malloc(cap * sizeof *p->val);
    p->node = malloc(cap * sizeof *p->node); p->slot = malloc(cap * sizeof *p->slot);
    const mpr_tree **stack = malloc(2 * cap * sizeof *stack);
    /* A pointer -> index hash for large DAGs. */
    size_t hcap = 64;
    while (hcap < 2 * cap) hcap *= 2;
    const mpr_tree **hk = calloc(hcap, sizeof *hk);
    int *hv = malloc(hcap * sizeof *hv);
    if (!p->op || !p->a || !p->b || !p->val || !p->node || !p->slot || !stack || !hk || !hv) {
        free(stack); free(hk); free(hv); dd_free(p); return -1;
    }
#define DD_H(x) ((((uintptr_t)(x) >> 4) * 0x9e3779b97f4a7c15ull >> 20) & (hcap - 1))
    size_t sp = 0;
    stack[sp++] = t;
    while (sp) {
        const mpr_tree *x = stack[sp - 1];
        size_t h = DD_H(x);
        while (hk[h] && hk[h] != x) h = (h + 1) & (hcap - 1);
        if (hk[h]) { sp--; continue; }
        const mpr_tree *l = mpr_tree_lhs(x), *r = mpr_tree_rhs(x);
        int pending = 0;
        const mpr_tree *kids[2] = {l, r};
        for (int k = 0; k < 2; k++) {
            if (!kids[k]) continue;
            size_t g = DD_H(kids[k]);
            while (hk[g] && hk[g] != kids[k]) g = (g + 1) & (hcap - 1);
            if (!hk[g]) { stack[sp++] = kids[k]; pending = 1; }
        }
        if (pending) continue;
        sp--;
        int i = p->n++;
        p->node[i] = x;
        p->op[i] = mpr_tree_op(x);
        p->val[i] = mpr_tree_value_d(x);
        p->a[i] = p->b[i] = -1;
        for (int k = 0; k < 2; k++) {
            if (!kids[k]) continue;
            size_t g = DD_H(kids[k]);
            while (hk[g] != kids[k]) g = (g + 1) & (hcap - 1);
            (k ? p->b : p->a)[i] = hv[g];
        }
        hk[h] = x;
        hv[h] = i;
    }
#undef DD_H
    free(stack); free(hk); free(hv);
    return 0;
}

/* The free variables take the values they have in `tape` (a tape of the
 * tree, or a binding of it). Returns -1 if one is not in the tape. */
static inline int dd_bind(dd_prog *p, const mpr_tape *tape) {
    for (int i = 0; i < p->n; i++) {
        size_t k;
        if (p->op[i] != MPR_OP_VAR) continue;
        if (mpr_tape_var_find(tape, p->node[i], &k) != MPR_OK) return -1;
        p->val[i] = mpr_tape_var_value(tape, k);
    }
    return 0;
}

/* f and its gradient at (x, y, z), in double. */
static inline mpr__dvd dd_eval(dd_prog *p, double x, double y, double z) {
    for (int i = 0; i < p->n; i++) {
        int op = p->op[i];
        mpr__dvd r;
        if (op == MPR_OP_CONST || op == MPR_OP_VAR) r = mpr__d_dv_make(p->val[i], 0, 0, 0);
        else if (op == MPR_OP_VAR_X) r = mpr__d_dv_make(x, 1, 0, 0);
        else if (op == MPR_OP_VAR_Y) r = mpr__d_dv_make(y, 0, 1, 0);
        else if (op == MPR_OP_VAR_Z) r = mpr__d_dv_make(z, 0, 0, 1);
        else {
            mpr__dvd a = p->slot[p->a[i]], b = p->b[i] >= 0 ? p->slot[p->b[i]] : a;
            r = mpr__d_dv_op(op, a, b);
        }
        p->slot[i] = r;
    }
    return p->slot[p->n - 1];
}

/* Distance estimate of a point to the surface of (shape ∩ box), in the
 * units of the coordinates: |max(f / |grad f|, signed distance to the box)|. */
static inline double dd_distance(dd_prog *p, const double lo[3], const double hi[3], const float *v) {
    mpr__dvd g = dd_eval(p, v[0], v[1], v[2]);
    double gl = sqrt(g.dx * g.dx + g.dy * g.dy + g.dz * g.dz);
    double s = gl > 0.0 ? g.v / gl : (g.v < 0 ? -INFINITY : INFINITY);
    double box = -INFINITY;
    for (int d = 0; d < 3; d++) box = fmax(box, fmax(lo[d] - v[d], v[d] - hi[d]));
    return fabs(fmax(s, box));
}

/* The field of (shape ∩ box) at v: max(f, signed distance to the box),
 * NaN counted as outside. */
static inline double dd__g(dd_prog *p, const double lo[3], const double hi[3], const double *v) {
    mpr__dvd g = dd_eval(p, v[0], v[1], v[2]);
    double box = -INFINITY;
    for (int d = 0; d < 3; d++) box = fmax(box, fmax(lo[d] - v[d], v[d] - hi[d]));
    double f = g.v != g.v ? INFINITY : g.v;
    return fmax(f, box);
}

/* Is the vertex v within h of the surface of (shape ∩ box)? First by the
 * first-order distance |g| / |grad g| (in double); fields that are not
 * distances overestimate it, so where that exceeds h, a sign change of g
 * within h along 26 directions (and the gradient's), sampled at eight
 * radii, also counts. *how gets 1 for the estimate, 2 for the search. */
static inline int dd_near_surface(dd_prog *p, const double lo[3], const double hi[3], const float *v, double h,
                           int *how) {
    if (dd_distance(p, lo, hi, v) <= h) { *how = 1; return 1; }
    double x0[3] = {v[0], v[1], v[2]};
    double g0 = dd__g(p, lo, hi, x0);
    mpr__dvd gr = dd_eval(p, v[0], v[1], v[2]);
    double dirs[27][3];
    int nd = 0;
    for (int i = -1; i <= 1; i++)
        for (int j = -1; j <= 1; j++)
            for (int k = -1; k <= 1; k++) {
                if (!i && !j && !k) continue;
                double l = sqrt((double)(i * i + j * j + k * k));
                dirs[nd][0] = i / l; dirs[nd][1] = j / l; dirs[nd][2] = k / l;
                nd++;
            }
    double gl = sqrt(gr.dx * gr.dx + gr.dy * gr.dy + gr.dz * gr.dz);
    if (gl > 0.0 && isfinite(gl)) {
        double s = g0 > 0 ? -1.0 : 1.0;
        dirs[nd][0] = s * gr.dx / gl; dirs[nd][1] = s * gr.dy / gl; dirs[nd][2] = s * gr.dz / gl;
        nd++;
    }
    for (int d = 0; d < nd; d++)
        for (int r = 1; r <= 8; r++) {
            double x[3];
            for (int a = 0; a < 3; a++) x[a] = x0[a] + dirs[d][a] * h * r / 8.0;
            if ((dd__g(p, lo, hi, x) < 0.0) != (g0 < 0.0)) { *how = 2; return 1; }
        }
    *how = 0;
    return 0;
}

#endif /* MPR_TEST_MESH_CHECK_H */
