/*
 * gp-mesh.c - the mesher's point evaluator on the GPU pipeline's backends
 * (cuda, opencl): the mpr__mesh_evaluator of libmpr/mesh/mesh.h,
 * written once; the backends supply only the device steps
 * (mpr__gp_mesh_dev in gp-host.h).
 *
 * The CPU's octree (mesh-octree.c) still walks the tiles and shortens
 * the tapes on the way down; the evaluation goes to the device in three
 * kinds of batch, each one buffer and one launch of mpr__gp_k_mesh with
 * one copy back:
 *   intervals  the leaf blocks of a 64^3 tile (the 4^3 children of its
 *              ambiguous 16^3 nodes, each node's shortened tape): sound
 *              intervals and the choice byte of every min/max clause, from
 *              which the octree shortens each ambiguous block's tape;
 *   values     the corners of a batch of leaf blocks (thousands at once),
 *              each with its block's tape;
 *   crossings  every crossing of the batch: all its regula-falsi steps
 *              (libmpr/mesh/mesh-refine.h, the octree's own rules) in one
 *              thread, then f and the gradient at the last guess.
 * Tapes go in the device tape format with their slots renumbered densely
 * (the scratch columns are as short as the longest of them); the values
 * and crossings calls of one batch share the same tapes, sent once. The
 * kernel walks the tapes with the same op rules as the CPU (mpr__pt_*,
 * mpr__dv_*) and no fused multiply-add, so the values are the CPU's bit
 * for bit and the mesh is the CPU path's mesh; the intervals may differ
 * from the CPU's in rounding (CUDA rounds + - * / sqrt by directed
 * rounding), which changes no mesh (see mesh-octree.c). The backend's
 * tuning `mesh` (bits 1 crossings, 2 intervals; default 3) turns the
 * last two off for comparisons.
 */
#include "config.h"

#include "gp-host.h"
#include "mesh/mesh.h"

#include <stdarg.h>
#include <stdio.h>
#include <string.h>

/* (Nothing here without a GPU backend to serve.) */
#if defined(MPR_HAVE_CUDA) || defined(MPR_HAVE_OPENCL)

/* Scratch of one batch at most (slot columns of every thread). */
#define MPR__GP_MESH_SCRATCH ((uint64_t)256 << 20)
/* Threads per group. */
#define MPR__GP_MESH_GROUP 64u

typedef struct mpr__gp_mesh_ctx {
    const mpr__gp_mesh_dev *dev;
    mpr_backend *be;
    void *d;                    /* the device state (opened at the first batch) */
    int opened;
    uint32_t n_consts;
    const float *consts;        /* the root's (shared by its shortened tapes) */
    uint32_t root_slots;
    uint32_t *map, *stamp;      /* slot renumbering, per root slot */
    uint32_t gen;
    /* The tapes in the stage and on the device (kept for the next call of
     * the same tapes_gen): each block's header cell, the cells, the slots. */
    uint32_t tapes_gen, tapes_ok;
    uint32_t *at, cap_at;
    uint64_t tape_cells;
    uint32_t tape_slots;
    uint32_t features;          /* MPR__MESH_EV_* (the backend's tuning `mesh`) */
    char msg[512];
} mpr__gp_mesh_ctx;

static void *mpr__gp_mesh_new(const mpr__gp_mesh_dev *dev, mpr_backend *be, const mpr__tape *root) {
    mpr__gp_mesh_ctx *c = mpr__calloc(1, sizeof *c);
    if (!c) return NULL;
    c->dev = dev;
    c->be = be;
    c->features = dev->features(be);
    c->n_consts = root->n_consts;
    c->consts = root->consts;
    c->root_slots = root->n_slots > 3 ? root->n_slots : 3;
    c->map = mpr__malloc(c->root_slots * sizeof *c->map);
    c->stamp = mpr__calloc(c->root_slots, sizeof *c->stamp);
    if (!c->map || !c->stamp) {
        mpr__free(c->map); mpr__free(c->stamp); mpr__free(c);
        return NULL;
    }
    return c;
}

static void mpr__gp_mesh_free(void *ctx) {
    mpr__gp_mesh_ctx *c = ctx;
    if (!c) return;
    if (c->d) c->dev->close(c->d);
    mpr__free(c->map); mpr__free(c->stamp); mpr__free(c->at); mpr__free(c);
}

static const char *mpr__gp_mesh_errmsg(void *ctx) {
    mpr__gp_mesh_ctx *c = ctx;
    return c && c->msg[0] ? c->msg : NULL;
}

static mpr_status mpr__gp_mesh_fail(mpr__gp_mesh_ctx *c, mpr_status st, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;
static mpr_status mpr__gp_mesh_fail(mpr__gp_mesh_ctx *c, mpr_status st, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(c->msg, sizeof c->msg, fmt, ap);
    va_end(ap);
    return st;
}

static inline uint64_t mpr__gp_mesh_align(uint64_t x) { return (x + 255u) & ~(uint64_t)255u; }

/* Slot s of the tape being written, renumbered densely in order of first
 * use (x, y, z keep 0..2). */
static inline uint32_t mpr__gp_mesh_slot(mpr__gp_mesh_ctx *c, uint32_t s, uint32_t *next) {
    if (s >= c->root_slots) return UINT32_MAX;
    if (c->stamp[s] != c->gen) {
        c->stamp[s] = c->gen;
        c->map[s] = s < 3 ? s : (*next)++;
    }
    return c->map[s];
}

/* Writes tape t at cells[0 ..] (header, then clauses); returns the slots
 * it uses, or 0 when it does not fit the device format. */
static uint32_t mpr__gp_mesh_put_tape(mpr__gp_mesh_ctx *c, const mpr__tape *t, uint32_t *cells) {
    if (++c->gen == 0) {
        memset(c->stamp, 0, c->root_slots * sizeof *c->stamp);
        c->gen = 1;
    }
    uint32_t next = 3;
    for (uint32_t s = 0; s < 3; s++) mpr__gp_mesh_slot(c, s, &next);
    for (uint32_t i = 0; i < t->n_clauses; i++) {
        const mpr__clause *cl = &t->clauses[i];
        uint32_t a = cl->a, b = 0;
        if (cl->flags & MPR__ARG_A_CONST) { if (a > 0xffffu) return 0; }
        else if ((a = mpr__gp_mesh_slot(c, a, &next)) > 0xffffu) return 0;
        if (mpr__op_arity(cl->op) == 2) {
            b = cl->b;
            if (cl->flags & MPR__ARG_B_CONST) { if (b > 0xffffu) return 0; }
            else if ((b = mpr__gp_mesh_slot(c, b, &next)) > 0xffffu) return 0;
        }
        const uint32_t o = mpr__gp_mesh_slot(c, cl->out, &next);
        if (o > 0xffffu) return 0;
        cells[2 + 2 * i] = (uint32_t)cl->op | (uint32_t)cl->flags << 8 | o << 16;
        cells[3 + 2 * i] = a | b << 16;
    }
    uint32_t out;
    if (t->out_is_const) {
        if (t->out > 0xffffu) return 0;
        out = t->out | MPR__GP_OUT_CONST;
    } else {
        out = mpr__gp_mesh_slot(c, t->out, &next);
    }
    if (next > 0x7fffu || (out & 0x7fffffffu) > 0xffffu) return 0;
    cells[0] = t->n_clauses;
    cells[1] = out | next << 16;
    return next;
}

/* One launch: the points of p (mode MPR__GP_MESH_*; x: the crossings'
 * refinement data in mode crossings; bx: the boxes in mode intervals,
 * where p has only its blocks = nodes, tapes and first). */
static mpr_status mpr__gp_mesh_batch(mpr__gp_mesh_ctx *c, const mpr__mesh_points *p, const mpr__mesh_crossings *x,
                                     const mpr__mesh_boxes *bx, uint32_t mode) {
    const uint32_t n = p->first[p->n_blocks];
    if (!n) return MPR_OK;
    c->msg[0] = 0;
    if (!c->opened) {
        c->opened = 1;
        if (c->n_consts > 0x10000u)
            return mpr__gp_mesh_fail(c, MPR_ERR_UNSUPPORTED, "%s: tapes of more than 65536 constants "
                                     "do not fit the device tape format", mpr_backend_name(c->be));
        if (!(c->d = c->dev->open(c->be)))
            return mpr__gp_mesh_fail(c, MPR_ERR_NOMEM, "out of memory for the mesher's device state");
    }
    if (!c->d) return mpr__gp_mesh_fail(c, MPR_ERR_NOMEM, "out of memory for the mesher's device state");
    /* The tapes of the last call stay where they are (stage and device)
     * when this call has the same ones. */
    const int reuse = p->tapes_gen != 0 && c->tapes_ok && c->tapes_gen == p->tapes_gen;
    c->tapes_ok = 0;
    if (!reuse) {
        uint64_t cells = 0;
        for (uint32_t k = 0; k < p->n_blocks; k++) cells += 1u + p->tapes[k].n_clauses;
        c->tape_cells = cells;
    }
    /* The layout (gp-format.h). */
    mpr__gp_mesh_params M;
    memset(&M, 0, sizeof M);
    const uint32_t unit = MPR__GP_MESH_SLOT_UNIT(mode);
    M.off_consts = 0;
    M.off_tapes = mpr__gp_mesh_align((uint64_t)(c->n_consts ? c->n_consts : 1) * 4u);
    M.off_tape_of = mpr__gp_mesh_align(M.off_tapes + c->tape_cells * 8u);
    M.off_xyz = mpr__gp_mesh_align(M.off_tape_of + (uint64_t)n * 4u);
    M.off_aux = mpr__gp_mesh_align(M.off_xyz + (uint64_t)n * 12u);
    const uint64_t aux_bytes = mode == MPR__GP_MESH_CROSSINGS ? (uint64_t)n * 24u
                               : mode == MPR__GP_MESH_INTERVALS ? (uint64_t)n * 16u : 0u;
    uint64_t nch = 0;
    if (mode == MPR__GP_MESH_INTERVALS)
        for (uint32_t k = 0; k < p->n_blocks; k++) nch += (uint64_t)p->tapes[k].n_clauses * 64u;
    M.off_out = mpr__gp_mesh_align(M.off_aux + aux_bytes);
    M.off_ch = mpr__gp_mesh_align(M.off_out + (uint64_t)n * MPR__GP_MESH_OUT_UNIT(mode));
    M.off_scratch = mpr__gp_mesh_align(M.off_ch + nch);
    M.n_points = n;
    M.mode = mode;
    if (M.off_scratch > SIZE_MAX / 2)
        return mpr__gp_mesh_fail(c, MPR_ERR_LIMIT, "a batch of %u points is too large", n);
    uint8_t *buf = c->dev->stage(c->d, (size_t)M.off_scratch, reuse ? (size_t)M.off_tape_of : 0u, c->msg,
                                 sizeof c->msg);
    if (!buf) return MPR_ERR_NOMEM;
    uint32_t *tcells = (uint32_t *)(buf + M.off_tapes);
    uint32_t *tape_of = (uint32_t *)(buf + M.off_tape_of);
    float *xyz = (float *)(buf + M.off_xyz);
    if (!reuse) {
        if (c->cap_at < p->n_blocks) {
            uint32_t *na = mpr__realloc(c->at, (size_t)p->n_blocks * sizeof *na);
            if (!na) return mpr__gp_mesh_fail(c, MPR_ERR_NOMEM, "out of memory for a mesh batch");
            c->at = na;
            c->cap_at = p->n_blocks;
        }
        if (c->n_consts) memcpy(buf, c->consts, (size_t)c->n_consts * 4u);
        uint32_t at = 0, nslots = 3;
        for (uint32_t k = 0; k < p->n_blocks; k++) {
            const uint32_t ns = mpr__gp_mesh_put_tape(c, &p->tapes[k], tcells + 2 * (size_t)at);
            if (!ns)
                return mpr__gp_mesh_fail(c, MPR_ERR_UNSUPPORTED, "%s: a tape with %u slots does not fit the "
                                         "device tape format (16-bit slot numbers)", mpr_backend_name(c->be),
                                         p->tapes[k].n_slots);
            if (ns > nslots) nslots = ns;
            c->at[k] = at;
            at += 1u + p->tapes[k].n_clauses;
        }
        c->tape_slots = nslots;
    }
    const uint32_t nslots = c->tape_slots;
    for (uint32_t k = 0; k < p->n_blocks; k++)
        for (uint32_t i = p->first[k]; i < p->first[k + 1]; i++) tape_of[i] = c->at[k];
    if (mode == MPR__GP_MESH_INTERVALS) {
        float *hi = (float *)(buf + M.off_aux);
        uint32_t *place = (uint32_t *)(hi + 3 * (size_t)n);
        uint64_t c0 = 0;
        for (uint32_t k = 0; k < p->n_blocks; k++) {
            for (uint32_t i = p->first[k]; i < p->first[k + 1]; i++) {
                xyz[i] = bx->x[i].lo; xyz[n + i] = bx->y[i].lo; xyz[2 * (size_t)n + i] = bx->z[i].lo;
                hi[i] = bx->x[i].hi; hi[n + i] = bx->y[i].hi; hi[2 * (size_t)n + i] = bx->z[i].hi;
                place[i] = (uint32_t)(c0 * 64u) + (i - p->first[k]);
            }
            c0 += p->tapes[k].n_clauses;
        }
        if (nch > UINT32_MAX)
            return mpr__gp_mesh_fail(c, MPR_ERR_LIMIT, "a batch of %u boxes is too large", n);
    } else {
        memcpy(xyz, p->x, (size_t)n * 4u);
        memcpy(xyz + n, p->y, (size_t)n * 4u);
        memcpy(xyz + 2 * (size_t)n, p->z, (size_t)n * 4u);
    }
    if (mode == MPR__GP_MESH_CROSSINGS) {
        float *aux = (float *)(buf + M.off_aux);
        memcpy(aux, x->p0, (size_t)n * 4u);
        memcpy(aux + n, x->p1, (size_t)n * 4u);
        memcpy(aux + 2 * (size_t)n, x->t, (size_t)n * 4u);
        memcpy(aux + 3 * (size_t)n, x->f0, (size_t)n * 4u);
        memcpy(aux + 4 * (size_t)n, x->f1, (size_t)n * 4u);
        uint32_t *meta = (uint32_t *)(aux + 5 * (size_t)n);
        for (uint32_t i = 0; i < n; i++) meta[i] = (uint32_t)x->axis[i] | (uint32_t)x->steps[i] << 8;
    }
    /* The launch: enough threads for the points, as many as the device
     * runs at once at most, and no more than the scratch allows. */
    uint64_t nt = ((uint64_t)n + MPR__GP_MESH_GROUP - 1) / MPR__GP_MESH_GROUP * MPR__GP_MESH_GROUP;
    uint64_t most = c->dev->max_threads(c->d);
    if (nt > most) nt = most;
    uint64_t fit = MPR__GP_MESH_SCRATCH / ((uint64_t)nslots * unit);
    if (nt > fit) nt = fit;
    nt = nt / MPR__GP_MESH_GROUP * MPR__GP_MESH_GROUP;
    if (nt < MPR__GP_MESH_GROUP) nt = MPR__GP_MESH_GROUP;
    M.stride = (uint32_t)nt;
    M.nslots = nslots;
    const uint64_t dev_bytes = M.off_scratch + (uint64_t)nslots * unit * nt;
    mpr_status st = c->dev->run(c->d, reuse ? (size_t)M.off_tape_of : 0u, (size_t)M.off_out, dev_bytes, &M,
                                (uint32_t)(nt / MPR__GP_MESH_GROUP), MPR__GP_MESH_GROUP, c->msg, sizeof c->msg);
    if (st != MPR_OK) return st;
    c->tapes_ok = 1;
    c->tapes_gen = p->tapes_gen;
    const float *out = (const float *)(buf + M.off_out);
    if (mode == MPR__GP_MESH_VALUES) {
        memcpy(p->values, out, (size_t)n * 4u);
    } else if (mode == MPR__GP_MESH_INTERVALS) {
        for (uint32_t i = 0; i < n; i++) { bx->out[i].lo = out[2 * (size_t)i]; bx->out[i].hi = out[2 * (size_t)i + 1]; }
        memcpy(bx->choices, buf + M.off_ch, (size_t)nch);
    } else {
        const uint32_t u = mode == MPR__GP_MESH_CROSSINGS ? 8u : 4u;
        for (uint32_t i = 0; i < n; i++) {
            const float *o = out + (size_t)u * i;
            p->values[i] = o[0];
            p->grad[3 * (size_t)i] = o[1];
            p->grad[3 * (size_t)i + 1] = o[2];
            p->grad[3 * (size_t)i + 2] = o[3];
            if (u == 8u) { x->fx[i] = o[4]; x->fy[i] = o[5]; x->fz[i] = o[6]; }
        }
    }
    return MPR_OK;
}

static mpr_status mpr__gp_mesh_values(void *ctx, const mpr__mesh_points *p) {
    return mpr__gp_mesh_batch(ctx, p, NULL, NULL, MPR__GP_MESH_VALUES);
}

static mpr_status mpr__gp_mesh_derivs(void *ctx, const mpr__mesh_points *p) {
    return mpr__gp_mesh_batch(ctx, p, NULL, NULL, MPR__GP_MESH_DERIVS);
}

static mpr_status mpr__gp_mesh_crossings(void *ctx, const mpr__mesh_crossings *x) {
    return mpr__gp_mesh_batch(ctx, &x->pts, x, NULL, MPR__GP_MESH_CROSSINGS);
}

static mpr_status mpr__gp_mesh_intervals(void *ctx, const mpr__mesh_boxes *b) {
    const mpr__mesh_points p = {b->n_nodes, 0, b->tapes, b->first, NULL, NULL, NULL, NULL, NULL};
    return mpr__gp_mesh_batch(ctx, &p, NULL, b, MPR__GP_MESH_INTERVALS);
}

static uint32_t mpr__gp_mesh_features(void *ctx) {
    const mpr__gp_mesh_ctx *c = ctx;
    return c->features;
}

/* Blocks a batch holds at most: half a 64^3 tile's leaf blocks (the
 * octree flushes at the end of every tile anyway); a worker's host
 * arrays for it take about 45 MB. */
#define MPR__GP_MESH_BATCH 2048u

/* Each backend's evaluator: the same functions on its device steps. */
#define MPR__GP_MESH_EVALUATOR(backend, dev)                                          \
    static void *mpr__gp_mesh_new_##backend(mpr_backend *be, const mpr__tape *root) {  \
        return mpr__gp_mesh_new(&dev, be, root);                                       \
    }                                                                                  \
    const mpr__mesh_evaluator mpr__##backend##_mesh_evaluator = {                      \
        .name = #backend,                                                              \
        .batch_blocks = MPR__GP_MESH_BATCH,                                            \
        .ctx_new = mpr__gp_mesh_new_##backend,                                         \
        .ctx_free = mpr__gp_mesh_free,                                                 \
        .values = mpr__gp_mesh_values,                                                 \
        .derivs = mpr__gp_mesh_derivs,                                                 \
        .crossings = mpr__gp_mesh_crossings,                                           \
        .intervals = mpr__gp_mesh_intervals,                                           \
        .features = mpr__gp_mesh_features,                                             \
        .surface = NULL,                                                               \
        .errmsg = mpr__gp_mesh_errmsg,                                                 \
    };
#ifdef MPR_HAVE_CUDA
MPR__GP_MESH_EVALUATOR(cuda, mpr__cuda_mesh_dev)
#endif
#ifdef MPR_HAVE_OPENCL
MPR__GP_MESH_EVALUATOR(opencl, mpr__opencl_gp_mesh_dev)
#endif

#endif /* MPR_HAVE_CUDA || MPR_HAVE_OPENCL */
