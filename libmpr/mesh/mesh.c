/*
 * mesh.c - mpr_mesh_build: the stages of mesh.h, their threads, and the
 * topology of the mesh (one vertex per surface piece of a cell, two
 * triangles per sign-changing edge).
 *
 * Why the result is a closed manifold. The vertices and triangles are the
 * dual of the marching-cubes surface of the same signs: a vertex per
 * surface piece (loop of face arcs) of a cell, a quad per crossing (its
 * four cells' pieces that hold that edge), an edge of the mesh per face
 * arc. Face arcs are decided once per face (mpr__mesh_face_joined, the same
 * bits on both sides), so every arc is shared by exactly two pieces and
 * every mesh edge by exactly two quads - except where one piece holds both
 * arcs of an ambiguous face on both of its sides (a "digon": two quads
 * would then share both of their pieces). Flipping that face's decision
 * turns the two arcs into two others that lie in different pieces on
 * both sides (a piece holding both arcs splits in two when they are
 * reconnected the other way), and splitting never makes another digon, so
 * one pass over the faces found at stage 1 removes them all
 * (mpr__mesh_resolve_digons). Each quad's vertices lie strictly inside four
 * distinct cells, so no triangle repeats a vertex; the quad's diagonal is
 * the one that gives the better pair of triangles.
 */
#include "config.h"
#include "backend/backend.h"
#include "mesh/mesh.h"

#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

/* ---- job plumbing ---------------------------------------------------- */

static double mpr__now_ms(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec * 1e3 + ts.tv_nsec / 1e6;
}

mpr_status mpr__mesh_fail(mpr__mesh_job *job, mpr_status st, const char *fmt, ...) {
    int expected = MPR_OK;
    if (atomic_compare_exchange_strong(&job->status, &expected, (int)st)) {
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(job->msg, sizeof job->msg, fmt, ap);
        va_end(ap);
    }
    atomic_store(&job->cancel, 1);
    return st;
}

mpr_status mpr__mesh_account(mpr__mesh_job *job, uint64_t bytes) {
    uint64_t now = atomic_fetch_add(&job->bytes, bytes) + bytes;
    if (now > job->max_bytes)
        return mpr__mesh_fail(job, MPR_ERR_LIMIT,
                              "mesh: the mesh needs more than the memory limit of %.1f MiB "
                              "(mpr_mesh_options.max_bytes); lower the resolution or raise the limit",
                              job->max_bytes / 1048576.0);
    return MPR_OK;
}

typedef struct mpr__par {
    mpr__mesh_job *job;
    mpr__mesh_task task;
    void *ctx;
    uint32_t n;
    atomic_uint next, done;
    unsigned index;
} mpr__par;

typedef struct mpr__par_arg {
    mpr__par *par;
    unsigned worker;
} mpr__par_arg;

static void *mpr__par_main(void *varg) {
    mpr__par_arg *arg = varg;
    mpr__par *p = arg->par;
    double last = arg->worker == 0 ? mpr__now_ms() : 0.0;
    for (;;) {
        if (atomic_load(&p->job->cancel)) break;
        unsigned i = atomic_fetch_add(&p->next, 1);
        if (i >= p->n) break;
        p->task(p->ctx, arg->worker, i);
        unsigned d = atomic_fetch_add(&p->done, 1) + 1;
        if (arg->worker == 0) {
            double t = mpr__now_ms();
            if (t - last >= 20.0) {
                last = t;
                mpr__mesh_progress(p->job, (double)d / p->n);
            }
        }
    }
    return NULL;
}

mpr_status mpr__mesh_parallel(mpr__mesh_job *job, uint32_t n, mpr__mesh_task task, void *ctx) {
    mpr__par p;
    memset(&p, 0, sizeof p);
    p.job = job; p.task = task; p.ctx = ctx; p.n = n;
    atomic_store(&p.next, 0);
    atomic_store(&p.done, 0);
    unsigned nt = job->threads;
    if (nt > n) nt = n ? n : 1;
    pthread_t th[256];
    mpr__par_arg args[256];
    unsigned started = 1;
    for (unsigned i = 0; i < nt; i++) { args[i].par = &p; args[i].worker = i; }
    for (; started < nt; started++)
        if (pthread_create(&th[started], NULL, mpr__par_main, &args[started]) != 0) break;
    mpr__par_main(&args[0]);
    for (unsigned i = 1; i < started; i++) pthread_join(th[i], NULL);
    if (!atomic_load(&job->status) && atomic_load(&job->cancel))
        mpr__mesh_fail(job, MPR_ERR_CANCELLED, "mesh: cancelled by the progress callback");
    mpr__mesh_progress(job, 1.0);
    return (mpr_status)atomic_load(&job->status);
}

void mpr__mesh_progress(mpr__mesh_job *job, double f) {
    const mpr_mesh_options *o = job->opts;
    if (!o->progress || atomic_load(&job->cancel)) return;
    if (f > 1.0) f = 1.0;
    double done = job->progress_lo + (job->progress_hi - job->progress_lo) * f;
    if (o->progress(o->progress_user, done) != 0) atomic_store(&job->cancel, 1);
}

static void mpr__stage(mpr__mesh_job *job, double lo, double hi) {
    job->progress_lo = lo;
    job->progress_hi = hi;
    mpr__mesh_progress(job, 0.0);
}

/* ---- public: options ------------------------------------------------- */

MPR_API void mpr_mesh_options_init(mpr_mesh_options *o) {
    if (o) memset(o, 0, sizeof *o);
}

MPR_API void mpr_mesh_free(mpr_mesh *m) {
    if (!m) return;
    mpr__free(m->vertices);
    mpr__free(m->triangles);
    mpr__free(m);
}

MPR_API mpr_status mpr_mesh_append(mpr_mesh *dst, const mpr_mesh *src) {
    if (!dst || !src) return mpr__fail(MPR_ERR_INVALID, "mpr_mesh_append: NULL mesh");
    if (!src->vertex_count && !src->triangle_count) return MPR_OK;
    size_t nv = dst->vertex_count + src->vertex_count, nt = dst->triangle_count + src->triangle_count;
    if (nv > UINT32_MAX || nt > SIZE_MAX / 12)
        return mpr__fail(MPR_ERR_LIMIT, "mpr_mesh_append: more than 2^32 vertices");
    float *v = dst->vertices ? mpr__realloc(dst->vertices, nv * 3 * sizeof *v)
                             : mpr__malloc(nv * 3 * sizeof *v);
    if (!v) return mpr__fail(MPR_ERR_NOMEM, "out of memory appending a mesh");
    dst->vertices = v;
    uint32_t *t = dst->triangles ? mpr__realloc(dst->triangles, (nt ? nt : 1) * 3 * sizeof *t)
                                 : mpr__malloc((nt ? nt : 1) * 3 * sizeof *t);
    if (!t) return mpr__fail(MPR_ERR_NOMEM, "out of memory appending a mesh");
    dst->triangles = t;
    if (src->vertex_count) memcpy(v + 3 * dst->vertex_count, src->vertices, src->vertex_count * 3 * sizeof *v);
    uint32_t base = (uint32_t)dst->vertex_count;
    for (size_t i = 0; i < 3 * src->triangle_count; i++)
        t[3 * dst->triangle_count + i] = src->triangles[i] + base;
    dst->vertex_count = nv;
    dst->triangle_count = nt;
    return MPR_OK;
}

/* ---- stage 2: blocks, hash, digons, vertex numbering ----------------- */

static uint64_t mpr__block_key(const mpr__mesh_block *b) {
    return mpr__mesh_morton3(b->b[0], b->b[1], b->b[2]);
}

typedef struct mpr__bref {
    uint64_t key;
    uint32_t worker, index;
} mpr__bref;

static inline uint64_t mpr__hkey(uint32_t bx, uint32_t by, uint32_t bz) {
    return ((uint64_t)bx | (uint64_t)by << 21 | (uint64_t)bz << 42) + 1;
}

static inline size_t mpr__hslot(uint64_t key, size_t cap) {
    uint64_t h = key * 0x9e3779b97f4a7c15ull;
    return (size_t)(h >> 20) & (cap - 1);
}

/* Index of the block at block coordinates b, or -1. */
static inline int64_t mpr__find_block(const mpr__mesh_build *mb, uint32_t bx, uint32_t by, uint32_t bz) {
    const mpr__mesh_grid *g = &mb->job->grid;
    if (bx >= g->nb[0] || by >= g->nb[1] || bz >= g->nb[2]) return -1;
    uint64_t key = mpr__hkey(bx, by, bz);
    size_t i = mpr__hslot(key, mb->hcap);
    for (;;) {
        /* (relaxed: the table was complete a pass before any lookup) */
        uint64_t k = atomic_load_explicit(&mb->hkeys[i], memory_order_relaxed);
        if (!k) return -1;
        if (k == key) return mb->hvals[i];
        i = (i + 1) & (mb->hcap - 1);
    }
}

/* The block at block coordinates b: `hint` (an index, or -1) first. */
static inline int64_t mpr__find_block_hint(const mpr__mesh_build *mb, uint32_t bx, uint32_t by, uint32_t bz,
                                           int64_t hint) {
    if (hint >= 0) {
        const mpr__mesh_block *h = &mb->all.blocks[hint];
        if (h->b[0] == bx && h->b[1] == by && h->b[2] == bz) return hint;
    }
    return mpr__find_block(mb, bx, by, bz);
}

/* The cell record of the surface cell at global cell coordinates c (NULL
 * if it is not one); *bi gets its block. `hint`: a block to try first. */
static mpr__mesh_cell *mpr__find_cell_hint(const mpr__mesh_build *mb, const int64_t c[3], int64_t *bi,
                                           int64_t hint) {
    const mpr__mesh_grid *g = &mb->job->grid;
    for (int a = 0; a < 3; a++)
        if (c[a] < 0 || c[a] >= g->n[a]) return NULL;
    int64_t b = mpr__find_block_hint(mb, (uint32_t)c[0] / MPR__MESH_B, (uint32_t)c[1] / MPR__MESH_B,
                                     (uint32_t)c[2] / MPR__MESH_B, hint);
    if (b < 0) return NULL;
    const mpr__mesh_block *blk = &mb->all.blocks[b];
    uint32_t m = mpr__mesh_morton2((uint32_t)c[0] & 3u, (uint32_t)c[1] & 3u, (uint32_t)c[2] & 3u);
    if (!((blk->cmask >> m) & 1u)) return NULL;
    *bi = b;
    return &blk->cells[mpr__mesh_popcount(blk->cmask & ((1ull << m) - 1))];
}

static mpr__mesh_cell *mpr__find_cell(const mpr__mesh_build *mb, const int64_t c[3], int64_t *bi) {
    return mpr__find_cell_hint(mb, c, bi, -1);
}

/* The Hermite sample of the edge of cell c with cell-edge index e. */
static const mpr__mesh_hermite *mpr__find_edge(const mpr__mesh_build *mb, const int64_t c[3], int e,
                                               int64_t hint) {
    int a = e >> 2, u = mpr__mesh_axis_u(a), v = mpr__mesh_axis_v(a);
    int64_t o[3] = {c[0], c[1], c[2]};
    o[u] += e & 1;
    o[v] += (e >> 1) & 1;
    int64_t b = mpr__find_block_hint(mb, (uint32_t)o[0] / MPR__MESH_B, (uint32_t)o[1] / MPR__MESH_B,
                                     (uint32_t)o[2] / MPR__MESH_B, hint);
    if (b < 0) return NULL;
    const mpr__mesh_block *blk = &mb->all.blocks[b];
    uint32_t m = mpr__mesh_morton2((uint32_t)o[0] & 3u, (uint32_t)o[1] & 3u, (uint32_t)o[2] & 3u);
    if (!((blk->emask[a] >> m) & 1u)) return NULL;
    size_t idx = 0;
    for (int d = 0; d < a; d++) idx += (size_t)mpr__mesh_popcount(blk->emask[d]);
    idx += (size_t)mpr__mesh_popcount(blk->emask[a] & ((1ull << m) - 1));
    return &blk->edges[idx];
}

static void mpr__cell_coords(const mpr__mesh_block *blk, int rank, int64_t c[3]) {
    uint64_t mask = blk->cmask;
    for (int r = 0; r < rank; r++) mask &= mask - 1;
    uint32_t m = (uint32_t)mpr__mesh_ctz(mask), l[3];
    mpr__mesh_demorton2(m, &l[0], &l[1], &l[2]);
    for (int a = 0; a < 3; a++) c[a] = (int64_t)blk->b[a] * MPR__MESH_B + l[a];
}

/*
 * The merge of the workers' blocks into one Morton-sorted set runs in
 * passes, each split into pieces that write only their own part of the
 * output, so the merged arrays are the same for any thread count (the
 * blocks' keys are distinct: there is one sorted order):
 *
 *   keys     (chunks of the workers' blocks, in worker order) a ref per
 *            block and, per chunk, a count per bucket (a bucket: the
 *            key's high bits);
 *   (serial) each (bucket, chunk)'s first position: a counting sort;
 *   scatter  (chunks) every ref to its bucket;
 *   sort     (buckets) each bucket alone (by the key's low bits: radix
 *            passes); its cells' and edges' totals;
 *   (serial) each bucket's first cell and edge;
 *   place    (buckets) the blocks into the merged array, pointing at their
 *            cells and Hermite samples in the workers' arrays (copying
 *            those took most of the stage: they stay where they are until
 *            the triangles are made), and into the hash of block
 *            coordinates.
 *
 * The hash's slots are taken by compare-exchange: where a key lands
 * depends on the timing, what a lookup finds does not.
 */
#define MPR__MERGE_BUCKETS 4096u      /* at most */
#define MPR__MERGE_CHUNK 8192u        /* blocks per chunk, at least */

typedef struct mpr__merge {
    mpr__mesh_build *mb;
    mpr__mesh_blocks *outs;
    size_t *wfirst;             /* nw + 1: the first ref of each worker's blocks */
    size_t nb, chunk;
    uint32_t nchunks, nbuckets, shift;
    mpr__bref *refs, *sorted;
    uint32_t *pos;              /* nchunks x nbuckets: counts, then first positions */
    size_t *bfirst;             /* nbuckets + 1: the first sorted ref of each bucket */
    size_t *bcell, *bedge;      /* per bucket: its totals, then its first cell, edge */
    uint32_t *remap;            /* merged index of ref wfirst[w] + i */
} mpr__merge;

static size_t mpr__block_cells(const mpr__mesh_block *b) { return (size_t)mpr__mesh_popcount(b->cmask); }

static size_t mpr__block_edges(const mpr__mesh_block *b) {
    return (size_t)mpr__mesh_popcount(b->emask[0]) + (size_t)mpr__mesh_popcount(b->emask[1]) +
           (size_t)mpr__mesh_popcount(b->emask[2]);
}

static void mpr__merge_keys_task(void *vctx, unsigned wi, uint32_t c) {
    (void)wi;
    mpr__merge *mg = vctx;
    size_t k0 = (size_t)c * mg->chunk, k1 = k0 + mg->chunk < mg->nb ? k0 + mg->chunk : mg->nb;
    uint32_t *count = mg->pos + (size_t)c * mg->nbuckets;
    unsigned w = 0;
    for (size_t k = k0; k < k1; k++) {
        while (mg->wfirst[w + 1] <= k) w++;
        uint32_t i = (uint32_t)(k - mg->wfirst[w]);
        uint64_t key = mpr__block_key(&mg->outs[w].blocks[i]);
        mg->refs[k].key = key;
        mg->refs[k].worker = w;
        mg->refs[k].index = i;
        count[key >> mg->shift]++;
    }
}

static void mpr__merge_scatter_task(void *vctx, unsigned wi, uint32_t c) {
    (void)wi;
    mpr__merge *mg = vctx;
    size_t k0 = (size_t)c * mg->chunk, k1 = k0 + mg->chunk < mg->nb ? k0 + mg->chunk : mg->nb;
    uint32_t *pos = mg->pos + (size_t)c * mg->nbuckets;
    for (size_t k = k0; k < k1; k++) mg->sorted[pos[mg->refs[k].key >> mg->shift]++] = mg->refs[k];
}

/* Sorts a bucket's refs (keys below 2^bits apart) by key, with scratch
 * space for n: insertion sort when short, else least significant digit
 * first radix passes over the bits that differ. */
static void mpr__bref_sort(mpr__bref *r, mpr__bref *tmp, size_t n, uint32_t bits) {
    if (n <= 32) {
        for (size_t j = 1; j < n; j++) {
            mpr__bref x = r[j];
            size_t i = j;
            for (; i > 0 && r[i - 1].key > x.key; i--) r[i] = r[i - 1];
            r[i] = x;
        }
        return;
    }
    mpr__bref *src = r, *dst = tmp;
    for (uint32_t lo = 0; lo < bits; lo += 6) {
        size_t count[64] = {0};
        for (size_t j = 0; j < n; j++) count[(src[j].key >> lo) & 63u]++;
        size_t p = 0;
        for (int d = 0; d < 64; d++) {
            size_t c = count[d];
            count[d] = p;
            p += c;
        }
        for (size_t j = 0; j < n; j++) dst[count[(src[j].key >> lo) & 63u]++] = src[j];
        mpr__bref *t = src; src = dst; dst = t;
    }
    if (src != r) memcpy(r, src, n * sizeof *r);
}

static void mpr__merge_sort_task(void *vctx, unsigned wi, uint32_t b) {
    (void)wi;
    mpr__merge *mg = vctx;
    mpr__bref *r = mg->sorted + mg->bfirst[b];
    size_t n = mg->bfirst[b + 1] - mg->bfirst[b];
    /* (the refs' first array, free since the scatter, is the scratch) */
    mpr__bref_sort(r, mg->refs + mg->bfirst[b], n, mg->shift);
    size_t cells = 0, edges = 0;
    for (size_t j = 0; j < n; j++) {
        const mpr__mesh_block *src = &mg->outs[r[j].worker].blocks[r[j].index];
        cells += mpr__block_cells(src);
        edges += mpr__block_edges(src);
    }
    mg->bcell[b] = cells;
    mg->bedge[b] = edges;
}

static void mpr__merge_place_task(void *vctx, unsigned wi, uint32_t b) {
    (void)wi;
    mpr__merge *mg = vctx;
    mpr__mesh_build *mb = mg->mb;
    mpr__mesh_blocks *all = &mb->all;
    size_t cell = mg->bcell[b], edge = mg->bedge[b];
    for (size_t j = mg->bfirst[b]; j < mg->bfirst[b + 1]; j++) {
        const mpr__bref *r = &mg->sorted[j];
        const mpr__mesh_blocks *o = &mg->outs[r->worker];
        const mpr__mesh_block *src = &o->blocks[r->index];
        mpr__mesh_block *dst = &all->blocks[j];
        *dst = *src;
        size_t cells = mpr__block_cells(src), edges = mpr__block_edges(src);
        dst->cell0 = (uint32_t)cell;
        dst->edge0 = (uint32_t)edge;
        /* (an empty array may be NULL: no offset from it) */
        dst->cells = cells ? o->cells + src->cell0 : NULL;
        dst->edges = edges ? o->edges + src->edge0 : NULL;
        cell += cells;
        edge += edges;
        mg->remap[mg->wfirst[r->worker] + r->index] = (uint32_t)j;
        /* (relaxed: lookups come after the pass, whose end orders them) */
        uint64_t key = mpr__hkey(src->b[0], src->b[1], src->b[2]);
        size_t s = mpr__hslot(key, mb->hcap);
        for (;; s = (s + 1) & (mb->hcap - 1)) {
            uint64_t empty = 0;
            if (!atomic_load_explicit(&mb->hkeys[s], memory_order_relaxed) &&
                atomic_compare_exchange_strong_explicit(&mb->hkeys[s], &empty, key, memory_order_relaxed,
                                                        memory_order_relaxed))
                break;
        }
        mb->hvals[s] = (uint32_t)j;
    }
}

/* Runs a pass of the running stage as its part [f0, f1] of the stage's
 * progress range [lo, hi] (progress keeps growing over several passes). */
static mpr_status mpr__pass(mpr__mesh_job *job, double lo, double hi, double f0, double f1, uint32_t n,
                            mpr__mesh_task task, void *ctx) {
    mpr__stage(job, lo + (hi - lo) * f0, lo + (hi - lo) * f1);
    return mpr__mesh_parallel(job, n, task, ctx);
}

static mpr_status mpr__merge_blocks(mpr__mesh_build *mb, mpr__mesh_blocks *outs, unsigned nw) {
    mpr__mesh_job *job = mb->job;
    const double lo = job->progress_lo, hi = job->progress_hi;
    size_t nb = 0, nc = 0, ne = 0, nd = 0;
    for (unsigned w = 0; w < nw; w++) {
        nb += outs[w].n_blocks; nc += outs[w].n_cells; ne += outs[w].n_edges; nd += outs[w].n_digons;
    }
    if (ne > UINT32_MAX / 2 || nc > UINT32_MAX / 4)
        return mpr__mesh_fail(job, MPR_ERR_LIMIT, "mesh: more than 2^31 triangles");
    mpr__mesh_blocks *all = &mb->all;
    mpr__merge mg;
    memset(&mg, 0, sizeof mg);
    mg.mb = mb;
    mg.outs = outs;
    mg.nb = nb;
    /* Buckets of about 16 blocks were they spread evenly over the keys
     * (Morton keys grow with each coordinate: the grid's last block has
     * the largest). */
    const mpr__mesh_grid *g = &job->grid;
    uint64_t maxkey = mpr__mesh_morton3(g->nb[0] - 1, g->nb[1] - 1, g->nb[2] - 1);
    uint64_t want = nb / 16;
    if (want < 1) want = 1;
    if (want > MPR__MERGE_BUCKETS) want = MPR__MERGE_BUCKETS;
    while ((maxkey >> mg.shift) + 1 > want) mg.shift++;
    mg.nbuckets = (uint32_t)(maxkey >> mg.shift) + 1;
    /* Two chunks a thread, of at least MPR__MERGE_CHUNK blocks. */
    size_t nch = (nb + MPR__MERGE_CHUNK - 1) / MPR__MERGE_CHUNK;
    if (nch > 2 * (size_t)job->threads) nch = 2 * (size_t)job->threads;
    if (nch < 1) nch = 1;
    mg.nchunks = (uint32_t)nch;
    mg.chunk = (nb + nch - 1) / nch;
    mpr_status st = MPR_OK;
    mg.wfirst = mpr__malloc((nw + 1) * sizeof *mg.wfirst);
    mg.refs = mpr__malloc((nb ? nb : 1) * sizeof *mg.refs);
    mg.sorted = mpr__malloc((nb ? nb : 1) * sizeof *mg.sorted);
    mg.pos = mpr__calloc(nch * mg.nbuckets, sizeof *mg.pos);
    mg.bfirst = mpr__malloc((mg.nbuckets + 1) * sizeof *mg.bfirst);
    mg.bcell = mpr__malloc(mg.nbuckets * sizeof *mg.bcell);
    mg.bedge = mpr__malloc(mg.nbuckets * sizeof *mg.bedge);
    mg.remap = mpr__malloc((nb ? nb : 1) * sizeof *mg.remap);
    /* The hash of block coordinates (all-zero bits: every slot empty). */
    mb->hcap = 64;
    while (mb->hcap < 2 * nb) mb->hcap *= 2;
    mb->hkeys = mpr__calloc(mb->hcap, sizeof *mb->hkeys);
    mb->hvals = mpr__malloc(mb->hcap * sizeof *mb->hvals);
    if (!mg.wfirst || !mg.refs || !mg.sorted || !mg.pos || !mg.bfirst || !mg.bcell || !mg.bedge || !mg.remap ||
        !mb->hkeys || !mb->hvals || mpr__mesh_blocks_reserve(all, nb ? nb : 1, 0, 0) != 0) {
        st = mpr__mesh_fail(job, MPR_ERR_NOMEM, "out of memory sorting the mesh's blocks");
        goto done;
    }
    mg.wfirst[0] = 0;
    for (unsigned w = 0; w < nw; w++) mg.wfirst[w + 1] = mg.wfirst[w] + outs[w].n_blocks;
    if ((st = mpr__pass(job, lo, hi, 0.0, 0.2, mg.nchunks, mpr__merge_keys_task, &mg)) != MPR_OK) goto done;
    /* Bucket by bucket, chunk by chunk: a bucket keeps the workers' order
     * (the sort pass does not depend on it, the blocks' keys being
     * distinct). */
    size_t p = 0;
    for (uint32_t b = 0; b < mg.nbuckets; b++) {
        mg.bfirst[b] = p;
        for (uint32_t c = 0; c < mg.nchunks; c++) {
            uint32_t *q = &mg.pos[(size_t)c * mg.nbuckets + b], n = *q;
            *q = (uint32_t)p;
            p += n;
        }
    }
    mg.bfirst[mg.nbuckets] = p;
    if ((st = mpr__pass(job, lo, hi, 0.2, 0.35, mg.nchunks, mpr__merge_scatter_task, &mg)) != MPR_OK) goto done;
    if ((st = mpr__pass(job, lo, hi, 0.35, 0.5, mg.nbuckets, mpr__merge_sort_task, &mg)) != MPR_OK) goto done;
    size_t cells = 0, edges = 0;
    for (uint32_t b = 0; b < mg.nbuckets; b++) {
        size_t c = mg.bcell[b], e = mg.bedge[b];
        mg.bcell[b] = cells;
        mg.bedge[b] = edges;
        cells += c;
        edges += e;
    }
    if ((st = mpr__pass(job, lo, hi, 0.5, 1.0, mg.nbuckets, mpr__merge_place_task, &mg)) != MPR_OK) goto done;
    all->n_blocks = nb;
    all->n_cells = cells;
    all->n_edges = edges;
    /* Digon candidates, in the merged numbering (mpr__resolve_digons sorts
     * them). */
    if (nd) {
        all->digons = mpr__malloc(nd * sizeof *all->digons);
        if (!all->digons) { st = mpr__mesh_fail(job, MPR_ERR_NOMEM, "out of memory sorting the mesh's blocks"); goto done; }
        all->cap_digons = nd;
        for (unsigned w = 0; w < nw; w++)
            for (size_t i = 0; i < outs[w].n_digons; i += 3) {
                all->digons[all->n_digons++] = mg.remap[mg.wfirst[w] + outs[w].digons[i]];
                all->digons[all->n_digons++] = outs[w].digons[i + 1];
                all->digons[all->n_digons++] = outs[w].digons[i + 2];
            }
    }
done:
    mpr__free(mg.wfirst); mpr__free(mg.refs); mpr__free(mg.sorted); mpr__free(mg.pos);
    mpr__free(mg.bfirst); mpr__free(mg.bcell); mpr__free(mg.bedge); mpr__free(mg.remap);
    return st;
}

typedef struct mpr__dig {
    uint32_t block, rank, face;
} mpr__dig;

static int mpr__dig_cmp(const void *x, const void *y) {
    const mpr__dig *a = x, *b = y;
    if (a->block != b->block) return a->block < b->block ? -1 : 1;
    if (a->rank != b->rank) return a->rank < b->rank ? -1 : 1;
    return (a->face > b->face) - (a->face < b->face);
}

/* See the top of this file. Candidates are cells with a piece holding both
 * arcs of an ambiguous upper face under the first decisions; the face is
 * flipped when the cell above has the same; later flips only split pieces,
 * so a face that is not a candidate never becomes a digon. */
static uint64_t mpr__resolve_digons(mpr__mesh_build *mb) {
    mpr__mesh_blocks *all = &mb->all;
    size_t n = all->n_digons / 3;
    uint64_t flips = 0;
    if (n) qsort(all->digons, n, sizeof(mpr__dig), mpr__dig_cmp);
    for (size_t i = 0; i < n; i++) {
        const mpr__dig *d = (const mpr__dig *)all->digons + i;
        const mpr__mesh_block *blk = &all->blocks[d->block];
        mpr__mesh_cell *lo = &blk->cells[d->rank];
        int64_t c[3], bi;
        mpr__cell_coords(blk, (int)d->rank, c);
        int f = (int)d->face, a = f >> 1;
        c[a]++;
        mpr__mesh_cell *hi = mpr__find_cell(mb, c, &bi);
        if (!hi) continue;
        uint8_t cl[12], ch[12];
        mpr__mesh_components(lo->config, lo->joined, cl);
        mpr__mesh_components(hi->config, hi->joined, ch);
        if (mpr__mesh_face_together(f, cl) && mpr__mesh_face_together(f - 1, ch)) {
            lo->joined ^= (uint8_t)(1u << f);
            hi->joined ^= (uint8_t)(1u << (f - 1));
            flips++;
        }
    }
    return flips;
}

static void mpr__count_task(void *vctx, unsigned wi, uint32_t i) {
    (void)wi;
    mpr__mesh_build *mb = vctx;
    mpr__mesh_block *blk = &mb->all.blocks[i];
    int n = mpr__mesh_popcount(blk->cmask);
    uint32_t base = 0;
    for (int r = 0; r < n; r++) {
        mpr__mesh_cell *c = &blk->cells[r];
        uint32_t packed;
        if (!(mb->job->ambiguous[c->config] & c->joined)) {
            packed = mb->job->comp0[c->config];
        } else {
            uint8_t comp[12];
            int k = mpr__mesh_components(c->config, c->joined, comp);
            packed = (uint32_t)k << 24;
            for (int e = 0; e < 12; e++)
                if (comp[e] != 0xff) packed |= (uint32_t)comp[e] << (2 * e);
        }
        c->comp = packed;
        int k = (int)(packed >> 24);
        c->vbase = (uint16_t)base;
        base += (uint32_t)k;
    }
    blk->vert0 = base;     /* the count, until the prefix sum */
}

/* ---- stage 3: vertices ----------------------------------------------- */

/* A corner or crease point that a vertex's QEF puts outside its cell
 * (see mpr__vertex_task). */
typedef struct mpr__escape {
    uint64_t target;            /* Morton key of the cell holding the point */
    double err;                 /* the proposer's QEF error there */
    uint32_t vertex;            /* the proposer */
    int32_t rank;               /* 2 crease, 3 corner */
    double x[3];
    uint32_t mover;             /* (settling) the vertex it moves, or UINT32_MAX */
    int32_t merge;              /* (settling) mover is a piece of the target: sum the QEFs */
} mpr__escape;

typedef struct mpr__vctx {
    mpr__mesh_build *mb;
    double tau;
    int keep_qef;
    mpr__escape **esc;          /* per worker */
    size_t *n_esc, *cap_esc;
} mpr__vctx;

static int mpr__escape_cmp(const void *x, const void *y) {
    const mpr__escape *a = x, *b = y;
    if (a->target != b->target) return a->target < b->target ? -1 : 1;
    if (a->rank != b->rank) return a->rank > b->rank ? -1 : 1;
    if (a->err != b->err) return a->err < b->err ? -1 : 1;
    return (a->vertex > b->vertex) - (a->vertex < b->vertex);
}

/* The cell of the grid holding coordinate x on axis a (clamped). */
static int64_t mpr__cell_of(const mpr__mesh_grid *g, int a, double x) {
    double t = (x - g->lower[a]) / (g->upper[a] - g->lower[a]) * g->n[a];
    int64_t i = (int64_t)floor(t);
    if (i < 0) i = 0;
    if (i >= (int64_t)g->n[a]) i = g->n[a] - 1;
    while (i > 0 && x < mpr__mesh_coord(g, a, (uint32_t)i)) i--;
    while (i + 1 < (int64_t)g->n[a] && x >= mpr__mesh_coord(g, a, (uint32_t)i + 1)) i++;
    return i;
}

/* The box of cell c, shrunk by a thousandth of it on every side (so that
 * vertices of different cells never coincide); *size gets its longest
 * edge. */
static void mpr__cell_box(const mpr__mesh_grid *g, const int64_t c[3], double lo[3], double hi[3],
                          double *size) {
    double hs = 0.0;
    for (int a = 0; a < 3; a++) {
        double c0 = mpr__mesh_coord(g, a, (uint32_t)c[a]), c1 = mpr__mesh_coord(g, a, (uint32_t)c[a] + 1);
        double m = (c1 - c0) * 1e-3;
        lo[a] = c0 + m;
        hi[a] = c1 - m;
        if (c1 - c0 > hs) hs = c1 - c0;
    }
    if (size) *size = hs;
}

/* The QEF of piece p of the surface cell at c. */
static int mpr__piece_qef(const mpr__mesh_build *mb, const mpr__mesh_cell *cell, const int64_t c[3], int p,
                          int64_t hint, mpr__qef *q) {
    const mpr__mesh_hermite *h[12];
    int nh = 0;
    for (int e = 0; e < 12; e++) {
        int s0 = (cell->config >> mpr__mesh_edge_c0(e)) & 1, s1 = (cell->config >> mpr__mesh_edge_c1(e)) & 1;
        if (s0 == s1 || (int)((cell->comp >> (2 * e)) & 3u) != p) continue;
        const mpr__mesh_hermite *he = mpr__find_edge(mb, c, e, hint);
        if (!he) return -1;
        h[nh++] = he;
    }
    mpr__qef_build(q, h, nh);
    return 0;
}

/* A piece waiting in a batch of mpr__vertex_task. */
typedef struct mpr__vpend {
    mpr__qef q;
    int64_t c[3];
    double lo[3], hi[3], hsz;
    size_t v;
} mpr__vpend;

/* Solves the batch's QEFs (their eigen-decompositions together) and places
 * their vertices; 0, or -1 when out of memory. */
static int mpr__vertex_batch(mpr__vctx *vc, unsigned wi, mpr__vpend *pd, int n) {
    mpr__mesh_build *mb = vc->mb;
    const mpr__mesh_grid *g = &mb->job->grid;
    const mpr__qef *qs[MPR__QEF_LANES] = {NULL};
    double l[MPR__QEF_LANES][3], V[MPR__QEF_LANES][3][3];
    for (int k = 0; k < n; k++) qs[k] = &pd[k].q;
    mpr__qef_eigen(qs, n, l, V);
    for (int k = 0; k < n; k++) {
        const mpr__vpend *e = &pd[k];
        double x[3], xf[3];
        int rank = 0;
        mpr__qef_solve_eig(&e->q, l[k], (const double (*)[3])V[k], vc->tau, e->lo, e->hi, x, xf, &rank);
        const size_t v = e->v;
        mb->pos[3 * v] = (float)x[0];
        mb->pos[3 * v + 1] = (float)x[1];
        mb->pos[3 * v + 2] = (float)x[2];
        if (vc->keep_qef) {
            mb->qef[v] = e->q;
            mb->vkey[v] = mpr__mesh_morton3((uint32_t)e->c[0], (uint32_t)e->c[1], (uint32_t)e->c[2]);
        }
        if (rank < 2 || (xf[0] >= e->lo[0] && xf[0] <= e->hi[0] && xf[1] >= e->lo[1] && xf[1] <= e->hi[1] &&
                         xf[2] >= e->lo[2] && xf[2] <= e->hi[2]))
            continue;
        int64_t t[3];
        int near = 1;
        for (int a = 0; a < 3; a++) {
            t[a] = mpr__cell_of(g, a, xf[a]);
            if (t[a] < e->c[a] - 1 || t[a] > e->c[a] + 1) near = 0;
        }
        /* The planes must agree on the point to a tenth of a cell. */
        double err = mpr__qef_error(&e->q, xf);
        if (!near || !(err <= 0.01 * e->hsz * e->hsz)) continue;
        if (vc->n_esc[wi] == vc->cap_esc[wi]) {
            size_t nc = vc->cap_esc[wi] ? 2 * vc->cap_esc[wi] : 64;
            mpr__escape *ne = mpr__realloc(vc->esc[wi], nc * sizeof *ne);
            if (!ne) return -1;
            vc->esc[wi] = ne;
            vc->cap_esc[wi] = nc;
        }
        mpr__escape *es = &vc->esc[wi][vc->n_esc[wi]++];
        es->target = mpr__mesh_morton3((uint32_t)t[0], (uint32_t)t[1], (uint32_t)t[2]);
        es->err = err;
        es->vertex = (uint32_t)v;
        es->rank = rank;
        memcpy(es->x, xf, sizeof es->x);
    }
    return 0;
}

/*
 * One vertex per piece: the QEF of the piece's Hermite samples, solved in
 * its cell. The edges of one cell do not always see every plane of a sharp
 * corner or crease that passes through it (a corner's tip can even lie in
 * a cell whose eight corners are all outside); a neighbour cell that sees
 * them puts the exact point outside itself. Such points are proposed to
 * the cell holding them and settled after this stage (mpr__vertices).
 * The block's pieces are solved MPR__QEF_LANES at a time.
 */
static void mpr__vertex_task(void *vctx, unsigned wi, uint32_t i) {
    mpr__vctx *vc = vctx;
    mpr__mesh_build *mb = vc->mb;
    const mpr__mesh_grid *g = &mb->job->grid;
    const mpr__mesh_block *blk = &mb->all.blocks[i];
    int n = mpr__mesh_popcount(blk->cmask);
    mpr__vpend pd[MPR__QEF_LANES];
    int np = 0;
    for (int r = 0; r < n; r++) {
        const mpr__mesh_cell *cell = &blk->cells[r];
        int64_t c[3];
        mpr__cell_coords(blk, r, c);
        double lo[3], hi[3], hsz;
        mpr__cell_box(g, c, lo, hi, &hsz);
        int k = (int)(cell->comp >> 24);
        for (int p = 0; p < k; p++) {
            mpr__vpend *e = &pd[np];
            if (mpr__piece_qef(mb, cell, c, p, (int64_t)i, &e->q) != 0) {
                mpr__mesh_fail(mb->job, MPR_ERR_INTERNAL, "mesh: a crossing has no Hermite sample");
                return;
            }
            memcpy(e->c, c, sizeof e->c);
            memcpy(e->lo, lo, sizeof e->lo);
            memcpy(e->hi, hi, sizeof e->hi);
            e->hsz = hsz;
            e->v = (size_t)blk->vert0 + cell->vbase + (size_t)p;
            if (++np == MPR__QEF_LANES) {
                if (mpr__vertex_batch(vc, wi, pd, np) != 0) goto nomem;
                np = 0;
            }
        }
    }
    if (np && mpr__vertex_batch(vc, wi, pd, np) != 0) goto nomem;
    return;
nomem:
    mpr__mesh_fail(mb->job, MPR_ERR_NOMEM, "out of memory placing mesh vertices");
}

/*
 * The proposals to one target cell (see mpr__vertices): which vertex each
 * moves depends only on what the stage does not change (the target's
 * pieces, their QEFs, the proposals), so targets are settled in parallel;
 * the moves are then made in the proposals' order, as one pass would (a
 * proposer may itself be moved, and merging sums QEFs as it goes).
 */
typedef struct mpr__sctx {
    mpr__mesh_build *mb;
    double tau;
    mpr__escape *all;           /* sorted by mpr__escape_cmp */
    const uint32_t *group;      /* first proposal of each target, then their count */
} mpr__sctx;

static void mpr__settle_task(void *vctx, unsigned wi, uint32_t gi) {
    (void)wi;
    mpr__sctx *sc = vctx;
    mpr__mesh_build *mb = sc->mb;
    mpr__escape *all = sc->all;
    size_t i = sc->group[gi], j = sc->group[gi + 1];
    for (size_t e = i; e < j; e++) all[e].mover = UINT32_MAX;
    uint32_t tc[3];
    mpr__mesh_demorton3(all[i].target, tc);
    int64_t t[3] = {tc[0], tc[1], tc[2]}, bi;
    double lo[3], hi[3], hsz;
    mpr__cell_box(&mb->job->grid, t, lo, hi, &hsz);
    const mpr__mesh_cell *cell = mpr__find_cell(mb, t, &bi);
    if (!cell) {
        all[i].mover = all[i].vertex;
        all[i].merge = 0;
        return;
    }
    int k = (int)(cell->comp >> 24);
    /* Each piece's QEF and rank, solved when first needed (k <= 4). */
    mpr__qef q[4];
    int rank[4];
    uint32_t taken = 0, solved = 0, bad = 0;
    for (size_t e = i; e < j; e++)
        for (int p = 0; p < k; p++) {
            if ((taken >> p) & 1u) continue;
            if (!((solved >> p) & 1u)) {
                solved |= 1u << p;
                if (mpr__piece_qef(mb, cell, t, p, bi, &q[p]) != 0) {
                    bad |= 1u << p;
                } else {
                    double x[3], xf[3];
                    rank[p] = 0;
                    mpr__qef_solve_ex(&q[p], sc->tau, lo, hi, x, xf, &rank[p]);
                }
            }
            if ((bad >> p) & 1u) continue;
            if (rank[p] >= all[e].rank || !(mpr__qef_error(&q[p], all[e].x) <= 0.01 * hsz * hsz)) continue;
            all[e].mover = mb->all.blocks[bi].vert0 + cell->vbase + (uint32_t)p;
            all[e].merge = 1;
            taken |= 1u << p;
            break;
        }
}

/*
 * Stage 3: vertices, then the proposed feature points, by target cell, best
 * first (corners before creases, then by error). A cell without a vertex
 * takes the best proposer itself (it moves there: the tip of a corner).
 * A surface cell's piece takes a proposed point when its own solution has
 * a lower rank and its own planes pass within a tenth of a cell of the
 * point (it saw part of the same feature). Each piece moves at most once;
 * points are clamped into the target cell's box, so vertices of different
 * cells still never coincide.
 */
static mpr_status mpr__vertices(mpr__mesh_build *mb, double tau, int keep_qef, uint64_t *moved) {
    mpr__mesh_job *job = mb->job;
    const mpr__mesh_grid *g = &job->grid;
    mpr__vctx vc = {mb, tau, keep_qef, NULL, NULL, NULL};
    mpr_status st;
    vc.esc = mpr__calloc(job->threads, sizeof *vc.esc);
    vc.n_esc = mpr__calloc(job->threads, sizeof *vc.n_esc);
    vc.cap_esc = mpr__calloc(job->threads, sizeof *vc.cap_esc);
    mpr__escape *all = NULL;
    uint32_t *group = NULL;
    const double lo = job->progress_lo, hi = job->progress_hi;
    if (!vc.esc || !vc.n_esc || !vc.cap_esc) {
        st = mpr__mesh_fail(job, MPR_ERR_NOMEM, "out of memory placing mesh vertices");
        goto done;
    }
    if ((st = mpr__pass(job, lo, hi, 0.0, 0.9, (uint32_t)mb->all.n_blocks, mpr__vertex_task, &vc)) != MPR_OK)
        goto done;
    size_t n = 0;
    for (unsigned w = 0; w < job->threads; w++) n += vc.n_esc[w];
    if (n) {
        all = mpr__malloc(n * sizeof *all);
        if (!all) { st = mpr__mesh_fail(job, MPR_ERR_NOMEM, "out of memory placing mesh vertices"); goto done; }
        size_t k = 0;
        for (unsigned w = 0; w < job->threads; w++) {
            if (vc.n_esc[w]) memcpy(all + k, vc.esc[w], vc.n_esc[w] * sizeof *all);
            k += vc.n_esc[w];
        }
        qsort(all, n, sizeof *all, mpr__escape_cmp);
        size_t ng = 0;
        for (size_t i = 0; i < n; i++) ng += !i || all[i].target != all[i - 1].target;
        group = mpr__malloc((ng + 1) * sizeof *group);
        if (!group) { st = mpr__mesh_fail(job, MPR_ERR_NOMEM, "out of memory placing mesh vertices"); goto done; }
        ng = 0;
        for (size_t i = 0; i < n; i++)
            if (!i || all[i].target != all[i - 1].target) group[ng++] = (uint32_t)i;
        group[ng] = (uint32_t)n;
        mpr__sctx sc = {mb, tau, all, group};
        if ((st = mpr__pass(job, lo, hi, 0.9, 1.0, (uint32_t)ng, mpr__settle_task, &sc)) != MPR_OK) goto done;
        /* The moves, in the proposals' order. */
        for (size_t e = 0; e < n; e++) {
            if (all[e].mover == UINT32_MAX) continue;
            uint32_t tc[3];
            mpr__mesh_demorton3(all[e].target, tc);
            int64_t t[3] = {tc[0], tc[1], tc[2]};
            double blo[3], bhi[3];
            mpr__cell_box(g, t, blo, bhi, NULL);
            size_t v = all[e].mover;
            float *px = mb->pos + 3 * v;
            for (int a = 0; a < 3; a++) px[a] = (float)fmin(fmax(all[e].x[a], blo[a]), bhi[a]);
            if (keep_qef && all[e].merge) {
                /* Merging must know the whole feature. */
                const mpr__qef *two[2] = {&mb->qef[v], &mb->qef[all[e].vertex]};
                mpr__qef sum;
                mpr__qef_merge(&sum, two, 2);
                mb->qef[v] = sum;
            }
            (*moved)++;
        }
    }
done:
    if (vc.esc)
        for (unsigned w = 0; w < job->threads; w++) mpr__free(vc.esc[w]);
    mpr__free(vc.esc); mpr__free(vc.n_esc); mpr__free(vc.cap_esc); mpr__free(all); mpr__free(group);
    return st;
}

/* ---- stage 4: triangles ---------------------------------------------- */

static void mpr__sub3(const float *a, const float *b, double *o) {
    o[0] = (double)a[0] - b[0]; o[1] = (double)a[1] - b[1]; o[2] = (double)a[2] - b[2];
}

/* Twice the area vector of triangle (a, b, c) and a shape measure in
 * [0, 1] (1: equilateral). */
static double mpr__tri_quality(const float *a, const float *b, const float *c, double n[3]) {
    double u[3], v[3], w[3];
    mpr__sub3(b, a, u); mpr__sub3(c, a, v); mpr__sub3(c, b, w);
    n[0] = u[1] * v[2] - u[2] * v[1];
    n[1] = u[2] * v[0] - u[0] * v[2];
    n[2] = u[0] * v[1] - u[1] * v[0];
    double area2 = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    double l2 = u[0] * u[0] + u[1] * u[1] + u[2] * u[2] + v[0] * v[0] + v[1] * v[1] + v[2] * v[2] +
                w[0] * w[0] + w[1] * w[1] + w[2] * w[2];
    return l2 > 0.0 ? 2.0 * sqrt(3.0) * area2 / l2 : 0.0;
}

static double mpr__cos_between(const double *a, const double *b) {
    double la = sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]), lb = sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2]);
    if (!(la > 0.0) || !(lb > 0.0)) return -2.0;
    return (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]) / (la * lb);
}

static void mpr__tri_task(void *vctx, unsigned wi, uint32_t i) {
    (void)wi;
    mpr__mesh_build *mb = vctx;
    const mpr__mesh_block *blk = &mb->all.blocks[i];
    size_t k = blk->edge0;
    for (int a = 0; a < 3; a++) {
        int p = (a + 1) % 3, q = (a + 2) % 3;      /* (a, p, q) right-handed */
        int u = mpr__mesh_axis_u(a);
        for (uint64_t mask = blk->emask[a]; mask; mask &= mask - 1, k++) {
            uint32_t m = (uint32_t)mpr__mesh_ctz(mask), l[3];
            mpr__mesh_demorton2(m, &l[0], &l[1], &l[2]);
            int64_t o[3] = {(int64_t)blk->b[0] * MPR__MESH_B + l[0], (int64_t)blk->b[1] * MPR__MESH_B + l[1],
                            (int64_t)blk->b[2] * MPR__MESH_B + l[2]};
            /* Cells around the edge counter-clockwise seen from +a. */
            static const int dp[4] = {0, 1, 1, 0}, dq[4] = {0, 0, 1, 1};
            uint32_t vid[4];
            int lower_in = -1;
            for (int j = 0; j < 4; j++) {
                int64_t c[3] = {o[0], o[1], o[2]}, bi;
                c[p] -= dp[j];
                c[q] -= dq[j];
                const mpr__mesh_cell *cell = mpr__find_cell_hint(mb, c, &bi, (int64_t)i);
                if (!cell) {
                    mpr__mesh_fail(mb->job, MPR_ERR_INTERNAL, "mesh: a crossing lacks one of its cells");
                    return;
                }
                int bu = u == p ? dp[j] : dq[j], bv = u == p ? dq[j] : dp[j];
                int e = 4 * a + bu + 2 * bv;
                if (j == 0) lower_in = cell->config & 1;
                vid[j] = mb->all.blocks[bi].vert0 + cell->vbase + ((cell->comp >> (2 * e)) & 3u);
            }
            if (!lower_in) {      /* normal along -a: reverse */
                uint32_t t = vid[1]; vid[1] = vid[3]; vid[3] = t;
            }
            const float *P[4];
            for (int j = 0; j < 4; j++) P[j] = mb->pos + 3 * (size_t)vid[j];
            double n1[3], n2[3], n3[3], n4[3];
            double qa = fmin(mpr__tri_quality(P[0], P[1], P[2], n1), mpr__tri_quality(P[0], P[2], P[3], n2));
            double qb = fmin(mpr__tri_quality(P[0], P[1], P[3], n3), mpr__tri_quality(P[1], P[2], P[3], n4));
            /* The split that folds less (the two triangles' normals agree
             * more): it follows the surface's curvature; but never a
             * sliver when the other split has none. */
            double fa = mpr__cos_between(n1, n2), fb = mpr__cos_between(n3, n4);
            int pick_a;
            if ((qa < 0.05) != (qb < 0.05)) pick_a = qa >= qb;
            else if (fa != fb) pick_a = fa > fb;
            else pick_a = qa >= qb;
            uint32_t *t = mb->tris + 6 * k;
            if (pick_a) {
                t[0] = vid[0]; t[1] = vid[1]; t[2] = vid[2];
                t[3] = vid[0]; t[4] = vid[2]; t[5] = vid[3];
            } else {
                t[0] = vid[0]; t[1] = vid[1]; t[2] = vid[3];
                t[3] = vid[1]; t[4] = vid[2]; t[5] = vid[3];
            }
        }
    }
}

/* ---- the whole ------------------------------------------------------- */

static unsigned mpr__ncpu(void) {
    long n = sysconf(_SC_NPROCESSORS_ONLN);
    return n > 0 ? (unsigned)n : 1u;
}

static uint64_t mpr__default_max_bytes(void) {
    long pages = sysconf(_SC_PHYS_PAGES), size = sysconf(_SC_PAGESIZE);
    if (pages <= 0 || size <= 0) return (uint64_t)4 << 30;
    return (uint64_t)pages * (uint64_t)size / 2;
}

static mpr_status mpr__grid_init(mpr__mesh_grid *g, const mpr_mesh_region *r) {
    double ext[3], longest = 0.0;
    for (int a = 0; a < 3; a++) {
        if (!isfinite(r->lower[a]) || !isfinite(r->upper[a]) || !(r->lower[a] < r->upper[a]))
            return mpr__fail(MPR_ERR_INVALID, "mesh: the region needs finite lower < upper on every axis");
        ext[a] = r->upper[a] - r->lower[a];
        if (!isfinite(ext[a])) return mpr__fail(MPR_ERR_INVALID, "mesh: the region is too large");
        if (ext[a] > longest) longest = ext[a];
    }
    if (r->resolution == 0) return mpr__fail(MPR_ERR_INVALID, "mesh: the resolution must be at least 1");
    if (r->resolution > MPR_MESH_MAX_RESOLUTION)
        return mpr__fail(MPR_ERR_LIMIT, "mesh: resolution %u is above the limit of %u cells a side",
                         r->resolution, MPR_MESH_MAX_RESOLUTION);
    double h = longest / r->resolution;
    for (int a = 0; a < 3; a++) {
        double c = floor(ext[a] / h + 0.5);
        g->n[a] = c < 1.0 ? 1u : (c > r->resolution ? r->resolution : (uint32_t)c);
        g->nb[a] = (g->n[a] + MPR__MESH_B - 1) / MPR__MESH_B;
        g->lower[a] = r->lower[a];
        g->upper[a] = r->upper[a];
    }
    /* Float coordinates must grow with the index, or cells would be empty
     * boxes. */
    for (int a = 0; a < 3; a++) {
        float c0 = mpr__mesh_coord(g, a, 0), c1 = mpr__mesh_coord(g, a, 1);
        float cn = mpr__mesh_coord(g, a, g->n[a] - 1), cn1 = mpr__mesh_coord(g, a, g->n[a]);
        if (!(c1 > c0) || !(cn1 > cn))
            return mpr__fail(MPR_ERR_INVALID, "mesh: cells of the region are below float precision "
                             "(region far from the origin or too fine)");
    }
    return MPR_OK;
}

static void mpr__build_release(mpr__mesh_build *mb) {
    mpr__mesh_blocks_release(&mb->all);
    mpr__free(mb->hkeys); mpr__free(mb->hvals);
    mpr__free(mb->pos); mpr__free(mb->qef); mpr__free(mb->vkey); mpr__free(mb->tris);
    memset(mb, 0, sizeof *mb);
}

/* The final mesh from the build: every vertex a live triangle uses, in id
 * order, and the live triangles (merging kills some). */
static mpr_status mpr__finish(mpr__mesh_build *mb, int compact, mpr_mesh **out) {
    mpr_mesh *m = mpr__calloc(1, sizeof *m);
    if (!m) return mpr__fail(MPR_ERR_NOMEM, "out of memory for the mesh");
    if (!compact) {
        m->vertex_count = mb->n_verts;
        m->triangle_count = mb->n_tris;
        m->vertices = mb->pos;
        m->triangles = mb->tris;
        mb->pos = NULL;
        mb->tris = NULL;
        if (!m->vertices) m->vertices = mpr__malloc(sizeof(float));
        if (!m->triangles) m->triangles = mpr__malloc(sizeof(uint32_t));
        if (!m->vertices || !m->triangles) { mpr_mesh_free(m); return mpr__fail(MPR_ERR_NOMEM, "out of memory for the mesh"); }
        *out = m;
        return MPR_OK;
    }
    uint32_t *remap = mpr__malloc((mb->n_verts ? mb->n_verts : 1) * sizeof *remap);
    if (!remap) { mpr__free(m); return mpr__fail(MPR_ERR_NOMEM, "out of memory for the mesh"); }
    for (size_t v = 0; v < mb->n_verts; v++) remap[v] = UINT32_MAX;
    size_t nt = 0, nv = 0;
    for (size_t t = 0; t < mb->n_tris; t++) {
        const uint32_t *x = mb->tris + 3 * t;
        if (x[0] == x[1] || x[1] == x[2] || x[0] == x[2]) continue;
        nt++;
        for (int j = 0; j < 3; j++) remap[x[j]] = 0;
    }
    for (size_t v = 0; v < mb->n_verts; v++)
        if (remap[v] == 0) remap[v] = (uint32_t)nv++;
    m->vertices = mpr__malloc((nv ? nv : 1) * 3 * sizeof(float));
    m->triangles = mpr__malloc((nt ? nt : 1) * 3 * sizeof(uint32_t));
    if (!m->vertices || !m->triangles) {
        mpr__free(remap);
        mpr_mesh_free(m);
        return mpr__fail(MPR_ERR_NOMEM, "out of memory for the mesh");
    }
    for (size_t v = 0; v < mb->n_verts; v++)
        if (remap[v] != UINT32_MAX) memcpy(m->vertices + 3 * (size_t)remap[v], mb->pos + 3 * v, 3 * sizeof(float));
    size_t k = 0;
    for (size_t t = 0; t < mb->n_tris; t++) {
        const uint32_t *x = mb->tris + 3 * t;
        if (x[0] == x[1] || x[1] == x[2] || x[0] == x[2]) continue;
        for (int j = 0; j < 3; j++) m->triangles[3 * k + j] = remap[x[j]];
        k++;
    }
    m->vertex_count = nv;
    m->triangle_count = nt;
    mpr__free(remap);
    *out = m;
    return MPR_OK;
}

MPR_API mpr_status mpr_mesh_build(const mpr_tape *tape, const mpr_mesh_region *region,
                                  const mpr_mesh_options *opts, mpr_mesh **out) {
    if (out) *out = NULL;
    const mpr__tape *root = mpr__tape_get(tape);
    if (!root || !region || !out) return mpr__fail(MPR_ERR_INVALID, "mpr_mesh_build: bad argument");
    mpr_mesh_options defaults;
    mpr_mesh_options_init(&defaults);
    if (!opts) opts = &defaults;
    if (opts->feature_angle < 0.0 || opts->feature_angle >= 180.0 || opts->feature_angle != opts->feature_angle)
        return mpr__fail(MPR_ERR_INVALID, "mpr_mesh_build: feature_angle must be in [0, 180) degrees");
    if (!(opts->adapt_error >= 0.0) || !isfinite(opts->adapt_error))
        return mpr__fail(MPR_ERR_INVALID, "mpr_mesh_build: adapt_error must be a number >= 0");
    if (opts->stats) memset(opts->stats, 0, sizeof *opts->stats);
    unsigned threads = opts->threads;
    const mpr__mesh_evaluator *ev = &mpr__mesh_cpu_evaluator;
    mpr_backend *backend = NULL;
    if (opts->backend) {
        const char *name = mpr_backend_name(opts->backend);
        if (!name || !*name) return mpr__fail(MPR_ERR_INVALID, "mpr_mesh_build: not a backend");
        if (strcmp(name, "cpu") != 0) {
            /* A GPU evaluator takes the point work; the octree, topology and
             * vertices stay on the CPU's threads (all cores by default). */
            ev = opts->backend->iface->mesh;
            if (!ev)
                return mpr__fail(MPR_ERR_UNSUPPORTED, "mpr_mesh_build: the %s backend has no mesh evaluator "
                                 "(cpu, cuda and opencl mesh)", name);
            backend = opts->backend;
        } else if (!threads) {
            mpr_backend_caps caps;
            if (mpr_backend_capabilities(opts->backend, &caps) == MPR_OK) threads = caps.parallelism;
        }
    }
    if (!threads) threads = mpr__ncpu();
    if (threads > 256) threads = 256;

    mpr__mesh_job job;
    memset(&job, 0, sizeof job);
    mpr_status st = mpr__grid_init(&job.grid, region);
    if (st != MPR_OK) return st;
    job.root = root;
    job.opts = opts;
    job.ev = ev;
    job.backend = backend;
    job.threads = threads;
    job.max_bytes = opts->max_bytes ? opts->max_bytes : mpr__default_max_bytes();
    job.refine = 1;
    for (uint32_t cfg = 0; cfg < 256; cfg++) {
        uint8_t comp[12];
        int k = mpr__mesh_components(cfg, 0, comp);
        uint32_t packed = (uint32_t)k << 24;
        for (int e = 0; e < 12; e++)
            if (comp[e] != 0xff) packed |= (uint32_t)comp[e] << (2 * e);
        job.comp0[cfg] = packed;
        int pair;
        job.ambiguous[cfg] = 0;
        for (int f = 0; f < 6; f++)
            if (mpr__mesh_face_ambiguous(cfg, f, &pair)) job.ambiguous[cfg] |= (uint8_t)(1u << f);
    }
    atomic_store(&job.bytes, 0);
    atomic_store(&job.cancel, 0);
    atomic_store(&job.status, 0);
    double fangle = opts->feature_angle > 0.0 ? opts->feature_angle : 30.0;
    double tau = tan(fangle * 3.14159265358979323846 / 360.0);
    tau *= tau;
    int adapt = opts->adapt_error > 0.0;

    mpr__mesh_build mb;
    memset(&mb, 0, sizeof mb);
    mb.job = &job;
    mpr__mesh_blocks *outs = mpr__calloc(threads, sizeof *outs);
    if (!outs) return mpr__fail(MPR_ERR_NOMEM, "out of memory for mesh workers");
    double t0 = mpr__now_ms(), t1, ms[5] = {0, 0, 0, 0, 0};
    uint64_t flips = 0, moved = 0;

    /* 1. The surface. */
    mpr__stage(&job, 0.0, 0.7);
    st = mpr__mesh_surface(&job, outs);
    if (st != MPR_OK) goto fail;
    t1 = mpr__now_ms(); ms[0] = t1 - t0; t0 = t1;

    /* 2. Topology. */
    mpr__stage(&job, 0.7, 0.74);
    if ((st = mpr__merge_blocks(&mb, outs, threads)) != MPR_OK) goto fail;
    flips = mpr__resolve_digons(&mb);
    mpr__stage(&job, 0.74, 0.75);
    if ((st = mpr__mesh_parallel(&job, (uint32_t)mb.all.n_blocks, mpr__count_task, &mb)) != MPR_OK) goto fail;
    {
        uint64_t v = 0;
        for (size_t i = 0; i < mb.all.n_blocks; i++) {
            uint32_t c = mb.all.blocks[i].vert0;
            mb.all.blocks[i].vert0 = (uint32_t)v;
            v += c;
        }
        if (v >= UINT32_MAX) { st = mpr__mesh_fail(&job, MPR_ERR_LIMIT, "mesh: more than 2^32 vertices"); goto fail; }
        mb.n_verts = (size_t)v;
        mb.n_tris = 2 * mb.all.n_edges;
    }
    /* What the rest needs, against the limit (the surface stage counted a
     * projection; replace it with the real figure). */
    {
        uint64_t need = (uint64_t)mb.all.n_blocks * sizeof(mpr__mesh_block) +
                        (uint64_t)mb.all.n_cells * sizeof(mpr__mesh_cell) +
                        (uint64_t)mb.all.n_edges * sizeof(mpr__mesh_hermite) +
                        (uint64_t)mb.hcap * 12 + (uint64_t)mb.n_verts * 12 + (uint64_t)mb.n_tris * 12;
        if (adapt)
            need += (uint64_t)mb.n_verts * (sizeof(mpr__qef) + 8 + 24) + (uint64_t)mb.n_tris * 24;
        atomic_store(&job.bytes, 0);
        if ((st = mpr__mesh_account(&job, need)) != MPR_OK) goto fail;
    }
    t1 = mpr__now_ms(); ms[1] = t1 - t0; t0 = t1;

    /* 3. Vertices. */
    mpr__stage(&job, 0.75, 0.85);
    mb.pos = mpr__malloc((mb.n_verts ? mb.n_verts : 1) * 3 * sizeof *mb.pos);
    mb.tris = mpr__malloc((mb.n_tris ? mb.n_tris : 1) * 3 * sizeof *mb.tris);
    if (adapt) {
        mb.qef = mpr__malloc((mb.n_verts ? mb.n_verts : 1) * sizeof *mb.qef);
        mb.vkey = mpr__malloc((mb.n_verts ? mb.n_verts : 1) * sizeof *mb.vkey);
    }
    if (!mb.pos || !mb.tris || (adapt && (!mb.qef || !mb.vkey))) {
        st = mpr__mesh_fail(&job, MPR_ERR_NOMEM, "out of memory for %zu mesh vertices", mb.n_verts);
        goto fail;
    }
    if ((st = mpr__vertices(&mb, tau, adapt, &moved)) != MPR_OK) goto fail;
    t1 = mpr__now_ms(); ms[2] = t1 - t0; t0 = t1;

    /* 4. Triangles. */
    mpr__stage(&job, 0.85, adapt ? 0.9 : 1.0);
    if ((st = mpr__mesh_parallel(&job, (uint32_t)mb.all.n_blocks, mpr__tri_task, &mb)) != MPR_OK) goto fail;
    t1 = mpr__now_ms(); ms[3] = t1 - t0; t0 = t1;

    if (opts->stats) {
        mpr_mesh_stats *s = opts->stats;
        for (int a = 0; a < 3; a++) s->cells[a] = job.grid.n[a];
        s->leaf_blocks = mb.all.n_blocks;
        s->surface_cells = mb.all.n_cells;
        s->crossings = mb.all.n_edges;
        s->leaf_vertices = mb.n_verts;
        s->leaf_triangles = mb.n_tris;
        s->split_faces = flips;
        s->escaped = moved;
    }
    /* The topology stage's arrays are not needed any more. */
    mpr__mesh_blocks_release(&mb.all);
    for (unsigned w = 0; w < threads; w++) mpr__mesh_blocks_release(&outs[w]);
    mpr__free(mb.hkeys); mb.hkeys = NULL;
    mpr__free(mb.hvals); mb.hvals = NULL;

    /* 5. Merging. */
    if (adapt) {
        mpr__stage(&job, 0.9, 1.0);
        const mpr__mesh_grid *g = &job.grid;
        double h = 0.0;
        for (int a = 0; a < 3; a++) h = fmax(h, (g->upper[a] - g->lower[a]) / g->n[a]);
        if ((st = mpr__mesh_simplify(&mb, opts->adapt_error * h, tau)) != MPR_OK) goto fail;
        t1 = mpr__now_ms(); ms[4] = t1 - t0; t0 = t1;
    }
    if ((st = mpr__finish(&mb, adapt, out)) != MPR_OK) goto fail;
    if (opts->stats) memcpy(opts->stats->ms, ms, sizeof ms);
    job.progress_lo = job.progress_hi = 1.0;
    mpr__mesh_progress(&job, 1.0);
    mpr__build_release(&mb);
    mpr__free(outs);
    return MPR_OK;
fail:
    if (st == MPR_OK) st = MPR_ERR_INTERNAL;
    if (job.msg[0]) mpr__fail(st, "%s", job.msg);
    for (unsigned w = 0; w < threads; w++) mpr__mesh_blocks_release(&outs[w]);
    mpr__free(outs);
    mpr__build_release(&mb);
    return st;
}
