/*
 * gp-host.h - the host side of the GPU pipeline, written once for the CUDA
 * and OpenCL backends (internal). It owns everything that does not touch a
 * device API: checking and preparing the tape (rebalancing, wave
 * schedules, the device tape format), planning a frame (the hierarchy,
 * the arena layout, the parameter block, the launches), deciding what to
 * grow after a frame, statistics, and writing the caller's images. A
 * backend supplies its device's limits and executes the plan: it owns the
 * arena, copies, launches and waits.
 *
 * A FRAME:
 *   mpr__gp_plan()          -> f.P (parameters), f.ops (what to run), f.arena_bytes
 *   backend                 arena >= f.arena_bytes (a new arena needs
 *                           mpr__gp_root_image() uploaded at offset 0 again),
 *                           writes f.P at f.P.off_params... runs f.ops,
 *                           reads back into its staging buffer, waits
 *   mpr__gp_after()         0 done, 1 render again (something overflowed and
 *                           was grown), or an error status
 *   mpr__gp_write_2d/_3d()  the caller's images from the staging buffer
 */
#ifndef MPR_GP_HOST_H
#define MPR_GP_HOST_H

#include "backend/backend.h"

#include <stddef.h>
#include <stdint.h>

#include "gp-format.h"

/* Kernels: kind x real type (f, d) x slot space (group l, device g). */
enum {
    MPR__GP_K_ROOT_S, MPR__GP_K_ROOT_F, MPR__GP_K_TILES_S, MPR__GP_K_TILES_F,
    MPR__GP_K_POINTS, MPR__GP_K_BRUTE3D, MPR__GP_K_MERGE, MPR__GP_K_COOP_S, MPR__GP_K_COOP_F,
    MPR__GP_NKINDS
};
#define MPR__GP_KID(kind, dbl, glob) (((kind) * 2 + (dbl)) * 2 + (glob))
#define MPR__GP_K_WIDEN (MPR__GP_NKINDS * 4)
#define MPR__GP_NK (MPR__GP_K_WIDEN + 1)

/* The kernel's name (mpr__gp_k_root_s_fl ...), or NULL for a combination
 * that does not exist (fast rules in double). */
const char *mpr__gp_kernel_name(int k);
/* Does kernel k take the level argument (the tiles kernels)? */
int mpr__gp_kernel_takes_level(int k);

/* What the backend tells the planner about its device. */
typedef struct mpr__gp_dev {
    uint32_t nsm;                      /* multiprocessors / compute units */
    uint32_t max_group[MPR__GP_NK];    /* largest group per kernel (0: absent) */
    size_t smem_max;                   /* group memory a group may use */
    size_t max_buffer;                 /* the largest arena */
    int cpu;                           /* a CPU device (OpenCL): small groups */
    int f64;                           /* double kernels exist */
    /* Resident groups of kernel k per multiprocessor for a launch shape,
     * or 0 when unknown (the planner then assumes 2048 threads / SM). */
    int (*occupancy)(void *user, int k, uint32_t threads, size_t smem);
    void *user;
} mpr__gp_dev;

/* Knobs (options.tuning: "key=value,..."; see gpu/README.md). */
typedef struct mpr__gp_tuning {
    uint32_t root2d, root3d;           /* root tile edge; 0 = by view size */
    uint32_t threads2d, threads3d;     /* root group size; 0 = by tape */
    int rebalance;                     /* -1 auto, 0 never, 1 always */
    int space;                         /* -1 auto, 0 group memory only, 1 device memory */
    uint32_t min_keep;                 /* tiles keep their parent's tape unless saving 1/min_keep */
    int demand;                        /* 1 (default): masks and depth frames choose at min/max
                                          by the sign demand too; 2: frames with normals as well,
                                          below the root; 0: by intervals alone */
    int graph;                         /* CUDA: -1 auto, 0 stream, 1 graph */
    long fault;                        /* test only: fail the fault-th device operation (0 none) */
    uint64_t maxmem;                   /* test only: device memory limit (bytes, 0 none) */
    int output;                        /* bench only: 0 = leave the images on the device */
    int nvidia;                        /* OpenCL: accepted for old scripts, no effect (NVIDIA's
                                          driver used to be refused: its frames faulted) */
    int counters;                      /* bench only: 0 = statistics without the device's
                                          counters (device_ms alone, kernels as without stats) */
    int coop;                          /* group-per-child level 1: -1 auto, 0 never, 1 always */
    uint32_t coop_min;                 /* ... for shortened root tapes of at least this many
                                          clauses (0: the default) */
    uint32_t coop_threads;             /* its group size (0: the default) */
    uint32_t coop_max;                 /* ... while the root tiles sent to it have at most this
                                          many children in all (0: the default) */
    int coop_fmt;                      /* its wave tapes: 0 by the root's wave slots, a child a
                                          group; 1 compact, coop_c children a group; -1 auto */
    uint32_t coop_c;                   /* children a group (1, 2, 4, 8; 0: the default) */
    uint32_t coop_k;                   /* most entries of a compact wave tape (0: the default) */
    int coop_pf;                       /* compact: 1 = each wave's first entry loaded a wave ahead */
    int coop_vw;                       /* compact: values by the root's wave slots (1) or by entry
                                          (0); -1: by wave slot where there are fewer than coop_k */
    int simulator;                     /* OpenCL, test only: 1 = accept a device that does not
                                        * report correctly rounded float divide and sqrt or
                                        * denormals (Oclgrind, for its race checks) */
    int sync;                          /* OpenCL, diagnosis: 1 = wait after every step of a
                                          frame, so a failure names its step */
    int opt;                           /* OpenCL: 1 (default) = the kernels built with the
                                          compiler's optimizer, 0 = with -cl-opt-disable (PoCL
                                          3.1: seconds to build instead of 13 minutes a root
                                          kernel, frames 3.5-6x slower) */
    int params;                        /* OpenCL: 0 = parameters in a __constant buffer,
                                          1 = in the arena (device memory), as CUDA reads them */
    int mesh;                          /* the mesher's evaluator: MPR__MESH_EV_* bits it uses
                                          (1 crossings in one call, 2 interval passes; -1: the
                                          backend's default: 3) */
    int jit;                           /* CUDA, compiled leaves in 2D: -1 auto (the default:
                                          measured against the interpreted levels per view,
                                          compiled once a tape has drawn 3 frames), 0 never,
                                          1 whenever the tape's module is ready */
    long jit_wait;                     /* ms an upload waits for the module (-1: until it is
                                          compiled; 0, the default: not at all) */
    long readk;                        /* CUDA: how a frame's results reach the pinned staging
                                          buffer (mapped into the device's address space):
                                          -1 auto (the default: a copy kernel writing the
                                          mapped memory for reads up to MPR__GP_READK_MAX bytes,
                                          the copy engine above), 0 always the copy engine
                                          (cudaMemcpyAsync), 1 always the kernel */
    long narrow2d;                     /* root tiles from which a 2D frame's root groups use the
                                          narrow (3D) schedule: -1 auto (the multiprocessors'
                                          count), 0 never */
    uint32_t leaf_root;                /* the compiled leaves' root tile edge: 16, 32 or 64
                                          (0: by view size) */
    uint32_t leaf_threads;             /* their kernel's block size: 64, 128, 256 (0: 256) */
    int jroot;                         /* the compiled leaves' root level for a tape of at most
                                          MPR__GP_JROOT_MAX clauses (its module then has the
                                          interval function too): -1 auto (the default: 1 on
                                          16^2 root tiles unless leaf_root or root2d pins
                                          them), 0 interpreted, 1 a compiled kernel (a thread a root tile) before the
                                          leaf kernel, 2 one fused kernel (a group a root tile:
                                          its interval, then its pixels), 3 no root level: the
                                          leaf kernel on every tile, unguided (the compiled
                                          brute force) */
    int leaf_sub;                      /* 1: the compiled leaves cut each ambiguous root tile
                                          into 32 sub-tiles, classified by the module's guided
                                          interval code, their pixels guided by their own
                                          choices (kernel mpr__leafs_k2d), where the module has
                                          it (built so only then); 0 (the default): not, and the
                                          module is built without it (measured slower but on
                                          the largest views, and NVRTC 3-5x slower on long
                                          tapes: bench/RESULTS.md) */
    int jit3d;                         /* CUDA, compiled 3D points and normals (float, not brute
                                          force; a tape of at most MPR__GP_LEAF3D_MAX clauses,
                                          whose module then has them): 1 whenever the module
                                          is ready (the interpreted levels above, the points
                                          guided by the root tiles' choices), 2 the last
                                          interval level compiled too (sound frames, at most
                                          MPR__GP_LEAF3D_WORDS choice words; its children's
                                          refined choices guide the points), -1 auto (the
                                          default: 2 where it can be, else 1, against the
                                          interpreted levels per view as jit auto does in 2D),
                                          0 never */
} mpr__gp_tuning;

/* The largest tape whose compiled-leaf module also has the 3D kernels
 * (tuning jit3d; the derivative function doubles NVRTC's work, which the
 * 2D giants text and prospero are spared). */
#define MPR__GP_LEAF3D_MAX 2048u
/* ... and tuning jit3d=2, whose interval kernel keeps its 64 children's
 * words in group memory (at most 48 KiB) */
#define MPR__GP_LEAF3D_WORDS 192u

/* tuning readk auto: the largest read a copy kernel makes (above it the
 * copy engine's bandwidth wins; bench/RESULTS.md "Results through mapped
 * memory") */
#define MPR__GP_READK_MAX (1u << 20)

/* The largest tape whose compiled-leaf module also has the interval
 * function (tuning jroot): inlined interval rules compile slowly (a
 * 6000-clause tape took NVRTC 15 minutes, bench/RESULTS.md). */
#define MPR__GP_JROOT_MAX 1024u

/* The most choice words a tape may have for its module to carry the
 * sub-tile leaves (tuning leaf_sub): their kernel keeps 32 sub-tiles'
 * words in group memory, at most 48 KiB. Tapes longer than
 * MPR__GP_JROOT_MAX get the interval rules outlined (codegen's
 * `outline`), which NVRTC compiles in a fraction of the time. */
#define MPR__GP_LEAFSUB_WORDS 384u

/* One step of a frame. LEAF: a kernel of the tape's compiled module (the
 * backend's; CUDA only, see mpr__gp.jit_*), `groups` blocks of `threads`:
 * level 0 the leaf kernel, 1 the compiled root level, 2 the fused root
 * and leaves, 3 the leaf kernel unguided on every tile (tuning jroot), 4
 * the sub-tile leaves (leaf_sub); 5 the 3D points, 6 the 3D merge, 7 the
 * 3D last interval level (jit3d, whose kernels read mpr__gp_params.leaf3;
 * 7 takes `smem` bytes of group memory). */
enum { MPR__GP_OP_CLEAR, MPR__GP_OP_LAUNCH, MPR__GP_OP_READ, MPR__GP_OP_LEAF };
typedef struct mpr__gp_op {
    int kind;
    int kernel;                 /* LAUNCH: MPR__GP_K_* id */
    uint32_t groups, threads, level;
    size_t smem;
    uint64_t off, bytes;        /* CLEAR, READ: arena range */
    size_t stage;               /* READ: offset in the staging buffer */
} mpr__gp_op;

#define MPR__GP_MAXOPS 16

typedef struct mpr__gp_frame {
    mpr__gp_params P;
    mpr__gp_op ops[MPR__GP_MAXOPS];
    int nops;
    uint64_t arena_bytes;       /* the arena this frame needs */
    size_t stage_bytes;         /* host staging: counters at 0, outputs behind */
    size_t stage_out;           /* where outputs start in staging */
    size_t off_d, off_n, off_s; /* 3D: images in staging, from stage_out */
    int is3d, dbl, sound;
    int shade_rgb, want_depth, want_norm, want_shade;
    int no_output;              /* tuning output=0, or params.on_device */
    int no_ctr;                 /* the counters neither cleared nor read: a
                                   frame of the compiled leaves on a compiled
                                   root or none, without statistics, writes
                                   none and uses no pool or list */
    int leaf;                   /* the compiled leaves draw this 2D frame */
    int jroot;                  /* ... and their root level is compiled too:
                                   1 a kernel of its own, 2 fused, 3 none (tuning jroot) */
    int leafsub;                /* ... by the sub-tile kernel (tuning leaf_sub) */
    int leaf3;                  /* 3D: points and merge by the compiled kernels */
} mpr__gp_frame;

/* The pipeline's host state, one per backend. */
typedef struct mpr__gp {
    mpr__gp_dev dev;
    mpr__gp_tuning tune;
    size_t pool_first;          /* options.pool_bytes / 8; 0 default */
    int pool_fixed;
    /* the uploaded tape (rebalanced or as given) */
    int have_tape;
    uint64_t code_serial;       /* of the tape whose clauses are resident */
    uint32_t n, ns, nconsts, nmm, root_out, waves_in, waves_out;
    uint32_t ndem;                     /* min/max with a sign demand (MPR__GP_FL_LT / _GT) */
    uint32_t *root;             /* the root region, cells (2 words each) */
    size_t root_cells;
    float *consts_f;
    double *consts_d;
    struct { uint32_t threads, cell, steps, wslots, bits, res, resbit, widest, waves; } sched[2];
    uint32_t widest;
    /* adaptive sizes, kept across frames */
    uint32_t slot_bound;
    uint64_t pool_cells;
    uint32_t list_cap[2][MPR__GP_NLISTS + 1];   /* per 2D / 3D */
    uint32_t last_edge[2][MPR__GP_MAXLEV];
    /* tuning coop auto: the last frame of this view (2D / 3D) had more
     * children than coop_max, so the root writes no wave tapes */
    struct { uint32_t w, h, d, skip; } coop_seen[2];
    /* compact wave tapes, tuning coop_k auto: the most entries a wave tape
     * of the last frame of this view (2D / 3D) had */
    struct { uint32_t w, h, d, k; } coop_kseen[2];
    /* test hook: device operations so far (see tuning.fault) */
    long ops_seen;
    /* the last frame, kept on the device when it had params.on_device
     * (backend.c knows whether it still is) */
    mpr__gp_frame kept;
    /* Compiled leaves (CUDA): when the backend sets jit_extra (its kernel
     * text, codegen.h part 6), an upload also writes the choice map into
     * the root region (jit_map: cell; jit_words words a tile) and either
     * the tape's module source (jit_src, jit_len: the uploaded tape's
     * guided point function + jit_extra) when jit_eager, or the tape as it
     * went to the device (jit_tape), from which mpr__gp_leaf_make writes
     * the source when the backend first wants it (about 15 ms for a
     * 6000-clause tape, which a one-off render need not pay). The backend
     * compiles it, and sets jit_frame before mpr__gp_plan for a frame the
     * leaves should draw. */
    const char *jit_extra;
    int jit_eager;
    mpr_tape *jit_tape;
    char *jit_src;
    size_t jit_len;
    uint32_t jit_map, jit_words;
    int jit_root;               /* the module has the root kernels (a tape of at
                                   most MPR__GP_JROOT_MAX clauses) */
    int jit_sub;                /* the module has the sub-tile leaves (tuning
                                   leaf_sub; at most MPR__GP_LEAFSUB_WORDS words) */
    int jit_3d;                 /* the module has the 3D kernels (at most
                                   MPR__GP_LEAF3D_MAX clauses): 1 the points and
                                   merge, 2 also the last interval level */
    int jit_frame;              /* 1: the compiled leaves (3D: points and
                                   merge); 2: they, with no root level when
                                   jroot is auto (jroot=3) */
} mpr__gp;

/* Fills g (zeroed) from the options; MPR_ERR_INVALID (message set on be)
 * for a tuning string that does not parse. */
mpr_status mpr__gp_init(mpr_backend *be, mpr__gp *g, const mpr_backend_options *o);
void mpr__gp_release(mpr__gp *g);

/* Checks the tape, rebalances it and builds the root region (device tape
 * and wave schedules) and constants; for a binding of the resident tape
 * (same code_serial) only the constants. On failure the old tape is gone. */
mpr_status mpr__gp_upload(mpr_backend *be, mpr__gp *g, const mpr_tape *tape);

/* The compiled leaves of the uploaded tape: 1 when they can be had
 * (jit_extra set, clauses uploaded since the last binding); make writes
 * jit_src from jit_tape if it is not there yet. */
int mpr__gp_leaf_able(const mpr__gp *g);
mpr_status mpr__gp_leaf_make(mpr__gp *g);

/* The module source of the compiled leaves for tape t as it goes to the
 * device (rebalanced as mpr__gp_upload would, with tuning rebalance r:
 * -1 auto; sub: tuning leaf_sub), with kernel text `extra`: what mpr__gp_upload puts in jit_src,
 * for tools that compile it ahead (bench/gpu-brute --prebuild-leaf). The
 * caller frees *src. */
mpr_status mpr__gp_leaf_source(const mpr_tape *tape, int r, int sub, const char *extra, char **src, size_t *len);

/* Widens one row of w mask bits (least significant first) into w GRAY8
 * pixels, 0 or 255: simd 1 with AVX2 where the CPU has it (x86-64), 0
 * with the byte table only (bench/widen-bench compares them). */
void mpr__gp_widen_row(const uint8_t *src, uint8_t *dst, uint32_t w, int simd);

/* Arena offsets of what mpr__gp_upload prepared: constants (float, then
 * double) and the root region, which starts the pool. */
uint64_t mpr__gp_off_consts(const mpr__gp *g);
uint64_t mpr__gp_off_consts_d(const mpr__gp *g);
uint64_t mpr__gp_off_pool(const mpr__gp *g);
/* Where the parameter block and the counters sit in every arena. */
#define MPR__GP_OFF_PARAMS 0u
#define MPR__GP_OFF_CTR 1024u

/* Plans a frame. outputs: 2D mask (only its presence matters); 3D each
 * may be NULL. */
mpr_status mpr__gp_plan(mpr_backend *be, mpr__gp *g, mpr__gp_frame *f, const mpr__xform *xf,
                        const mpr_view *v, const mpr_render_params *p, int is3d,
                        const mpr_image *depth, const mpr_image *normals, const mpr_image *shaded);

/* After a frame's counters are back (at staging offset 0): 0 done, 1 the
 * frame must be rendered again (grown), or a status (message set). */
int mpr__gp_after(mpr_backend *be, mpr__gp *g, const mpr__gp_frame *f, const void *stage,
                  mpr_status *st);

/* What still overflowed in a frame (flags, list lengths / capacities,
 * slots), for the backends' error message. */
void mpr__gp_overflow_what(const mpr__gp_frame *f, const void *stage, char *buf, size_t n);

void mpr__gp_stats(const mpr__gp *g, const mpr__gp_frame *f, const void *stage,
                   const mpr_view *v, mpr_stats *s);

/* The caller's images from the staging buffer. */
void mpr__gp_write_2d(const mpr__gp_frame *f, const void *stage, mpr_image *mask);
void mpr__gp_write_3d(const mpr__gp_frame *f, const void *stage, mpr_image *depth,
                      mpr_image *normals, mpr_image *shaded);

/* Frames kept on the device (params.on_device; mpr.h): the backend
 * keeps the frame after it rendered (mpr__gp_keep); a fetch runs the READ
 * steps of mpr__gp_fetch_plan (images into staging as the frame would
 * have put them), then mpr__gp_write_2d / _3d with that plan;
 * mpr__gp_kept_image gives an image's arena offset and row stride (2D:
 * the GRAY8 mask the frame's widen step wrote). */
void mpr__gp_keep(mpr__gp *g, const mpr__gp_frame *f);
void mpr__gp_fetch_plan(const mpr__gp *g, mpr__gp_frame *r);
void mpr__gp_kept_image(const mpr__gp *g, int which, uint64_t *off, size_t *stride);

/* ---- the mesher's points (gp-mesh.c) ----------------------------- */

/*
 * What a GPU backend does for the mesher's point evaluator (gp-mesh.c
 * packs the batches: tapes, points, the layout of gp-format.h). Each of
 * the mesher's worker threads opens its own device state (a stream or
 * queue, a device buffer, a host staging buffer), so workers run batches
 * side by side. Failures write their text into msg (cap bytes) and
 * return a status (MPR_ERR_NOMEM for memory, MPR_ERR_DEVICE otherwise);
 * nothing is written to the backend's message (workers are other threads).
 */
typedef struct mpr__gp_mesh_dev {
    /* Per-worker device state of backend be; NULL on out of memory (device
     * work waits for the first run). */
    void *(*open)(mpr_backend *be);
    void (*close)(void *d);
    /* The MPR__MESH_EV_* features of the evaluator that backend be's
     * tuning leaves on (tuning `mesh`). */
    uint32_t (*features)(mpr_backend *be);
    /* The most threads one launch should run (the kernel loops over the
     * points with them). */
    uint32_t (*max_threads)(void *d);
    /* A host buffer of at least `bytes` (kept until the next call or close;
     * pinned where that helps) whose first `keep` bytes are the last
     * buffer's, or NULL with msg set. */
    uint8_t *(*stage)(void *d, size_t bytes, size_t keep, char *msg, size_t cap);
    /* Copies stage[in_from, in_bytes) to the same place of a device buffer
     * of at least dev_bytes (all of stage[0, in_bytes) when that buffer is
     * new: the bytes below in_from are the last run's otherwise), runs
     * mpr__gp_k_mesh(buffer, *M) on groups x threads, copies the results
     * ([M->off_out, M->off_scratch)) back into the stage at the same
     * offset, and waits. */
    mpr_status (*run)(void *d, size_t in_from, size_t in_bytes, uint64_t dev_bytes, const mpr__gp_mesh_params *M,
                      uint32_t groups, uint32_t threads, char *msg, size_t cap);
} mpr__gp_mesh_dev;

/* The backends' device steps, and the evaluators gp-mesh.c makes of them
 * (their backends' mesh slots). */
#ifdef MPR_HAVE_CUDA
extern const mpr__gp_mesh_dev mpr__cuda_mesh_dev;        /* cuda/cuda-backend.cu */
extern const struct mpr__mesh_evaluator mpr__cuda_mesh_evaluator;
#endif
#ifdef MPR_HAVE_OPENCL
extern const mpr__gp_mesh_dev mpr__opencl_gp_mesh_dev;      /* opencl/opencl-gp.c */
extern const struct mpr__mesh_evaluator mpr__opencl_mesh_evaluator;
#endif

/* The test hook: 1 if this device operation must fail (tuning.fault). */
static inline int mpr__gp_fault(mpr__gp *g) {
    return g->tune.fault > 0 && ++g->ops_seen == g->tune.fault;
}

#endif /* MPR_GP_HOST_H */
