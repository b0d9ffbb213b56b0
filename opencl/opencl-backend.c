/*
 * opencl.c - the OpenCL backend: the paper's tile hierarchy on any OpenCL
 * 1.2+ device with cl_khr_fp64 (see opencl/README.md).
 *
 * One render is a short sequence of launches on one in-order queue:
 *   2D: 64^2 tiles -> 8^2 subtiles -> pixels -> compose the mask;
 *   3D: 64^3 -> 16^3 -> 4^3 tiles -> voxel columns -> compose the depth
 *       -> normals (when normals or shading are wanted).
 * Between levels the host reads the counter block: it learns how many
 * tiles are ambiguous (the next launch's size), sizes the next lists
 * exactly, and grows the clause pool if a tile ran out of room. Normals are
 * packed into RGB8 and shaded on the host with the same expressions as the
 * CPU backend, so every backend writes the same bytes for the same normal.
 *
 * All device memory belongs to the backend and is reused across renders;
 * buffers only grow. Every OpenCL failure is recorded with the error's name
 * and unwound through `goto fail`.
 */
#include "config.h"

#include "opencl-device.h"  /* the OpenCL headers and backend/backend.h */
#include "opencl-shared.h"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* The program text (opencl/opencl-embed.sh writes opencl-kernels-src.c at build time). */
extern const char *const mpr__opencl_source[];
extern const size_t mpr__opencl_source_count;

_Static_assert(sizeof(mpr__clause) == 16, "clause layout shared with the kernels");
_Static_assert(sizeof(mpr__cl_tile) == 32, "tile layout shared with the kernels");
_Static_assert(sizeof(mpr__iv) == 8 && sizeof(mpr__dv) == 16, "slot layouts");

/* Limits that keep every 32-bit device index exact: the pool counter can
 * overshoot its capacity by at most one request per work item in flight,
 * and stride * root length is bounded by the choices buffer. */
#define MPR__CL_POOL_MAX   (1u << 30)          /* clauses */
#define MPR__CL_CHOICES_MAX ((size_t)1 << 31)  /* bytes */

enum {
    MPR__CL_K_TILES,
    MPR__CL_K_POINTS2D,
    MPR__CL_K_VOXELS,
    MPR__CL_K_COMPOSE2D,
    MPR__CL_K_COMPOSE3D,
    MPR__CL_K_NORMALS,
    MPR__CL_K_COUNT
};

static const char *const mpr__cl_knames[MPR__CL_K_COUNT] = {
    "mpr_tiles", "mpr_points2d", "mpr_voxels", "mpr_compose2d", "mpr_compose3d", "mpr_normals",
};

typedef struct mpr__clbuf {
    cl_mem mem;
    size_t size;
} mpr__clbuf;

/* Lists: the root entry, then ambiguous and filled tiles per level. */
enum { MPR__CL_L_ROOT = 0, MPR__CL_L_AMB = 1, MPR__CL_L_FILLED = 4, MPR__CL_L_COUNT = 7 };

typedef struct mpr__cl {
    cl_device_id dev;
    cl_context ctx;
    cl_command_queue q;
    cl_program prog;
    cl_kernel k[MPR__CL_K_COUNT];
    size_t local;                /* work-group size of every launch */
    size_t max_alloc;
    cl_ulong global_mem;
    uint32_t max_stride;         /* cap on work items of one launch */

    /* The resident tape. */
    uint32_t root_len, n_slots, n_consts, out, out_is_const;
    uint32_t pool_cap;           /* clauses */
    mpr__clbuf pool, consts;
    uint64_t pool_first;         /* first capacity (clauses) from the options; 0 = default */
    int pool_fixed;              /* never grow: tiles keep their parents' tapes */
    cl_uint cus;                 /* compute units */

    /* Scratch for `stride` work items (sized by upload). */
    uint32_t stride;
    mpr__clbuf slots, choices, live;

    /* Per render, reused. */
    mpr__clbuf xform, ctr, maps, mask, normals;
    mpr__clbuf list[MPR__CL_L_COUNT];
    uint32_t list_cap[MPR__CL_L_COUNT];
    uint32_t counters[MPR__CL_CTR_COUNT];
    /* The first command and the last copy of a render (device_ms). */
    cl_event ev_first, ev_last;
} mpr__cl;

/* ---- errors -------------------------------------------------------- */

#define MPR__CL_TRY(expr, what)                                                 \
    do {                                                                       \
        cl_int e_ = (expr);                                                    \
        if (e_ != CL_SUCCESS) { st = mpr__cl_fail(be, e_, what); goto fail; } \
    } while (0)

/* ---- buffers ------------------------------------------------------- */

static void mpr__clbuf_release(mpr__clbuf *b) {
    if (b->mem) clReleaseMemObject(b->mem);
    b->mem = NULL;
    b->size = 0;
}

/* Makes b hold at least `bytes` (contents are not kept). */
static mpr_status mpr__cl_reserve(mpr_backend *be, mpr__cl *c, mpr__clbuf *b, size_t bytes,
                                  const char *what) {
    /* Multiples of 16 bytes, so a 4-byte fill pattern always fits. */
    bytes = bytes < 64 ? 64 : (bytes + 15) & ~(size_t)15;
    if (b->mem && b->size >= bytes) return MPR_OK;
    if (bytes > c->max_alloc)
        return mpr__be_fail(be, MPR_ERR_LIMIT,
                            "OpenCL: the %s needs %zu bytes, more than one buffer of this "
                            "device may hold (%zu)", what, bytes, c->max_alloc);
    /* Grow by half again at least, so a series of larger renders does
     * not reallocate every time. */
    size_t want = b->size + b->size / 2;
    if (want < bytes || want > c->max_alloc) want = bytes;
    mpr__clbuf_release(b);
    cl_int e = CL_SUCCESS;
    cl_mem m = clCreateBuffer(c->ctx, CL_MEM_READ_WRITE, want, NULL, &e);
    if (!m) {
        char msg[96];
        snprintf(msg, sizeof msg, "allocating the %s (%zu bytes)", what, want);
        return mpr__cl_fail(be, e, msg);
    }
    b->mem = m;
    b->size = want;
    return MPR_OK;
}

static cl_int mpr__cl_zero(mpr__cl *c, mpr__clbuf *b, size_t bytes) {
    static const cl_uint zero = 0;
    return clEnqueueFillBuffer(c->q, b->mem, &zero, sizeof zero, 0, (bytes + 3) & ~(size_t)3, 0,
                               NULL, NULL);
}

/* Kernel arguments as (size, pointer) pairs, ended by MPR__CL_END; the
 * count must be the kernel's (checked, so a mismatch is an error rather
 * than a garbage argument). */
static cl_int mpr__cl_args(cl_kernel k, ...) {
    va_list ap;
    va_start(ap, k);
    cl_int e = CL_SUCCESS;
    cl_uint i = 0, want = 0;
    for (;; i++) {
        size_t sz = va_arg(ap, size_t);
        if (sz == 0) break;
        const void *p = va_arg(ap, const void *);
        if (e == CL_SUCCESS) e = clSetKernelArg(k, i, sz, p);
    }
    va_end(ap);
    if (e == CL_SUCCESS)
        e = clGetKernelInfo(k, CL_KERNEL_NUM_ARGS, sizeof want, &want, NULL);
    if (e == CL_SUCCESS && want != i) e = CL_INVALID_KERNEL_ARGS;
    return e;
}
#define MPR__CL_END ((size_t)0)
#define MPR__CL_MEM(b) sizeof(cl_mem), (const void *)&(b).mem
#define MPR__CL_VAL(v) sizeof(v), (const void *)&(v)

/* ---- device selection and setup ------------------------------------ */

static void mpr__cl_events_release(mpr__cl *c) {
    if (c->ev_first) clReleaseEvent(c->ev_first);
    if (c->ev_last) clReleaseEvent(c->ev_last);
    c->ev_first = c->ev_last = NULL;
}

/* Milliseconds from the start of the render's first command to the end of
 * its last copy (0 if the driver cannot say). */
static double mpr__cl_device_ms(mpr__cl *c) {
    cl_ulong t0 = 0, t1 = 0;
    if (!c->ev_first || !c->ev_last ||
        clGetEventProfilingInfo(c->ev_first, CL_PROFILING_COMMAND_START, sizeof t0, &t0, NULL) !=
            CL_SUCCESS ||
        clGetEventProfilingInfo(c->ev_last, CL_PROFILING_COMMAND_END, sizeof t1, &t1, NULL) !=
            CL_SUCCESS || t1 < t0)
        return 0.0;
    return (double)(t1 - t0) * 1e-6;
}

static void mpr__cl_destroy(mpr__cl *c) {
    if (!c) return;
    mpr__cl_events_release(c);
    mpr__clbuf *bufs[] = {&c->pool, &c->consts, &c->slots, &c->choices, &c->live, &c->xform,
                          &c->ctr, &c->maps, &c->mask, &c->normals};
    for (size_t i = 0; i < sizeof bufs / sizeof bufs[0]; i++) mpr__clbuf_release(bufs[i]);
    for (int i = 0; i < MPR__CL_L_COUNT; i++) mpr__clbuf_release(&c->list[i]);
    for (int i = 0; i < MPR__CL_K_COUNT; i++)
        if (c->k[i]) clReleaseKernel(c->k[i]);
    if (c->prog) clReleaseProgram(c->prog);
    if (c->q) clReleaseCommandQueue(c->q);
    if (c->ctx) clReleaseContext(c->ctx);
    mpr__free(c);
}

static mpr_status mpr__cl_build(mpr_backend *be, mpr__cl *c, const char *name,
                                const char *extra) {
    mpr_status st = MPR_OK;
    cl_int e = CL_SUCCESS;
    char opts[1024] = "-cl-fp32-correctly-rounded-divide-sqrt";
    if (extra && *extra) {
        size_t n = strlen(opts), m = strlen(extra);
        if (m >= sizeof opts - n - 1)
            return mpr__be_fail(be, MPR_ERR_INVALID, "OpenCL: compiler options are too long");
        opts[n] = ' ';
        memcpy(opts + n + 1, extra, m + 1);
    }
    c->prog = clCreateProgramWithSource(c->ctx, (cl_uint)mpr__opencl_source_count,
                                        (const char **)mpr__opencl_source, NULL, &e);
    if (!c->prog) return mpr__cl_fail(be, e, "clCreateProgramWithSource");
    e = clBuildProgram(c->prog, 1, &c->dev, opts, NULL, NULL);
    if (e != CL_SUCCESS) {
        size_t n = 0;
        char *log = NULL;
        if (clGetProgramBuildInfo(c->prog, c->dev, CL_PROGRAM_BUILD_LOG, 0, NULL, &n) ==
                CL_SUCCESS && n > 0 && (log = mpr__malloc(n + 1)) != NULL) {
            if (clGetProgramBuildInfo(c->prog, c->dev, CL_PROGRAM_BUILD_LOG, n, log, NULL) !=
                CL_SUCCESS)
                n = 0;
            log[n] = 0;
        }
        st = mpr__be_fail(be, n > 0 && !log ? MPR_ERR_NOMEM : MPR_ERR_DEVICE,
                          "OpenCL: building the kernels for %s failed: %s (%d); options '%s'; "
                          "compiler log: %s", name, mpr__cl_errname(e), (int)e, opts,
                          log && *log ? log : "(empty)");
        mpr__free(log);
        return st;
    }
    for (int i = 0; i < MPR__CL_K_COUNT; i++) {
        c->k[i] = clCreateKernel(c->prog, mpr__cl_knames[i], &e);
        if (!c->k[i]) return mpr__cl_fail(be, e, mpr__cl_knames[i]);
        size_t wg = 0;
        e = clGetKernelWorkGroupInfo(c->k[i], c->dev, CL_KERNEL_WORK_GROUP_SIZE, sizeof wg, &wg,
                                     NULL);
        if (e != CL_SUCCESS) return mpr__cl_fail(be, e, "clGetKernelWorkGroupInfo");
        while (c->local > wg && c->local > 1) c->local /= 2;
    }
    return MPR_OK;
}

static mpr_status mpr__cl_init(mpr_backend *be, const mpr_backend_options *opts) {
    const int device = opts->device;
    mpr__cl *c = mpr__calloc(1, sizeof *c);
    if (!c) return mpr__be_fail(be, MPR_ERR_NOMEM, "out of memory");
    c->pool_first = opts->pool_bytes / sizeof(mpr__clause);
    c->pool_fixed = opts->pool_fixed != 0;
    mpr_status st = MPR_OK;
    cl_int e = CL_SUCCESS;
    cl_platform_id pl = NULL;
    char name[128], pname[128], ver[128], drv[64];
    if ((st = mpr__cl_pick(be, device, &c->dev, &pl)) != MPR_OK) goto fail;
    if (mpr__cl_str(c->dev, CL_DEVICE_NAME, name, sizeof name) ||
        mpr__cl_str(c->dev, CL_DEVICE_VERSION, ver, sizeof ver) ||
        mpr__cl_str(c->dev, CL_DRIVER_VERSION, drv, sizeof drv)) {
        st = mpr__be_fail(be, MPR_ERR_NOMEM, "out of memory reading device information");
        goto fail;
    }
    if ((st = mpr__cl_check(be, c->dev, name, 0)) != MPR_OK) goto fail;
    if (clGetPlatformInfo(pl, CL_PLATFORM_NAME, sizeof pname, pname, NULL) != CL_SUCCESS)
        pname[0] = 0;
    pname[sizeof pname - 1] = 0;

    cl_ulong max_alloc = 0;
    cl_uint cus = 1;
    cl_device_type type = 0;
    size_t max_wg = 0;
    MPR__CL_TRY(clGetDeviceInfo(c->dev, CL_DEVICE_MAX_MEM_ALLOC_SIZE, sizeof max_alloc, &max_alloc,
                               NULL), "clGetDeviceInfo");
    MPR__CL_TRY(clGetDeviceInfo(c->dev, CL_DEVICE_GLOBAL_MEM_SIZE, sizeof c->global_mem,
                               &c->global_mem, NULL), "clGetDeviceInfo");
    MPR__CL_TRY(clGetDeviceInfo(c->dev, CL_DEVICE_MAX_COMPUTE_UNITS, sizeof cus, &cus, NULL),
               "clGetDeviceInfo");
    MPR__CL_TRY(clGetDeviceInfo(c->dev, CL_DEVICE_TYPE, sizeof type, &type, NULL),
               "clGetDeviceInfo");
    MPR__CL_TRY(clGetDeviceInfo(c->dev, CL_DEVICE_MAX_WORK_GROUP_SIZE, sizeof max_wg, &max_wg,
                               NULL), "clGetDeviceInfo");
    c->max_alloc = max_alloc > (cl_ulong)SIZE_MAX ? SIZE_MAX : (size_t)max_alloc;
    /* 64 work items = one 8x8 subtile, or four 4x4 voxel columns blocks:
     * a work group then shares one tape. */
    c->local = 64;
    while (c->local > max_wg && c->local > 1) c->local /= 2;
    /* A CPU device gains nothing from more work items than it has lanes;
     * fewer keeps the scratch in cache. A GPU wants many in flight. */
    c->max_stride = (type & CL_DEVICE_TYPE_GPU) ? (1u << 17) : 256u * (cus ? cus : 1);

    c->ctx = clCreateContext(NULL, 1, &c->dev, NULL, NULL, &e);
    if (!c->ctx) { st = mpr__cl_fail(be, e, "clCreateContext"); goto fail; }
    c->q = clCreateCommandQueue(c->ctx, c->dev, CL_QUEUE_PROFILING_ENABLE, &e);
    if (!c->q) { st = mpr__cl_fail(be, e, "clCreateCommandQueue"); goto fail; }
    c->cus = cus;
    if ((st = mpr__cl_build(be, c, name, opts->compiler_options)) != MPR_OK) goto fail;
    if (c->local < 1) c->local = 1;
    c->max_stride -= c->max_stride % (uint32_t)c->local;
    if ((st = mpr__cl_reserve(be, c, &c->xform, sizeof(mpr__xform), "view transform")) ||
        (st = mpr__cl_reserve(be, c, &c->ctr, sizeof c->counters, "counter block")) ||
        (st = mpr__cl_reserve(be, c, &c->list[MPR__CL_L_ROOT], sizeof(mpr__cl_tile), "root list")))
        goto fail;
    c->list_cap[MPR__CL_L_ROOT] = 1;
    snprintf(be->device, sizeof be->device, "%.90s (%.50s, %.60s, driver %.40s)", name, pname,
             ver, drv);
    be->ctx = c;
    return MPR_OK;
fail:
    mpr__cl_destroy(c);
    return st;
}

static void mpr__cl_free(mpr_backend *be) {
    mpr__cl_destroy(be->ctx);
    be->ctx = NULL;
}

/* ---- the tape ------------------------------------------------------ */

/* Grows the pool to at least `need` clauses, keeping its first `used`. */
static mpr_status mpr__cl_grow_pool(mpr_backend *be, mpr__cl *c, uint64_t need, uint32_t used) {
    uint64_t cap = (uint64_t)c->pool_cap * 2;
    if (cap < need) cap = need;
    if (cap > MPR__CL_POOL_MAX) cap = MPR__CL_POOL_MAX;
    if (cap * sizeof(mpr__clause) > c->max_alloc) cap = c->max_alloc / sizeof(mpr__clause);
    if (cap <= c->pool_cap) return MPR_OK;    /* tiles keep their parents' tapes */
    mpr_status st = MPR_OK;
    cl_int e = CL_SUCCESS;
    cl_mem m = clCreateBuffer(c->ctx, CL_MEM_READ_WRITE, (size_t)cap * sizeof(mpr__clause), NULL, &e);
    if (!m) return mpr__cl_fail(be, e, "allocating the clause pool");
    if (used) {
        e = clEnqueueCopyBuffer(c->q, c->pool.mem, m, 0, 0, (size_t)used * sizeof(mpr__clause), 0,
                                NULL, NULL);
        if (e != CL_SUCCESS) {
            clReleaseMemObject(m);
            return mpr__cl_fail(be, e, "copying the clause pool");
        }
    }
    mpr__clbuf_release(&c->pool);
    c->pool.mem = m;
    c->pool.size = (size_t)cap * sizeof(mpr__clause);
    c->pool_cap = (uint32_t)cap;
    return st;
}

static mpr_status mpr__cl_upload(mpr_backend *be, const mpr_tape *tape) {
    mpr__cl *c = be->ctx;
    const mpr__tape *t = mpr__tape_get(tape);
    mpr_status st = MPR_OK;
    if (!t) return mpr__be_fail(be, MPR_ERR_INVALID, "not a live tape");
    /* Every index is checked here once, so kernels never index out of
     * bounds whatever the tape holds. */
    if (t->n_slots < MPR__FIRST_SLOT ||
        (t->out_is_const ? t->out >= t->n_consts : t->out >= t->n_slots))
        return mpr__be_fail(be, MPR_ERR_INVALID, "OpenCL: malformed tape (result index)");
    for (uint32_t i = 0; i < t->n_clauses; i++) {
        const mpr__clause *k = &t->clauses[i];
        int ar = mpr_op_arity(k->op);
        if (ar < 1 || k->out < MPR__FIRST_SLOT || k->out >= t->n_slots ||
            k->a >= ((k->flags & MPR__ARG_A_CONST) ? t->n_consts : t->n_slots) ||
            (ar == 2 && k->b >= ((k->flags & MPR__ARG_B_CONST) ? t->n_consts : t->n_slots)) ||
            (ar == 1 && (k->flags & MPR__ARG_B_CONST) && k->b >= t->n_consts) ||
            (ar == 1 && !(k->flags & MPR__ARG_B_CONST) && k->b >= t->n_slots))
            return mpr__be_fail(be, MPR_ERR_INVALID, "OpenCL: malformed tape (clause %u)", i);
    }
    if (t->n_clauses >= MPR__CL_POOL_MAX / 2)
        return mpr__be_fail(be, MPR_ERR_LIMIT, "OpenCL: the tape has %u clauses; at most %u fit",
                            t->n_clauses, MPR__CL_POOL_MAX / 2 - 1);

    /* Scratch per work item: derivative slots (the widest kind), one
     * choice byte per clause, one liveness byte per slot. */
    size_t per_slot = sizeof(mpr__dv) + 1, nc = t->n_clauses ? t->n_clauses : 1;
    size_t per_item = t->n_slots * per_slot + nc;
    size_t budget = c->global_mem / 4;
    if (budget > ((size_t)1 << 30)) budget = (size_t)1 << 30;
    size_t stride = budget / per_item;
    if (stride > c->max_stride) stride = c->max_stride;
    if (stride > c->max_alloc / (t->n_slots * sizeof(mpr__dv)))
        stride = c->max_alloc / (t->n_slots * sizeof(mpr__dv));
    if (stride > c->max_alloc / nc) stride = c->max_alloc / nc;
    if (stride > MPR__CL_CHOICES_MAX / nc) stride = MPR__CL_CHOICES_MAX / nc;
    stride -= stride % c->local;
    if (stride < c->local)
        return mpr__be_fail(be, MPR_ERR_LIMIT,
                            "OpenCL: a tape of %u clauses and %u slots needs %zu bytes of scratch "
                            "per work item; the device cannot hold one work group's worth",
                            t->n_clauses, t->n_slots, per_item);

    c->root_len = c->n_slots = c->n_consts = 0;
    if ((st = mpr__cl_reserve(be, c, &c->slots, stride * t->n_slots * sizeof(mpr__dv), "slots")) ||
        (st = mpr__cl_reserve(be, c, &c->choices, stride * nc, "choice bytes")) ||
        (st = mpr__cl_reserve(be, c, &c->live, stride * t->n_slots, "liveness bytes")) ||
        (st = mpr__cl_reserve(be, c, &c->consts, (t->n_consts ? t->n_consts : 1) * sizeof(float),
                              "constant table")))
        return st;
    /* Initial pool: room for a few shortened tapes per root clause, or the
     * options' pool size (at least the root tape and one more clause). */
    uint64_t cap = (uint64_t)t->n_clauses * 8;
    if (cap < (1u << 18)) cap = 1u << 18;
    if (c->pool_first) {
        cap = c->pool_first > t->n_clauses ? c->pool_first : (uint64_t)t->n_clauses + 1;
        mpr__clbuf_release(&c->pool);
        c->pool_cap = 0;
    }
    if (c->pool_cap < cap) {
        mpr__clbuf_release(&c->pool);
        c->pool_cap = 0;
        if ((st = mpr__cl_grow_pool(be, c, cap, 0)) != MPR_OK) return st;
        if (c->pool_cap <= t->n_clauses)
            return mpr__be_fail(be, MPR_ERR_LIMIT, "OpenCL: the tape does not fit one buffer");
    }
    if (t->n_clauses)
        MPR__CL_TRY(clEnqueueWriteBuffer(c->q, c->pool.mem, CL_TRUE, 0,
                                        t->n_clauses * sizeof(mpr__clause), t->clauses, 0, NULL,
                                        NULL), "uploading the tape");
    if (t->n_consts)
        MPR__CL_TRY(clEnqueueWriteBuffer(c->q, c->consts.mem, CL_TRUE, 0,
                                        t->n_consts * sizeof(float), t->consts, 0, NULL, NULL),
                   "uploading the constants");
    c->stride = (uint32_t)stride;
    c->root_len = t->n_clauses;
    c->n_slots = t->n_slots;
    c->n_consts = t->n_consts;
    c->out = t->out;
    c->out_is_const = t->out_is_const;
    return MPR_OK;
fail:
    return st;
}

/* ---- launches ------------------------------------------------------ */

static mpr_status mpr__cl_read_counters(mpr_backend *be, mpr__cl *c) {
    mpr_status st = MPR_OK;
    MPR__CL_TRY(clEnqueueReadBuffer(c->q, c->ctr.mem, CL_TRUE, 0, sizeof c->counters, c->counters,
                                   0, NULL, NULL), "reading the counters");
    if (c->counters[MPR__CL_CTR_LIST_OVF])
        return mpr__be_fail(be, MPR_ERR_INTERNAL, "OpenCL: a tile list overflowed");
    return MPR_OK;
fail:
    return st;
}

/* After a level: if a tile found the pool full, grow it for the next. */
static mpr_status mpr__cl_after_level(mpr_backend *be, mpr__cl *c) {
    mpr_status st = mpr__cl_read_counters(be, c);
    if (st) return st;
    uint32_t top = c->counters[MPR__CL_CTR_POOL];
    if (!c->counters[MPR__CL_CTR_POOL_OVF] && top <= c->pool_cap) return MPR_OK;
    /* A fixed pool stays as it is: tiles that found it full keep their
     * parents' tapes, which are valid there too (slower, never wrong). */
    if (c->pool_fixed) return MPR_OK;
    /* Allocations past the capacity failed and used nothing, and every
     * later one failed as well: the pool holds exactly [0, min(top, cap)). */
    uint32_t used = top < c->pool_cap ? top : c->pool_cap;
    if ((st = mpr__cl_grow_pool(be, c, (uint64_t)c->pool_cap * 2, used)) != MPR_OK) return st;
    c->counters[MPR__CL_CTR_POOL] = used;
    c->counters[MPR__CL_CTR_POOL_OVF] = 0;
    MPR__CL_TRY(clEnqueueWriteBuffer(c->q, c->ctr.mem, CL_TRUE, 0, 2 * sizeof(cl_uint), c->counters,
                                    0, NULL, NULL), "resetting the pool counter");
    return MPR_OK;
fail:
    return st;
}

/* Runs kernel k over `n_work` items (its argument 5 is the work base, 6
 * the count), in launches of at most `stride` work items that loop, and
 * chunks of at most 2^31 items. */
static mpr_status mpr__cl_run(mpr_backend *be, mpr__cl *c, cl_kernel k, uint64_t n_work,
                              const char *what) {
    mpr_status st = MPR_OK;
    const uint64_t chunk = (uint64_t)1 << 31;
    for (uint64_t base = 0; base < n_work; base += chunk) {
        cl_ulong wb = base;
        cl_uint n = (cl_uint)(n_work - base < chunk ? n_work - base : chunk);
        size_t g = n < c->stride ? n : c->stride;
        g = (g + c->local - 1) / c->local * c->local;
        MPR__CL_TRY(clSetKernelArg(k, 5, sizeof wb, &wb), what);
        MPR__CL_TRY(clSetKernelArg(k, 6, sizeof n, &n), what);
        MPR__CL_TRY(clEnqueueNDRangeKernel(c->q, k, 1, NULL, &g, &c->local, 0, NULL, NULL), what);
    }
    return MPR_OK;
fail:
    return st;
}

/* One launch per sample column (compose kernels). */
static mpr_status mpr__cl_run_pixels(mpr_backend *be, mpr__cl *c, cl_kernel k, size_t n,
                                     const char *what) {
    mpr_status st = MPR_OK;
    size_t g = (n + c->local - 1) / c->local * c->local;
    MPR__CL_TRY(clEnqueueNDRangeKernel(c->q, k, 1, NULL, &g, &c->local, 0, NULL, NULL), what);
    return MPR_OK;
fail:
    return st;
}

/* Makes list `which` hold `n` entries. */
static mpr_status mpr__cl_list(mpr_backend *be, mpr__cl *c, int which, uint64_t n) {
    if (n > UINT32_MAX)
        return mpr__be_fail(be, MPR_ERR_LIMIT, "OpenCL: %llu tiles in one level exceed 2^32",
                            (unsigned long long)n);
    mpr_status st = mpr__cl_reserve(be, c, &c->list[which], (size_t)n * sizeof(mpr__cl_tile),
                                    "tile list");
    if (st == MPR_OK) c->list_cap[which] = (uint32_t)(c->list[which].size / sizeof(mpr__cl_tile));
    return st;
}

typedef struct mpr__cl_job {
    cl_uint W, H, D, is2d;
    cl_uint4 map_off, map_tsz;
    cl_int sound;
    cl_uint want_stats, want_filled;
} mpr__cl_job;

/* Common start of a render: transform, counters, root entry. */
static mpr_status mpr__cl_begin(mpr_backend *be, mpr__cl *c, const mpr__xform *xf,
                                const mpr_render_params *params, mpr__cl_job *j) {
    mpr_status st = MPR_OK;
    j->sound = params->precision != MPR_PRECISION_FAST;
    j->want_stats = params->stats != NULL;
    memset(c->counters, 0, sizeof c->counters);
    c->counters[MPR__CL_CTR_POOL] = c->root_len;
    mpr__cl_tile root;
    memset(&root, 0, sizeof root);
    root.len = c->root_len;
    mpr__cl_events_release(c);
    MPR__CL_TRY(clEnqueueWriteBuffer(c->q, c->xform.mem, CL_FALSE, 0, sizeof *xf, xf, 0, NULL,
                                    &c->ev_first), "uploading the view");
    MPR__CL_TRY(clEnqueueWriteBuffer(c->q, c->ctr.mem, CL_FALSE, 0, sizeof c->counters, c->counters,
                                    0, NULL, NULL), "resetting the counters");
    MPR__CL_TRY(clEnqueueWriteBuffer(c->q, c->list[MPR__CL_L_ROOT].mem, CL_TRUE, 0, sizeof root,
                                    &root, 0, NULL, NULL), "writing the root tile");
    return MPR_OK;
fail:
    return st;
}

/* One level of tiles: children of the `in` list's n_in entries. */
static mpr_status mpr__cl_level(mpr_backend *be, mpr__cl *c, const mpr__cl_job *j, int in,
                                uint32_t n_in, cl_uint fan_x, cl_uint fan_y, cl_uint fan_z,
                                cl_uint tsize, cl_uint level) {
    mpr_status st = MPR_OK;
    uint64_t n_work = (uint64_t)n_in * fan_x * fan_y * fan_z;
    int amb = MPR__CL_L_AMB + (int)level, filled = MPR__CL_L_FILLED + (int)level;
    if ((st = mpr__cl_list(be, c, amb, n_work)) ||
        (j->want_filled && (st = mpr__cl_list(be, c, filled, n_work))))
        return st;
    cl_uint cap = c->list_cap[amb];
    if (j->want_filled && c->list_cap[filled] < cap) cap = c->list_cap[filled];
    cl_ulong zero64 = 0;
    cl_uint zero = 0;
    cl_kernel k = c->k[MPR__CL_K_TILES];
    cl_mem filled_mem = j->want_filled ? c->list[filled].mem : c->list[amb].mem;
    MPR__CL_TRY(mpr__cl_args(k, MPR__CL_MEM(c->xform), MPR__CL_MEM(c->consts),
                            MPR__CL_MEM(c->pool), MPR__CL_MEM(c->ctr), MPR__CL_MEM(c->list[in]),
                            MPR__CL_VAL(zero64), MPR__CL_VAL(zero), MPR__CL_VAL(fan_x),
                            MPR__CL_VAL(fan_y), MPR__CL_VAL(fan_z), MPR__CL_VAL(tsize),
                            MPR__CL_VAL(level), MPR__CL_VAL(j->is2d), MPR__CL_VAL(j->W),
                            MPR__CL_VAL(j->H), MPR__CL_VAL(j->D), MPR__CL_MEM(c->maps),
                            MPR__CL_VAL(j->map_off), MPR__CL_VAL(j->map_tsz),
                            MPR__CL_MEM(c->list[amb]), sizeof(cl_mem), (const void *)&filled_mem,
                            MPR__CL_VAL(cap), MPR__CL_VAL(j->want_filled), MPR__CL_MEM(c->slots),
                            MPR__CL_MEM(c->choices), MPR__CL_MEM(c->live), MPR__CL_VAL(c->stride),
                            MPR__CL_VAL(c->n_slots), MPR__CL_VAL(c->out),
                            MPR__CL_VAL(c->out_is_const), MPR__CL_VAL(j->sound),
                            MPR__CL_VAL(c->pool_cap), MPR__CL_VAL(j->want_stats), MPR__CL_END),
               "setting mpr_tiles arguments");
    if ((st = mpr__cl_run(be, c, k, n_work, "launching mpr_tiles")) != MPR_OK) return st;
    return mpr__cl_after_level(be, c);
fail:
    return st;
}

static void mpr__cl_stats(const mpr__cl *c, const mpr__cl_job *j, mpr_stats *s, unsigned levels,
                          const uint32_t *tsize) {
    if (!s) return;
    const uint32_t *k = c->counters;
#define MPR__U64(i) ((uint64_t)k[i] | (uint64_t)k[(i) + 1] << 32)
    memset(s, 0, sizeof *s);
    s->levels = levels;
    for (unsigned l = 0; l < levels; l++) {
        uint32_t b = MPR__CL_CTR_STATS + 12u * l;
        s->tile_size[l] = tsize[l];
        s->tiles[l] = MPR__U64(b + 2 * MPR__CL_STAT_TILES);
        s->filled[l] = MPR__U64(b + 2 * MPR__CL_STAT_FILLED);
        s->empty[l] = MPR__U64(b + 2 * MPR__CL_STAT_EMPTY);
        s->ambiguous[l] = MPR__U64(b + 2 * MPR__CL_STAT_AMBIG);
        s->culled[l] = MPR__U64(b + 2 * MPR__CL_STAT_CULLED);
        s->tape_sum[l] = (double)MPR__U64(b + 2 * MPR__CL_STAT_TAPE);
        s->interval_clauses += s->tape_sum[l];
    }
    s->points = MPR__U64(MPR__CL_CTR_POINTS);
    s->point_clauses = (double)MPR__U64(MPR__CL_CTR_PCLAUSES);
#undef MPR__U64
    s->root_clauses = c->root_len;
    s->samples = (uint64_t)j->W * j->H * j->D;
}

/* ---- 2D ------------------------------------------------------------ */

static mpr_status mpr__cl_render_2d(mpr_backend *be, const mpr_tape *tape, const mpr__xform *xf,
                                    const mpr_view *view, const mpr_render_params *params,
                                    mpr_image *mask) {
    (void)tape;
    mpr__cl *c = be->ctx;
    mpr_status st = MPR_OK;
    mpr__cl_job j;
    memset(&j, 0, sizeof j);
    j.W = view->width; j.H = view->height; j.D = 1; j.is2d = 1;
    static const uint32_t tsz[3] = {64, 8, 1};
    cl_uint nx0 = (j.W + 63) / 64, ny0 = (j.H + 63) / 64, nx1 = (j.W + 7) / 8, ny1 = (j.H + 7) / 8;
    j.map_tsz = (cl_uint4){{64, 8, 1, 1}};
    j.map_off = (cl_uint4){{0, nx0 * ny0, 0, 0}};
    size_t map_words = (size_t)nx0 * ny0 + (size_t)nx1 * ny1, npix = (size_t)j.W * j.H;
    if ((st = mpr__cl_begin(be, c, xf, params, &j))) return st;
    if ((st = mpr__cl_reserve(be, c, &c->maps, map_words * sizeof(cl_uint), "tile maps")) ||
        (st = mpr__cl_reserve(be, c, &c->mask, npix, "mask")))
        return st;
    MPR__CL_TRY(mpr__cl_zero(c, &c->maps, map_words * sizeof(cl_uint)), "clearing the tile maps");
    MPR__CL_TRY(mpr__cl_zero(c, &c->mask, npix), "clearing the mask");

    int pts_in = MPR__CL_L_ROOT;
    uint64_t pts_work = npix;
    cl_uint fan_x = j.W, fan_y = j.H;
    if (!params->brute) {
        if ((st = mpr__cl_level(be, c, &j, MPR__CL_L_ROOT, 1, nx0, ny0, 1, 64, 0)) ||
            (st = mpr__cl_level(be, c, &j, MPR__CL_L_AMB + 0, c->counters[MPR__CL_CTR_AMB + 0], 8, 8,
                                1, 8, 1)))
            return st;
        pts_in = MPR__CL_L_AMB + 1;
        pts_work = (uint64_t)c->counters[MPR__CL_CTR_AMB + 1] * 64;
        fan_x = fan_y = 8;
    }
    cl_kernel k = c->k[MPR__CL_K_POINTS2D];
    cl_ulong zero64 = 0;
    cl_uint zero = 0;
    MPR__CL_TRY(mpr__cl_args(k, MPR__CL_MEM(c->xform), MPR__CL_MEM(c->consts),
                            MPR__CL_MEM(c->pool), MPR__CL_MEM(c->ctr), MPR__CL_MEM(c->list[pts_in]),
                            MPR__CL_VAL(zero64), MPR__CL_VAL(zero), MPR__CL_VAL(fan_x),
                            MPR__CL_VAL(fan_y), MPR__CL_VAL(j.W), MPR__CL_VAL(j.H),
                            MPR__CL_MEM(c->mask), MPR__CL_MEM(c->slots), MPR__CL_VAL(c->stride),
                            MPR__CL_VAL(c->out), MPR__CL_VAL(c->out_is_const),
                            MPR__CL_VAL(j.want_stats), MPR__CL_END), "setting mpr_points2d arguments");
    if ((st = mpr__cl_run(be, c, k, pts_work, "launching mpr_points2d"))) return st;
    k = c->k[MPR__CL_K_COMPOSE2D];
    MPR__CL_TRY(mpr__cl_args(k, MPR__CL_MEM(c->maps), MPR__CL_VAL(j.map_off),
                            MPR__CL_VAL(j.map_tsz), MPR__CL_VAL(j.W), MPR__CL_VAL(j.H),
                            MPR__CL_MEM(c->mask), MPR__CL_END), "setting mpr_compose2d arguments");
    if ((st = mpr__cl_run_pixels(be, c, k, npix, "launching mpr_compose2d"))) return st;
    {
        size_t origin[3] = {0, 0, 0}, region[3] = {j.W, j.H, 1};
        MPR__CL_TRY(clEnqueueReadBufferRect(c->q, c->mask.mem, CL_TRUE, origin, origin, region,
                                           j.W, 0, mask->stride, 0, mask->data, 0, NULL,
                                           &c->ev_last), "reading the mask");
    }
    if (params->stats) {
        if ((st = mpr__cl_read_counters(be, c))) return st;
        mpr__cl_stats(c, &j, params->stats, 2, tsz);
        params->stats->device_ms = mpr__cl_device_ms(c);
    }
    return MPR_OK;
fail:
    return st;
}

/* ---- 3D ------------------------------------------------------------ */

/* Normals of the pixels whose visible voxel lies in list `which`. */
static mpr_status mpr__cl_normals(mpr_backend *be, mpr__cl *c, const mpr__cl_job *j, int which,
                                  uint32_t n, cl_uint fx, cl_uint fy, cl_uint fz) {
    mpr_status st = MPR_OK;
    if (n == 0) return MPR_OK;
    cl_kernel k = c->k[MPR__CL_K_NORMALS];
    cl_ulong zero64 = 0;
    cl_uint zero = 0, depth_off = j->map_off.s[3];
    MPR__CL_TRY(mpr__cl_args(k, MPR__CL_MEM(c->xform), MPR__CL_MEM(c->consts),
                            MPR__CL_MEM(c->pool), MPR__CL_MEM(c->ctr), MPR__CL_MEM(c->list[which]),
                            MPR__CL_VAL(zero64), MPR__CL_VAL(zero), MPR__CL_VAL(fx), MPR__CL_VAL(fy),
                            MPR__CL_VAL(fz), MPR__CL_VAL(j->W), MPR__CL_VAL(j->H),
                            MPR__CL_MEM(c->maps), MPR__CL_VAL(depth_off), MPR__CL_MEM(c->normals),
                            MPR__CL_MEM(c->slots), MPR__CL_VAL(c->stride), MPR__CL_VAL(c->out),
                            MPR__CL_VAL(c->out_is_const), MPR__CL_END),
               "setting mpr_normals arguments");
    return mpr__cl_run(be, c, k, (uint64_t)n * fx * fy, "launching mpr_normals");
fail:
    return st;
}

static mpr_status mpr__cl_render_3d(mpr_backend *be, const mpr_tape *tape, const mpr__xform *xf,
                                    const mpr_view *view, const mpr_render_params *params,
                                    mpr_image *depth, mpr_image *normals, mpr_image *shaded) {
    (void)tape;
    mpr__cl *c = be->ctx;
    mpr_status st = MPR_OK;
    mpr__cl_job j;
    memset(&j, 0, sizeof j);
    j.W = view->width; j.H = view->height; j.D = view->depth; j.is2d = 0;
    static const uint32_t tsz[4] = {64, 16, 4, 1};
    size_t off = 0;
    for (int l = 0; l < 4; l++) {
        j.map_tsz.s[l] = tsz[l];
        j.map_off.s[l] = (cl_uint)off;
        off += (size_t)((j.W + tsz[l] - 1) / tsz[l]) * ((j.H + tsz[l] - 1) / tsz[l]);
    }
    size_t npix = (size_t)j.W * j.H, map_words = off;
    int want_n = normals || shaded;
    j.want_filled = want_n && !params->brute;
    uint32_t *hmap = NULL;
    float *nrm = NULL;
    if (map_words > UINT32_MAX)
        return mpr__be_fail(be, MPR_ERR_LIMIT, "OpenCL: a %ux%u heightmap is too large", j.W, j.H);
    if ((st = mpr__cl_begin(be, c, xf, params, &j))) return st;
    if ((st = mpr__cl_reserve(be, c, &c->maps, map_words * sizeof(cl_uint), "heightmaps")) ||
        (want_n && (st = mpr__cl_reserve(be, c, &c->normals, npix * 3 * sizeof(float), "normals"))))
        return st;
    MPR__CL_TRY(mpr__cl_zero(c, &c->maps, map_words * sizeof(cl_uint)), "clearing the heightmaps");

    cl_uint nx0 = (j.W + 63) / 64, ny0 = (j.H + 63) / 64, nz0 = (j.D + 63) / 64;
    int vox_in = MPR__CL_L_ROOT;
    uint64_t vox_work = npix;
    cl_uint fan_x = j.W, fan_y = j.H, fan_z = j.D;
    if (!params->brute) {
        if ((st = mpr__cl_level(be, c, &j, MPR__CL_L_ROOT, 1, nx0, ny0, nz0, 64, 0)) ||
            (st = mpr__cl_level(be, c, &j, MPR__CL_L_AMB + 0, c->counters[MPR__CL_CTR_AMB + 0], 4, 4,
                                4, 16, 1)) ||
            (st = mpr__cl_level(be, c, &j, MPR__CL_L_AMB + 1, c->counters[MPR__CL_CTR_AMB + 1], 4, 4,
                                4, 4, 2)))
            return st;
        vox_in = MPR__CL_L_AMB + 2;
        vox_work = (uint64_t)c->counters[MPR__CL_CTR_AMB + 2] * 16;
        fan_x = fan_y = fan_z = 4;
    }
    cl_kernel k = c->k[MPR__CL_K_VOXELS];
    cl_ulong zero64 = 0;
    cl_uint zero = 0;
    MPR__CL_TRY(mpr__cl_args(k, MPR__CL_MEM(c->xform), MPR__CL_MEM(c->consts),
                            MPR__CL_MEM(c->pool), MPR__CL_MEM(c->ctr), MPR__CL_MEM(c->list[vox_in]),
                            MPR__CL_VAL(zero64), MPR__CL_VAL(zero), MPR__CL_VAL(fan_x),
                            MPR__CL_VAL(fan_y), MPR__CL_VAL(fan_z), MPR__CL_VAL(j.W), MPR__CL_VAL(j.H),
                            MPR__CL_VAL(j.D), MPR__CL_MEM(c->maps), MPR__CL_VAL(j.map_off),
                            MPR__CL_VAL(j.map_tsz), MPR__CL_MEM(c->slots), MPR__CL_VAL(c->stride),
                            MPR__CL_VAL(c->out), MPR__CL_VAL(c->out_is_const),
                            MPR__CL_VAL(j.want_stats), MPR__CL_END), "setting mpr_voxels arguments");
    if ((st = mpr__cl_run(be, c, k, vox_work, "launching mpr_voxels"))) return st;
    k = c->k[MPR__CL_K_COMPOSE3D];
    MPR__CL_TRY(mpr__cl_args(k, MPR__CL_MEM(c->maps), MPR__CL_VAL(j.map_off),
                            MPR__CL_VAL(j.map_tsz), MPR__CL_VAL(j.W), MPR__CL_VAL(j.H),
                            MPR__CL_END), "setting mpr_compose3d arguments");
    if ((st = mpr__cl_run_pixels(be, c, k, npix, "launching mpr_compose3d"))) return st;

    if (want_n) {
        MPR__CL_TRY(mpr__cl_zero(c, &c->normals, npix * 3 * sizeof(float)), "clearing the normals");
        if (params->brute) {
            st = mpr__cl_normals(be, c, &j, MPR__CL_L_ROOT, 1, j.W, j.H, j.D);
        } else {
            for (int l = 0; l < 3 && st == MPR_OK; l++)
                st = mpr__cl_normals(be, c, &j, MPR__CL_L_FILLED + l,
                                     c->counters[MPR__CL_CTR_FILLED + l], tsz[l], tsz[l], tsz[l]);
            if (st == MPR_OK)
                st = mpr__cl_normals(be, c, &j, MPR__CL_L_AMB + 2, c->counters[MPR__CL_CTR_AMB + 2],
                                     4, 4, 4);
        }
        if (st) return st;
    }

    hmap = mpr__malloc(npix * sizeof *hmap);
    if (want_n) nrm = mpr__malloc(npix * 3 * sizeof *nrm);
    if (!hmap || (want_n && !nrm)) {
        st = mpr__be_fail(be, MPR_ERR_NOMEM, "out of memory for a %ux%u heightmap", j.W, j.H);
        goto fail;
    }
    MPR__CL_TRY(clEnqueueReadBuffer(c->q, c->maps.mem, CL_FALSE, j.map_off.s[3] * sizeof(cl_uint),
                                   npix * sizeof *hmap, hmap, 0, NULL, want_n ? NULL : &c->ev_last),
               "reading the depth");
    if (want_n)
        MPR__CL_TRY(clEnqueueReadBuffer(c->q, c->normals.mem, CL_FALSE, 0, npix * 3 * sizeof *nrm,
                                       nrm, 0, NULL, &c->ev_last), "reading the normals");
    MPR__CL_TRY(clFinish(c->q), "finishing the render");
    if (params->stats) {
        if ((st = mpr__cl_read_counters(be, c))) goto fail;
        mpr__cl_stats(c, &j, params->stats, 3, tsz);
        params->stats->device_ms = mpr__cl_device_ms(c);
    }

    /* Output bytes exactly as the CPU backend writes them (maps count
     * rows from the bottom). */
    float light[3];
    mpr__light_dir(params, light);
    mpr__write_3d(hmap, nrm, j.W, j.H, 1, light, depth, normals, shaded);
    mpr__free(hmap);
    mpr__free(nrm);
    return MPR_OK;
fail:
    /* Leave the queue idle so the host buffers are no longer targets. */
    clFinish(c->q);
    mpr__free(hmap);
    mpr__free(nrm);
    return st;
}

static void mpr__cl_caps(mpr_backend *be, mpr_backend_caps *caps) {
    mpr__cl *c = be->ctx;
    caps->memory_bytes = c->global_mem;
    caps->parallelism = c->cus;
}

const mpr__backend_iface mpr__opencl_iface = {
    .name = "opencl",
    .init = mpr__cl_init,
    .caps = mpr__cl_caps,
    .free = mpr__cl_free,
    .upload = mpr__cl_upload,
    .render_2d = mpr__cl_render_2d,
    .render_3d = mpr__cl_render_3d,
};
