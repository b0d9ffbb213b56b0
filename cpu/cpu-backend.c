/*
 * cpu-backend.c - the CPU backend: the paper's hierarchy on threads.
 *
 * 2D: root tiles -> interval -> filled / empty / ambiguous; an ambiguous
 * tile gets a shortened tape and splits into subtiles, evaluated the same
 * way with it, all of a tile's subtiles in one interval batch; an
 * ambiguous tile of the last level is evaluated per pixel (at most 64
 * lanes at once) with its own shortened tape. The edges of the levels are
 * the paper's 64 -> 8 for small views and deeper for large ones
 * (mpr__levels_auto), or pinned by the tuning tiles2d.
 *
 * 3D: columns of 64x64 pixels; in each, 64^3 tiles from the viewer down
 * (a column's root tiles in one interval batch), split 64 -> 16 -> 4 ->
 * voxels, nearest sub-tiles first. A tile whose pixels all already hold a
 * depth at or above its top layer is culled; a filled tile writes its top
 * face. The first depth a pixel receives is final (tiles are visited in
 * decreasing z for every pixel). In the float modes the tapes carry sign
 * demand whatever the outputs; normals come from a value tape of the root
 * or level-1 tile, for up to 64 hits at once (job->vnorm); in f64 mode
 * from the shortest (value) tape valid at the hit, right then.
 *
 * Threads take root tiles (2D) or columns (3D) from a shared atomic
 * counter. Every thread allocates its scratch once per render.
 */
#include "config.h"
#include "backend/backend.h"
#include "core/eval.h"
#include "cpu-sample.h"

#include <pthread.h>
#include <stdio.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#define MPR__MAX_LEVELS 4
/* Longest tape whose 2D batches list their live clauses (64 lists of it
 * a level and worker). */
#define MPR__LISTS_MAX 16384u
/* ... and the shortest: below, most of a short tape's clauses are live in
 * every child and one dense walk each costs less (bench/RESULTS.md). */
#define MPR__LISTS_MIN 64u
/* Tapes shorter than this are not shortened (tuning keep). */
#define MPR__KEEP 16u
/* The most scratch (bytes, all workers) a backend keeps between renders. */
#define MPR__KEEP_SCRATCH ((size_t)256 << 20)

/* The 2D hierarchy: tile edges, largest (the root tiles) first; the
 * ambiguous tiles of the last level are evaluated per pixel. */
typedef struct mpr__levels2d {
    unsigned n;                  /* 0: chosen per render (mpr__levels_auto) */
    uint32_t size[MPR__MAX_LEVELS];
} mpr__levels2d;

typedef struct mpr__cpu_ctx {
    unsigned default_threads;
    mpr__levels2d lv2;           /* tuning tiles2d */
    uint32_t keep;               /* tuning keep */
    int split;                   /* tuning split (mpr__top_2d), default 1 */
    struct mpr__worker *ws;      /* the last render's workers and their scratch */
    unsigned nws;
    /* The sign demand of the last tape rendered (mpr__tape_demand), kept
     * for the next render of the same tape object (its serial). */
    uint64_t dem_serial;         /* 0: none kept */
    uint8_t *dem_dk;
    float *dem_dt;
} mpr__cpu_ctx;

/* 2D renders with few root tiles for their threads (mpr__top_2d): an
 * ambiguous root tile's state that its children's subtrees read, shared
 * by the workers (read only once they start). */
typedef struct mpr__top {
    mpr__tape tape;              /* its shortened tape (clauses in cl) */
    mpr__clause *cl;
    uint8_t *dk;                 /* its sign demand, or NULL */
    float *dt;
    uint8_t *ch;                 /* its children's choices (stride MPR__BATCH) */
    uint32_t *lists;             /* the clauses each child keeps, or NULL */
    uint32_t counts[MPR__BATCH];
} mpr__top;

/* One task of such a render: child q of root tile `top`, ambiguous. */
typedef struct mpr__toptask {
    uint32_t top, q, i0, i1, j0, j1;
} mpr__toptask;

/* What every worker of one render shares. */
typedef struct mpr__job {
    const mpr__tape *root;
    const mpr__xform *xf;
    const mpr_view *view;
    const mpr_render_params *params;
    int is3d, sound, brute, f64;
    uint32_t w, h, d;
    uint32_t tiles_x, tiles_y, tiles_z;
    mpr__levels2d lv2;           /* 2D: the hierarchy of this render */
    uint32_t keep;               /* tapes shorter than this are not shortened */
    float *xs, *ys, *zs;         /* per-axis sample coordinates (identity) */
    mpr__cpu_proj proj;          /* per-axis products of a projective view */
    const mpr__cpu_proj *pj;     /* &proj when built, else NULL */
    int signs;                   /* sign demand (masks and first hits) */
    int vnorm;                   /* 3D normals with sign demand: from each root
                                    tile's value tape (mpr__column_3d) */
    uint64_t serial;             /* the tape object's (mpr_tape.serial) */
    uint8_t *root_dk;            /* the root tape's sign demand (mpr__tape_demand) */
    float *root_dt;
    atomic_uint next;            /* next root tile / column */
    uint32_t ntasks;
    uint32_t chunk;              /* 2D: root tiles per task */
    int split;                   /* 2D: the tasks are level-1 tiles (mpr__top_2d) */
    mpr__top *top;               /* split: per root tile */
    mpr__toptask *tt;            /* split: the tasks */
    uint32_t ntop;
    /* outputs */
    uint8_t *mask; size_t mask_stride;
    uint32_t *height;            /* 3D: z index + 1, 0 = empty */
    float *normals;              /* 3D: 3 floats per pixel, or NULL */
    atomic_int failed;
} mpr__job;

/* Per-thread scratch and counters. */
typedef struct mpr__worker {
    uint8_t *blk;                /* the scratch below, one block (mpr__worker_carve) */
    size_t blk_cap;
    mpr__job *job;
    unsigned index;              /* 0 .. threads - 1 (mpr_trace_tile.worker) */
    mpr__iv *iv;
    uint8_t *choices;
    mpr__clause *tapebuf[MPR__MAX_LEVELS];
    mpr__tape tapes[MPR__MAX_LEVELS];
    mpr__shorten_scratch sh;
    uint8_t *dk[MPR__MAX_LEVELS];        /* sign demand of tapes[l] (job->signs) */
    float *dt[MPR__MAX_LEVELS];
    const uint8_t *dkv[MPR__MAX_LEVELS]; /* the one tapes[l] uses: dk[l], or its
                                            parent's when it was not shortened */
    const float *dtv[MPR__MAX_LEVELS];
    uint32_t *lists[MPR__MAX_LEVELS];    /* 2D batches: the clauses each child keeps */
    uint32_t counts[MPR__MAX_LEVELS][MPR__BATCH];
    uint64_t *need;                      /* n_slots words (mpr__tape_live_batch) */
    float *slots;                /* n_slots * MPR__BATCH */
    mpr__dv *dv;
    float px[MPR__BATCH], py[MPR__BATCH], pz[MPR__BATCH], out[MPR__BATCH];
    /* f64 mode */
    double *slots_d;
    mpr__ivd *ivd;
    mpr__dvd *dvd;
    double dx[MPR__BATCH], dy[MPR__BATCH], dz[MPR__BATCH], dout[MPR__BATCH];
    uint8_t inside[MPR__BATCH];
    /* batched subtile intervals (2D, float modes) */
    float *ivb;                  /* n_slots * 2 * MPR__BATCH (bounds as arrays) */
    float *dvb;                  /* 3D normals: n_slots * 4 * MPR__BATCH (derivative batch) */
    mpr__dv nseed[4][MPR__BATCH];        /* its x, y, z seeds and results */
    uint8_t *rchoices;           /* root tiles' choices while their subtiles run */
    uint8_t *lchoices[MPR__MAX_LEVELS];  /* each level's batch choices */
    mpr__iv bx[MPR__BATCH], by[MPR__BATCH], bz[MPR__BATCH];
    /* job->vnorm: value tapes of the current root tile (0) and level-1
     * tile (1), their batches' value choices, the one the hits so far
     * take (vcur) and those hits, waiting for their normals. */
    mpr__tape vtape[2];
    mpr__clause *vbuf[2];
    uint8_t *vchoices[2];
    const mpr__tape *vcur;
    const uint8_t *vpend;        /* vcur (level 1) still to shorten from these choices */
    int v1;                      /* this root tile's level-1 tiles get value tapes */
    uint32_t nhits, hits[MPR__BATCH][3];
    mpr_stats st;
} mpr__worker;

static unsigned mpr__ncpu(void) {
    long n = sysconf(_SC_NPROCESSORS_ONLN);
    return n > 0 ? (unsigned)n : 1u;
}

/* A 2D hierarchy "E0/E1/.../En" (tuning tiles2d): 1 to MPR__MAX_LEVELS
 * edges, each a multiple of the next and at most 8 times it (a tile's
 * children, at most 64, are one interval batch), the last at most 8 (its
 * pixels are one point batch); "auto" or "0": chosen per render. */
static int mpr__parse_levels(const char *s, size_t len, mpr__levels2d *lv, char *err, size_t errn) {
    memset(lv, 0, sizeof *lv);
    if ((len == 4 && !strncmp(s, "auto", 4)) || (len == 1 && s[0] == '0')) return 0;
    const char *e = s + len;
    while (s < e) {
        if (lv->n == MPR__MAX_LEVELS) { snprintf(err, errn, "tiles2d has at most %d levels", MPR__MAX_LEVELS); return -1; }
        unsigned long v = 0;
        const char *d = s;
        while (s < e && *s >= '0' && *s <= '9' && v < 100000) v = v * 10 + (unsigned long)(*s++ - '0');
        if (s == d || v == 0 || v > 65536 || (s < e && *s != '/')) {
            snprintf(err, errn, "tiles2d is 'auto' or edges such as 256/64/8");
            return -1;
        }
        if (s < e && ++s == e) { snprintf(err, errn, "tiles2d ends with '/'"); return -1; }
        if (lv->n && (lv->size[lv->n - 1] <= v || lv->size[lv->n - 1] % v || lv->size[lv->n - 1] / v > 8)) {
            snprintf(err, errn, "tiles2d: %lu after %u: each edge divides the one before, at most 8 times smaller",
                     v, lv->size[lv->n - 1]);
            return -1;
        }
        lv->size[lv->n++] = (uint32_t)v;
    }
    if (!lv->n || lv->size[lv->n - 1] > 8) { snprintf(err, errn, "tiles2d: the last edge is at most 8"); return -1; }
    return 0;
}

/* CPU tuning: "key=value,...": tiles2d, keep, split. */
static int mpr__cpu_parse_tuning(mpr__cpu_ctx *c, const char *s, char *err, size_t errn) {
    if (!s) return 0;
    while (*s) {
        const char *eq = strchr(s, '='), *end = strchr(s, ',');
        if (!end) end = s + strlen(s);
        if (!eq || eq > end) { snprintf(err, errn, "'%.*s' has no value", (int)(end - s), s); return -1; }
        if ((size_t)(eq - s) == 7 && !strncmp(s, "tiles2d", 7)) {
            if (mpr__parse_levels(eq + 1, (size_t)(end - eq - 1), &c->lv2, err, errn)) return -1;
        } else if ((size_t)(eq - s) == 4 && !strncmp(s, "keep", 4)) {
            char *e = NULL;
            unsigned long v = strtoul(eq + 1, &e, 10);
            if (e == eq + 1 || e != end || v > 1000000) {
                snprintf(err, errn, "keep is a clause count, 0 .. 1000000");
                return -1;
            }
            c->keep = (uint32_t)v;
        } else if ((size_t)(eq - s) == 5 && !strncmp(s, "split", 5)) {
            if (end - eq != 2 || (eq[1] != '0' && eq[1] != '1')) {
                snprintf(err, errn, "split is 0 or 1");
                return -1;
            }
            c->split = eq[1] == '1';
        } else {
            snprintf(err, errn, "unknown setting '%.*s'", (int)(eq - s), s);
            return -1;
        }
        s = *end ? end + 1 : end;
    }
    return 0;
}

static mpr_status mpr__cpu_init(mpr_backend *be, const mpr_backend_options *opts) {
    mpr__cpu_ctx *c = mpr__calloc(1, sizeof *c);
    if (!c) return mpr__be_fail(be, MPR_ERR_NOMEM, "out of memory");
    char err[160];
    c->default_threads = opts->threads ? opts->threads : mpr__ncpu();
    c->keep = MPR__KEEP;
    c->split = 1;
    if (mpr__cpu_parse_tuning(c, opts->tuning, err, sizeof err)) {
        mpr__free(c);
        return mpr__be_fail(be, MPR_ERR_INVALID, "tuning '%s': %s", opts->tuning, err);
    }
    be->ctx = c;
    snprintf(be->device, sizeof be->device, "CPU, %u thread%s", c->default_threads,
             c->default_threads == 1 ? "" : "s");
    return MPR_OK;
}

static void mpr__cpu_caps(mpr_backend *be, mpr_backend_caps *caps) {
    caps->precisions |= 1u << MPR_PRECISION_F64;
    caps->features |= MPR_CAP_TRACE;
    caps->parallelism = ((mpr__cpu_ctx *)be->ctx)->default_threads;
}

static void mpr__worker_release(mpr__worker *w);

/* Frees the workers' scratch the backend holds between renders. */
static void mpr__cpu_workers_release(mpr__cpu_ctx *c) {
    for (unsigned i = 0; i < c->nws; i++) mpr__worker_release(&c->ws[i]);
    mpr__free(c->ws);
    c->ws = NULL;
    c->nws = 0;
}

static void mpr__cpu_dem_release(mpr__cpu_ctx *c) {
    mpr__free(c->dem_dk); mpr__free(c->dem_dt);
    c->dem_dk = NULL; c->dem_dt = NULL; c->dem_serial = 0;
}

static void mpr__cpu_free(mpr_backend *be) {
    if (be->ctx) { mpr__cpu_workers_release(be->ctx); mpr__cpu_dem_release(be->ctx); }
    mpr__free(be->ctx);
    be->ctx = NULL;
}

/* A worker's scratch is one block, carved by mpr__worker_carve; the
 * backend keeps the blocks of its last render's workers (mpr__cpu_ctx),
 * so that renders after the first allocate nothing and touch no new pages
 * (at prospero 1024^2 on 2 threads: 359 page faults a frame before, and
 * 0.84x the CPU time without them; bench/RESULTS.md). The sub-buffers
 * start 64 bytes apart. */
static size_t mpr__worker_carve(mpr__worker *w, const mpr__job *job, uint8_t *base) {
    const mpr__tape *t = job->root;
    const size_t ns = t->n_slots, nc = t->n_clauses ? t->n_clauses : 1;
    size_t off = 0;
#define MPR__CARVE(ptr, bytes)                                                     \
    do {                                                                           \
        off = (off + 63u) & ~(size_t)63u;                                          \
        if (base) (ptr) = (void *)(base + off);                                    \
        off += (bytes);                                                            \
    } while (0)
    MPR__CARVE(w->iv, ns * sizeof *w->iv);
    MPR__CARVE(w->choices, nc);
    MPR__CARVE(w->slots, ns * MPR__BATCH * sizeof *w->slots);
    MPR__CARVE(w->dv, ns * sizeof *w->dv);
    MPR__CARVE(w->ivb, ns * 2 * MPR__BATCH * sizeof *w->ivb);
    MPR__CARVE(w->rchoices, nc * MPR__BATCH);
    if (!job->f64)
        for (int l = 0; l < MPR__MAX_LEVELS; l++) MPR__CARVE(w->lchoices[l], nc * MPR__BATCH);
    if (!job->is3d && job->signs && nc <= MPR__LISTS_MAX) {
        for (int l = 0; l < MPR__MAX_LEVELS; l++) MPR__CARVE(w->lists[l], nc * MPR__BATCH * sizeof(uint32_t));
        MPR__CARVE(w->need, ns * sizeof(uint64_t));
    }
    if (job->is3d && !job->f64 && job->normals) MPR__CARVE(w->dvb, ns * 4 * MPR__BATCH * sizeof *w->dvb);
    if (job->vnorm)
        for (int l = 0; l < 2; l++) {
            MPR__CARVE(w->vbuf[l], nc * sizeof(mpr__clause));
            MPR__CARVE(w->vchoices[l], nc * MPR__BATCH);
        }
    if (job->signs)
        for (int l = 0; l < MPR__MAX_LEVELS; l++) {
            MPR__CARVE(w->dk[l], nc);
            MPR__CARVE(w->dt[l], nc * sizeof(float));
        }
    if (job->f64) {
        MPR__CARVE(w->slots_d, ns * MPR__BATCH * sizeof *w->slots_d);
        MPR__CARVE(w->ivd, ns * sizeof *w->ivd);
        MPR__CARVE(w->dvd, ns * sizeof *w->dvd);
    }
    for (int l = 0; l < MPR__MAX_LEVELS; l++) MPR__CARVE(w->tapebuf[l], nc * sizeof(mpr__clause));
#undef MPR__CARVE
    return off;
}

/* Sets up worker `index` of `job` in w, reusing the block and shortening
 * scratch w already holds when they are large enough. */
static int mpr__worker_init(mpr__worker *w, mpr__job *job, unsigned index) {
    uint8_t *blk = w->blk;
    size_t cap = w->blk_cap;
    mpr__shorten_scratch sh = w->sh;
    memset(w, 0, sizeof *w);
    w->sh = sh;
    w->job = job;
    w->index = index;
    size_t need = mpr__worker_carve(w, job, NULL);
    if (cap < need) {
        mpr__free(blk);
        if (!(blk = mpr__malloc(need))) return -1;     /* (w->blk stays NULL) */
        cap = need;
    }
    w->blk = blk;
    w->blk_cap = cap;
    mpr__worker_carve(w, job, blk);
    if (mpr__shorten_scratch_reserve(&w->sh, job->root->n_slots) != 0) return -1;
    return 0;
}

static void mpr__worker_release(mpr__worker *w) {
    mpr__free(w->blk);
    w->blk = NULL;
    w->blk_cap = 0;
    mpr__shorten_scratch_release(&w->sh);
}

/* Model point of sample (i, j, k); k ignored in 2D. */
static inline void mpr__sample(const mpr__job *job, uint32_t i, uint32_t j, uint32_t k,
                               float *x, float *y, float *z) {
    if (job->xf->identity) {
        *x = job->xs[i]; *y = job->ys[j]; *z = job->is3d ? job->zs[k] : job->zs[0];
        return;
    }
    float p[3];
    double sz = job->is3d ? mpr__world(job->xf, 2, k) : job->xf->z2d;
    mpr__point(job->xf, mpr__world(job->xf, 0, i), mpr__world(job->xf, 1, j), sz, p);
    *x = p[0]; *y = p[1]; *z = p[2];
}

/* Model point of a sample in double (f64 mode: never rounded to float). */
static inline void mpr__sample_d(const mpr__job *job, uint32_t i, uint32_t j, uint32_t k,
                                 double *x, double *y, double *z) {
    const mpr__xform *xf = job->xf;
    double p[3];
    mpr__point_d(xf, mpr__world(xf, 0, i), mpr__world(xf, 1, j),
                 job->is3d ? mpr__world(xf, 2, k) : xf->z2d, p);
    *x = p[0]; *y = p[1]; *z = p[2];
}

/* The f64 twin of mpr__box: exact for the identity; under a projective
 * matrix the hull of the corners, widened for the rounding of interior
 * points (a few ulps of double). */
static void mpr__box_d(const mpr__job *job, uint32_t i0, uint32_t i1, uint32_t j0, uint32_t j1,
                       uint32_t k0, uint32_t k1, mpr__ivd *box) {
    const mpr__xform *xf = job->xf;
    double s0[3] = {mpr__world(xf, 0, i0), mpr__world(xf, 1, j0), job->is3d ? mpr__world(xf, 2, k0) : xf->z2d};
    double s1[3] = {mpr__world(xf, 0, i1), mpr__world(xf, 1, j1), job->is3d ? mpr__world(xf, 2, k1) : xf->z2d};
    if (xf->identity) {
        for (int a = 0; a < 3; a++) box[a] = mpr__d_iv_make(s0[a], s1[a]);
        return;
    }
    double lo[3] = {1e308, 1e308, 1e308}, hi[3] = {-1e308, -1e308, -1e308};
    for (int c = 0; c < 8; c++) {
        double q[4];
        mpr__project(xf, (c & 1) ? s1[0] : s0[0], (c & 2) ? s1[1] : s0[1], (c & 4) ? s1[2] : s0[2], q);
        if (!(q[3] > 0.0)) { box[0] = box[1] = box[2] = mpr__d_iv_full(); return; }
        for (int a = 0; a < 3; a++) {
            double v = q[a] / q[3];
            lo[a] = v < lo[a] ? v : lo[a];
            hi[a] = v > hi[a] ? v : hi[a];
        }
    }
    for (int a = 0; a < 3; a++)
        box[a] = mpr__d_iv_make(lo[a] - 1e-13 * (1.0 + fabs(lo[a])), hi[a] + 1e-13 * (1.0 + fabs(hi[a])));
}

/* Interval of a block of samples (inclusive index ranges). */
static inline void mpr__block_iv(const mpr__job *job, uint32_t i0, uint32_t i1, uint32_t j0,
                                 uint32_t j1, uint32_t k0, uint32_t k1, mpr__iv *box) {
    mpr__box(job->xf, !job->is3d, i0, i1, j0, j1, k0, k1, box);
}

/* Records a tile's outcome in the worker's counters and, when the render
 * asked for one, in the trace: the one place every tile of every level
 * passes through, so stats and trace agree by construction. Sample indices
 * are half-open. cls: -1 filled, 1 empty, 0 ambiguous, 2 culled. */
static void mpr__tile_done(mpr__worker *w, int lvl, uint32_t i0, uint32_t i1, uint32_t j0,
                           uint32_t j1, uint32_t k0, uint32_t k1, int cls, uint32_t tape_in,
                           uint32_t tape_out) {
    if (cls == 2) {
        w->st.culled[lvl]++;
    } else {
        w->st.tiles[lvl]++;
        w->st.tape_sum[lvl] += tape_in;
        w->st.interval_clauses += tape_in;
        if (cls < 0) w->st.filled[lvl]++;
        else if (cls > 0) w->st.empty[lvl]++;
        else w->st.ambiguous[lvl]++;
    }
    const mpr_render_params *p = w->job->params;
    if (!p->trace) return;
    mpr_trace_tile tr;
    tr.level = (unsigned)lvl;
    tr.worker = w->index;
    tr.i0 = i0; tr.i1 = i1; tr.j0 = j0; tr.j1 = j1; tr.k0 = k0; tr.k1 = k1;
    tr.result = cls == 2 ? MPR_TILE_CULLED
              : cls < 0 ? MPR_TILE_FILLED : cls > 0 ? MPR_TILE_EMPTY : MPR_TILE_AMBIGUOUS;
    tr.tape_in = tape_in;
    tr.tape_out = tape_out;
    p->trace(&tr, p->trace_user);
}

/* The sign demand of `t` (the root tape or one of this worker's level
 * tapes), NULL without sign demand. */
static inline const uint8_t *mpr__dem_of(const mpr__worker *w, const mpr__tape *t, const float **dt) {
    if (!w->job->signs) { *dt = NULL; return NULL; }
    if (t == w->job->root) { *dt = w->job->root_dt; return w->job->root_dk; }
    int l = (int)(t - w->tapes);
    *dt = w->dtv[l];
    return w->dkv[l];
}

/* Is lvl the last tile level (whose ambiguous tiles are evaluated at
 * their samples)? */
static inline int mpr__last_level(const mpr__worker *w, int lvl) {
    return w->job->is3d ? lvl == 2 : lvl == (int)w->job->lv2.n - 1;
}

/* Shortens `t` with the choices at choices[i * stride] into level lvl,
 * carrying the sign demand of the clauses kept over. A tape shorter than
 * the tuning `keep` is not shortened: level lvl evaluates `t` itself
 * (valid in the parent's region, so in this one), which costs less than
 * shortening where little is left to remove. */
static void mpr__shorten(mpr__worker *w, const mpr__tape *t, const uint8_t *choices,
                         uint32_t stride, int lvl) {
    const float *dt;
    const uint8_t *dk = mpr__dem_of(w, t, &dt);
    if (t->n_clauses < w->job->keep) {
        w->tapes[lvl] = *t;
        w->dkv[lvl] = dk; w->dtv[lvl] = dt;
        return;
    }
    if (!w->job->signs || mpr__last_level(w, lvl)) {
        /* The same clauses; a last level's tape is only evaluated at
         * points, so its sign demand is not carried (a fifth of bear's
         * shortening was that copy). */
        mpr__tape_shorten_strided(t, choices, stride, &w->sh, w->tapebuf[lvl], &w->tapes[lvl]);
        w->dkv[lvl] = NULL; w->dtv[lvl] = NULL;
        return;
    }
    mpr__tape_shorten_demand(t, choices, stride, &w->sh, w->tapebuf[lvl], &w->tapes[lvl], dk, dt,
                             w->dk[lvl], w->dt[lvl]);
    w->dkv[lvl] = w->dk[lvl]; w->dtv[lvl] = w->dt[lvl];
}

/* After a 2D batch of n tiles evaluated with `t` into `choices` (stride
 * cs): the clauses each of their shortenings keeps, all at once,
 * into w->lists[lvl] (1), or nothing (0) where the tiles will not be
 * shortened (mpr__shorten's keep), there is no sign demand or the tape is
 * too long for the lists or too short to gain. */
static int mpr__live_batch(mpr__worker *w, const mpr__tape *t, const uint8_t *choices, uint32_t cs,
                           uint32_t n, int lvl) {
    if (!w->lists[lvl] || t->n_clauses < w->job->keep || t->n_clauses < MPR__LISTS_MIN) return 0;
    mpr__tape_live_batch(t, choices, cs, n, w->need, w->lists[lvl], w->counts[lvl]);
    return 1;
}

/* mpr__shorten for tile q of such a batch, visiting only its live clauses
 * (mpr__live_batch returned 1). */
static void mpr__shorten_live(mpr__worker *w, const mpr__tape *t, const uint8_t *choices, uint32_t cs,
                              uint32_t q, int lvl) {
    const float *dt;
    const uint8_t *dk = mpr__dem_of(w, t, &dt);
    int last = mpr__last_level(w, lvl);     /* (no demand carried: as mpr__shorten) */
    mpr__tape_shorten_live(t, choices + q, cs, &w->sh, w->tapebuf[lvl], &w->tapes[lvl],
                           last ? NULL : dk, last ? NULL : dt, last ? NULL : w->dk[lvl],
                           last ? NULL : w->dt[lvl], w->lists[lvl] + (size_t)q * t->n_clauses,
                           w->counts[lvl][q]);
    w->dkv[lvl] = last ? NULL : w->dk[lvl]; w->dtv[lvl] = last ? NULL : w->dt[lvl];
}

/* Interval-evaluates `t` over the block of samples [i0, i1] x [j0, j1] x
 * [k0, k1] (inclusive) and, when ambiguous, shortens it into level `lvl`.
 * Returns -1 filled, 1 empty, 0 ambiguous (w->tapes[lvl] set). A filled
 * block is also shortened when `want_tape` (3D normals). */
static int mpr__classify(mpr__worker *w, const mpr__tape *t, int lvl, uint32_t i0, uint32_t i1,
                         uint32_t j0, uint32_t j1, uint32_t k0, uint32_t k1, int want_tape) {
    mpr__job *job = w->job;
    int cls;
    if (job->f64) {
        mpr__ivd box[3];
        mpr__box_d(job, i0, i1, j0, j1, k0, k1, box);
        mpr__ivd r = mpr__eval_interval_d(t, w->ivd, box[0], box[1], box[2], w->choices);
        cls = r.hi < 0.0 ? -1 : (r.lo >= 0.0 ? 1 : 0);
    } else if (job->signs) {
        /* A batch of one box: the batch evaluator makes the sign-demand
         * choices (the same intervals as mpr__eval_interval). */
        mpr__iv box[3], r;
        mpr__block_iv(job, i0, i1, j0, j1, k0, k1, box);
        const float *dt;
        const uint8_t *dk = mpr__dem_of(w, t, &dt);
        mpr__eval_interval_batch(t, w->ivb, 1, &box[0], &box[1], &box[2], w->rchoices, &r, job->sound, dk, dt);
        cls = r.hi < 0.0f ? -1 : (r.lo >= 0.0f ? 1 : 0);
    } else {
        mpr__iv box[3];
        mpr__block_iv(job, i0, i1, j0, j1, k0, k1, box);
        mpr__iv r = mpr__eval_interval(t, w->iv, box[0], box[1], box[2], w->choices, job->sound);
        cls = r.hi < 0.0f ? -1 : (r.lo >= 0.0f ? 1 : 0);
    }
    uint32_t out = 0;
    if (cls == 0 || (cls < 0 && want_tape)) {
        if (job->signs && !job->f64) mpr__shorten(w, t, w->rchoices, MPR__BATCH, lvl);
        else mpr__shorten(w, t, w->choices, 1, lvl);
        out = w->tapes[lvl].n_clauses;
    }
    mpr__tile_done(w, lvl, i0, i1 + 1, j0, j1 + 1, k0, job->is3d ? k1 + 1 : 1, cls, t->n_clauses, out);
    return cls;
}

/* Evaluates the n samples whose indices the caller listed in w->px/py/pz
 * order (set by mpr__gather) and writes w->inside[]. */
static void mpr__eval_samples(mpr__worker *w, const mpr__tape *t, uint32_t n) {
    if (w->job->f64) {
        mpr__eval_batch_d(t, w->slots_d, n, w->dx, w->dy, w->dz, w->dout);
        for (uint32_t q = 0; q < n; q++) w->inside[q] = w->dout[q] < 0.0;
    } else {
        mpr__eval_batch(t, w->slots, n, w->px, w->py, w->pz, w->out);
        for (uint32_t q = 0; q < n; q++) w->inside[q] = w->out[q] < 0.0f;
    }
    w->st.points += n;
    w->st.point_clauses += (double)n * t->n_clauses;
}

static inline void mpr__gather(mpr__worker *w, uint32_t n, uint32_t i, uint32_t j, uint32_t k) {
    if (w->job->f64) mpr__sample_d(w->job, i, j, k, &w->dx[n], &w->dy[n], &w->dz[n]);
    else mpr__sample(w->job, i, j, k, &w->px[n], &w->py[n], &w->pz[n]);
}

/* ---- 2D ------------------------------------------------------------ */

static void mpr__fill_rows(mpr__job *job, uint32_t i0, uint32_t i1, uint32_t j0, uint32_t j1,
                           uint8_t v) {
    /* (Rows run upwards in the mask: row j at h - 1 - j.) */
    uint8_t *row = job->mask + (size_t)(job->h - 1 - j0) * job->mask_stride + i0;
    const size_t stride = job->mask_stride, n = i1 - i0;
    if (n == 8) {
        /* The common leaf tile: one 8-byte store a row, not a call. */
        uint64_t v8 = v ? ~(uint64_t)0 : 0;
        for (uint32_t j = j0; j < j1; j++, row -= stride) memcpy(row, &v8, 8);
    } else if (n == 32) {
        /* The next level's tile likewise: one 32-byte store a row. */
        uint8_t v32[32];
        memset(v32, v, sizeof v32);
        for (uint32_t j = j0; j < j1; j++, row -= stride) memcpy(row, v32, sizeof v32);
    } else {
        for (uint32_t j = j0; j < j1; j++, row -= stride) memset(row, v, n);
    }
}

/* Per-pixel evaluation of a block of at most 8x8 pixels. */
static void mpr__pixels_2d(mpr__worker *w, const mpr__tape *t, uint32_t i0, uint32_t i1,
                           uint32_t j0, uint32_t j1) {
    mpr__job *job = w->job;
    uint32_t n = 0;
    if (job->f64) {
        for (uint32_t j = j0; j < j1; j++)
            for (uint32_t i = i0; i < i1; i++, n++) mpr__gather(w, n, i, j, 0);
    } else if (job->xf->identity && i1 - i0 == 8) {
        /* The common leaf, 8 wide, under the identity: the per-axis
         * coordinates (mpr__axes) are the same floats, written into the
         * evaluator's slots and the mask by one vectorised call. */
        mpr__eval_leaf8(t, w->slots, job->xs + i0, job->ys + j0, job->zs[0], j1 - j0,
                        job->mask + (size_t)(job->h - 1 - j0) * job->mask_stride + i0,
                        (ptrdiff_t)job->mask_stride);
        n = (j1 - j0) * 8;
        w->st.points += n;
        w->st.point_clauses += (double)n * t->n_clauses;
        return;
    } else if (job->xf->identity) {
        float z = job->zs[0];
        for (uint32_t j = j0; j < j1; j++) {
            float y = job->ys[j];
            for (uint32_t i = i0; i < i1; i++, n++) { w->px[n] = job->xs[i]; w->py[n] = y; w->pz[n] = z; }
        }
    } else {
        n = (i1 - i0) * (j1 - j0);
        mpr__cpu_sample_block(job->xf, job->pj, 0, i0, i1 - i0, j0, j1 - j0, 0, 1, w->px, w->py, w->pz);
    }
    mpr__eval_samples(w, t, n);
    n = 0;
    for (uint32_t j = j0; j < j1; j++) {
        uint8_t *row = job->mask + (size_t)(job->h - 1 - j) * job->mask_stride;
        for (uint32_t i = i0; i < i1; i++, n++) row[i] = w->inside[n] ? 255 : 0;
    }
}

static void mpr__children_2d(mpr__worker *w, int lvl, uint32_t i0, uint32_t i1, uint32_t j0,
                             uint32_t j1);

/* What follows the class c of the 2D tile [i0, i1) x [j0, j1) of level
 * lvl: a fill, its pixels (the last level) or its children, with its
 * shortened tape w->tapes[lvl] when c is 0. */
static void mpr__tile_2d_class(mpr__worker *w, int lvl, int c, uint32_t i0, uint32_t i1,
                               uint32_t j0, uint32_t j1) {
    mpr__job *job = w->job;
    if (c != 0) mpr__fill_rows(job, i0, i1, j0, j1, c < 0 ? 255 : 0);
    else if ((unsigned)lvl + 1 == job->lv2.n) mpr__pixels_2d(w, &w->tapes[lvl], i0, i1, j0, j1);
    else mpr__children_2d(w, lvl, i0, i1, j0, j1);
}

/* The children of edge ss of the 2D tile [i0, i1) x [j0, j1): their
 * sample ranges into sub (half-open) and their boxes into w->bx, by, bz;
 * returns how many (at most MPR__BATCH). */
static uint32_t mpr__child_boxes_2d(mpr__worker *w, uint32_t i0, uint32_t i1, uint32_t j0, uint32_t j1,
                                    uint32_t ss, uint32_t sub[][4]) {
    const mpr__job *job = w->job;
    uint32_t n = 0, box[MPR__BATCH][6];
    for (uint32_t sj = j0; sj < j1; sj += ss)
        for (uint32_t si = i0; si < i1; si += ss, n++) {
            uint32_t si1 = si + ss < i1 ? si + ss : i1, sj1 = sj + ss < j1 ? sj + ss : j1;
            box[n][0] = si; box[n][1] = si1 - 1; box[n][2] = sj; box[n][3] = sj1 - 1;
            box[n][4] = box[n][5] = 0;
            sub[n][0] = si; sub[n][1] = si1; sub[n][2] = sj; sub[n][3] = sj1;
        }
    if (job->xf->identity) {
        /* mpr__box under the identity, from the per-axis floats (the same
         * roundings of the same doubles). */
        mpr__iv bz = mpr__iv_make(job->zs[0], job->zs[0]);
        for (uint32_t q = 0; q < n; q++) {
            float x0 = job->xs[box[q][0]], x1 = job->xs[box[q][1]];
            float y0 = job->ys[box[q][2]], y1 = job->ys[box[q][3]];
            w->bx[q] = mpr__iv_make(mpr__lmin(x0, x1), mpr__lmax(x0, x1));
            w->by[q] = mpr__iv_make(mpr__lmin(y0, y1), mpr__lmax(y0, y1));
            w->bz[q] = bz;
        }
    } else {
        mpr__cpu_box_batch(job->xf, job->pj, 1, n, (const uint32_t (*)[6])box, w->bx, w->by, w->bz);
    }
    return n;
}

/* The children (level lvl + 1) of an ambiguous tile of level lvl, with
 * its tape w->tapes[lvl]. In the float modes all of them (at most 8 x 8)
 * are interval-evaluated in one batch, into their level's own choices
 * (w->lchoices), which the children's children leave alone. */
static void mpr__children_2d(mpr__worker *w, int lvl, uint32_t i0, uint32_t i1, uint32_t j0,
                             uint32_t j1) {
    mpr__job *job = w->job;
    const mpr__tape *t = &w->tapes[lvl];
    int cl = lvl + 1;
    uint32_t ss = job->lv2.size[cl];
    if (job->f64) {
        for (uint32_t sj = j0; sj < j1; sj += ss)
            for (uint32_t si = i0; si < i1; si += ss) {
                uint32_t si1 = si + ss < i1 ? si + ss : i1, sj1 = sj + ss < j1 ? sj + ss : j1;
                int c = mpr__classify(w, t, cl, si, si1 - 1, sj, sj1 - 1, 0, 0, 0);
                mpr__tile_2d_class(w, cl, c, si, si1, sj, sj1);
            }
        return;
    }
    uint32_t sub[MPR__BATCH][4];
    const uint32_t n = mpr__child_boxes_2d(w, i0, i1, j0, j1, ss, sub);
    mpr__iv res[MPR__BATCH];
    uint8_t *ch = w->lchoices[cl];
    const float *dt;
    const uint8_t *dk = mpr__dem_of(w, t, &dt);
    const uint32_t cs = MPR__CSTRIDE(n);      /* (dense choices: a quarter of the lines) */
    mpr__eval_interval_batch_cs(t, w->ivb, n, w->bx, w->by, w->bz, ch, cs, res, job->sound, dk, dt);
    int lv = mpr__live_batch(w, t, ch, cs, n, cl);
    for (uint32_t q = 0; q < n; q++) {
        int c = res[q].hi < 0.0f ? -1 : (res[q].lo >= 0.0f ? 1 : 0);
        if (c == 0 && lv) mpr__shorten_live(w, t, ch, cs, q, cl);
        else if (c == 0) mpr__shorten(w, t, ch + q, cs, cl);
        mpr__tile_done(w, cl, sub[q][0], sub[q][1], sub[q][2], sub[q][3], 0, 1, c, t->n_clauses,
                       c == 0 ? w->tapes[cl].n_clauses : 0);
        mpr__tile_2d_class(w, cl, c, sub[q][0], sub[q][1], sub[q][2], sub[q][3]);
    }
}

/* One root tile. `pre` is its class when the caller already evaluated it
 * (-1 filled, 1 empty, 0 ambiguous with w->tapes[0] set), or 2. */
static void mpr__tile_2d(mpr__worker *w, uint32_t tile, int pre) {
    mpr__job *job = w->job;
    uint32_t s = job->lv2.size[0];
    uint32_t tx = tile % job->tiles_x, ty = tile / job->tiles_x;
    uint32_t i0 = tx * s, j0 = ty * s;
    uint32_t i1 = i0 + s < job->w ? i0 + s : job->w;
    uint32_t j1 = j0 + s < job->h ? j0 + s : job->h;
    if (job->brute) {
        for (uint32_t j = j0; j < j1; j += 8)
            for (uint32_t i = i0; i < i1; i += 8)
                mpr__pixels_2d(w, job->root, i, i + 8 < i1 ? i + 8 : i1, j, j + 8 < j1 ? j + 8 : j1);
        return;
    }
    int c = pre != 2 ? pre : mpr__classify(w, job->root, 0, i0, i1 - 1, j0, j1 - 1, 0, 0, 0);
    mpr__tile_2d_class(w, 0, c, i0, i1, j0, j1);
}

/* Root tiles t0 .. t0 + n - 1 (n <= MPR__BATCH): their sample ranges into
 * box_idx (i0, i1, j0, j1, half-open) and their boxes into w->bx, by, bz. */
static void mpr__root_boxes_2d(mpr__worker *w, uint32_t t0, uint32_t n, uint32_t box_idx[][4]) {
    const mpr__job *job = w->job;
    const uint32_t s = job->lv2.size[0];
    for (uint32_t q = 0; q < n; q++) {
        uint32_t tx = (t0 + q) % job->tiles_x, ty = (t0 + q) / job->tiles_x;
        uint32_t i0 = tx * s, j0 = ty * s;
        uint32_t i1 = i0 + s < job->w ? i0 + s : job->w, j1 = j0 + s < job->h ? j0 + s : job->h;
        mpr__iv box[3];
        mpr__block_iv(job, i0, i1 - 1, j0, j1 - 1, 0, 0, box);
        w->bx[q] = box[0]; w->by[q] = box[1]; w->bz[q] = box[2];
        box_idx[q][0] = i0; box_idx[q][1] = i1; box_idx[q][2] = j0; box_idx[q][3] = j1;
    }
}

/* A run of root tiles whose intervals are computed in one batched pass
 * over the root tape (float modes). */
static void mpr__chunk_2d(mpr__worker *w, uint32_t chunk) {
    mpr__job *job = w->job;
    uint32_t ntiles = job->tiles_x * job->tiles_y;
    uint32_t t0 = chunk * job->chunk, t1 = t0 + job->chunk < ntiles ? t0 + job->chunk : ntiles;
    if (job->brute || job->f64 || t1 - t0 < 2) {
        for (uint32_t t = t0; t < t1; t++) mpr__tile_2d(w, t, 2);
        return;
    }
    uint32_t n = t1 - t0, box_idx[MPR__BATCH][4];
    mpr__root_boxes_2d(w, t0, n, box_idx);
    const mpr__tape *root = job->root;
    mpr__iv res[MPR__BATCH];
    const uint32_t cs = MPR__CSTRIDE(n);
    mpr__eval_interval_batch_cs(root, w->ivb, n, w->bx, w->by, w->bz, w->rchoices, cs, res, job->sound,
                                job->root_dk, job->root_dt);
    int lv = mpr__live_batch(w, root, w->rchoices, cs, n, 0);
    for (uint32_t q = 0; q < n; q++) {
        int c = res[q].hi < 0.0f ? -1 : (res[q].lo >= 0.0f ? 1 : 0);
        if (c == 0 && lv) mpr__shorten_live(w, root, w->rchoices, cs, q, 0);
        else if (c == 0) mpr__shorten(w, root, w->rchoices + q, cs, 0);
        mpr__tile_done(w, 0, box_idx[q][0], box_idx[q][1], box_idx[q][2], box_idx[q][3], 0, 1, c,
                       root->n_clauses, c == 0 ? w->tapes[0].n_clauses : 0);
        mpr__tile_2d(w, t0 + q, c);
    }
}

/* A split 2D render (job->split: fewer root tiles than threads): worker 0
 * evaluates the root tiles and the children of each ambiguous one before
 * the other threads start, and keeps in job->top what
 * a child's subtree reads (the root tile's shortened tape, its sign
 * demand, the children's choices and live lists); the ambiguous children
 * are then the workers' tasks (mpr__top_task). The evaluations of
 * mpr__chunk_2d and mpr__children_2d, in the same order of dependence, so
 * the same tapes and images; only who runs them changes. */
static mpr_status mpr__top_2d(mpr_backend *be, mpr__worker *w) {
    mpr__job *job = w->job;
    const mpr__tape *root = job->root;
    uint32_t n = job->tiles_x * job->tiles_y, s = job->lv2.size[0], ss = job->lv2.size[1];
    uint32_t m = (s + ss - 1) / ss;
    job->top = mpr__calloc(n, sizeof *job->top);
    job->tt = mpr__malloc((size_t)n * m * m * sizeof *job->tt);
    if (!job->top || !job->tt)
        return mpr__be_fail(be, MPR_ERR_NOMEM, "out of memory for the root tiles' tapes");
    job->ntop = n;
    uint32_t box_idx[MPR__BATCH][4];
    mpr__root_boxes_2d(w, 0, n, box_idx);
    mpr__iv res[MPR__BATCH];
    const uint32_t cs = MPR__CSTRIDE(n);
    mpr__eval_interval_batch_cs(root, w->ivb, n, w->bx, w->by, w->bz, w->rchoices, cs, res, job->sound,
                                job->root_dk, job->root_dt);
    int lv = mpr__live_batch(w, root, w->rchoices, cs, n, 0);
    uint32_t nt = 0;
    for (uint32_t q = 0; q < n; q++) {
        int c = res[q].hi < 0.0f ? -1 : (res[q].lo >= 0.0f ? 1 : 0);
        if (c == 0 && lv) mpr__shorten_live(w, root, w->rchoices, cs, q, 0);
        else if (c == 0) mpr__shorten(w, root, w->rchoices + q, cs, 0);
        const uint32_t i0 = box_idx[q][0], i1 = box_idx[q][1], j0 = box_idx[q][2], j1 = box_idx[q][3];
        mpr__tile_done(w, 0, i0, i1, j0, j1, 0, 1, c, root->n_clauses, c == 0 ? w->tapes[0].n_clauses : 0);
        if (c != 0) { mpr__fill_rows(job, i0, i1, j0, j1, c < 0 ? 255 : 0); continue; }
        /* The root tile's tape, kept. */
        mpr__top *tp = &job->top[q];
        const float *dt;
        const uint8_t *dk = mpr__dem_of(w, &w->tapes[0], &dt);
        const uint32_t len = w->tapes[0].n_clauses, nc = len ? len : 1;
        tp->tape = w->tapes[0];
        tp->cl = mpr__malloc(nc * sizeof *tp->cl);
        tp->ch = mpr__malloc((size_t)nc * MPR__BATCH);
        if (dk) { tp->dk = mpr__malloc(nc); tp->dt = mpr__malloc(nc * sizeof *tp->dt); }
        if (!tp->cl || !tp->ch || (dk && (!tp->dk || !tp->dt)))
            return mpr__be_fail(be, MPR_ERR_NOMEM, "out of memory for the root tiles' tapes");
        memcpy(tp->cl, w->tapes[0].clauses, len * sizeof *tp->cl);
        tp->tape.clauses = tp->cl;
        if (dk) { memcpy(tp->dk, dk, len); memcpy(tp->dt, dt, len * sizeof *dt); }
        w->tapes[0] = tp->tape; w->dkv[0] = tp->dk; w->dtv[0] = tp->dt;
        /* Its children, one batch (as mpr__children_2d). */
        uint32_t sub[MPR__BATCH][4];
        const uint32_t nb = mpr__child_boxes_2d(w, i0, i1, j0, j1, ss, sub);
        mpr__iv cres[MPR__BATCH];
        mpr__eval_interval_batch(&tp->tape, w->ivb, nb, w->bx, w->by, w->bz, tp->ch, cres, job->sound, tp->dk,
                                 tp->dt);
        if (w->lists[1] && len >= job->keep && len >= MPR__LISTS_MIN) {
            if (!(tp->lists = mpr__malloc((size_t)nc * MPR__BATCH * sizeof *tp->lists)))
                return mpr__be_fail(be, MPR_ERR_NOMEM, "out of memory for the root tiles' tapes");
            mpr__tape_live_batch(&tp->tape, tp->ch, MPR__BATCH, nb, w->need, tp->lists, tp->counts);
        }
        for (uint32_t k = 0; k < nb; k++) {
            int c1 = cres[k].hi < 0.0f ? -1 : (cres[k].lo >= 0.0f ? 1 : 0);
            if (c1 != 0) {
                mpr__tile_done(w, 1, sub[k][0], sub[k][1], sub[k][2], sub[k][3], 0, 1, c1, len, 0);
                mpr__fill_rows(job, sub[k][0], sub[k][1], sub[k][2], sub[k][3], c1 < 0 ? 255 : 0);
                continue;
            }
            job->tt[nt++] = (mpr__toptask){q, k, sub[k][0], sub[k][1], sub[k][2], sub[k][3]};
        }
    }
    job->ntasks = nt;
    return MPR_OK;
}

/* A task of a split render: an ambiguous level-1 tile, shortened from its
 * root tile's kept tape, and its subtree. */
static void mpr__top_task(mpr__worker *w, const mpr__toptask *t) {
    mpr__job *job = w->job;
    const mpr__top *tp = &job->top[t->top];
    w->tapes[0] = tp->tape; w->dkv[0] = tp->dk; w->dtv[0] = tp->dt;
    const mpr__tape *pt = &w->tapes[0];
    if (tp->lists) {
        int last = mpr__last_level(w, 1);     /* (no demand carried: as mpr__shorten) */
        mpr__tape_shorten_live(pt, tp->ch + t->q, MPR__BATCH, &w->sh, w->tapebuf[1], &w->tapes[1],
                               last ? NULL : tp->dk, last ? NULL : tp->dt, last ? NULL : w->dk[1],
                               last ? NULL : w->dt[1], tp->lists + (size_t)t->q * pt->n_clauses,
                               tp->counts[t->q]);
        w->dkv[1] = last ? NULL : w->dk[1]; w->dtv[1] = last ? NULL : w->dt[1];
    } else {
        mpr__shorten(w, pt, tp->ch + t->q, MPR__BATCH, 1);
    }
    mpr__tile_done(w, 1, t->i0, t->i1, t->j0, t->j1, 0, 1, 0, pt->n_clauses, w->tapes[1].n_clauses);
    mpr__tile_2d_class(w, 1, 0, t->i0, t->i1, t->j0, t->j1);
}

static void mpr__top_release(mpr__job *job) {
    for (uint32_t q = 0; job->top && q < job->ntop; q++) {
        mpr__top *tp = &job->top[q];
        mpr__free(tp->cl); mpr__free(tp->dk); mpr__free(tp->dt); mpr__free(tp->ch); mpr__free(tp->lists);
    }
    mpr__free(job->top); mpr__free(job->tt);
    job->top = NULL; job->tt = NULL; job->ntop = 0;
}

/* ---- 3D ------------------------------------------------------------ */

/* The normals of n <= MPR__BATCH pixels whose depth was just recorded,
 * hit[q] = (i, j, k), all with tape t: one derivative batch (float modes;
 * each lane as mpr__set_depth computes one). */
static void mpr__normals_batch(mpr__worker *w, const mpr__tape *t, uint32_t n,
                               const uint32_t (*hit)[3]) {
    mpr__job *job = w->job;
    mpr__dv *dx = w->nseed[0], *dy = w->nseed[1], *dz = w->nseed[2], *g = w->nseed[3];
    if (job->pj && !job->xf->identity) {
        /* Four hits a vector from the projection tables (cpu-sample.c). */
        mpr__cpu_seed_batch(job->xf, job->pj, n, hit, dx, dy, dz);
    } else {
        for (uint32_t q = 0; q < n; q++) {
            uint32_t i = hit[q][0], j = hit[q][1], k = hit[q][2];
            float x, y, z, J[9];
            mpr__jacobian(job->xf, mpr__world(job->xf, 0, i), mpr__world(job->xf, 1, j),
                          mpr__world(job->xf, 2, k), J);
            mpr__sample(job, i, j, k, &x, &y, &z);
            dx[q] = mpr__dv_make(x, J[0], J[1], J[2]);
            dy[q] = mpr__dv_make(y, J[3], J[4], J[5]);
            dz[q] = mpr__dv_make(z, J[6], J[7], J[8]);
        }
    }
    mpr__eval_deriv_batch(t, w->dvb, n, dx, dy, dz, g);
    for (uint32_t q = 0; q < n; q++) {
        size_t p = (size_t)(job->h - 1 - hit[q][1]) * job->w + hit[q][0];
        mpr__normal(g[q].dx, g[q].dy, g[q].dz, job->normals + 3 * p);
    }
}

/* The value tape of level l (0 or 1) shortened from t with the choices
 * at choices[0], choices[MPR__BATCH], ... (or t itself below keep). */
static void mpr__vshorten(mpr__worker *w, const mpr__tape *t, const uint8_t *choices, int l) {
    if (t->n_clauses < w->job->keep) w->vtape[l] = *t;
    else mpr__tape_shorten_strided(t, choices, MPR__BATCH, &w->sh, w->vbuf[l], &w->vtape[l]);
}

/* job->vnorm: the normals of the hits gathered so far, with the value
 * tape w->vcur (valid at each of them). */
static void mpr__hits_flush(mpr__worker *w) {
    if (w->nhits) {
        if (w->vpend) { mpr__vshorten(w, &w->vtape[0], w->vpend, 1); w->vpend = NULL; }
        mpr__normals_batch(w, w->vcur, w->nhits, (const uint32_t (*)[3])w->hits);
    }
    w->nhits = 0;
}

/* Records the depth k of pixel (i, j) (job->vnorm), its normal to come. */
static inline void mpr__hit(mpr__worker *w, uint32_t i, uint32_t j, uint32_t k) {
    mpr__job *job = w->job;
    job->height[(size_t)(job->h - 1 - j) * job->w + i] = k + 1;
    w->hits[w->nhits][0] = i; w->hits[w->nhits][1] = j; w->hits[w->nhits][2] = k;
    if (++w->nhits == MPR__BATCH) mpr__hits_flush(w);
}

/* Records the depth of pixel (i, j) and, if wanted, its normal. */
static void mpr__set_depth(mpr__worker *w, const mpr__tape *t, uint32_t i, uint32_t j,
                           uint32_t k) {
    mpr__job *job = w->job;
    size_t p = (size_t)(job->h - 1 - j) * job->w + i;
    job->height[p] = k + 1;
    if (!job->normals) return;
    float x, y, z, J[9];
    mpr__jacobian(job->xf, mpr__world(job->xf, 0, i), mpr__world(job->xf, 1, j),
                  mpr__world(job->xf, 2, k), J);
    if (job->f64) {
        double X, Y, Z;
        mpr__sample_d(job, i, j, k, &X, &Y, &Z);
        mpr__dvd g = mpr__eval_deriv_d(t, w->dvd, mpr__d_dv_make(X, J[0], J[1], J[2]),
                                      mpr__d_dv_make(Y, J[3], J[4], J[5]), mpr__d_dv_make(Z, J[6], J[7], J[8]));
        /* Scale before narrowing so huge or tiny gradients survive. */
        double m = fabs(g.dx) > fabs(g.dy) ? fabs(g.dx) : fabs(g.dy);
        m = fabs(g.dz) > m ? fabs(g.dz) : m;
        if (!(m > 0.0) || m != m || m > 1e308) m = 1.0;
        mpr__normal((float)(g.dx / m), (float)(g.dy / m), (float)(g.dz / m), job->normals + 3 * p);
        return;
    }
    mpr__sample(job, i, j, k, &x, &y, &z);
    /* Seeds: d(model)/d(world), so the gradient comes out in world
     * (screen-aligned) coordinates. */
    mpr__dv g = mpr__eval_deriv(t, w->dv, mpr__dv_make(x, J[0], J[1], J[2]), mpr__dv_make(y, J[3], J[4], J[5]),
                               mpr__dv_make(z, J[6], J[7], J[8]));
    mpr__normal(g.dx, g.dy, g.dz, job->normals + 3 * p);
}

static int mpr__culled(const mpr__job *job, uint32_t i0, uint32_t i1, uint32_t j0, uint32_t j1,
                       uint32_t k1) {
    for (uint32_t j = j0; j < j1; j++) {
        const uint32_t *row = job->height + (size_t)(job->h - 1 - j) * job->w;
        for (uint32_t i = i0; i < i1; i++)
            if (row[i] < k1) return 0;
    }
    return 1;
}

/* Voxels of a block of at most 4x4x4: evaluate all, then per column take
 * the highest filled one. */
static void mpr__voxels(mpr__worker *w, const mpr__tape *t, uint32_t i0, uint32_t i1, uint32_t j0,
                        uint32_t j1, uint32_t k0, uint32_t k1) {
    mpr__job *job = w->job;
    uint32_t n = 0;
    if (job->f64) {
        for (uint32_t k = k0; k < k1; k++)
            for (uint32_t j = j0; j < j1; j++)
                for (uint32_t i = i0; i < i1; i++, n++) mpr__gather(w, n, i, j, k);
    } else {
        n = (i1 - i0) * (j1 - j0) * (k1 - k0);
        mpr__cpu_sample_block(job->xf, job->pj, 1, i0, i1 - i0, j0, j1 - j0, k0, k1 - k0, w->px, w->py, w->pz);
    }
    mpr__eval_samples(w, t, n);
    uint32_t ni = i1 - i0, nj = j1 - j0, nh = 0, hit[MPR__BATCH][3];
    int batch = job->normals && !job->f64;
    for (uint32_t j = j0; j < j1; j++)
        for (uint32_t i = i0; i < i1; i++) {
            size_t p = (size_t)(job->h - 1 - j) * job->w + i;
            for (uint32_t k = k1; k-- > k0;) {
                if (job->height[p] > k) break;
                if (w->inside[((k - k0) * nj + (j - j0)) * ni + (i - i0)]) {
                    if (job->vnorm) { mpr__hit(w, i, j, k); break; }
                    if (!batch) { mpr__set_depth(w, t, i, j, k); break; }
                    job->height[p] = k + 1;
                    hit[nh][0] = i; hit[nh][1] = j; hit[nh][2] = k;
                    nh++;
                    break;
                }
            }
        }
    if (nh) mpr__normals_batch(w, t, nh, (const uint32_t (*)[3])hit);
}

static const uint32_t mpr__sizes3d[4] = {64, 16, 4, 1};

static void mpr__children_3d(mpr__worker *w, const mpr__tape *sub, int lvl, uint32_t i0,
                             uint32_t i1, uint32_t j0, uint32_t j1, uint32_t k0, uint32_t k1);

/* What follows the class c of a tile of level lvl (t: the tape it was
 * evaluated with; w->tapes[lvl]: its shortened tape where c is 0, or c is
 * -1 with normals wanted). */
static void mpr__tile_3d_class(mpr__worker *w, const mpr__tape *t, int lvl, int c, uint32_t i0,
                               uint32_t i1, uint32_t j0, uint32_t j1, uint32_t k0, uint32_t k1) {
    mpr__job *job = w->job;
    if (c > 0) return;
    if (c < 0) {
        const mpr__tape *tn = job->normals && !job->vnorm ? &w->tapes[lvl] : t;
        uint32_t nh = 0, hit[MPR__BATCH][3];
        int batch = job->normals && !job->f64;
        for (uint32_t j = j0; j < j1; j++)
            for (uint32_t i = i0; i < i1; i++) {
                size_t p = (size_t)(job->h - 1 - j) * job->w + i;
                if (job->height[p] >= k1) continue;
                if (job->vnorm) { mpr__hit(w, i, j, k1 - 1); continue; }
                if (!batch) { mpr__set_depth(w, tn, i, j, k1 - 1); continue; }
                job->height[p] = k1;
                hit[nh][0] = i; hit[nh][1] = j; hit[nh][2] = k1 - 1;
                if (++nh == MPR__BATCH) { mpr__normals_batch(w, tn, nh, (const uint32_t (*)[3])hit); nh = 0; }
            }
        if (nh) mpr__normals_batch(w, tn, nh, (const uint32_t (*)[3])hit);
        return;
    }
    const mpr__tape *sub = &w->tapes[lvl];
    if (lvl == 2) { mpr__voxels(w, sub, i0, i1, j0, j1, k0, k1); return; }
    mpr__children_3d(w, sub, lvl + 1, i0, i1, j0, j1, k0, k1);
}

/* A tile of edge mpr__sizes3d[lvl] at (i0, j0, k0), clipped to the view,
 * evaluated with tape t. */
static void mpr__tile_3d(mpr__worker *w, const mpr__tape *t, int lvl, uint32_t i0, uint32_t j0,
                         uint32_t k0) {
    mpr__job *job = w->job;
    uint32_t s = mpr__sizes3d[lvl];
    uint32_t i1 = i0 + s < job->w ? i0 + s : job->w;
    uint32_t j1 = j0 + s < job->h ? j0 + s : job->h;
    uint32_t k1 = k0 + s < job->d ? k0 + s : job->d;
    if (mpr__culled(job, i0, i1, j0, j1, k1)) {
        mpr__tile_done(w, lvl, i0, i1, j0, j1, k0, k1, 2, t->n_clauses, 0);
        return;
    }
    int c = mpr__classify(w, t, lvl, i0, i1 - 1, j0, j1 - 1, k0, k1 - 1, job->normals && !job->vnorm);
    mpr__tile_3d_class(w, t, lvl, c, i0, i1, j0, j1, k0, k1);
}

/* The sub-tiles of level lvl of the block [i0, i1) x [j0, j1) x [k0, k1),
 * nearest layer first. In the float modes each layer's sub-tiles (at most
 * 4 x 4) are interval-evaluated in one batch: sub-tiles of one layer
 * cover different pixels, so culling them all before the batch decides
 * exactly what culling them one by one would. Each level keeps its own
 * choices (w->lchoices), since the sub-tiles' own children overwrite the
 * batch scratch before the next sub-tile is shortened. */
static void mpr__children_3d(mpr__worker *w, const mpr__tape *sub, int lvl, uint32_t i0,
                             uint32_t i1, uint32_t j0, uint32_t j1, uint32_t k0, uint32_t k1) {
    mpr__job *job = w->job;
    uint32_t ss = mpr__sizes3d[lvl];
    uint32_t nk = (k1 - k0 + ss - 1) / ss;
    if (job->f64) {
        for (uint32_t kk = nk; kk-- > 0;)
            for (uint32_t sj = j0; sj < j1; sj += ss)
                for (uint32_t si = i0; si < i1; si += ss)
                    mpr__tile_3d(w, sub, lvl, si, sj, k0 + kk * ss);
        return;
    }
    uint8_t *ch = w->lchoices[lvl];
    for (uint32_t kk = nk; kk-- > 0;) {
        uint32_t kb0 = k0 + kk * ss, kb1 = kb0 + ss < job->d ? kb0 + ss : job->d;
        uint32_t n = 0, nall = 0, blk[16][4], box[16][6];
        int8_t slot[16];                 /* batch index of each sub-tile, -1 culled */
        mpr__iv bx[16], by[16], bz[16], res[16];
        for (uint32_t sj = j0; sj < j1; sj += ss)
            for (uint32_t si = i0; si < i1; si += ss, nall++) {
                uint32_t si1 = si + ss < job->w ? si + ss : job->w;
                uint32_t sj1 = sj + ss < job->h ? sj + ss : job->h;
                blk[nall][0] = si; blk[nall][1] = si1; blk[nall][2] = sj; blk[nall][3] = sj1;
                slot[nall] = -1;
                if (mpr__culled(job, si, si1, sj, sj1, kb1)) continue;
                box[n][0] = si; box[n][1] = si1 - 1; box[n][2] = sj; box[n][3] = sj1 - 1;
                box[n][4] = kb0; box[n][5] = kb1 - 1;
                slot[nall] = (int8_t)n++;
            }
        if (n) {
            mpr__cpu_box_batch(job->xf, job->pj, 0, n, (const uint32_t (*)[6])box, bx, by, bz);
            const float *dt;
            const uint8_t *dk = mpr__dem_of(w, sub, &dt);
            mpr__eval_interval_batch(sub, w->ivb, n, bx, by, bz, ch, res, job->sound, dk, dt);
            if (job->vnorm && lvl == 1 && w->v1) {
                /* The value tape's choices on the same boxes, for the
                 * children's value tapes (their class is the sign tape's). */
                mpr__iv vres[16];
                mpr__eval_interval_batch(&w->vtape[0], w->ivb, n, bx, by, bz, w->vchoices[1], vres, job->sound,
                                         NULL, NULL);
            }
        }
        /* In the order of the one-by-one walk: trace events and stats agree. */
        for (uint32_t a = 0; a < nall; a++) {
            const uint32_t *b = blk[a];
            if (slot[a] < 0) {
                mpr__tile_done(w, lvl, b[0], b[1], b[2], b[3], kb0, kb1, 2, sub->n_clauses, 0);
                continue;
            }
            uint32_t q = (uint32_t)slot[a];
            int c = res[q].hi < 0.0f ? -1 : (res[q].lo >= 0.0f ? 1 : 0);
            if (job->vnorm && lvl == 1 && w->v1) w->st.interval_clauses += w->vtape[0].n_clauses;
            uint32_t out = 0;
            if (c == 0 || (c < 0 && job->normals && !job->vnorm)) {
                mpr__shorten(w, sub, ch + q, MPR__BATCH, lvl);
                out = w->tapes[lvl].n_clauses;
            }
            mpr__tile_done(w, lvl, b[0], b[1], b[2], b[3], kb0, kb1, c, sub->n_clauses, out);
            if (job->vnorm && lvl == 1 && w->v1 && c <= 0) {
                mpr__hits_flush(w);
                /* Its value tape when its first normals are wanted (most
                 * such tiles have no hit: their children are empty or
                 * culled); the choices stay until the next layer's batch. */
                w->vpend = w->vchoices[1] + q;
                w->vcur = &w->vtape[1];
                mpr__tile_3d_class(w, sub, lvl, c, b[0], b[1], b[2], b[3], kb0, kb1);
                mpr__hits_flush(w);
                w->vpend = NULL;
                w->vcur = &w->vtape[0];
                continue;
            }
            mpr__tile_3d_class(w, sub, lvl, c, b[0], b[1], b[2], b[3], kb0, kb1);
        }
    }
}

static void mpr__column_3d(mpr__worker *w, uint32_t col) {
    mpr__job *job = w->job;
    uint32_t tx = col % job->tiles_x, ty = col / job->tiles_x;
    uint32_t i0 = tx * 64, j0 = ty * 64;
    if (job->brute) {
        uint32_t i1 = i0 + 64 < job->w ? i0 + 64 : job->w;
        uint32_t j1 = j0 + 64 < job->h ? j0 + 64 : job->h;
        for (uint32_t kt = job->tiles_z; kt-- > 0;)
            for (uint32_t sj = j0; sj < j1; sj += 4)
                for (uint32_t si = i0; si < i1; si += 4)
                    for (uint32_t k = kt * 64 + 64; k > kt * 64; k -= 4) {
                        uint32_t k0 = k - 4, kk1 = k < job->d ? k : job->d;
                        if (k0 >= kk1) continue;
                        uint32_t si1 = si + 4 < i1 ? si + 4 : i1, sj1 = sj + 4 < j1 ? sj + 4 : j1;
                        if (mpr__culled(job, si, si1, sj, sj1, kk1)) continue;
                        mpr__voxels(w, job->root, si, si1, sj, sj1, k0, kk1);
                    }
        return;
    }
    if (job->f64) {
        for (uint32_t kt = job->tiles_z; kt-- > 0;)
            mpr__tile_3d(w, job->root, 0, i0, j0, kt * 64);
        return;
    }
    /* The column's root tiles, nearest first, in interval batches of up to
     * MPR__BATCH: a batch of 8 costs what one costs. A tile culled by the
     * ones above it was evaluated for nothing, but is recorded (and
     * skipped) exactly as when tiles were evaluated one by one, so stats
     * and trace are those of the one-by-one walk. The batch's choices
     * (w->rchoices) stay untouched below level 0. */
    uint32_t i1 = i0 + 64 < job->w ? i0 + 64 : job->w, j1 = j0 + 64 < job->h ? j0 + 64 : job->h;
    const mpr__tape *root = job->root;
    for (uint32_t top = job->tiles_z; top > 0;) {
        uint32_t n = top < MPR__BATCH ? top : MPR__BATCH;
        mpr__iv res[MPR__BATCH];
        for (uint32_t q = 0; q < n; q++) {
            uint32_t k0 = (top - 1 - q) * 64, k1 = k0 + 64 < job->d ? k0 + 64 : job->d;
            mpr__iv box[3];
            mpr__block_iv(job, i0, i1 - 1, j0, j1 - 1, k0, k1 - 1, box);
            w->bx[q] = box[0]; w->by[q] = box[1]; w->bz[q] = box[2];
        }
        if (job->vnorm)     /* the value choices too (the same intervals) */
            mpr__eval_interval_batch(root, w->ivb, n, w->bx, w->by, w->bz, w->vchoices[0], res, job->sound,
                                     NULL, NULL);
        mpr__eval_interval_batch(root, w->ivb, n, w->bx, w->by, w->bz, w->rchoices, res, job->sound,
                                 job->root_dk, job->root_dt);
        for (uint32_t q = 0; q < n; q++) {
            uint32_t k0 = (top - 1 - q) * 64, k1 = k0 + 64 < job->d ? k0 + 64 : job->d;
            if (mpr__culled(job, i0, i1, j0, j1, k1)) {
                mpr__tile_done(w, 0, i0, i1, j0, j1, k0, k1, 2, root->n_clauses, 0);
                continue;
            }
            int c = res[q].hi < 0.0f ? -1 : (res[q].lo >= 0.0f ? 1 : 0);
            uint32_t out = 0;
            if (c == 0 || (c < 0 && job->normals && !job->vnorm)) {
                mpr__shorten(w, root, w->rchoices + q, MPR__BATCH, 0);
                out = w->tapes[0].n_clauses;
            }
            mpr__tile_done(w, 0, i0, i1, j0, j1, k0, k1, c, root->n_clauses, out);
            if (job->vnorm) w->st.interval_clauses += root->n_clauses;   /* its value batch */
            if (job->vnorm && c <= 0) {
                mpr__vshorten(w, root, w->vchoices[0] + q, 0);
                w->vcur = &w->vtape[0];
                /* Level-1 value tapes cost a second interval batch on every
                 * level-1 layer; they pay where the value tape is much
                 * longer than the sign tape the traversal runs (1.25x:
                 * gears-3d, architecture; not bear, whose smooth blends
                 * prune alike either way; bench/RESULTS.md). */
                w->v1 = c == 0 && 4 * (uint64_t)w->vtape[0].n_clauses > 5 * (uint64_t)w->tapes[0].n_clauses;
            }
            mpr__tile_3d_class(w, root, 0, c, i0, i1, j0, j1, k0, k1);
            if (job->vnorm) mpr__hits_flush(w);
        }
        top -= n;
    }
}

/* ---- threads ------------------------------------------------------- */

static void *mpr__worker_main(void *arg) {
    mpr__worker *w = arg;
    mpr__job *job = w->job;
    for (;;) {
        unsigned task = atomic_fetch_add(&job->next, 1);
        if (task >= job->ntasks) break;
        if (job->is3d) mpr__column_3d(w, task);
        else if (job->split) mpr__top_task(w, &job->tt[task]);
        else mpr__chunk_2d(w, task);
    }
    return NULL;
}

static void mpr__stats_add(mpr_stats *a, const mpr_stats *b) {
    for (int l = 0; l < MPR_STATS_LEVELS; l++) {
        a->tiles[l] += b->tiles[l]; a->filled[l] += b->filled[l];
        a->empty[l] += b->empty[l]; a->ambiguous[l] += b->ambiguous[l];
        a->culled[l] += b->culled[l]; a->tape_sum[l] += b->tape_sum[l];
    }
    a->points += b->points;
    a->point_clauses += b->point_clauses;
    a->interval_clauses += b->interval_clauses;
}

static mpr_status mpr__run(mpr_backend *be, mpr__job *job) {
    mpr__cpu_ctx *ctx = be->ctx;
    unsigned nt = job->params->threads ? job->params->threads : ctx->default_threads;
    if (nt > job->ntasks) nt = job->ntasks ? job->ntasks : 1;
    if (nt > 256) nt = 256;
    mpr_status st = MPR_OK;
    unsigned started = 0;
    pthread_t *th = mpr__calloc(nt, sizeof *th);
    if (!th) return mpr__be_fail(be, MPR_ERR_NOMEM, "out of memory for %u workers", nt);
    /* The workers (their scratch kept from the last render). */
    if (ctx->nws < nt) {
        mpr__worker *nw = mpr__realloc(ctx->ws, nt * sizeof *nw);
        if (!nw) { mpr__free(th); return mpr__be_fail(be, MPR_ERR_NOMEM, "out of memory for %u workers", nt); }
        memset(nw + ctx->nws, 0, (nt - ctx->nws) * sizeof *nw);
        ctx->ws = nw;
        ctx->nws = nt;
    }
    mpr__worker *ws = ctx->ws;
    for (unsigned i = 0; i < nt; i++) {
        if (mpr__worker_init(&ws[i], job, i) != 0) {
            st = mpr__be_fail(be, MPR_ERR_NOMEM, "out of memory for render scratch");
            goto done;
        }
    }
    if (job->signs && (ctx->dem_serial != job->serial || !job->serial)) {
        /* The root's sign demand, once per tape object (an edited model is
         * a new tape, a binding a new serial). */
        mpr__cpu_dem_release(ctx);
        uint32_t nc = job->root->n_clauses ? job->root->n_clauses : 1, ns = job->root->n_slots;
        uint8_t *sk = mpr__malloc(ns);
        float *sv = mpr__malloc(ns * sizeof *sv);
        ctx->dem_dk = mpr__malloc(nc);
        ctx->dem_dt = mpr__malloc(nc * sizeof *ctx->dem_dt);
        if (sk && sv && ctx->dem_dk && ctx->dem_dt) {
            mpr__tape_demand(job->root, sk, sv, ctx->dem_dk, ctx->dem_dt);
            ctx->dem_serial = job->serial;
        }
        mpr__free(sk); mpr__free(sv);
        if (!ctx->dem_serial) {
            mpr__cpu_dem_release(ctx);
            st = mpr__be_fail(be, MPR_ERR_NOMEM, "out of memory for the sign demand");
            goto done;
        }
    }
    if (job->signs) { job->root_dk = ctx->dem_dk; job->root_dt = ctx->dem_dt; }
    if (job->split && (st = mpr__top_2d(be, &ws[0])) != MPR_OK) goto done;
    atomic_store(&job->next, 0);
    /* Worker 0 runs on this thread. */
    for (started = 1; started < nt; started++)
        if (pthread_create(&th[started], NULL, mpr__worker_main, &ws[started]) != 0) break;
    mpr__worker_main(&ws[0]);
    for (unsigned i = 1; i < started; i++) pthread_join(th[i], NULL);
    if (job->params->stats) {
        mpr_stats *s = job->params->stats;
        for (unsigned i = 0; i < nt; i++) mpr__stats_add(s, &ws[i].st);
    }
done:
    /* Kept for the next render, unless this one failed or its scratch is
     * large (a huge tape's is not worth holding on to). */
    {
        size_t held = 0;
        for (unsigned i = 0; i < ctx->nws; i++) held += ctx->ws[i].blk_cap;
        if (st != MPR_OK || held > MPR__KEEP_SCRATCH) mpr__cpu_workers_release(ctx);
        if (st != MPR_OK) mpr__cpu_dem_release(ctx);
    }
    mpr__free(th);
    job->root_dk = NULL; job->root_dt = NULL;      /* (the backend's: ctx->dem_*) */
    mpr__top_release(job);
    return st;
}

static mpr_status mpr__axes(mpr_backend *be, mpr__job *job) {
    job->xs = mpr__malloc(job->w * sizeof(float));
    job->ys = mpr__malloc(job->h * sizeof(float));
    job->zs = mpr__malloc((job->d ? job->d : 1) * sizeof(float));
    if (!job->xs || !job->ys || !job->zs)
        return mpr__be_fail(be, MPR_ERR_NOMEM, "out of memory for sample coordinates");
    for (uint32_t i = 0; i < job->w; i++) job->xs[i] = (float)mpr__world(job->xf, 0, i);
    for (uint32_t j = 0; j < job->h; j++) job->ys[j] = (float)mpr__world(job->xf, 1, j);
    if (job->is3d)
        for (uint32_t k = 0; k < job->d; k++) job->zs[k] = (float)mpr__world(job->xf, 2, k);
    else
        job->zs[0] = (float)job->xf->z2d;
    if (!job->xf->identity && !job->f64) {
        if (mpr__cpu_proj_init(&job->proj, job->xf, job->is3d, job->w, job->h, job->d) != 0)
            return mpr__be_fail(be, MPR_ERR_NOMEM, "out of memory for sample coordinates");
        job->pj = &job->proj;
    }
    return MPR_OK;
}

static void mpr__job_init(mpr__job *job, const mpr_tape *tape, const mpr__xform *xf,
                          const mpr_view *view, const mpr_render_params *params, int is3d) {
    memset(job, 0, sizeof *job);
    job->root = mpr__tape_get(tape);
    job->serial = tape->serial;
    job->xf = xf;
    job->view = view;
    job->params = params;
    job->is3d = is3d;
    job->sound = params->precision != MPR_PRECISION_FAST;
    job->brute = params->brute;
    job->f64 = params->precision == MPR_PRECISION_F64;
    job->w = view->width; job->h = view->height; job->d = is3d ? view->depth : 0;
    job->tiles_x = (job->w + 63) / 64;
    job->tiles_y = (job->h + 63) / 64;
    job->tiles_z = is3d ? (job->d + 63) / 64 : 1;
    job->ntasks = job->tiles_x * job->tiles_y;
    job->chunk = 1;
}

static void mpr__stats_finish(mpr_stats *s, const mpr__job *job) {
    if (!s) return;
    if (job->is3d) {
        s->levels = 3;
        s->tile_size[0] = 64; s->tile_size[1] = 16; s->tile_size[2] = 4;
    } else {
        s->levels = job->lv2.n;
        for (unsigned l = 0; l < job->lv2.n; l++) s->tile_size[l] = job->lv2.size[l];
    }
    s->root_clauses = job->root->n_clauses;
    s->samples = (uint64_t)job->w * job->h * (job->is3d ? job->d : 1);
}

/* The 2D hierarchy of a render that did not pin one (tuning tiles2d), by
 * the view's size and the render's threads: the larger the view, the
 * more the root level over the whole tape would cost, so large views get
 * larger root tiles and levels that divide by 4 (16 children a tile), each
 * with a tape shortened from its parent's. 512^2 root tiles from 1024^2
 * pixels while there are at least two a thread (tasks to share), else
 * 128^2 root tiles from 512^2 pixels, else the paper's 64 -> 8
 * (bench/RESULTS.md, "CPU engine", has the measurements behind these). */
static void mpr__levels_auto(mpr__job *job, unsigned threads) {
    static const mpr__levels2d paper = {2, {64, 8, 0, 0}}, mid = {3, {128, 32, 8, 0}},
                               big = {4, {512, 128, 32, 8}};
    uint64_t px = (uint64_t)job->w * job->h;
    uint64_t n512 = (uint64_t)((job->w + 511) / 512) * ((job->h + 511) / 512);
    job->lv2 = px >= 1024u * 1024u && n512 >= 2u * threads ? big : px >= 512u * 512u ? mid : paper;
}

static mpr_status mpr__cpu_render_2d(mpr_backend *be, const mpr_tape *tape, const mpr__xform *xf,
                                     const mpr_view *view, const mpr_render_params *params,
                                     mpr_image *mask) {
    mpr_status st;
    mpr__job job;
    mpr__job_init(&job, tape, xf, view, params, 0);
    unsigned nt = params->threads ? params->threads : ((mpr__cpu_ctx *)be->ctx)->default_threads;
    job.lv2 = ((mpr__cpu_ctx *)be->ctx)->lv2;
    job.keep = ((mpr__cpu_ctx *)be->ctx)->keep;
    if (!job.lv2.n) mpr__levels_auto(&job, nt);
    job.tiles_x = (job.w + job.lv2.size[0] - 1) / job.lv2.size[0];
    job.tiles_y = (job.h + job.lv2.size[0] - 1) / job.lv2.size[0];
    job.ntasks = job.tiles_x * job.tiles_y;
    job.mask = mask->data;
    job.signs = !job.f64 && !job.brute;
    job.mask_stride = mask->stride;
    /* Batch root tiles, but keep about eight tasks per thread (a single
     * thread batches them all: at 1024^2, 4 root tiles of 512^2 in one
     * pass over the root tape instead of four); with fewer
     * root tiles than threads (some would idle), the level-1 tiles are the
     * tasks (mpr__top_2d). Not with more root tiles: at 1024^2 on 2 threads
     * (4 root tiles of 512^2) that was 1.02-1.15x slower (its serial first
     * phase; bench/RESULTS.md, "CPU: scratch kept, root tiles split"). */
    uint32_t k = nt == 1 ? job.ntasks : job.ntasks / (8 * nt);   /* (one thread: no balance to keep) */
    job.chunk = k < 1 ? 1 : (k > MPR__BATCH ? MPR__BATCH : k);
    job.ntasks = (job.ntasks + job.chunk - 1) / job.chunk;
    const uint32_t per = job.lv2.n >= 3 ? (job.lv2.size[0] / job.lv2.size[1]) * (job.lv2.size[0] / job.lv2.size[1]) : 0;
    if (nt >= 2 && job.signs && job.lv2.n >= 3 && job.tiles_x * job.tiles_y <= MPR__BATCH &&
        job.tiles_x * job.tiles_y < nt && per <= MPR__BATCH && ((mpr__cpu_ctx *)be->ctx)->split) {
        job.split = 1;
        job.ntasks = job.tiles_x * job.tiles_y * per;   /* at most; mpr__top_2d sets it */
    }
    if ((st = mpr__axes(be, &job)) == MPR_OK) st = mpr__run(be, &job);
    mpr__stats_finish(params->stats, &job);
    mpr__free(job.xs); mpr__free(job.ys); mpr__free(job.zs);
    mpr__cpu_proj_release(&job.proj);
    return st;
}

static mpr_status mpr__cpu_render_3d(mpr_backend *be, const mpr_tape *tape, const mpr__xform *xf,
                                     const mpr_view *view, const mpr_render_params *params,
                                     mpr_image *depth, mpr_image *normals, mpr_image *shaded) {
    mpr_status st = MPR_OK;
    mpr__job job;
    mpr__job_init(&job, tape, xf, view, params, 1);
    job.keep = ((mpr__cpu_ctx *)be->ctx)->keep;
    size_t npix = (size_t)job.w * job.h;
    job.height = mpr__calloc(npix, sizeof *job.height);
    if (normals || shaded) job.normals = mpr__malloc(npix * 3 * sizeof(float));
    /* Sign demand for the first hits; normals then come from a value tape
     * of each root tile (the same gradients as the leaf's value tape: a
     * min / max decided on a box is decided so at its points). */
    job.signs = !job.f64 && !job.brute;
    job.vnorm = job.signs && job.normals;
    if (!job.height || ((normals || shaded) && !job.normals)) {
        st = mpr__be_fail(be, MPR_ERR_NOMEM, "out of memory for a %ux%u heightmap", job.w, job.h);
        goto done;
    }
    if ((st = mpr__axes(be, &job)) != MPR_OK) goto done;
    if ((st = mpr__run(be, &job)) != MPR_OK) goto done;
    float light[3];
    mpr__light_dir(params, light);
    mpr__write_3d(job.height, job.normals, job.w, job.h, 0, light, depth, normals, shaded);
done:
    mpr__stats_finish(params->stats, &job);
    mpr__free(job.height); mpr__free(job.normals);
    mpr__free(job.xs); mpr__free(job.ys); mpr__free(job.zs);
    mpr__cpu_proj_release(&job.proj);
    return st;
}

/* No upload slot: the CPU renders straight from the tape. */
const mpr__backend_iface mpr__cpu_iface = {
    .name = "cpu", .init = mpr__cpu_init, .caps = mpr__cpu_caps, .free = mpr__cpu_free,
    .render_2d = mpr__cpu_render_2d, .render_3d = mpr__cpu_render_3d,
};
