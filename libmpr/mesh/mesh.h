/*
 * mesh.h - the mesher's internal interface (libmpr/mesh/).
 *
 * mpr_mesh_build (mesh.c) runs in stages:
 *
 *   1. surface  (mesh-octree.c) top tiles of 64^3 cells -> interval ->
 *               empty / filled / ambiguous, the tape shortened per node on
 *               the way down 64 -> 16 -> 4; every ambiguous 4^3 leaf block
 *               gets its 125 corner values, cell sign configurations, face
 *               decisions and, for each sign-changing edge it owns, a
 *               Hermite sample (point and unit normal). The point values
 *               and gradients come in batches from an evaluator
 *               (mpr__mesh_evaluator below), the piece a GPU backend
 *               replaces; a GPU evaluator also takes the leaf blocks'
 *               interval pass of each tile and a batch's whole crossing
 *               refinement in one call each.
 *   2. topology (mesh.c) blocks sorted in Morton order and hashed; faces
 *               whose two arcs would form one piece on both sides are
 *               flipped (see mpr__mesh_resolve_digons); one vertex per
 *               piece of every surface cell.
 *   3. vertices (mesh.c, mesh-qef.c) QEF per piece, solved with a
 *               truncated pseudo-inverse about the mass point, clamped to
 *               the cell (a block's pieces MPR__QEF_LANES at a time: their
 *               Jacobi rotations overlap).
 *   4. faces    (mesh.c) two triangles per sign-changing edge, wound so
 *               that normals face out.
 *   5. merging  (mesh-simplify.c) optional octree vertex clustering where
 *               the QEF error allows and the mesh stays a closed manifold.
 */
#ifndef MPR_MESH_H
#define MPR_MESH_H

#include "core/errors.h"
#include "core/tape.h"
#include "math/mpr-math.h"
#include "mesh/mesh-grid.h"

#include <stdatomic.h>

/* A Hermite sample: a point on the surface and the unit outward normal
 * there (all zero when the gradient was not finite: the point then only
 * enters the mass point). */
typedef struct mpr__mesh_hermite {
    float p[3];
    float n[3];
} mpr__mesh_hermite;

typedef struct mpr__mesh_cell {
    uint8_t config;             /* bit c: corner c inside */
    uint8_t joined;             /* bit f: ambiguous face f joins its inside corners */
    uint16_t vbase;             /* first vertex, relative to the block's vert0 */
    uint32_t comp;              /* 2 bits per edge: its piece (stage 2) */
} mpr__mesh_cell;

/* A leaf block as the surface stage delivers it. Cells are numbered by
 * their local Morton index; only surface cells (sign configuration other
 * than all-in / all-out) are stored, in that order. */
typedef struct mpr__mesh_block {
    uint32_t b[3];              /* block coordinates (cells / 4) */
    uint32_t cell0;             /* first of its cells (mpr__mesh_cell) */
    uint64_t cmask;             /* surface cells */
    uint64_t emask[3];          /* owned sign-changing edges along x, y, z,
                                   bit = owner cell's Morton index */
    uint32_t edge0;             /* first of its Hermite samples: x edges in
                                   bit order, then y, then z */
    uint32_t vert0;             /* first vertex (stage 2) */
    /* (merged blocks, stage 2) its cells and Hermite samples where the
     * surface stage put them: the merge does not copy them. cell0 and
     * edge0 are then the numbers in the merged order (edge0 numbers the
     * triangles). */
    mpr__mesh_cell *cells;
    const mpr__mesh_hermite *edges;
} mpr__mesh_block;

/* Growable arrays of blocks, cells and Hermite samples (one per worker of
 * the surface stage, then one merged set of blocks only, which point into
 * the workers' cells and samples). */
typedef struct mpr__mesh_blocks {
    mpr__mesh_block *blocks;
    mpr__mesh_cell *cells;
    mpr__mesh_hermite *edges;
    uint32_t *digons;           /* candidate faces: (block, cell rank, face) triples */
    size_t n_blocks, n_cells, n_edges, n_digons;
    size_t cap_blocks, cap_cells, cap_edges, cap_digons;
} mpr__mesh_blocks;

/* ---- evaluation ----------------------------------------------------- */

typedef struct mpr__mesh_job mpr__mesh_job;

/*
 * Points to evaluate, grouped by leaf block: the points of block k are
 * [first[k], first[k + 1]) and are all inside block k's box, where tapes[k]
 * (a shortened tape, valid in that box) computes f exactly as the root
 * tape does. values[i] gets f at point i; when derivatives are asked for,
 * grad[3 i .. 3 i + 2] gets df/dx, df/dy, df/dz too.
 */
typedef struct mpr__mesh_points {
    uint32_t n_blocks;
    /* Nonzero: calls of one context with the same tapes_gen have the same
     * blocks and tapes (the points differ), so an evaluator may keep the
     * tapes it prepared at the first of them. 0: new tapes. */
    uint32_t tapes_gen;
    const mpr__tape *tapes;
    const uint32_t *first;
    const float *x, *y, *z;
    float *values;
    float *grad;
} mpr__mesh_points;

/*
 * The crossings of a batch, refined and sampled in one call (the optional
 * `crossings` slot below): for crossing i (grouped by block as in pts) on
 * the edge along axis[i] from p0[i] to p1[i] at parameter t[i] (the end
 * values f0[i], f1[i], the point pts.x/y/z[i] = the first guess), the
 * steps of mesh-refine.h that steps[i] asks for, each with f from the
 * block's tape, then f and its gradient at the last point into
 * pts.values / pts.grad and the point into fx, fy, fz (which may be
 * pts.x, pts.y, pts.z). Exactly what mesh-octree.c's own loop of values
 * calls computes.
 */
typedef struct mpr__mesh_crossings {
    mpr__mesh_points pts;
    const uint8_t *axis, *steps;
    const float *p0, *p1, *t, *f0, *f1;
    float *fx, *fy, *fz;
} mpr__mesh_crossings;

/*
 * Boxes to classify, grouped by octree node: the boxes of node k are
 * [first[k], first[k + 1]) (at most MPR__BATCH = 64 of them: its children),
 * all inside node k's box, where tapes[k] is valid. out[j] gets the sound
 * interval of f over box j (x[j] x y[j] x z[j]); the choice of clause i of
 * tapes[k] for its q-th box goes to choices[64 * (c0 + i) + q], c0 being
 * the clauses of tapes[0 .. k) (the layout mpr__eval_interval_batch writes
 * per node, so mpr__tape_shorten_strided reads it with stride 64). Any
 * sound interval will do (the mesh does not depend on which, see
 * mesh-octree.c), so a device's own rounding is fine.
 */
typedef struct mpr__mesh_boxes {
    uint32_t n_nodes;
    const mpr__tape *tapes;
    const uint32_t *first;
    const mpr__iv *x, *y, *z;
    mpr__iv *out;
    uint8_t *choices;
} mpr__mesh_boxes;

/* What an evaluator context does beyond values and derivs (its features
 * slot; all that it has slots for when that is NULL). */
#define MPR__MESH_EV_CROSSINGS 1u
#define MPR__MESH_EV_INTERVALS 2u

/*
 * The evaluator of the surface stage: what a backend implements to take
 * over the point work (corner values, edge refinement, gradients). The
 * CPU's is in mesh-eval-cpu.c. Every worker thread of the surface stage
 * makes its own context. Calls get up to `batch_blocks` blocks (the
 * points of a block: up to 125 corners, or its crossings); a GPU
 * evaluator sets it large (thousands), the CPU's to two 16^3 nodes'
 * worth. Results must be the
 * root tape's point values (mpr__pt_* rules) bit for bit, so that every
 * evaluator yields the same signs, hence the same mesh topology.
 */
typedef struct mpr__mesh_evaluator {
    const char *name;
    uint32_t batch_blocks;
    /* Makes a context for one worker evaluating shortened tapes of `root`
     * on backend `be` (NULL for the CPU's); NULL on out of memory. Device
     * work may wait for the first call, whose failure is then a status. */
    void *(*ctx_new)(mpr_backend *be, const mpr__tape *root);
    void (*ctx_free)(void *ctx);
    /* f at every point. */
    mpr_status (*values)(void *ctx, const mpr__mesh_points *p);
    /* f and its gradient (forward-mode derivatives) at every point. */
    mpr_status (*derivs)(void *ctx, const mpr__mesh_points *p);
    /* (optional) The crossings' refinement and Hermite samples in one
     * call (a device round trip instead of one per step). NULL: the
     * octree's loop calls values per step, then derivs. */
    mpr_status (*crossings)(void *ctx, const mpr__mesh_crossings *c);
    /* (optional) The interval classification of the leaf blocks of a 64^3
     * tile (the children of its ambiguous 16^3 nodes) in one call; the
     * octree shortens the tapes from the choices. NULL: the CPU's batched
     * interval passes. */
    mpr_status (*intervals)(void *ctx, const mpr__mesh_boxes *b);
    /* (optional) The MPR__MESH_EV_* of the slots above that this context
     * uses (a backend's tuning may turn them off, for comparisons). */
    uint32_t (*features)(void *ctx);
    /* (optional) The whole of stage 1 instead of the CPU's octree: fills
     * outs[0 .. job->threads) (any split; one is enough) with the records
     * mpr__mesh_surface would make: every block holding a surface cell,
     * its surface cells' configurations and face bits, and a Hermite sample
     * per owned crossing, by the rules of mesh-grid.h. NULL: the CPU's
     * octree runs and calls values and derivs. */
    mpr_status (*surface)(mpr__mesh_job *job, mpr__mesh_blocks *outs);
    /* (optional) What the context's last failing call found (a device
     * error's text), or NULL: the job's message then names the stage only. */
    const char *(*errmsg)(void *ctx);
} mpr__mesh_evaluator;

extern const mpr__mesh_evaluator mpr__mesh_cpu_evaluator;

/* ---- the job -------------------------------------------------------- */

struct mpr__mesh_job {
    const mpr__tape *root;
    mpr__mesh_grid grid;
    const mpr_mesh_options *opts;
    const mpr__mesh_evaluator *ev;
    mpr_backend *backend;       /* the evaluator's (borrowed); NULL: the CPU's */
    unsigned threads;
    uint64_t max_bytes;
    atomic_ullong bytes;        /* what the stages hold so far */
    atomic_int cancel;          /* set by a progress callback or a failure */
    atomic_int status;          /* first failure */
    double progress_lo, progress_hi;   /* range of the running stage */
    int refine;                 /* extra regula-falsi steps per crossing */
    char msg[512];              /* the first failure's message (workers
                                   fail on other threads than the caller's) */
    uint32_t comp0[256];        /* pieces of each configuration with no
                                   face joined: 2 bits per edge, count << 24 */
    uint8_t ambiguous[256];     /* mask of a configuration's ambiguous faces */
};

/* Records a failure of the job (first one wins) and stops every worker.
 * Returns st. */
mpr_status mpr__mesh_fail(mpr__mesh_job *job, mpr_status st, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

/* Counts bytes against the job's limit; MPR_ERR_LIMIT (recorded) when
 * they would pass it. */
mpr_status mpr__mesh_account(mpr__mesh_job *job, uint64_t bytes);

/* Runs task(ctx, worker, i) for i in [0, n) on the job's threads (worker 0
 * is the calling thread, which also reports progress). Stops early on a
 * failure or a cancellation; returns the job's status. */
typedef void (*mpr__mesh_task)(void *ctx, unsigned worker, uint32_t i);
mpr_status mpr__mesh_parallel(mpr__mesh_job *job, uint32_t n, mpr__mesh_task task, void *ctx);

/* Calls the progress callback (calling thread only) with a fraction of
 * the running stage; sets job->cancel when it asks to stop. */
void mpr__mesh_progress(mpr__mesh_job *job, double stage_fraction);

/* Growth of mpr__mesh_blocks (0, or -1 on out of memory). */
int mpr__mesh_blocks_reserve(mpr__mesh_blocks *b, size_t blocks, size_t cells, size_t edges);
int mpr__mesh_blocks_add_digon(mpr__mesh_blocks *b, uint32_t block, uint32_t rank, uint32_t face);
void mpr__mesh_blocks_release(mpr__mesh_blocks *b);

/* Stage 1 on the CPU's octree with job->ev for the point work: one
 * mpr__mesh_blocks per worker in outs[0 .. job->threads). */
mpr_status mpr__mesh_surface(mpr__mesh_job *job, mpr__mesh_blocks *outs);

/* ---- QEF ------------------------------------------------------------ */

/* A quadric error function sum_i (n_i . (x - p_i))^2 kept about its mass
 * point m (the mean of the p_i): E(m + d) = d'Ad - 2b'd + c. */
typedef struct mpr__qef {
    float m[3];
    float count;
    float a[6];                 /* xx xy xz yy yz zz */
    float b[3];
    float c;
} mpr__qef;

/* Builds the QEF of n Hermite samples. */
void mpr__qef_build(mpr__qef *q, const mpr__mesh_hermite *const *h, int n);
/* Sum of k QEFs (about their common mass point). */
void mpr__qef_merge(mpr__qef *out, const mpr__qef *const *q, int k);
/* The minimizer in the box [lo, hi] (mesh-qef.c): the pseudo-inverse
 * solution about the mass point with eigenvalues below `tau` times the
 * largest dropped; when that leaves the box, the least-error candidate of
 * every rank's solution clamped to the box and the crease line clipped to
 * it. Writes x and returns E(x). */
double mpr__qef_solve(const mpr__qef *q, double tau, const double lo[3], const double hi[3],
                      double x[3]);
/* The same, also giving the minimizer without the box (xfree) and its
 * rank (0: the mass point, 1 a plane, 2 a crease, 3 a corner). */
double mpr__qef_solve_ex(const mpr__qef *q, double tau, const double lo[3], const double hi[3],
                         double x[3], double xfree[3], int *rank_free);
/* The eigen-decompositions of n <= MPR__QEF_LANES QEFs' matrices (mesh-qef.c;
 * several at once run faster, each with the result it would have alone):
 * eigenvalues l[k] in decreasing order, eigenvectors the columns of V[k]. */
#define MPR__QEF_LANES 4
void mpr__qef_eigen(const mpr__qef *const *q, int n, double (*l)[3], double (*V)[3][3]);
/* mpr__qef_solve_ex from the eigen-decomposition of q's matrix. */
double mpr__qef_solve_eig(const mpr__qef *q, const double l[3], const double V[3][3], double tau,
                          const double lo[3], const double hi[3], double x[3], double xfree[3],
                          int *rank_free);
/* E at x. */
double mpr__qef_error(const mpr__qef *q, const double x[3]);

/* ---- the mesh under construction ------------------------------------ */

typedef struct mpr__mesh_build {
    mpr__mesh_job *job;
    mpr__mesh_blocks all;       /* merged, Morton-sorted */
    _Atomic uint64_t *hkeys;    /* block hash: key + 1 (0 = empty); slots are
                                   taken by compare-exchange (mesh.c) */
    uint32_t *hvals;
    size_t hcap;
    size_t n_verts, n_tris;
    float *pos;                 /* 3 per vertex */
    mpr__qef *qef;              /* per vertex (only when merging) */
    uint64_t *vkey;             /* Morton key of the vertex's leaf cell (merging) */
    uint32_t *tris;             /* 3 per triangle */
} mpr__mesh_build;

/* Stage 5: octree vertex clustering (mesh-simplify.c). */
mpr_status mpr__mesh_simplify(mpr__mesh_build *mb, double max_error, double tau);

/* Morton code of cell coordinates (up to 21 bits each): bits spread by
 * shifts and masks. */
static inline uint64_t mpr__mesh_spread3(uint32_t v) {
    uint64_t x = v & 0x1fffffu;
    x = (x | x << 32) & 0x1f00000000ffffull;
    x = (x | x << 16) & 0x1f0000ff0000ffull;
    x = (x | x << 8) & 0x100f00f00f00f00full;
    x = (x | x << 4) & 0x10c30c30c30c30c3ull;
    x = (x | x << 2) & 0x1249249249249249ull;
    return x;
}

static inline uint32_t mpr__mesh_compact3(uint64_t x) {
    x &= 0x1249249249249249ull;
    x = (x ^ (x >> 2)) & 0x10c30c30c30c30c3ull;
    x = (x ^ (x >> 4)) & 0x100f00f00f00f00full;
    x = (x ^ (x >> 8)) & 0x1f0000ff0000ffull;
    x = (x ^ (x >> 16)) & 0x1f00000000ffffull;
    x = (x ^ (x >> 32)) & 0x1fffffull;
    return (uint32_t)x;
}

static inline uint64_t mpr__mesh_morton3(uint32_t x, uint32_t y, uint32_t z) {
    return mpr__mesh_spread3(x) | mpr__mesh_spread3(y) << 1 | mpr__mesh_spread3(z) << 2;
}

static inline void mpr__mesh_demorton3(uint64_t m, uint32_t c[3]) {
    c[0] = mpr__mesh_compact3(m);
    c[1] = mpr__mesh_compact3(m >> 1);
    c[2] = mpr__mesh_compact3(m >> 2);
}

#if defined(__GNUC__) && defined(__POPCNT__)
static inline int mpr__mesh_popcount(uint64_t x) { return __builtin_popcountll(x); }
static inline int mpr__mesh_ctz(uint64_t x) { return __builtin_ctzll(x); }
#elif defined(__GNUC__)
/* Without the popcnt instruction the builtin is a libgcc call with a
 * table per byte; the bit-parallel count is a few shifts and masks. */
static inline int mpr__mesh_popcount(uint64_t x) {
    x = x - ((x >> 1) & 0x5555555555555555ull);
    x = (x & 0x3333333333333333ull) + ((x >> 2) & 0x3333333333333333ull);
    x = (x + (x >> 4)) & 0x0f0f0f0f0f0f0f0full;
    return (int)((x * 0x0101010101010101ull) >> 56);
}
static inline int mpr__mesh_ctz(uint64_t x) { return __builtin_ctzll(x); }
#else
static inline int mpr__mesh_popcount(uint64_t x) {
    int n = 0;
    for (; x; x &= x - 1) n++;
    return n;
}
static inline int mpr__mesh_ctz(uint64_t x) {
    int n = 0;
    while (!(x & 1u)) { x >>= 1; n++; }
    return n;
}
#endif

#endif /* MPR_MESH_H */
