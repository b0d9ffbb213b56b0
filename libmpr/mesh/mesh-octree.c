/*
 * mesh-octree.c - stage 1 of the mesher: find the surface.
 *
 * Workers take top tiles of 64^3 cells from a counter. A tile's box is
 * evaluated with intervals and the root tape: empty -> nothing; filled ->
 * only its blocks on the region's faces matter (their corners there are
 * outside by the sign rule), and they need no evaluation; ambiguous -> the
 * tape is shortened for the tile and its 4^3 children of 16^3 cells are
 * evaluated in one batched interval pass, then likewise their 4^3 children
 * of 4^3 cells (the leaf blocks). Each ambiguous leaf block keeps its
 * shortened tape in a pool until a batch of blocks is full; then the
 * evaluator computes the corner values of the batch, this file the cell
 * configurations, face decisions and edge crossings, the evaluator the
 * values and gradients at the crossings, and the blocks are appended to
 * the worker's output. An evaluator with the optional slots (a GPU's)
 * classifies all the leaf blocks of a tile in one call (mpr__tile_nodes)
 * and refines and samples a batch's crossings in one call.
 */
#include "config.h"
#include "core/eval.h"
#include "mesh/mesh.h"
#include "mesh/mesh-refine.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

typedef struct mpr__mesh_leaf {
    uint32_t b[3];              /* block coordinates */
    uint32_t nc[3];             /* cells per axis in this block (clipped) */
} mpr__mesh_leaf;

/* A corner of the tile's table: stamp == the batch's stamp: u.idx is its
 * point in the batch; stamp at least the tile's: u.val is its value (an
 * earlier batch's); else nothing yet. */
typedef struct mpr__tcorner {
    uint32_t stamp;
    union { uint32_t idx; float val; } u;
} mpr__tcorner;

/* Bricks of 4^3 corners a side of the (MPR__MESH_TILE + 1)^3 corners. */
#define MPR__TBRICKS ((MPR__MESH_TILE + 4) / 4)
#define MPR__TCORNERS ((size_t)MPR__TBRICKS * MPR__TBRICKS * MPR__TBRICKS * 64)

/* The table entry of tile corner (i, j, k), each in [0, MPR__MESH_TILE]. */
static inline uint32_t mpr__tcorner_at(uint32_t i, uint32_t j, uint32_t k) {
    return (((k >> 2) * MPR__TBRICKS + (j >> 2)) * MPR__TBRICKS + (i >> 2)) * 64u + ((k & 3u) << 4 | (j & 3u) << 2 | (i & 3u));
}

typedef struct mpr__mesh_worker {
    mpr__mesh_job *job;
    mpr__mesh_blocks *out;
    void *ev;                   /* evaluator context */
    const float *xs[3];         /* corner coordinates per axis */
    /* intervals and shortening */
    mpr__iv *iv;
    float *ivb;                  /* batch interval slots (bounds as arrays, eval-simd.c) */
    uint8_t *choices, *bchoices, *bchoices2;  /* children of a tile, of a 16^3 node */
    mpr__shorten_scratch sh;
    mpr__clause *tbuf[2];
    mpr__tape tapes[2];
    mpr__iv bx[MPR__BATCH], by[MPR__BATCH], bz[MPR__BATCH], bout[MPR__BATCH];
    /* the pending batch of leaf blocks */
    uint32_t cap_blocks, n_leaf;
    mpr__mesh_leaf *leaf;
    mpr__tape *ltapes;
    mpr__clause *pool;
    size_t pool_cap, pool_used;
    /* corner points of the batch */
    uint32_t *cfirst;           /* cap_blocks + 1 */
    float *cx, *cy, *cz, *cval; /* cap_blocks * 125 */
    float *corner;              /* cap_blocks * 125, by local index li + 5 lj + 25 lk */
    uint32_t *cidx;             /* cap_blocks * 125: the corner's point */
    uint8_t *cfg;               /* cap_blocks * 64: cell configurations */
    /* Corners are evaluated once per tile: a dense 65^3 table of the
     * tile's corners holds the values of earlier batches and the points
     * of this batch (stamps from one counter: the tile's when it starts,
     * each batch's), in bricks of 4^3 corners (mpr__tcorner_at), so that
     * a block's corners share cache lines. */
    mpr__tcorner *tc;
    uint32_t *pidx;
    uint32_t stamp, tile_stamp, t0[3];
    /* crossing points of the batch */
    uint32_t *efirst;           /* cap_blocks + 1 */
    float *ex, *ey, *ez, *eval, *egrad;
    float *elo, *ehi;           /* refinement brackets: parameter along the edge */
    float *eflo, *efhi;
    uint32_t *eslot;            /* crossing -> (block, edge id) */
    float *etp;                 /* the crossing's parameter along its edge */
    uint8_t *esteps;            /* refinement steps it needs; 0x80: a NaN end */
    uint8_t *eaxis;             /* (an evaluator's crossings call) axis, */
    float *ep0, *ep1, *et0;     /* the edge's ends, the first guess */
    uint32_t tapes_gen;         /* of the pending batch (mpr__mesh_points) */
    int use_xing, use_iv;       /* the evaluator's crossings, intervals */
    /* the ambiguous 16^3 nodes of a tile (the evaluator's interval pass) */
    mpr__tape ntapes[64];
    mpr__clause *npool;
    size_t npool_cap, nch_cap;
    uint32_t nfirst[65];
    uint32_t nc0[64][64][3], nc1[64][64][3];
    mpr__iv nbx[64 * 64], nby[64 * 64], nbz[64 * 64], nout[64 * 64];
    uint8_t *nch;
    uint32_t *afirst, *amap;    /* the crossings still refined, by block */
    float *ax, *ay, *az, *aval;
    mpr__mesh_hermite *herm;    /* cap_blocks * 192, by (block, edge id) */
    uint8_t *etype;             /* cap_blocks * 192: 0 none, 1 forced, 2 evaluated */
} mpr__mesh_worker;

#define MPR__MESH_EDGES (3 * 64)

static void mpr__worker_release(mpr__mesh_worker *w) {
    if (w->ev) w->job->ev->ctx_free(w->ev);
    mpr__free(w->iv); mpr__free(w->ivb); mpr__free(w->choices); mpr__free(w->bchoices); mpr__free(w->bchoices2);
    mpr__shorten_scratch_release(&w->sh);
    mpr__free(w->tbuf[0]); mpr__free(w->tbuf[1]);
    mpr__free(w->leaf); mpr__free(w->ltapes); mpr__free(w->pool);
    mpr__free(w->cfirst); mpr__free(w->cx); mpr__free(w->cy); mpr__free(w->cz);
    mpr__free(w->cval); mpr__free(w->corner); mpr__free(w->cidx); mpr__free(w->cfg);
    mpr__free(w->tc); mpr__free(w->pidx);
    mpr__free(w->efirst); mpr__free(w->ex); mpr__free(w->ey); mpr__free(w->ez);
    mpr__free(w->eval); mpr__free(w->egrad); mpr__free(w->elo); mpr__free(w->ehi);
    mpr__free(w->eflo); mpr__free(w->efhi); mpr__free(w->eslot);
    mpr__free(w->etp); mpr__free(w->esteps);
    mpr__free(w->npool); mpr__free(w->nch);
    mpr__free(w->eaxis); mpr__free(w->ep0); mpr__free(w->ep1); mpr__free(w->et0); mpr__free(w->afirst); mpr__free(w->amap);
    mpr__free(w->ax); mpr__free(w->ay); mpr__free(w->az); mpr__free(w->aval);
    mpr__free(w->herm); mpr__free(w->etype);
    memset(w, 0, sizeof *w);
}

static int mpr__worker_init(mpr__mesh_worker *w, mpr__mesh_job *job, mpr__mesh_blocks *out,
                            const float *const xs[3]) {
    memset(w, 0, sizeof *w);
    w->job = job;
    w->out = out;
    for (int a = 0; a < 3; a++) w->xs[a] = xs[a];
    const mpr__tape *t = job->root;
    uint32_t ns = t->n_slots, nc = t->n_clauses ? t->n_clauses : 1;
    uint32_t cap = job->ev->batch_blocks ? job->ev->batch_blocks : 64;
    w->cap_blocks = cap;
    w->ev = job->ev->ctx_new(job->backend, t);
    w->iv = mpr__malloc(ns * sizeof *w->iv);
    w->ivb = mpr__malloc((size_t)ns * 2 * MPR__BATCH * sizeof *w->ivb);
    w->choices = mpr__malloc(nc);
    w->bchoices = mpr__malloc((size_t)nc * MPR__BATCH);
    w->bchoices2 = mpr__malloc((size_t)nc * MPR__BATCH);
    w->tbuf[0] = mpr__malloc(nc * sizeof(mpr__clause));
    w->tbuf[1] = mpr__malloc(nc * sizeof(mpr__clause));
    w->leaf = mpr__malloc(cap * sizeof *w->leaf);
    w->ltapes = mpr__malloc(cap * sizeof *w->ltapes);
    /* Leaf tapes are short: room for `cap` of up to 256 clauses, and always
     * for one of the full length. */
    w->pool_cap = (size_t)cap * (nc < 256 ? nc : 256) + nc;
    w->pool = mpr__malloc(w->pool_cap * sizeof *w->pool);
    size_t nco = (size_t)cap * MPR__MESH_BCORNERS, ned = (size_t)cap * MPR__MESH_EDGES;
    w->cfirst = mpr__malloc((cap + 1) * sizeof *w->cfirst);
    w->cx = mpr__malloc(nco * sizeof(float));
    w->cy = mpr__malloc(nco * sizeof(float));
    w->cz = mpr__malloc(nco * sizeof(float));
    w->cval = mpr__malloc(nco * sizeof(float));
    w->corner = mpr__malloc(nco * sizeof(float));
    w->cidx = mpr__malloc(nco * sizeof(uint32_t));
    w->cfg = mpr__malloc((size_t)cap * 64);
    w->tc = mpr__calloc(MPR__TCORNERS, sizeof *w->tc);
    w->pidx = mpr__malloc(nco * sizeof *w->pidx);
    w->efirst = mpr__malloc((cap + 1) * sizeof *w->efirst);
    w->ex = mpr__malloc(ned * sizeof(float));
    w->ey = mpr__malloc(ned * sizeof(float));
    w->ez = mpr__malloc(ned * sizeof(float));
    w->eval = mpr__malloc(ned * sizeof(float));
    w->egrad = mpr__malloc(3 * ned * sizeof(float));
    w->elo = mpr__malloc(ned * sizeof(float));
    w->ehi = mpr__malloc(ned * sizeof(float));
    w->eflo = mpr__malloc(ned * sizeof(float));
    w->efhi = mpr__malloc(ned * sizeof(float));
    w->eslot = mpr__malloc(ned * sizeof(uint32_t));
    w->etp = mpr__malloc(ned * sizeof(float));
    w->esteps = mpr__malloc(ned);
    if (w->ev) {
        uint32_t f = job->ev->features ? job->ev->features(w->ev)
                                       : (job->ev->crossings ? MPR__MESH_EV_CROSSINGS : 0u) |
                                             (job->ev->intervals ? MPR__MESH_EV_INTERVALS : 0u);
        w->use_xing = job->ev->crossings && (f & MPR__MESH_EV_CROSSINGS);
        w->use_iv = job->ev->intervals && (f & MPR__MESH_EV_INTERVALS);
    }
    if (w->use_xing) {
        w->eaxis = mpr__malloc(ned);
        w->ep0 = mpr__malloc(ned * sizeof(float));
        w->ep1 = mpr__malloc(ned * sizeof(float));
        w->et0 = mpr__malloc(ned * sizeof(float));
        if (!w->eaxis || !w->ep0 || !w->ep1 || !w->et0) return -1;
    }
    w->afirst = mpr__malloc((cap + 1) * sizeof(uint32_t));
    w->amap = mpr__malloc(ned * sizeof(uint32_t));
    w->ax = mpr__malloc(ned * sizeof(float));
    w->ay = mpr__malloc(ned * sizeof(float));
    w->az = mpr__malloc(ned * sizeof(float));
    w->aval = mpr__malloc(ned * sizeof(float));
    w->herm = mpr__malloc(ned * sizeof *w->herm);
    w->etype = mpr__malloc(ned);
    if (!w->ev || !w->iv || !w->ivb || !w->choices || !w->bchoices || !w->bchoices2 || !w->tbuf[0] ||
        !w->tbuf[1] || !w->leaf || !w->ltapes || !w->pool || !w->cfirst || !w->cx || !w->cy ||
        !w->cz || !w->cval || !w->corner || !w->cidx || !w->cfg || !w->tc || !w->pidx || !w->efirst || !w->ex || !w->ey || !w->ez ||
        !w->eval || !w->egrad || !w->elo || !w->ehi || !w->eflo || !w->efhi || !w->eslot || !w->etp || !w->esteps || !w->afirst || !w->amap || !w->ax ||
        !w->ay || !w->az || !w->aval ||
        !w->herm || !w->etype || mpr__shorten_scratch_reserve(&w->sh, ns) != 0)
        return -1;
    return 0;
}

/* The evaluator's own account of a failure, for the job's message. */
static const char *mpr__ev_msg(const mpr__mesh_worker *w) {
    const char *m = w->job->ev->errmsg ? w->job->ev->errmsg(w->ev) : NULL;
    return m ? m : "";
}
static const char *mpr__ev_why(const mpr__mesh_worker *w) { return *mpr__ev_msg(w) ? ": " : ""; }

/* ---- output ---------------------------------------------------------- */

int mpr__mesh_blocks_reserve(mpr__mesh_blocks *b, size_t blocks, size_t cells, size_t edges) {
#define MPR__GROW(arr, n, cap, want)                                          \
    if ((n) + (want) > (cap)) {                                               \
        size_t nc_ = (cap) ? (cap) : 64;                                      \
        while (nc_ < (n) + (want)) nc_ *= 2;                                  \
        void *p_ = mpr__realloc((arr), nc_ * sizeof *(arr));                 \
        if (!p_) return -1;                                                   \
        (arr) = p_;                                                           \
        (cap) = nc_;                                                          \
    }
    MPR__GROW(b->blocks, b->n_blocks, b->cap_blocks, blocks)
    MPR__GROW(b->cells, b->n_cells, b->cap_cells, cells)
    MPR__GROW(b->edges, b->n_edges, b->cap_edges, edges)
    return 0;
}

int mpr__mesh_blocks_add_digon(mpr__mesh_blocks *b, uint32_t block, uint32_t rank, uint32_t face) {
    MPR__GROW(b->digons, b->n_digons, b->cap_digons, 3)
#undef MPR__GROW
    b->digons[b->n_digons++] = block;
    b->digons[b->n_digons++] = rank;
    b->digons[b->n_digons++] = face;
    return 0;
}

void mpr__mesh_blocks_release(mpr__mesh_blocks *b) {
    mpr__free(b->blocks); mpr__free(b->cells); mpr__free(b->edges); mpr__free(b->digons);
    memset(b, 0, sizeof *b);
}

/* Bytes a block holds now and, projected, in the later stages (vertices,
 * triangles, QEFs, hashes) per crossing. */
#define MPR__MESH_BYTES_PER_CROSSING 160u

/* Appends one block with its cells (surface cells only, in rank order) and
 * its owned crossings (etype/herm indexed by edge id) to the output. */
static int mpr__emit(mpr__mesh_worker *w, const uint32_t b[3], const uint8_t *config,
                     const uint8_t *joined, const uint8_t *etype, const mpr__mesh_hermite *herm) {
    mpr__mesh_blocks *o = w->out;
    uint64_t cmask = 0, emask[3] = {0, 0, 0};
    uint32_t ncells = 0, nedges = 0;
    for (int m = 0; m < 64; m++)
        if (config[m] != 0 && config[m] != 0xff) { cmask |= 1ull << m; ncells++; }
    for (int e = 0; e < MPR__MESH_EDGES; e++)
        if (etype[e]) { emask[e >> 6] |= 1ull << (e & 63); nedges++; }
    if (!cmask) return 0;
    if (mpr__mesh_blocks_reserve(o, 1, ncells, nedges) != 0) return -1;
    mpr__mesh_block *blk = &o->blocks[o->n_blocks];
    blk->b[0] = b[0]; blk->b[1] = b[1]; blk->b[2] = b[2];
    blk->cell0 = (uint32_t)o->n_cells;
    blk->cmask = cmask;
    blk->emask[0] = emask[0]; blk->emask[1] = emask[1]; blk->emask[2] = emask[2];
    blk->edge0 = (uint32_t)o->n_edges;
    blk->vert0 = 0;
    blk->cells = NULL;          /* (set by the merge) */
    blk->edges = NULL;
    uint32_t rank = 0;
    for (int m = 0; m < 64; m++) {
        if (!((cmask >> m) & 1u)) continue;
        mpr__mesh_cell *c = &o->cells[o->n_cells++];
        c->config = config[m];
        c->joined = joined[m];
        c->vbase = 0;
        c->comp = 0;
        /* A piece holding both arcs of an ambiguous upper face: a candidate
         * for the digon pass (mesh.c), which needs the cell above. */
        uint8_t comp[12];
        uint32_t upper = w->job->ambiguous[config[m]] & 0x2au;
        if (upper) {
            mpr__mesh_components(config[m], joined[m], comp);
            for (int f = 1; f < 6; f += 2)
                if (((upper >> f) & 1u) && mpr__mesh_face_together(f, comp) &&
                    mpr__mesh_blocks_add_digon(o, (uint32_t)o->n_blocks, rank, (uint32_t)f) != 0)
                    return -1;
        }
        rank++;
    }
    for (int e = 0; e < MPR__MESH_EDGES; e++)
        if (etype[e]) o->edges[o->n_edges++] = herm[e];
    o->n_blocks++;
    return 0;
}

/* The forced crossing of the edge from corner (i, j, k) along axis a whose
 * outside end `bc` (0 the lower, 1 the upper) is a boundary corner: that
 * corner lies on the region face perpendicular to a (were it on a face
 * parallel to the edge, the inside end would be a boundary corner too), so
 * the crossing is the corner itself with that face's outward normal. */
static void mpr__forced(const mpr__mesh_worker *w, uint32_t i, uint32_t j, uint32_t k, int a, int bc,
                        mpr__mesh_hermite *h) {
    uint32_t c[3] = {i, j, k};
    c[a] += (uint32_t)bc;
    for (int d = 0; d < 3; d++) { h->p[d] = w->xs[d][c[d]]; h->n[d] = 0.0f; }
    h->n[a] = bc ? 1.0f : -1.0f;
}

/* A filled block on the region's faces: interior corners inside, boundary
 * corners outside; its crossings are all forced. */
static int mpr__emit_filled_block(mpr__mesh_worker *w, const uint32_t b[3]) {
    const mpr__mesh_grid *g = &w->job->grid;
    uint8_t config[64], joined[64], etype[MPR__MESH_EDGES];
    mpr__mesh_hermite herm[MPR__MESH_EDGES];
    memset(joined, 0, sizeof joined);
    memset(etype, 0, sizeof etype);
    for (uint32_t m = 0; m < 64; m++) {
        uint32_t l[3], c[3];
        mpr__mesh_demorton2(m, &l[0], &l[1], &l[2]);
        int exists = 1;
        for (int d = 0; d < 3; d++) {
            c[d] = b[d] * MPR__MESH_B + l[d];
            if (c[d] >= g->n[d]) exists = 0;
        }
        config[m] = 0;
        if (!exists) continue;
        uint32_t cfg = 0;
        for (int q = 0; q < 8; q++)
            if (!mpr__mesh_on_boundary(g, c[0] + (q & 1), c[1] + ((q >> 1) & 1), c[2] + ((q >> 2) & 1)))
                cfg |= 1u << q;
        config[m] = (uint8_t)cfg;
        for (int a = 0; a < 3; a++) {
            int in0 = (int)(cfg & 1u), in1 = (int)((cfg >> (1 << a)) & 1u);
            if (in0 == in1) continue;
            etype[a * 64 + m] = 1;
            mpr__forced(w, c[0], c[1], c[2], a, in0 ? 1 : 0, &herm[a * 64 + m]);
        }
    }
    return mpr__emit(w, b, config, joined, etype, herm);
}

/* Every block of the filled cell range [c0, c1) that touches the region's
 * faces. */
static int mpr__emit_filled(mpr__mesh_worker *w, const uint32_t c0[3], const uint32_t c1[3]) {
    const mpr__mesh_grid *g = &w->job->grid;
    int touches = 0;
    for (int a = 0; a < 3; a++) touches |= c0[a] == 0 || c1[a] >= g->n[a];
    if (!touches) return 0;
    uint32_t b0[3], b1[3];
    for (int a = 0; a < 3; a++) {
        b0[a] = c0[a] / MPR__MESH_B;
        b1[a] = (c1[a] + MPR__MESH_B - 1) / MPR__MESH_B;
    }
    uint32_t b[3];
    for (b[2] = b0[2]; b[2] < b1[2]; b[2]++)
        for (b[1] = b0[1]; b[1] < b1[1]; b[1]++)
            for (b[0] = b0[0]; b[0] < b1[0]; b[0]++) {
                int t = 0;
                for (int a = 0; a < 3; a++)
                    t |= b[a] == 0 || (b[a] + 1) * MPR__MESH_B >= g->n[a];
                if (t && mpr__emit_filled_block(w, b) != 0) return -1;
            }
    return 0;
}

/* ---- leaf batches ---------------------------------------------------- */

static inline int mpr__lidx(uint32_t i, uint32_t j, uint32_t k) {
    return (int)(i + MPR__MESH_BC * (j + MPR__MESH_BC * k));
}

/* Corner values, configurations, crossings, Hermite samples of the pending
 * batch, then output. */
static mpr_status mpr__flush(mpr__mesh_worker *w) {
    mpr__mesh_job *job = w->job;
    const mpr__mesh_grid *g = &job->grid;
    uint32_t nb = w->n_leaf;
    if (!nb) return MPR_OK;
    /* 1. Corner values, each corner once per tile (the blocks of a tile
     * share faces), with the tape of the first block that needs it: tapes
     * of different blocks agree wherever both are valid. */
    uint32_t np = 0;
    const uint32_t bs = ++w->stamp;      /* (tiles restart the count long before it wraps) */
    for (uint32_t k = 0; k < nb; k++) {
        const mpr__mesh_leaf *L = &w->leaf[k];
        uint32_t *ci = w->cidx + (size_t)k * MPR__MESH_BCORNERS;
        float *cv = w->corner + (size_t)k * MPR__MESH_BCORNERS;
        w->cfirst[k] = np;
        for (uint32_t lk = 0; lk <= L->nc[2]; lk++)
            for (uint32_t lj = 0; lj <= L->nc[1]; lj++)
                for (uint32_t li = 0; li <= L->nc[0]; li++) {
                    uint32_t gi = L->b[0] * MPR__MESH_B + li, gj = L->b[1] * MPR__MESH_B + lj,
                             gk = L->b[2] * MPR__MESH_B + lk;
                    const uint32_t t = mpr__tcorner_at(gi - w->t0[0], gj - w->t0[1], gk - w->t0[2]);
                    mpr__tcorner *tcn = &w->tc[t];
                    int x = mpr__lidx(li, lj, lk);
                    if (tcn->stamp == bs) {
                        ci[x] = tcn->u.idx;
                        continue;
                    }
                    if (tcn->stamp >= w->tile_stamp) {
                        cv[x] = tcn->u.val;
                        ci[x] = UINT32_MAX;
                        continue;
                    }
                    tcn->stamp = bs;
                    tcn->u.idx = np;
                    w->pidx[np] = t;
                    w->cx[np] = w->xs[0][gi];
                    w->cy[np] = w->xs[1][gj];
                    w->cz[np] = w->xs[2][gk];
                    ci[x] = np++;
                }
    }
    w->cfirst[nb] = np;
    if (++w->tapes_gen == 0) w->tapes_gen = 1;
    mpr__mesh_points pts = {nb, w->tapes_gen, w->ltapes, w->cfirst, w->cx, w->cy, w->cz, w->cval, NULL};
    mpr_status st = job->ev->values(w->ev, &pts);
    if (st != MPR_OK) return mpr__mesh_fail(job, st, "mesh: corner evaluation failed%s%s", mpr__ev_why(w), mpr__ev_msg(w));
    for (uint32_t q = 0; q < np; q++) {
        w->tc[w->pidx[q]].u.val = w->cval[q];
    }
    /* 2. Signs, configurations, crossings. */
    uint32_t ne = 0;
    uint8_t config[64], joined[64];
    for (uint32_t k = 0; k < nb; k++) {
        const mpr__mesh_leaf *L = &w->leaf[k];
        float *cv = w->corner + (size_t)k * MPR__MESH_BCORNERS;
        const uint32_t *ci = w->cidx + (size_t)k * MPR__MESH_BCORNERS;
        uint8_t *cf = w->cfg + (size_t)k * 64;
        for (uint32_t lk = 0; lk <= L->nc[2]; lk++)
            for (uint32_t lj = 0; lj <= L->nc[1]; lj++)
                for (uint32_t li = 0; li <= L->nc[0]; li++) {
                    int x = mpr__lidx(li, lj, lk);
                    if (ci[x] != UINT32_MAX) cv[x] = w->cval[ci[x]];
                }
        memset(cf, 0, 64);
        /* The sign of every corner once. */
        uint8_t in[MPR__MESH_BCORNERS];
        for (uint32_t lk = 0; lk <= L->nc[2]; lk++)
            for (uint32_t lj = 0; lj <= L->nc[1]; lj++)
                for (uint32_t li = 0; li <= L->nc[0]; li++) {
                    int x = mpr__lidx(li, lj, lk);
                    in[x] = (uint8_t)mpr__mesh_inside(
                        mpr__mesh_on_boundary(g, L->b[0] * MPR__MESH_B + li, L->b[1] * MPR__MESH_B + lj,
                                              L->b[2] * MPR__MESH_B + lk), cv[x]);
                }
        uint8_t *et = w->etype + (size_t)k * MPR__MESH_EDGES;
        mpr__mesh_hermite *hm = w->herm + (size_t)k * MPR__MESH_EDGES;
        memset(et, 0, MPR__MESH_EDGES);
        w->efirst[k] = ne;
        for (uint32_t m = 0; m < 64; m++) {
            uint32_t l[3];
            mpr__mesh_demorton2(m, &l[0], &l[1], &l[2]);
            if (l[0] >= L->nc[0] || l[1] >= L->nc[1] || l[2] >= L->nc[2]) continue;
            uint32_t c[3] = {L->b[0] * MPR__MESH_B + l[0], L->b[1] * MPR__MESH_B + l[1],
                             L->b[2] * MPR__MESH_B + l[2]};
            int x0 = mpr__lidx(l[0], l[1], l[2]);
            uint32_t cfg = (uint32_t)in[x0] | (uint32_t)in[x0 + 1] << 1 | (uint32_t)in[x0 + 5] << 2 |
                           (uint32_t)in[x0 + 6] << 3 | (uint32_t)in[x0 + 25] << 4 | (uint32_t)in[x0 + 26] << 5 |
                           (uint32_t)in[x0 + 30] << 6 | (uint32_t)in[x0 + 31] << 7;
            cf[m] = (uint8_t)cfg;
            if (cfg == 0 || cfg == 0xff) continue;
            /* Owned edges: from the cell's corner 0 along each axis. */
            for (int a = 0; a < 3; a++) {
                int in0 = (int)(cfg & 1u), in1 = (int)((cfg >> (1 << a)) & 1u);
                if (in0 == in1) continue;
                int id = a * 64 + (int)m;
                /* The outside end: forced if it is a boundary corner where
                 * f < 0. */
                uint32_t o[3] = {l[0], l[1], l[2]};
                if (in0) o[a]++;
                float fo = cv[mpr__lidx(o[0], o[1], o[2])];
                uint32_t go[3] = {c[0] + (o[0] - l[0]), c[1] + (o[1] - l[1]), c[2] + (o[2] - l[2])};
                if (fo < 0.0f && mpr__mesh_on_boundary(g, go[0], go[1], go[2])) {
                    et[id] = 1;
                    mpr__forced(w, c[0], c[1], c[2], a, in0 ? 1 : 0, &hm[id]);
                    continue;
                }
                et[id] = 2;
                float f0 = cv[mpr__lidx(l[0], l[1], l[2])];
                uint32_t u1[3] = {l[0], l[1], l[2]};
                u1[a]++;
                float f1 = cv[mpr__lidx(u1[0], u1[1], u1[2])];
                /* Parameter of the crossing along the edge (0 at the lower
                 * end): linear interpolation, or the middle when a value is
                 * not finite. */
                const float t = mpr__mesh_guess(f0, f1);
                w->elo[ne] = 0.0f; w->ehi[ne] = 1.0f;
                w->eflo[ne] = f0; w->efhi[ne] = f1;
                float pc[3] = {w->xs[0][c[0]], w->xs[1][c[1]], w->xs[2][c[2]]};
                const float e0 = pc[a], e1 = w->xs[a][c[a] + 1];
                pc[a] = mpr__mesh_along(e0, e1, t);
                w->ex[ne] = pc[0]; w->ey[ne] = pc[1]; w->ez[ne] = pc[2];
                w->etp[ne] = t;
                /* A crossing into a NaN (or infinite) corner is a boundary of
                 * the field's domain, not a zero: bisect it finely. */
                w->esteps[ne] = (uint8_t)(mpr__mesh_finite(f0) && mpr__mesh_finite(f1)
                                              ? (uint32_t)job->refine
                                              : MPR__MESH_STEP_NAN | MPR__MESH_NAN_STEPS);
                if (w->eaxis) {
                    w->eaxis[ne] = (uint8_t)a;
                    w->ep0[ne] = e0; w->ep1[ne] = e1; w->et0[ne] = t;
                }
                w->eslot[ne] = k * MPR__MESH_EDGES + (uint32_t)id;
                ne++;
            }
        }
        w->efirst[k + 1] = ne;
    }
    w->efirst[nb] = ne;
    /* 3 and 4 in one call of the evaluator's, when it has one. */
    if (w->use_xing && ne) {
        mpr__mesh_crossings xc = {
            {nb, w->tapes_gen, w->ltapes, w->efirst, w->ex, w->ey, w->ez, w->eval, w->egrad},
            w->eaxis, w->esteps, w->ep0, w->ep1, w->et0, w->eflo, w->efhi, w->ex, w->ey, w->ez};
        if ((st = job->ev->crossings(w->ev, &xc)) != MPR_OK)
            return mpr__mesh_fail(job, st, "mesh: crossing evaluation failed%s%s", mpr__ev_why(w), mpr__ev_msg(w));
        goto sampled;
    }
    /* 3. Refinement: regula falsi (Illinois) steps, job->refine of them
     * and more while a step moves the guess by more than MPR__MESH_MOVE of
     * the edge (up to MPR__MESH_MAX_STEPS), or MPR__MESH_NAN_STEPS of
     * bisection where an end is not finite. */
    for (int step = 0;; step++) {
        uint32_t na = 0;
        for (uint32_t k = 0; k < nb; k++) {
            w->afirst[k] = na;
            for (uint32_t e = w->efirst[k]; e < w->efirst[k + 1]; e++) {
                if ((w->esteps[e] & 0x7f) <= step) continue;
                w->amap[na] = e;
                w->ax[na] = w->ex[e]; w->ay[na] = w->ey[e]; w->az[na] = w->ez[e];
                na++;
            }
        }
        w->afirst[nb] = na;
        if (!na) break;
        mpr__mesh_points ep = {nb, w->tapes_gen, w->ltapes, w->afirst, w->ax, w->ay, w->az, w->aval, NULL};
        if ((st = job->ev->values(w->ev, &ep)) != MPR_OK)
            return mpr__mesh_fail(job, st, "mesh: crossing evaluation failed%s%s", mpr__ev_why(w), mpr__ev_msg(w));
        for (uint32_t j = 0; j < na; j++) {
            uint32_t e = w->amap[j];
            uint32_t slot = w->eslot[e], k = slot / MPR__MESH_EDGES, id = slot % MPR__MESH_EDGES;
            const mpr__mesh_leaf *L = &w->leaf[k];
            int a = (int)(id >> 6);
            uint32_t l[3];
            mpr__mesh_demorton2(id & 63, &l[0], &l[1], &l[2]);
            uint32_t ca = L->b[a] * MPR__MESH_B + l[a];
            const float t = w->etp[e];
            const float nt = mpr__mesh_refine_step(w->aval[j], t, &w->elo[e], &w->ehi[e], &w->eflo[e], &w->efhi[e]);
            const float pa = mpr__mesh_along(w->xs[a][ca], w->xs[a][ca + 1], nt);
            if (a == 0) w->ex[e] = pa; else if (a == 1) w->ey[e] = pa; else w->ez[e] = pa;
            w->etp[e] = nt;
            /* Still moving: one more step. */
            w->esteps[e] = (uint8_t)mpr__mesh_refine_more(w->esteps[e], (uint32_t)step, t, nt);
        }
    }
    /* 4. Values and gradients at the crossings: Hermite samples. */
    if (ne) {
        mpr__mesh_points ep = {nb, w->tapes_gen, w->ltapes, w->efirst, w->ex, w->ey, w->ez, w->eval, w->egrad};
        if ((st = job->ev->derivs(w->ev, &ep)) != MPR_OK)
            return mpr__mesh_fail(job, st, "mesh: gradient evaluation failed%s%s", mpr__ev_why(w), mpr__ev_msg(w));
    }
sampled:
    for (uint32_t e = 0; e < ne; e++) {
        uint32_t slot = w->eslot[e];
        mpr__mesh_hermite *h = &w->herm[slot];
        int a = (int)((slot % MPR__MESH_EDGES) >> 6);
        float p[3] = {w->ex[e], w->ey[e], w->ez[e]};
        double gx = w->egrad[3 * e], gy = w->egrad[3 * e + 1], gz = w->egrad[3 * e + 2];
        double gl = sqrt(gx * gx + gy * gy + gz * gz);
        double f = w->eval[e];
        for (int d = 0; d < 3; d++) { h->p[d] = p[d]; h->n[d] = 0.0f; }
        if ((w->esteps[e] & 0x80) || !(gl > 0.0) || !isfinite(gl) || !isfinite(f)) continue;
        h->n[0] = (float)(gx / gl); h->n[1] = (float)(gy / gl); h->n[2] = (float)(gz / gl);
        /* One Newton step onto the tangent plane's zero, no farther than
         * half an edge. */
        double step = f / gl;
        double len = 0.5 * (g->upper[a] - g->lower[a]) / g->n[a];
        if (step > len) step = len;
        if (step < -len) step = -len;
        h->p[0] = (float)(p[0] - step * h->n[0]);
        h->p[1] = (float)(p[1] - step * h->n[1]);
        h->p[2] = (float)(p[2] - step * h->n[2]);
    }
    /* 5. Face decisions and output. */
    for (uint32_t k = 0; k < nb; k++) {
        const mpr__mesh_leaf *L = &w->leaf[k];
        const float *cv = w->corner + (size_t)k * MPR__MESH_BCORNERS;
        memcpy(config, w->cfg + (size_t)k * 64, 64);
        memset(joined, 0, sizeof joined);
        for (uint32_t m = 0; m < 64; m++) {
            uint32_t cfg = config[m];
            if (cfg == 0 || cfg == 0xff) continue;
            uint32_t l[3];
            mpr__mesh_demorton2(m, &l[0], &l[1], &l[2]);
            uint32_t jn = 0, amb = job->ambiguous[cfg];
            for (int f = 0; amb && f < 6; f++) {
                int pair = 0;
                if (!((amb >> f) & 1u)) continue;
                mpr__mesh_face_ambiguous(cfg, f, &pair);
                float fv[4];
                for (int q = 0; q < 4; q++) {
                    int cc = mpr__mesh_face_corner(f, q);
                    fv[q] = cv[mpr__lidx(l[0] + (cc & 1), l[1] + ((cc >> 1) & 1), l[2] + ((cc >> 2) & 1))];
                }
                if (mpr__mesh_face_joined(fv[0], fv[1], fv[2], fv[3], pair)) jn |= 1u << f;
            }
            joined[m] = (uint8_t)jn;
        }
        (void)L;
        if (mpr__emit(w, L->b, config, joined, w->etype + (size_t)k * MPR__MESH_EDGES,
                      w->herm + (size_t)k * MPR__MESH_EDGES) != 0)
            return mpr__mesh_fail(job, MPR_ERR_NOMEM, "out of memory for the mesh's cells");
    }
    uint64_t bytes = (uint64_t)ne * MPR__MESH_BYTES_PER_CROSSING +
                     (uint64_t)nb * (sizeof(mpr__mesh_block) + 16 * sizeof(mpr__mesh_cell));
    w->n_leaf = 0;
    w->pool_used = 0;
    return mpr__mesh_account(job, bytes);
}

/* ---- the octree ------------------------------------------------------ */

static inline int mpr__classify_iv(mpr__iv r) {
    return r.hi < 0.0f ? -1 : (r.lo >= 0.0f ? 1 : 0);
}

/* The cell range [c0, c1) of child q (of 4^3) of a node at c0 with child
 * edge `s`; 0 if it lies outside the grid. */
static int mpr__child(const mpr__mesh_grid *g, const uint32_t p0[3], const uint32_t p1[3],
                      uint32_t s, int q, uint32_t c0[3], uint32_t c1[3]) {
    uint32_t off[3] = {(uint32_t)q & 3u, ((uint32_t)q >> 2) & 3u, ((uint32_t)q >> 4) & 3u};
    for (int a = 0; a < 3; a++) {
        c0[a] = p0[a] + off[a] * s;
        if (c0[a] >= p1[a]) return 0;
        c1[a] = c0[a] + s < p1[a] ? c0[a] + s : p1[a];
        (void)g;
    }
    return 1;
}

/* The children (leaf blocks) of a 16^3 node: their boxes and cell
 * ranges; returns how many. */
static uint32_t mpr__node16_children(const mpr__mesh_worker *w, const uint32_t p0[3], const uint32_t p1[3],
                                     mpr__iv *bx, mpr__iv *by, mpr__iv *bz, uint32_t c0s[64][3],
                                     uint32_t c1s[64][3]) {
    const mpr__mesh_grid *g = &w->job->grid;
    uint32_t n = 0;
    for (int q = 0; q < 64; q++) {
        uint32_t c0[3], c1[3];
        if (!mpr__child(g, p0, p1, MPR__MESH_B, q, c0, c1)) continue;
        bx[n] = mpr__iv_make(w->xs[0][c0[0]], w->xs[0][c1[0]]);
        by[n] = mpr__iv_make(w->xs[1][c0[1]], w->xs[1][c1[1]]);
        bz[n] = mpr__iv_make(w->xs[2][c0[2]], w->xs[2][c1[2]]);
        memcpy(c0s[n], c0, sizeof c0); memcpy(c1s[n], c1, sizeof c1);
        n++;
    }
    return n;
}

/* The ambiguous leaf blocks of a 16^3 node with tape t, from its n
 * children's intervals res and their choices (clause i, child q at
 * choices[i * MPR__BATCH + q]). */
static mpr_status mpr__node16_leaves(mpr__mesh_worker *w, const mpr__tape *t, uint32_t n,
                                     const uint32_t c0s[64][3], const uint32_t c1s[64][3], const mpr__iv *res,
                                     const uint8_t *choices) {
    mpr__mesh_job *job = w->job;
    /* Keep the node's blocks in one batch, so they share their corners. */
    if (w->n_leaf + n > w->cap_blocks) {
        mpr_status st = mpr__flush(w);
        if (st != MPR_OK) return st;
    }
    for (uint32_t q = 0; q < n; q++) {
        int cls = mpr__classify_iv(res[q]);
        if (cls > 0) continue;
        if (cls < 0) {
            if (mpr__emit_filled(w, c0s[q], c1s[q]) != 0)
                return mpr__mesh_fail(job, MPR_ERR_NOMEM, "out of memory for the mesh's cells");
            continue;
        }
        if (w->n_leaf == w->cap_blocks || w->pool_cap - w->pool_used < (t->n_clauses ? t->n_clauses : 1)) {
            mpr_status st = mpr__flush(w);
            if (st != MPR_OK) return st;
        }
        mpr__mesh_leaf *L = &w->leaf[w->n_leaf];
        for (int a = 0; a < 3; a++) {
            L->b[a] = c0s[q][a] / MPR__MESH_B;
            L->nc[a] = c1s[q][a] - c0s[q][a];
        }
        mpr__tape *lt = &w->ltapes[w->n_leaf];
        mpr__tape_shorten_strided(t, choices + q, MPR__BATCH, &w->sh, w->pool + w->pool_used, lt);
        w->pool_used += lt->n_clauses;
        w->n_leaf++;
    }
    return MPR_OK;
}

/* The ambiguous leaf blocks of a 16^3 node with tape t. */
static mpr_status mpr__node16(mpr__mesh_worker *w, const mpr__tape *t, const uint32_t p0[3],
                              const uint32_t p1[3]) {
    uint32_t c0s[64][3], c1s[64][3];
    uint32_t n = mpr__node16_children(w, p0, p1, w->bx, w->by, w->bz, c0s, c1s);
    mpr__eval_interval_batch(t, w->ivb, n, w->bx, w->by, w->bz, w->bchoices2, w->bout, 1, NULL, NULL);
    return mpr__node16_leaves(w, t, n, c0s, c1s, w->bout, w->bchoices2);
}

/* The ambiguous 16^3 nodes of a tile (tape t0, their intervals res and
 * choices from the tile's pass) with the evaluator's interval pass: their
 * tapes shortened first, then the leaf blocks of all of them classified in
 * one call, then each node's leaves as mpr__node16 does. The mesh is the
 * same as with the CPU's passes whatever sound intervals the evaluator
 * computes: a leaf block called ambiguous instead of empty has no corner
 * inside; one called ambiguous instead of filled has every corner inside
 * but those on the region's faces (outside by the sign rule), hence the
 * configurations and forced crossings that mpr__emit_filled gives it; and
 * every tape shortened by sound choices computes the root's values. */
static mpr_status mpr__tile_nodes(mpr__mesh_worker *w, const mpr__tape *t0, uint32_t n, const uint32_t c0s[64][3],
                                  const uint32_t c1s[64][3], const mpr__iv *res) {
    mpr__mesh_job *job = w->job;
    uint32_t m = 0, cells = 0;
    for (uint32_t q = 0; q < n; q++) m += mpr__classify_iv(res[q]) == 0;
    /* Room for the node tapes, the boxes and the choices. */
    size_t need = (size_t)m * (t0->n_clauses ? t0->n_clauses : 1);
    if (need > w->npool_cap) {
        mpr__free(w->npool);
        w->npool_cap = 0;
        if (!(w->npool = mpr__malloc(need * sizeof *w->npool)))
            return mpr__mesh_fail(job, MPR_ERR_NOMEM, "out of memory for the mesh's octree");
        w->npool_cap = need;
    }
    size_t used = 0;
    m = 0;
    for (uint32_t q = 0; q < n; q++) {
        if (atomic_load(&job->cancel)) return MPR_ERR_CANCELLED;
        int c2 = mpr__classify_iv(res[q]);
        if (c2 > 0) continue;
        if (c2 < 0) {
            if (mpr__emit_filled(w, c0s[q], c1s[q]) != 0)
                return mpr__mesh_fail(job, MPR_ERR_NOMEM, "out of memory for the mesh's cells");
            continue;
        }
        mpr__tape_shorten_strided(t0, w->bchoices + q, MPR__BATCH, &w->sh, w->npool + used, &w->ntapes[m]);
        used += w->ntapes[m].n_clauses;
        w->nfirst[m] = cells;
        cells += mpr__node16_children(w, c0s[q], c1s[q], w->nbx + cells, w->nby + cells, w->nbz + cells,
                                      w->nc0[m], w->nc1[m]);
        m++;
    }
    w->nfirst[m] = cells;
    if (!m) return MPR_OK;
    size_t nch = 0;
    for (uint32_t k = 0; k < m; k++) nch += (size_t)w->ntapes[k].n_clauses * MPR__BATCH;
    if (nch > w->nch_cap) {
        mpr__free(w->nch);
        w->nch_cap = 0;
        if (!(w->nch = mpr__malloc(nch ? nch : 1)))
            return mpr__mesh_fail(job, MPR_ERR_NOMEM, "out of memory for the mesh's octree");
        w->nch_cap = nch;
    }
    mpr__mesh_boxes bx = {m, w->ntapes, w->nfirst, w->nbx, w->nby, w->nbz, w->nout, w->nch};
    mpr_status st = job->ev->intervals(w->ev, &bx);
    if (st != MPR_OK)
        return mpr__mesh_fail(job, st, "mesh: interval evaluation failed%s%s", mpr__ev_why(w), mpr__ev_msg(w));
    size_t c0 = 0;
    for (uint32_t k = 0; k < m; k++) {
        if (atomic_load(&job->cancel)) return MPR_ERR_CANCELLED;
        st = mpr__node16_leaves(w, &w->ntapes[k], w->nfirst[k + 1] - w->nfirst[k],
                                (const uint32_t(*)[3])w->nc0[k], (const uint32_t(*)[3])w->nc1[k],
                                w->nout + w->nfirst[k], w->nch + c0 * MPR__BATCH);
        if (st != MPR_OK) return st;
        c0 += w->ntapes[k].n_clauses;
    }
    return MPR_OK;
}

typedef struct mpr__surface_ctx {
    mpr__mesh_job *job;
    mpr__mesh_worker *workers;
    uint32_t tiles[3];
} mpr__surface_ctx;

static void mpr__tile_task(void *vctx, unsigned wi, uint32_t task) {
    mpr__surface_ctx *sc = vctx;
    mpr__mesh_worker *w = &sc->workers[wi];
    mpr__mesh_job *job = sc->job;
    const mpr__mesh_grid *g = &job->grid;
    uint32_t tc[3] = {task % sc->tiles[0], (task / sc->tiles[0]) % sc->tiles[1],
                      task / (sc->tiles[0] * sc->tiles[1])};
    uint32_t p0[3], p1[3];
    for (int a = 0; a < 3; a++) {
        p0[a] = tc[a] * MPR__MESH_TILE;
        p1[a] = p0[a] + MPR__MESH_TILE < g->n[a] ? p0[a] + MPR__MESH_TILE : g->n[a];
    }
    for (int a = 0; a < 3; a++) w->t0[a] = p0[a];
    if (w->stamp > UINT32_MAX - (1u << 20)) {  /* a tile takes far fewer stamps than this */
        for (size_t q = 0; q < MPR__TCORNERS; q++) w->tc[q].stamp = 0;
        w->stamp = 0;
    }
    w->tile_stamp = ++w->stamp;
    const mpr__tape *root = job->root;
    mpr__iv r = mpr__eval_interval(root, w->iv, mpr__iv_make(w->xs[0][p0[0]], w->xs[0][p1[0]]),
                                   mpr__iv_make(w->xs[1][p0[1]], w->xs[1][p1[1]]),
                                   mpr__iv_make(w->xs[2][p0[2]], w->xs[2][p1[2]]), w->choices, 1);
    int cls = mpr__classify_iv(r);
    if (cls > 0) return;
    if (cls < 0) {
        if (mpr__emit_filled(w, p0, p1) != 0)
            mpr__mesh_fail(job, MPR_ERR_NOMEM, "out of memory for the mesh's cells");
        return;
    }
    mpr__tape_shorten(root, w->choices, &w->sh, w->tbuf[0], &w->tapes[0]);
    const mpr__tape *t0 = &w->tapes[0];
    uint32_t c0s[64][3], c1s[64][3], n = 0;
    for (int q = 0; q < 64; q++) {
        uint32_t c0[3], c1[3];
        if (!mpr__child(g, p0, p1, 16, q, c0, c1)) continue;
        w->bx[n] = mpr__iv_make(w->xs[0][c0[0]], w->xs[0][c1[0]]);
        w->by[n] = mpr__iv_make(w->xs[1][c0[1]], w->xs[1][c1[1]]);
        w->bz[n] = mpr__iv_make(w->xs[2][c0[2]], w->xs[2][c1[2]]);
        memcpy(c0s[n], c0, sizeof c0); memcpy(c1s[n], c1, sizeof c1);
        n++;
    }
    mpr__iv res[MPR__BATCH];
    mpr__eval_interval_batch(t0, w->ivb, n, w->bx, w->by, w->bz, w->bchoices, w->bout, 1, NULL, NULL);
    memcpy(res, w->bout, n * sizeof *res);
    if (w->use_iv) {
        if (mpr__tile_nodes(w, t0, n, (const uint32_t(*)[3])c0s, (const uint32_t(*)[3])c1s, res) == MPR_OK)
            mpr__flush(w);
        return;
    }
    for (uint32_t q = 0; q < n; q++) {
        if (atomic_load(&job->cancel)) return;
        int c2 = mpr__classify_iv(res[q]);
        if (c2 > 0) continue;
        if (c2 < 0) {
            if (mpr__emit_filled(w, c0s[q], c1s[q]) != 0) {
                mpr__mesh_fail(job, MPR_ERR_NOMEM, "out of memory for the mesh's cells");
                return;
            }
            continue;
        }
        mpr__tape_shorten_strided(t0, w->bchoices + q, MPR__BATCH, &w->sh, w->tbuf[1], &w->tapes[1]);
        if (mpr__node16(w, &w->tapes[1], c0s[q], c1s[q]) != MPR_OK) return;
    }
    mpr__flush(w);
}

mpr_status mpr__mesh_surface(mpr__mesh_job *job, mpr__mesh_blocks *outs) {
    if (job->ev->surface) return job->ev->surface(job, outs);
    const mpr__mesh_grid *g = &job->grid;
    mpr_status st = MPR_OK;
    float *xs[3] = {NULL, NULL, NULL};
    mpr__surface_ctx sc;
    memset(&sc, 0, sizeof sc);
    sc.job = job;
    for (int a = 0; a < 3; a++) {
        xs[a] = mpr__malloc((g->n[a] + 1) * sizeof(float));
        if (!xs[a]) { st = mpr__mesh_fail(job, MPR_ERR_NOMEM, "out of memory for the mesh's grid"); goto done; }
        for (uint32_t i = 0; i <= g->n[a]; i++) xs[a][i] = mpr__mesh_coord(g, a, i);
        sc.tiles[a] = (g->n[a] + MPR__MESH_TILE - 1) / MPR__MESH_TILE;
    }
    sc.workers = mpr__calloc(job->threads, sizeof *sc.workers);
    if (!sc.workers) { st = mpr__mesh_fail(job, MPR_ERR_NOMEM, "out of memory for mesh workers"); goto done; }
    for (unsigned i = 0; i < job->threads; i++) {
        const float *cx[3] = {xs[0], xs[1], xs[2]};
        if (mpr__worker_init(&sc.workers[i], job, &outs[i], cx) != 0) {
            st = mpr__mesh_fail(job, MPR_ERR_NOMEM, "out of memory for mesh workers");
            goto done;
        }
    }
    uint64_t ntiles = (uint64_t)sc.tiles[0] * sc.tiles[1] * sc.tiles[2];
    st = mpr__mesh_parallel(job, (uint32_t)ntiles, mpr__tile_task, &sc);
done:
    if (sc.workers)
        for (unsigned i = 0; i < job->threads; i++) mpr__worker_release(&sc.workers[i]);
    mpr__free(sc.workers);
    for (int a = 0; a < 3; a++) mpr__free(xs[a]);
    return st;
}
