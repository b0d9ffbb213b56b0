/*
 * mesh-simplify.c - adaptive meshes by octree vertex clustering.
 *
 * Level by level (octree nodes of 2, 4, 8 ... cells a side), the live
 * vertices of a node are grouped by the mesh edges between them (one group
 * per surface piece in the node, as manifold dual contouring does) and each
 * group S is merged into one vertex when
 *   - the merged QEF's minimizer in the node's box has an error (the root
 *     of the summed squared distances to the group's tangent planes) no
 *     larger than the limit;
 *   - the triangles touching S form a disk D whose interior vertices are
 *     exactly S: every edge of D not touching S lies in one triangle of D,
 *     those edges form one simple cycle of B >= 3 edges, and Euler's
 *     formula V - E + F = 1 holds, which with V = |S| + B and
 *     E = (3F + B) / 2 reads F = 2|S| + B - 2. Replacing D by the cone from
 *     the new vertex over that cycle keeps the mesh a closed, consistently
 *     oriented manifold of the same topology;
 *   - no cone triangle is flipped against the triangle it replaces or
 *     (nearly) degenerate.
 * A group that could not be merged is frozen: a group of a larger node
 * that holds one of its vertices is not tried (merging only ever goes up
 * from fully merged pieces), while the node's other pieces go on.
 *
 * Threads: nodes of one level are processed in eight passes, one per
 * parity class of their coordinates. Nodes of one class are at least one
 * node apart, and every triangle's vertices come from leaf cells within
 * one cell of each other, so the triangles a node reads or writes never
 * meet those of another node of its class: the result does not depend on
 * the number of threads or their timing.
 */
#include "config.h"
#include "mesh/mesh.h"

#include <math.h>
#include <string.h>

#define MPR__V_ALIVE 1u
#define MPR__V_FROZEN 2u

typedef struct mpr__arena {
    uint32_t **chunks;
    size_t n_chunks, cap_chunks;
    size_t used, size;          /* in the last chunk */
} mpr__arena;

typedef struct mpr__sworker {
    mpr__arena arena;
    uint32_t *pos;              /* id - lo -> group slot */
    uint32_t *parent;
    uint32_t *members, *gstart;
    uint32_t *tlist;
    uint8_t *tkind;             /* S vertices per listed triangle */
    uint32_t *bsrc, *bdst, *htab;
    const mpr__qef **qs;
    size_t cap_range, cap_t, cap_b;
    uint64_t merges, rejects;
} mpr__sworker;

typedef struct mpr__simp {
    mpr__mesh_build *mb;
    double max_err2, tau;
    double margin[3];
    uint8_t *flag;
    uint32_t **lst;
    uint32_t *len;
    uint32_t *tmark, *vmark;
    atomic_uint stamp;
    mpr__sworker *workers;
    int level;
    uint32_t *nodes;            /* (lo, hi) pairs of the running class */
    size_t n_nodes;
} mpr__simp;

static uint32_t *mpr__arena_alloc(mpr__arena *a, size_t n) {
    if (!a->n_chunks || a->used + n > a->size) {
        size_t sz = n > 65536 ? n : 65536;
        if (a->n_chunks == a->cap_chunks) {
            size_t nc = a->cap_chunks ? 2 * a->cap_chunks : 16;
            uint32_t **c = mpr__realloc(a->chunks, nc * sizeof *c);
            if (!c) return NULL;
            a->chunks = c;
            a->cap_chunks = nc;
        }
        uint32_t *p = mpr__malloc(sz * sizeof *p);
        if (!p) return NULL;
        a->chunks[a->n_chunks++] = p;
        a->used = 0;
        a->size = sz;
    }
    uint32_t *r = a->chunks[a->n_chunks - 1] + a->used;
    a->used += n;
    return r;
}

static void mpr__arena_release(mpr__arena *a) {
    for (size_t i = 0; i < a->n_chunks; i++) mpr__free(a->chunks[i]);
    mpr__free(a->chunks);
    memset(a, 0, sizeof *a);
}

static int mpr__sw_reserve_range(mpr__sworker *w, size_t n) {
    if (n <= w->cap_range) return 0;
    size_t c = w->cap_range ? w->cap_range : 64;
    while (c < n) c *= 2;
    uint32_t *p0 = mpr__realloc(w->pos, c * sizeof *p0);
    if (!p0) return -1;
    w->pos = p0;
    uint32_t *p1 = mpr__realloc(w->parent, c * sizeof *p1);
    if (!p1) return -1;
    w->parent = p1;
    uint32_t *p2 = mpr__realloc(w->members, c * sizeof *p2);
    if (!p2) return -1;
    w->members = p2;
    uint32_t *p3 = mpr__realloc(w->gstart, (c + 1) * sizeof *p3);
    if (!p3) return -1;
    w->gstart = p3;
    const mpr__qef **p4 = mpr__realloc(w->qs, c * sizeof *p4);
    if (!p4) return -1;
    w->qs = p4;
    w->cap_range = c;
    return 0;
}

static int mpr__sw_reserve_t(mpr__sworker *w, size_t n) {
    if (n <= w->cap_t) return 0;
    size_t c = w->cap_t ? w->cap_t : 256;
    while (c < n) c *= 2;
    uint32_t *p0 = mpr__realloc(w->tlist, c * sizeof *p0);
    if (!p0) return -1;
    w->tlist = p0;
    uint8_t *p1 = mpr__realloc(w->tkind, c);
    if (!p1) return -1;
    w->tkind = p1;
    w->cap_t = c;
    return 0;
}

/* Room for n boundary edges and a hash of twice as many slots. */
static int mpr__sw_reserve_b(mpr__sworker *w, size_t n) {
    size_t want = 2 * n < 8 ? 8 : 2 * n;
    if (want <= w->cap_b) return 0;
    size_t c = w->cap_b ? w->cap_b : 64;
    while (c < want) c *= 2;
    uint32_t *p0 = mpr__realloc(w->bsrc, c * sizeof *p0);
    if (!p0) return -1;
    w->bsrc = p0;
    uint32_t *p1 = mpr__realloc(w->bdst, c * sizeof *p1);
    if (!p1) return -1;
    w->bdst = p1;
    uint32_t *p2 = mpr__realloc(w->htab, c * sizeof *p2);
    if (!p2) return -1;
    w->htab = p2;
    w->cap_b = c;
    return 0;
}

static inline int mpr__tri_dead(const uint32_t *t) {
    return t[0] == t[1] || t[1] == t[2] || t[0] == t[2];
}

static inline uint32_t mpr__find(uint32_t *p, uint32_t x) {
    while (p[x] != x) { p[x] = p[p[x]]; x = p[x]; }
    return x;
}

static void mpr__cross(const double *u, const double *v, double *o) {
    o[0] = u[1] * v[2] - u[2] * v[1];
    o[1] = u[2] * v[0] - u[0] * v[2];
    o[2] = u[0] * v[1] - u[1] * v[0];
}

/* Tries to merge the group S (ids, ascending) into one vertex inside the
 * box [lo, hi]. Returns 1 when merged, 0 when refused, -1 on out of
 * memory. */
static int mpr__try_merge(mpr__simp *sp, mpr__sworker *w, const uint32_t *S, uint32_t ns,
                          const double lo[3], const double hi[3]) {
    mpr__mesh_build *mb = sp->mb;
    /* The QEF first: it refuses most groups cheaply. */
    for (uint32_t i = 0; i < ns; i++) w->qs[i] = &mb->qef[S[i]];
    mpr__qef q;
    mpr__qef_merge(&q, w->qs, (int)ns);
    double x[3];
    double err = mpr__qef_solve(&q, sp->tau, lo, hi, x);
    if (!(err <= sp->max_err2)) return 0;
    /* The triangles touching S. */
    uint32_t stamp = atomic_fetch_add(&sp->stamp, 1) + 1;
    for (uint32_t i = 0; i < ns; i++) sp->vmark[S[i]] = stamp;
    size_t nt = 0;
    for (uint32_t i = 0; i < ns; i++) {
        uint32_t v = S[i];
        if (mpr__sw_reserve_t(w, nt + sp->len[v]) != 0) return -1;
        for (uint32_t j = 0; j < sp->len[v]; j++) {
            uint32_t t = sp->lst[v][j];
            const uint32_t *tv = mb->tris + 3 * (size_t)t;
            if (mpr__tri_dead(tv) || sp->tmark[t] == stamp) continue;
            sp->tmark[t] = stamp;
            w->tlist[nt] = t;
            w->tkind[nt] = (uint8_t)((sp->vmark[tv[0]] == stamp) + (sp->vmark[tv[1]] == stamp) +
                                     (sp->vmark[tv[2]] == stamp));
            nt++;
        }
    }
    /* The boundary: one edge a -> b per triangle (s, a, b) with one vertex
     * in S. */
    size_t nb = 0;
    for (size_t i = 0; i < nt; i++) nb += w->tkind[i] == 1;
    if (nb < 3 || nt != 2 * (size_t)ns + nb - 2) { w->rejects++; return 0; }
    if (mpr__sw_reserve_b(w, nb) != 0) return -1;
    size_t hcap = 8;
    while (hcap < 2 * nb) hcap *= 2;
    for (size_t i = 0; i < hcap; i++) w->htab[i] = UINT32_MAX;
    size_t k = 0;
    for (size_t i = 0; i < nt; i++) {
        if (w->tkind[i] != 1) continue;
        const uint32_t *tv = mb->tris + 3 * (size_t)w->tlist[i];
        int r = sp->vmark[tv[0]] == stamp ? 0 : (sp->vmark[tv[1]] == stamp ? 1 : 2);
        uint32_t a = tv[(r + 1) % 3], b = tv[(r + 2) % 3];
        w->bsrc[k] = a;
        w->bdst[k] = b;
        /* Sources must be unique. */
        size_t h = (a * 2654435761u) & (hcap - 1);
        while (w->htab[h] != UINT32_MAX) {
            if (w->bsrc[w->htab[h]] == a) { w->rejects++; return 0; }
            h = (h + 1) & (hcap - 1);
        }
        w->htab[h] = (uint32_t)k;
        k++;
    }
    /* Follow the cycle from edge 0: it must come back after exactly nb
     * edges (then targets are unique too). */
    size_t cur = 0, steps = 0;
    do {
        uint32_t b = w->bdst[cur];
        size_t h = (b * 2654435761u) & (hcap - 1), nx = SIZE_MAX;
        while (w->htab[h] != UINT32_MAX) {
            if (w->bsrc[w->htab[h]] == b) { nx = w->htab[h]; break; }
            h = (h + 1) & (hcap - 1);
        }
        if (nx == SIZE_MAX) { w->rejects++; return 0; }
        cur = nx;
        steps++;
    } while (cur != 0 && steps <= nb);
    if (steps != nb) { w->rejects++; return 0; }
    /* Shape: no cone triangle flipped or degenerate. */
    const double eps2 = sp->margin[0] * sp->margin[0] * 1e-4;
    for (size_t i = 0; i < nt; i++) {
        if (w->tkind[i] != 1) continue;
        const uint32_t *tv = mb->tris + 3 * (size_t)w->tlist[i];
        int r = sp->vmark[tv[0]] == stamp ? 0 : (sp->vmark[tv[1]] == stamp ? 1 : 2);
        const float *s = mb->pos + 3 * (size_t)tv[r];
        const float *a = mb->pos + 3 * (size_t)tv[(r + 1) % 3];
        const float *b = mb->pos + 3 * (size_t)tv[(r + 2) % 3];
        double ua[3], ub[3], va[3], vb[3], no[3], nn[3];
        for (int d = 0; d < 3; d++) {
            ua[d] = (double)a[d] - s[d]; ub[d] = (double)b[d] - s[d];
            va[d] = (double)a[d] - x[d]; vb[d] = (double)b[d] - x[d];
        }
        mpr__cross(ua, ub, no);
        mpr__cross(va, vb, nn);
        double ln = nn[0] * nn[0] + nn[1] * nn[1] + nn[2] * nn[2];
        if (!(ln > eps2)) { w->rejects++; return 0; }
        if (no[0] * nn[0] + no[1] * nn[1] + no[2] * nn[2] <= 0.0) { w->rejects++; return 0; }
    }
    /* Commit. */
    uint32_t v = S[0];
    uint32_t *nl = mpr__arena_alloc(&w->arena, nb);
    if (!nl) return -1;
    size_t j = 0;
    for (size_t i = 0; i < nt; i++) {
        uint32_t t = w->tlist[i];
        uint32_t *tv = mb->tris + 3 * (size_t)t;
        if (w->tkind[i] != 1) {
            tv[0] = tv[1] = tv[2] = v;
            continue;
        }
        for (int d = 0; d < 3; d++)
            if (sp->vmark[tv[d]] == stamp) tv[d] = v;
        nl[j++] = t;
    }
    sp->lst[v] = nl;
    sp->len[v] = (uint32_t)nb;
    for (int d = 0; d < 3; d++) mb->pos[3 * (size_t)v + d] = (float)x[d];
    mb->qef[v] = q;
    for (uint32_t i = 1; i < ns; i++) sp->flag[S[i]] = 0;
    w->merges++;
    return 1;
}

static void mpr__node_task(void *vctx, unsigned wi, uint32_t i) {
    mpr__simp *sp = vctx;
    mpr__sworker *w = &sp->workers[wi];
    mpr__mesh_build *mb = sp->mb;
    const mpr__mesh_grid *g = &mb->job->grid;
    uint32_t lo = sp->nodes[2 * i], hi = sp->nodes[2 * i + 1];
    uint32_t n = hi - lo, na = 0;
    for (uint32_t v = lo; v < hi; v++) na += sp->flag[v] & MPR__V_ALIVE;
    if (na < 2) return;
    if (mpr__sw_reserve_range(w, n) != 0) {
        mpr__mesh_fail(mb->job, MPR_ERR_NOMEM, "out of memory merging mesh vertices");
        return;
    }
    /* Groups: union-find over the node's live vertices along mesh edges
     * inside the node. */
    for (uint32_t v = lo; v < hi; v++) w->parent[v - lo] = v - lo;
    for (uint32_t v = lo; v < hi; v++) {
        if (!(sp->flag[v] & MPR__V_ALIVE)) continue;
        for (uint32_t j = 0; j < sp->len[v]; j++) {
            const uint32_t *tv = mb->tris + 3 * (size_t)sp->lst[v][j];
            if (mpr__tri_dead(tv)) continue;
            for (int d = 0; d < 3; d++) {
                uint32_t u = tv[d];
                if (u == v || u < lo || u >= hi) continue;
                uint32_t ra = mpr__find(w->parent, v - lo), rb = mpr__find(w->parent, u - lo);
                if (ra != rb) w->parent[ra > rb ? ra : rb] = ra < rb ? ra : rb;
            }
        }
    }
    /* Members grouped by root, each group in ascending id order. */
    for (uint32_t r = 0; r <= n; r++) w->gstart[r] = 0;
    for (uint32_t v = lo; v < hi; v++)
        if (sp->flag[v] & MPR__V_ALIVE) w->gstart[mpr__find(w->parent, v - lo) + 1]++;
    for (uint32_t r = 0; r < n; r++) w->gstart[r + 1] += w->gstart[r];
    for (uint32_t v = lo; v < hi; v++)
        if (sp->flag[v] & MPR__V_ALIVE) w->pos[v - lo] = w->gstart[mpr__find(w->parent, v - lo)]++;
    for (uint32_t v = lo; v < hi; v++)
        if (sp->flag[v] & MPR__V_ALIVE) w->members[w->pos[v - lo]] = v;
    /* gstart[r] is now the end of group r; recover the starts. */
    for (uint32_t r = n; r > 0; r--) w->gstart[r] = w->gstart[r - 1];
    w->gstart[0] = 0;
    /* The node's box, shrunk a little so vertices of different nodes never
     * coincide. */
    uint32_t nc[3];
    mpr__mesh_demorton3(mb->vkey[lo] >> (3 * sp->level), nc);
    double blo[3], bhi[3];
    for (int a = 0; a < 3; a++) {
        uint64_t c0 = (uint64_t)nc[a] << sp->level, c1 = c0 + ((uint64_t)1 << sp->level);
        if (c1 > g->n[a]) c1 = g->n[a];
        blo[a] = mpr__mesh_coord(g, a, (uint32_t)c0) + sp->margin[a];
        bhi[a] = mpr__mesh_coord(g, a, (uint32_t)c1) - sp->margin[a];
    }
    for (uint32_t r = 0; r < n; r++) {
        uint32_t s0 = w->gstart[r], s1 = w->gstart[r + 1];
        if (s1 - s0 < 2) continue;
        /* A piece holding a vertex that could not be merged stays as it is. */
        int frozen = 0;
        for (uint32_t k = s0; k < s1; k++) frozen |= (sp->flag[w->members[k]] & MPR__V_FROZEN) != 0;
        int rc = frozen ? 0 : mpr__try_merge(sp, w, w->members + s0, s1 - s0, blo, bhi);
        if (rc < 0) {
            mpr__mesh_fail(mb->job, MPR_ERR_NOMEM, "out of memory merging mesh vertices");
            return;
        }
        if (rc == 0)
            for (uint32_t k = s0; k < s1; k++) sp->flag[w->members[k]] |= MPR__V_FROZEN;
    }
}

mpr_status mpr__mesh_simplify(mpr__mesh_build *mb, double max_error, double tau) {
    mpr__mesh_job *job = mb->job;
    const mpr__mesh_grid *g = &job->grid;
    size_t V = mb->n_verts, T = mb->n_tris;
    mpr_status st = MPR_OK;
    mpr__simp sp;
    memset(&sp, 0, sizeof sp);
    sp.mb = mb;
    sp.max_err2 = max_error * max_error;
    sp.tau = tau;
    for (int a = 0; a < 3; a++) sp.margin[a] = 1e-3 * (g->upper[a] - g->lower[a]) / g->n[a];
    atomic_store(&sp.stamp, 0);
    uint32_t *inc = NULL, *off = NULL;
    double lo0 = job->progress_lo, hi0 = job->progress_hi;
    sp.flag = mpr__malloc(V ? V : 1);
    sp.lst = mpr__malloc((V ? V : 1) * sizeof *sp.lst);
    sp.len = mpr__calloc(V ? V : 1, sizeof *sp.len);
    sp.vmark = mpr__calloc(V ? V : 1, sizeof *sp.vmark);
    sp.tmark = mpr__calloc(T ? T : 1, sizeof *sp.tmark);
    off = mpr__calloc(V + 1, sizeof *off);
    inc = mpr__malloc((T ? 3 * T : 1) * sizeof *inc);
    sp.workers = mpr__calloc(job->threads, sizeof *sp.workers);
    sp.nodes = mpr__malloc((V ? V : 1) * sizeof *sp.nodes);
    if (!sp.flag || !sp.lst || !sp.len || !sp.vmark || !sp.tmark || !off || !inc || !sp.workers ||
        !sp.nodes) {
        st = mpr__mesh_fail(job, MPR_ERR_NOMEM, "out of memory merging mesh vertices");
        goto done;
    }
    /* Incidence lists. */
    for (size_t t = 0; t < 3 * T; t++) off[mb->tris[t] + 1]++;
    for (size_t v = 0; v < V; v++) off[v + 1] += off[v];
    for (size_t t = 0; t < T; t++)
        for (int d = 0; d < 3; d++) inc[off[mb->tris[3 * t + d]] + sp.len[mb->tris[3 * t + d]]++] = (uint32_t)t;
    for (size_t v = 0; v < V; v++) {
        sp.lst[v] = inc + off[v];
        sp.flag[v] = MPR__V_ALIVE;
        /* A vertex that most of its samples give no plane for (the
         * boundary of a NaN region) has no error to judge merges by. */
        const mpr__qef *q = &mb->qef[v];
        if (q->a[0] + q->a[3] + q->a[5] < 0.5f * q->count) sp.flag[v] |= MPR__V_FROZEN;
    }
    uint32_t nmax = g->n[0] > g->n[1] ? g->n[0] : g->n[1];
    if (g->n[2] > nmax) nmax = g->n[2];
    int levels = 0;
    while (((uint32_t)1 << levels) < nmax) levels++;
    for (int l = 1; l <= levels; l++) {
        sp.level = l;
        for (int color = 0; color < 8; color++) {
            /* Nodes of this class with two or more live vertices. */
            sp.n_nodes = 0;
            for (size_t v = 0; v < V;) {
                uint64_t key = mb->vkey[v] >> (3 * l);
                size_t e = v, alive = 0;
                while (e < V && (mb->vkey[e] >> (3 * l)) == key) alive += sp.flag[e++] & MPR__V_ALIVE;
                if ((int)(key & 7u) == color && alive >= 2) {
                    sp.nodes[2 * sp.n_nodes] = (uint32_t)v;
                    sp.nodes[2 * sp.n_nodes + 1] = (uint32_t)e;
                    sp.n_nodes++;
                }
                v = e;
            }
            if (!sp.n_nodes) continue;
            double f0 = (double)((l - 1) * 8 + color) / (8.0 * levels);
            double f1 = (double)((l - 1) * 8 + color + 1) / (8.0 * levels);
            job->progress_lo = lo0 + (hi0 - lo0) * f0;
            job->progress_hi = lo0 + (hi0 - lo0) * f1;
            st = mpr__mesh_parallel(job, (uint32_t)sp.n_nodes, mpr__node_task, &sp);
            if (st != MPR_OK) goto done;
        }
    }
    if (job->opts->stats)
        for (unsigned i = 0; i < job->threads; i++) {
            job->opts->stats->merges += sp.workers[i].merges;
            job->opts->stats->merge_rejects += sp.workers[i].rejects;
        }
done:
    if (sp.workers)
        for (unsigned i = 0; i < job->threads; i++) {
            mpr__sworker *w = &sp.workers[i];
            mpr__arena_release(&w->arena);
            mpr__free(w->pos); mpr__free(w->parent); mpr__free(w->members); mpr__free(w->gstart);
            mpr__free(w->tlist); mpr__free(w->tkind); mpr__free(w->bsrc); mpr__free(w->bdst);
            mpr__free(w->htab); mpr__free(w->qs);
        }
    mpr__free(sp.workers);
    mpr__free(sp.flag); mpr__free(sp.lst); mpr__free(sp.len);
    mpr__free(sp.vmark); mpr__free(sp.tmark); mpr__free(off); mpr__free(inc); mpr__free(sp.nodes);
    return st;
}
