/*
 * opencl-gp.c - the OpenCL backend "opencl": the shared GPU pipeline
 * (gpu/) on any OpenCL 1.2+ device with cl_khr_fp64 and 64-bit atomics
 * (see opencl/README.md), tested on PoCL and on NVIDIA's OpenCL driver.
 * (It was the backend "opencl-gp", a name still accepted, until it
 * replaced the kernels "opencl" had of its own.)
 *
 * The kernels are the same text the CUDA backend compiles (gpu/gp-*.h),
 * embedded at build time and compiled by the driver when the backend is
 * created (the double-precision kernels when f64 is first asked for). A
 * frame is what gpu/gp-host.c plans: one in-order queue of fills,
 * launches and reads with no host wait until the last read; each level
 * reads its work from device-side counters. When a tile list or the slot
 * bound overflowed, the host grows it and renders the frame again.
 *
 * All device memory is one buffer, the arena, plus the parameter block (a
 * __constant buffer); both grow, never shrink. Every OpenCL failure is
 * recorded with the error's name and unwound through `goto fail`.
 */
#include "config.h"

#include "opencl-device.h"  /* the OpenCL headers and backend/backend.h */
#include "gp-host.h"

#include <pthread.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* The program text (opencl/opencl-gp-embed.sh writes opencl-gp-src.c at build time). */
extern const char *const mpr__opencl_gp_source[];
extern const size_t mpr__opencl_gp_source_count;

_Static_assert(sizeof(mpr__clause) == 16, "clause layout");

typedef struct mpr__cl {
    cl_device_id dev;
    cl_context ctx;
    cl_command_queue q;
    cl_program prog[2];          /* float kernels; float and double kernels (built on demand) */
    cl_kernel k[MPR__GP_NK];
    char *build_extra;           /* options.compiler_options, copied */
    char name[128];
    cl_ulong global_mem;
    cl_ulong local_mem;          /* CL_DEVICE_LOCAL_MEM_SIZE */
    cl_ulong static_local;       /* the most group memory a kernel uses by itself */
    cl_uint cus;

    mpr__gp gp;                  /* the pipeline's host side */
    cl_mem arena, params;
    uint64_t arena_bytes;
    int arena_has_root;          /* the root region and constants are uploaded */
    mpr__gp_params P;            /* the last frame's parameters (host copy being written) */
    uint8_t *stage;              /* host staging of a frame's results */
    size_t stage_cap;
    cl_event ev_first, ev_last;

    /* the mesher's worker states, kept for the next mesh */
    pthread_mutex_t mesh_lock;
    int mesh_lock_ok;
    struct mpr__cl_mesh *mesh_kept[64];
    int n_mesh_kept;
} mpr__cl;

static void mpr__cl_mesh_destroy(struct mpr__cl_mesh *m);

/* ---- errors -------------------------------------------------------- */

#define MPR__CL_TRY(expr, what)                                                 \
    do {                                                                       \
        cl_int e_ = (expr);                                                    \
        if (e_ != CL_SUCCESS) { st = mpr__cl_fail(be, e_, what); goto fail; } \
    } while (0)

/* ---- the test hook: every device operation may be made to fail -------- */

#define MPR__CL_FAULT(c, alloc) (mpr__gp_fault(&(c)->gp) ? ((alloc) ? CL_MEM_OBJECT_ALLOCATION_FAILURE : CL_OUT_OF_RESOURCES) : CL_SUCCESS)

static void mpr__cl_events_release(mpr__cl *c) {
    if (c->ev_first) clReleaseEvent(c->ev_first);
    if (c->ev_last) clReleaseEvent(c->ev_last);
    c->ev_first = c->ev_last = NULL;
}

/* Milliseconds from the start of the frame's first command to the end of
 * its last read (0 if the driver cannot say). */
static double mpr__cl_device_ms(mpr__cl *c) {
    cl_ulong t0 = 0, t1 = 0;
    if (!c->ev_first || !c->ev_last ||
        clGetEventProfilingInfo(c->ev_first, CL_PROFILING_COMMAND_START, sizeof t0, &t0, NULL) != CL_SUCCESS ||
        clGetEventProfilingInfo(c->ev_last, CL_PROFILING_COMMAND_END, sizeof t1, &t1, NULL) != CL_SUCCESS ||
        t1 < t0)
        return 0.0;
    return (double)(t1 - t0) * 1e-6;
}

static void mpr__cl_destroy(mpr__cl *c) {
    if (!c) return;
    for (int i = 0; i < c->n_mesh_kept; i++) mpr__cl_mesh_destroy(c->mesh_kept[i]);
    c->n_mesh_kept = 0;
    if (c->mesh_lock_ok) pthread_mutex_destroy(&c->mesh_lock);
    if (c->q) clFinish(c->q);
    mpr__cl_events_release(c);
    if (c->arena) clReleaseMemObject(c->arena);
    if (c->params) clReleaseMemObject(c->params);
    for (int i = 0; i < MPR__GP_NK; i++)
        if (c->k[i]) clReleaseKernel(c->k[i]);
    for (int i = 0; i < 2; i++)
        if (c->prog[i]) clReleaseProgram(c->prog[i]);
    if (c->q) clReleaseCommandQueue(c->q);
    if (c->ctx) clReleaseContext(c->ctx);
    mpr__gp_release(&c->gp);
    mpr__free(c->stage);
    mpr__free(c->build_extra);
    mpr__free(c);
}

/* Builds program `which` (0: float kernels, 1: float and double) and its
 * kernels. */
static mpr_status mpr__cl_build(mpr_backend *be, mpr__cl *c, int which) {
    mpr_status st = MPR_OK;
    cl_int e = CL_SUCCESS;
    char opts[1024];
    /* On a CPU device the points kernel without barriers: PoCL 5.0's
     * compiler aborts (an assertion in its parallel-region formation,
     * PoCL issue 1435) on the barriers of the other one. Tuning opt=0:
     * without the optimizer (PoCL 3.1 spends 13 minutes of a core
     * optimising one root kernel; unoptimised, frames take 3.5-6x as long;
     * bench/RESULTS.md "PoCL: compile time against frame time"). */
    const int noopt = c->gp.tune.opt == 0;
    snprintf(opts, sizeof opts, "-cl-fp32-correctly-rounded-divide-sqrt%s%s%s%s%s%s",
             which ? " -DMPR__WANT_F64=1 -DMPR__GP_WANT_F64=1" : "",
             c->gp.tune.params ? " -DMPR__GP_PARAMS_GLOBAL=1" : "",
             c->gp.dev.cpu ? " -DMPR__GP_POINTS_SERIAL=1" : "", noopt ? " -cl-opt-disable" : "",
             c->build_extra ? " " : "", c->build_extra ? c->build_extra : "");
    if ((e = MPR__CL_FAULT(c, 1)) == CL_SUCCESS)
        c->prog[which] = clCreateProgramWithSource(c->ctx, (cl_uint)mpr__opencl_gp_source_count,
                                                   (const char **)mpr__opencl_gp_source, NULL, &e);
    if (!c->prog[which]) return mpr__cl_fail(be, e, "clCreateProgramWithSource");
    e = MPR__CL_FAULT(c, 0);
    if (e == CL_SUCCESS) e = clBuildProgram(c->prog[which], 1, &c->dev, opts, NULL, NULL);
    if (e != CL_SUCCESS) {
        size_t n = 0;
        char *log = NULL;
        if (clGetProgramBuildInfo(c->prog[which], c->dev, CL_PROGRAM_BUILD_LOG, 0, NULL, &n) == CL_SUCCESS &&
            n > 0 && (log = mpr__malloc(n + 1)) != NULL) {
            if (clGetProgramBuildInfo(c->prog[which], c->dev, CL_PROGRAM_BUILD_LOG, n, log, NULL) != CL_SUCCESS) n = 0;
            log[n] = 0;
        }
        st = mpr__be_fail(be, n > 0 && !log ? MPR_ERR_NOMEM : MPR_ERR_DEVICE,
                          "OpenCL: building the kernels for %s failed: %s (%d); options '%s'; "
                          "compiler log: %s", c->name, mpr__cl_errname(e), (int)e, opts,
                          log && *log ? log : "(empty)");
        mpr__free(log);
        clReleaseProgram(c->prog[which]);
        c->prog[which] = NULL;
        return st;
    }
    for (int k = 0; k < MPR__GP_NK; k++) {
        const char *nm = mpr__gp_kernel_name(k);
        if (!nm || c->k[k]) continue;
        const int dbl = k < MPR__GP_K_WIDEN && (k / 2) % 2 == 1;
        if (dbl != which) continue;
        if ((e = MPR__CL_FAULT(c, 1)) == CL_SUCCESS) c->k[k] = clCreateKernel(c->prog[which], nm, &e);
        if (!c->k[k]) return mpr__cl_fail(be, e, nm);
        size_t wg = 0;
        e = clGetKernelWorkGroupInfo(c->k[k], c->dev, CL_KERNEL_WORK_GROUP_SIZE, sizeof wg, &wg, NULL);
        if (e != CL_SUCCESS) return mpr__cl_fail(be, e, "clGetKernelWorkGroupInfo");
        c->gp.dev.max_group[k] = (uint32_t)(wg > 1024 ? 1024 : wg);
        cl_ulong lm = 0;
        e = clGetKernelWorkGroupInfo(c->k[k], c->dev, CL_KERNEL_LOCAL_MEM_SIZE, sizeof lm, &lm, NULL);
        if (e != CL_SUCCESS) return mpr__cl_fail(be, e, "clGetKernelWorkGroupInfo");
        if (lm > c->static_local) c->static_local = lm;
        if (c->gp.dev.max_group[k] < 64 && k != MPR__GP_K_WIDEN && (k / 4) != MPR__GP_K_ROOT_S && (k / 4) != MPR__GP_K_ROOT_F &&
            (k / 4) != MPR__GP_K_COOP_S && (k / 4) != MPR__GP_K_COOP_F)
            return mpr__be_fail(be, MPR_ERR_UNSUPPORTED, "OpenCL: %s runs at most %zu work items "
                                "a group on %s; the pipeline needs 64", nm, wg, c->name);
    }
    /* The group memory a launch may ask for: the device's, less what the
     * kernels use by themselves, and on a GPU at least 1 KiB less (as the
     * CUDA backend leaves it: a bear in f64 asking for exactly 48 KiB
     * failed with CL_OUT_OF_RESOURCES on NVIDIA's driver). */
    cl_ulong reserve = c->static_local;
    if (!c->gp.dev.cpu && reserve < 1024) reserve = 1024;
    c->gp.dev.smem_max = c->local_mem > reserve ? (size_t)(c->local_mem - reserve) : 0;
    return MPR_OK;
}

/* The layout check (gp-format.h): the device compiler's offsets and sizes
 * of the shared structs against the host's, once per backend, with the
 * float program's mpr__gp_k_layout on a scratch buffer. */
#define MPR__CL_LAYOUT_OFF(T, f) offsetof(T, f),
#define MPR__CL_LAYOUT_SIZE(T) sizeof(T),
#define MPR__CL_LAYOUT_OFF_NAME(T, f) #T "." #f,
#define MPR__CL_LAYOUT_SIZE_NAME(T) "sizeof(" #T ")",
static const uint64_t mpr__cl_layout_host[] = {MPR__GP_LAYOUT(MPR__CL_LAYOUT_OFF, MPR__CL_LAYOUT_SIZE)};
static const char *const mpr__cl_layout_name[] = {MPR__GP_LAYOUT(MPR__CL_LAYOUT_OFF_NAME, MPR__CL_LAYOUT_SIZE_NAME)};
enum { MPR__CL_NLAYOUT = sizeof mpr__cl_layout_host / sizeof mpr__cl_layout_host[0] };
_Static_assert(MPR__CL_NLAYOUT <= MPR__GP_LAYOUT_MAX, "layout values fit the probe's buffer");

static mpr_status mpr__cl_layout_check(mpr_backend *be, mpr__cl *c) {
    mpr_status st = MPR_OK;
    cl_int e = CL_SUCCESS;
    cl_kernel k = NULL;
    cl_mem buf = NULL;
    uint64_t dev[MPR__CL_NLAYOUT];
    uint8_t pat[sizeof(mpr__gp_params)], back[sizeof(mpr__gp_params)];
    const size_t one = 1;
    /* The parameter block it reads: a pattern, in the __constant buffer the
     * frames use, or (tuning params=1) at the start of the scratch buffer,
     * where a frame's parameters sit in the arena. */
    for (size_t i = 0; i < sizeof pat; i++) pat[i] = (uint8_t)(i * 7u + 1u);
    if ((e = MPR__CL_FAULT(c, 1)) == CL_SUCCESS) k = clCreateKernel(c->prog[0], "mpr__gp_k_layout", &e);
    if (!k) return mpr__cl_fail(be, e, "mpr__gp_k_layout");
    if ((e = MPR__CL_FAULT(c, 1)) == CL_SUCCESS)
        buf = clCreateBuffer(c->ctx, CL_MEM_READ_WRITE, MPR__GP_LAYOUT_BYTES, NULL, &e);
    if (!buf) { st = mpr__cl_fail(be, e, "allocating the layout check's buffer"); goto fail; }
    cl_mem pbuf = c->gp.tune.params ? buf : c->params;
    if ((e = MPR__CL_FAULT(c, 0)) == CL_SUCCESS)
        e = clEnqueueWriteBuffer(c->q, pbuf, CL_TRUE, 0, sizeof pat, pat, 0, NULL, NULL);
    MPR__CL_TRY(e, "writing the layout check's parameters");
    MPR__CL_TRY(clSetKernelArg(k, 0, sizeof(cl_mem), &buf), "setting kernel arguments");
    MPR__CL_TRY(clSetKernelArg(k, 1, sizeof(cl_mem), &pbuf), "setting kernel arguments");
    MPR__CL_TRY(clSetKernelArg(k, 2, 16, NULL), "setting kernel arguments");
    if ((e = MPR__CL_FAULT(c, 0)) == CL_SUCCESS) e = clEnqueueNDRangeKernel(c->q, k, 1, NULL, &one, &one, 0, NULL, NULL);
    MPR__CL_TRY(e, "mpr__gp_k_layout");
    if ((e = MPR__CL_FAULT(c, 0)) == CL_SUCCESS)
        e = clEnqueueReadBuffer(c->q, buf, CL_FALSE, MPR__GP_LAYOUT_OUT, sizeof dev, dev, 0, NULL, NULL);
    MPR__CL_TRY(e, "reading the layout check");
    if ((e = MPR__CL_FAULT(c, 0)) == CL_SUCCESS)
        e = clEnqueueReadBuffer(c->q, buf, CL_TRUE, MPR__GP_LAYOUT_COPY, sizeof back, back, 0, NULL, NULL);
    MPR__CL_TRY(e, "reading the layout check");
    for (int q = 0; q < MPR__CL_NLAYOUT; q++)
        if (dev[q] != mpr__cl_layout_host[q]) {
            st = mpr__be_fail(be, MPR_ERR_DEVICE, "OpenCL: %s's compiler gives %s as %llu, the host "
                              "%llu: the kernels and the host disagree on the layout of their shared data",
                              c->name, mpr__cl_layout_name[q], (unsigned long long)dev[q],
                              (unsigned long long)mpr__cl_layout_host[q]);
            goto fail;
        }
    for (size_t i = 0; i < sizeof back; i++)
        if (back[i] != pat[i]) {
            st = mpr__be_fail(be, MPR_ERR_DEVICE, "OpenCL: on %s the kernels read byte %zu of their "
                              "%s parameter block as %u, written as %u", c->name, i,
                              c->gp.tune.params ? "device-memory" : "__constant", back[i], pat[i]);
            goto fail;
        }
fail:
    if (buf) clReleaseMemObject(buf);
    clReleaseKernel(k);
    clFinish(c->q);
    return st;
}

static mpr_status mpr__cl_init(mpr_backend *be, const mpr_backend_options *opts) {
    mpr__cl *c = mpr__calloc(1, sizeof *c);
    if (!c) return mpr__be_fail(be, MPR_ERR_NOMEM, "out of memory");
    mpr_status st = MPR_OK;
    cl_int e = CL_SUCCESS;
    cl_platform_id pl = NULL;
    char pname[128], ver[128], drv[64];
    if ((st = mpr__gp_init(be, &c->gp, opts)) != MPR_OK) goto fail;
    if (pthread_mutex_init(&c->mesh_lock, NULL) != 0) {
        st = mpr__be_fail(be, MPR_ERR_NOMEM, "OpenCL: cannot make a mutex");
        goto fail;
    }
    c->mesh_lock_ok = 1;
    if (opts->compiler_options && *opts->compiler_options) {
        size_t n = strlen(opts->compiler_options);
        if (n > 900) { st = mpr__be_fail(be, MPR_ERR_INVALID, "OpenCL: compiler options are too long"); goto fail; }
        if (!(c->build_extra = mpr__malloc(n + 1))) { st = mpr__be_fail(be, MPR_ERR_NOMEM, "out of memory"); goto fail; }
        memcpy(c->build_extra, opts->compiler_options, n + 1);
    }
    if ((st = mpr__cl_pick(be, opts->device, &c->dev, &pl)) != MPR_OK) goto fail;
    if (mpr__cl_str(c->dev, CL_DEVICE_NAME, c->name, sizeof c->name) ||
        mpr__cl_str(c->dev, CL_DEVICE_VERSION, ver, sizeof ver) ||
        mpr__cl_str(c->dev, CL_DRIVER_VERSION, drv, sizeof drv)) {
        st = mpr__be_fail(be, MPR_ERR_NOMEM, "out of memory reading device information");
        goto fail;
    }
    if ((st = mpr__cl_check(be, c->dev, c->name, 1, c->gp.tune.simulator)) != MPR_OK) goto fail;
    if (clGetPlatformInfo(pl, CL_PLATFORM_NAME, sizeof pname, pname, NULL) != CL_SUCCESS) pname[0] = 0;
    pname[sizeof pname - 1] = 0;
    /* (Every frame used to fault on NVIDIA's OpenCL driver: the dynamic
     * group memory was declared as bytes, so the driver aligned it for
     * bytes, and the kernels' 8- and 16-byte accesses there faulted. It is
     * declared as uint4 now (gp-dialect.h); bench/RESULTS.md.) */
    {
        cl_ulong max_alloc = 0, local = 0;
        cl_device_type type = 0;
        MPR__CL_TRY(clGetDeviceInfo(c->dev, CL_DEVICE_MAX_MEM_ALLOC_SIZE, sizeof max_alloc, &max_alloc, NULL), "clGetDeviceInfo");
        MPR__CL_TRY(clGetDeviceInfo(c->dev, CL_DEVICE_GLOBAL_MEM_SIZE, sizeof c->global_mem, &c->global_mem, NULL), "clGetDeviceInfo");
        MPR__CL_TRY(clGetDeviceInfo(c->dev, CL_DEVICE_MAX_COMPUTE_UNITS, sizeof c->cus, &c->cus, NULL), "clGetDeviceInfo");
        MPR__CL_TRY(clGetDeviceInfo(c->dev, CL_DEVICE_TYPE, sizeof type, &type, NULL), "clGetDeviceInfo");
        MPR__CL_TRY(clGetDeviceInfo(c->dev, CL_DEVICE_LOCAL_MEM_SIZE, sizeof local, &local, NULL), "clGetDeviceInfo");
        c->gp.dev.nsm = c->cus ? c->cus : 1;
        c->local_mem = local;
        c->gp.dev.max_buffer = max_alloc > (cl_ulong)SIZE_MAX ? SIZE_MAX : (size_t)max_alloc;
        c->gp.dev.cpu = (type & CL_DEVICE_TYPE_GPU) == 0;
        c->gp.dev.f64 = 1;
    }
    /* Tuning opt=0 is for CPU devices (PoCL's compile time). On NVIDIA's
     * GPU driver (580, H100) the unoptimised program's 3D frames end with
     * CL_INVALID_COMMAND_QUEUE and every later context of the process
     * fails, so a GPU device refuses it here, before anything runs. */
    if (c->gp.tune.opt == 0 && !c->gp.dev.cpu) {
        st = mpr__be_fail(be, MPR_ERR_UNSUPPORTED,
                          "OpenCL: tuning opt=0 (-cl-opt-disable) is for CPU devices; %s is a GPU", c->name);
        goto fail;
    }
    if ((e = MPR__CL_FAULT(c, 1)) == CL_SUCCESS) c->ctx = clCreateContext(NULL, 1, &c->dev, NULL, NULL, &e);
    if (!c->ctx) { st = mpr__cl_fail(be, e, "clCreateContext"); goto fail; }
    if ((e = MPR__CL_FAULT(c, 1)) == CL_SUCCESS) c->q = clCreateCommandQueue(c->ctx, c->dev, CL_QUEUE_PROFILING_ENABLE, &e);
    if (!c->q) { st = mpr__cl_fail(be, e, "clCreateCommandQueue"); goto fail; }
    if ((st = mpr__cl_build(be, c, 0)) != MPR_OK) goto fail;
    if ((e = MPR__CL_FAULT(c, 1)) == CL_SUCCESS)
        c->params = clCreateBuffer(c->ctx, CL_MEM_READ_ONLY, sizeof(mpr__gp_params), NULL, &e);
    if (!c->params) { st = mpr__cl_fail(be, e, "allocating the parameter block"); goto fail; }
    if ((st = mpr__cl_layout_check(be, c)) != MPR_OK) goto fail;
    snprintf(be->device, sizeof be->device, "%.90s (%.50s, %.60s, driver %.40s)", c->name, pname, ver, drv);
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

static void mpr__cl_caps(mpr_backend *be, mpr_backend_caps *caps) {
    mpr__cl *c = be->ctx;
    caps->precisions |= 1u << MPR_PRECISION_F64;
    caps->features |= MPR_CAP_DEVICE_FRAMES;
    caps->memory_bytes = c->global_mem;
    caps->parallelism = c->cus;
}

/* ---- the tape ------------------------------------------------------- */

static mpr_status mpr__cl_upload(mpr_backend *be, const mpr_tape *tape) {
    mpr__cl *c = be->ctx;
    clFinish(c->q);
    c->arena_has_root = 0;
    return mpr__gp_upload(be, &c->gp, tape);
}

/* Writes the root region and constants into the arena. */
static mpr_status mpr__cl_put_root(mpr_backend *be, mpr__cl *c) {
    mpr_status st = MPR_OK;
    const mpr__gp *g = &c->gp;
    const size_t nc = g->nconsts ? g->nconsts : 1;
    cl_int e;
    if ((e = MPR__CL_FAULT(c, 0)) == CL_SUCCESS)
        e = clEnqueueWriteBuffer(c->q, c->arena, CL_FALSE, mpr__gp_off_consts(g), nc * sizeof(float), g->consts_f, 0, NULL, NULL);
    MPR__CL_TRY(e, "uploading the constants");
    if ((e = MPR__CL_FAULT(c, 0)) == CL_SUCCESS)
        e = clEnqueueWriteBuffer(c->q, c->arena, CL_FALSE, mpr__gp_off_consts_d(g), nc * sizeof(double), g->consts_d, 0, NULL, NULL);
    MPR__CL_TRY(e, "uploading the constants");
    if ((e = MPR__CL_FAULT(c, 0)) == CL_SUCCESS)
        e = clEnqueueWriteBuffer(c->q, c->arena, CL_TRUE, mpr__gp_off_pool(g), g->root_cells * 8, g->root, 0, NULL, NULL);
    MPR__CL_TRY(e, "uploading the tape");
    c->arena_has_root = 1;
    return MPR_OK;
fail:
    clFinish(c->q);
    return st;
}

/* ---- frames --------------------------------------------------------- */

/* Makes the arena hold `bytes` (contents are lost: the root is put back). */
static mpr_status mpr__cl_arena(mpr_backend *be, mpr__cl *c, uint64_t bytes) {
    if (c->arena && c->arena_bytes >= bytes) return MPR_OK;
    if (c->arena) clReleaseMemObject(c->arena);
    c->arena = NULL;
    c->arena_bytes = 0;
    c->arena_has_root = 0;
    /* Grow by half again at least, so a series of larger renders does not
     * reallocate every time. */
    uint64_t want = bytes + bytes / 2;
    if (want > c->gp.dev.max_buffer) want = bytes;
    cl_int e;
    if ((e = MPR__CL_FAULT(c, 1)) == CL_SUCCESS)
        c->arena = clCreateBuffer(c->ctx, CL_MEM_READ_WRITE, (size_t)want, NULL, &e);
    if (!c->arena) {
        char msg[96];
        snprintf(msg, sizeof msg, "allocating %llu bytes of device memory", (unsigned long long)want);
        return mpr__cl_fail(be, e, msg);
    }
    c->arena_bytes = want;
    return MPR_OK;
}

static mpr_status mpr__cl_stage(mpr_backend *be, mpr__cl *c, size_t bytes) {
    if (c->stage_cap >= bytes) return MPR_OK;
    uint8_t *s = mpr__malloc(bytes);
    if (!s) return mpr__be_fail(be, MPR_ERR_NOMEM, "out of memory for a %zu-byte result", bytes);
    mpr__free(c->stage);
    c->stage = s;
    c->stage_cap = bytes;
    return MPR_OK;
}

/* Enqueues a frame's steps and waits for the last one. */
static mpr_status mpr__cl_run(mpr_backend *be, mpr__cl *c, const mpr__gp_frame *f) {
    mpr_status st = MPR_OK;
    cl_int e;
    char step[96];
    mpr__cl_events_release(c);
    c->P = f->P;
    /* tuning params=1: the kernels read the parameters from the arena's
     * start (MPR__GP_OFF_PARAMS), as the CUDA backend's do */
    cl_mem pbuf = c->gp.tune.params ? c->arena : c->params;
    if ((e = MPR__CL_FAULT(c, 0)) == CL_SUCCESS)
        e = clEnqueueWriteBuffer(c->q, pbuf, CL_FALSE, c->gp.tune.params ? MPR__GP_OFF_PARAMS : 0, sizeof c->P, &c->P,
                                 0, NULL, &c->ev_first);
    MPR__CL_TRY(e, "writing the frame's parameters");
    for (int i = 0; i < f->nops; i++) {
        const mpr__gp_op *o = &f->ops[i];
        const int last = i == f->nops - 1;
        cl_event *ev = last ? &c->ev_last : NULL;
        if ((e = MPR__CL_FAULT(c, 0)) != CL_SUCCESS) MPR__CL_TRY(e, "a frame step");
        switch (o->kind) {
        case MPR__GP_OP_CLEAR: {
            static const cl_uint zero = 0;
            MPR__CL_TRY(clEnqueueFillBuffer(c->q, c->arena, &zero, sizeof zero, (size_t)o->off,
                                            (size_t)((o->bytes + 3) & ~(uint64_t)3), 0, NULL, ev), "clearing device memory");
            break;
        }
        case MPR__GP_OP_READ:
            MPR__CL_TRY(clEnqueueReadBuffer(c->q, c->arena, CL_FALSE, (size_t)o->off, (size_t)o->bytes,
                                            c->stage + o->stage, 0, NULL, ev), "reading the results");
            break;
        default: {
            cl_kernel k = c->k[o->kernel];
            if (!k) return mpr__be_fail(be, MPR_ERR_INTERNAL, "OpenCL: kernel %s is missing", mpr__gp_kernel_name(o->kernel));
            cl_uint a = 0;
            cl_uint lev = o->level;
            MPR__CL_TRY(clSetKernelArg(k, a++, sizeof(cl_mem), &c->arena), "setting kernel arguments");
            MPR__CL_TRY(clSetKernelArg(k, a++, sizeof(cl_mem), &pbuf), "setting kernel arguments");
            if (mpr__gp_kernel_takes_level(o->kernel))
                MPR__CL_TRY(clSetKernelArg(k, a++, sizeof lev, &lev), "setting kernel arguments");
            MPR__CL_TRY(clSetKernelArg(k, a++, o->smem, NULL), "setting kernel arguments");
            const size_t local = o->threads, global = (size_t)o->groups * o->threads;
            MPR__CL_TRY(clEnqueueNDRangeKernel(c->q, k, 1, NULL, &global, &local, 0, NULL, ev),
                        mpr__gp_kernel_name(o->kernel));
            break;
        }
        }
        if (c->gp.tune.sync) {
            /* diagnosis: wait here, so that a failure names its step */
            snprintf(step, sizeof step, "step %d of %d (%s)", i + 1, f->nops,
                     o->kind == MPR__GP_OP_CLEAR ? "clearing" : o->kind == MPR__GP_OP_READ ? "reading back"
                                                                                       : mpr__gp_kernel_name(o->kernel));
            MPR__CL_TRY(clFinish(c->q), step);
        }
    }
    if ((e = MPR__CL_FAULT(c, 0)) == CL_SUCCESS) e = clFinish(c->q);
    MPR__CL_TRY(e, "rendering");
    return MPR_OK;
fail:
    clFinish(c->q);
    return st;
}

static mpr_status mpr__cl_render(mpr_backend *be, const mpr__xform *xf, const mpr_view *view,
                                 const mpr_render_params *params, int is3d, mpr_image *mask,
                                 mpr_image *depth, mpr_image *normals, mpr_image *shaded) {
    mpr__cl *c = be->ctx;
    mpr_status st = MPR_OK;
    mpr__gp_frame f;
    if (!c->gp.have_tape) return mpr__be_fail(be, MPR_ERR_INTERNAL, "OpenCL: no tape uploaded");
    if (params->precision == MPR_PRECISION_F64 && !c->prog[1] && (st = mpr__cl_build(be, c, 1))) return st;
    c->gp.dev.f64 = 1;
    for (int attempt = 0;; attempt++) {
        if ((st = mpr__gp_plan(be, &c->gp, &f, xf, view, params, is3d, depth, normals, shaded))) return st;
        if ((st = mpr__cl_arena(be, c, f.arena_bytes)) || (st = mpr__cl_stage(be, c, f.stage_bytes))) return st;
        if (!c->arena_has_root && (st = mpr__cl_put_root(be, c))) return st;
        if ((st = mpr__cl_run(be, c, &f))) return st;
        int r = mpr__gp_after(be, &c->gp, &f, c->stage, &st);
        if (r < 0) return st;
        if (r == 0) break;
        if (attempt >= 8) {
            char what[160];
            mpr__gp_overflow_what(&f, c->stage, what, sizeof what);
            return mpr__be_fail(be, MPR_ERR_INTERNAL, "OpenCL: buffers still overflow after %d attempts (%s)", attempt + 1, what);
        }
    }
    if (params->on_device) mpr__gp_keep(&c->gp, &f);
    if (is3d) mpr__gp_write_3d(&f, c->stage, depth, normals, shaded);
    else mpr__gp_write_2d(&f, c->stage, mask);
    if (params->stats) {
        mpr__gp_stats(&c->gp, &f, c->stage, view, params->stats);
        params->stats->device_ms = mpr__cl_device_ms(c);
    }
    return MPR_OK;
}

static mpr_status mpr__cl_render_2d(mpr_backend *be, const mpr_tape *tape, const mpr__xform *xf,
                                    const mpr_view *view, const mpr_render_params *params,
                                    mpr_image *mask) {
    (void)tape;
    return mpr__cl_render(be, xf, view, params, 0, mask, NULL, NULL, NULL);
}

static mpr_status mpr__cl_render_3d(mpr_backend *be, const mpr_tape *tape, const mpr__xform *xf,
                                    const mpr_view *view, const mpr_render_params *params,
                                    mpr_image *depth, mpr_image *normals, mpr_image *shaded) {
    (void)tape;
    return mpr__cl_render(be, xf, view, params, 1, NULL, depth, normals, shaded);
}

/* ---- the mesher's points (gpu/gp-mesh.c packs the batches) ---------- */

/* One mesher worker's device state: its own queue, kernel object (kernel
 * arguments are not thread-safe), buffer and host staging. */
typedef struct mpr__cl_mesh {
    mpr__cl *c;
    cl_command_queue q;
    cl_kernel k;
    cl_mem buf;
    uint64_t cap;
    uint8_t *stage;
    size_t scap;
} mpr__cl_mesh;

static void mpr__cl_mesh_msg(char *msg, size_t cap, cl_int e, const char *what) {
    snprintf(msg, cap, "OpenCL: %s: %s (%d)", what, mpr__cl_errname(e), (int)e);
}

static void mpr__cl_mesh_destroy(struct mpr__cl_mesh *m) {
    if (m->q) clFinish(m->q);
    if (m->buf) clReleaseMemObject(m->buf);
    if (m->k) clReleaseKernel(m->k);
    if (m->q) clReleaseCommandQueue(m->q);
    mpr__free(m->stage);
    mpr__free(m);
}

/* A kept state if there is one (the backend's mutex: workers open and
 * close theirs on their own threads). */
static void *mpr__cl_mesh_open(mpr_backend *be) {
    mpr__cl *c = be->ctx;
    mpr__cl_mesh *m = NULL;
    pthread_mutex_lock(&c->mesh_lock);
    if (c->n_mesh_kept > 0) m = c->mesh_kept[--c->n_mesh_kept];
    pthread_mutex_unlock(&c->mesh_lock);
    if (!m && (m = mpr__calloc(1, sizeof *m)) != NULL) m->c = c;
    return m;
}

static void mpr__cl_mesh_close(void *d) {
    mpr__cl_mesh *m = d;
    if (!m) return;
    mpr__cl *c = m->c;
    int kept = 0;
    /* A state whose queue saw an error is not kept. */
    if (!m->q || clFinish(m->q) == CL_SUCCESS) {
        pthread_mutex_lock(&c->mesh_lock);
        if (c->n_mesh_kept < (int)(sizeof c->mesh_kept / sizeof *c->mesh_kept)) {
            c->mesh_kept[c->n_mesh_kept++] = m;
            kept = 1;
        }
        pthread_mutex_unlock(&c->mesh_lock);
    }
    if (!kept) mpr__cl_mesh_destroy(m);
}

static uint32_t mpr__cl_mesh_features(mpr_backend *be) {
    const int m = ((mpr__cl *)be->ctx)->gp.tune.mesh;
    return m < 0 ? 3u : (uint32_t)m;
}

static uint32_t mpr__cl_mesh_max_threads(void *d) {
    mpr__cl_mesh *m = d;
    return (m->c->cus ? m->c->cus : 1u) * (m->c->gp.dev.cpu ? 256u : 1024u);
}

static uint8_t *mpr__cl_mesh_stage(void *d, size_t bytes, size_t keep, char *msg, size_t cap) {
    mpr__cl_mesh *m = d;
    if (m->stage && m->scap >= bytes) return m->stage;
    uint8_t *nw = mpr__malloc(bytes + bytes / 2);
    if (!nw) {
        mpr__free(m->stage);
        m->stage = NULL;
        m->scap = 0;
        snprintf(msg, cap, "out of memory for a %zu-byte mesh batch", bytes);
        return NULL;
    }
    if (m->stage && keep) memcpy(nw, m->stage, keep < m->scap ? keep : m->scap);
    mpr__free(m->stage);
    m->stage = nw;
    m->scap = bytes + bytes / 2;
    return m->stage;
}

static mpr_status mpr__cl_mesh_run(void *d, size_t in_from, size_t in_bytes, uint64_t dev_bytes, const mpr__gp_mesh_params *M,
                                   uint32_t groups, uint32_t threads, char *msg, size_t cap) {
    mpr__cl_mesh *m = d;
    mpr__cl *c = m->c;
    cl_int e = CL_SUCCESS;
    const char *what = "a queue for the mesher";
    if (!m->q && (e = MPR__CL_FAULT(c, 1)) == CL_SUCCESS) m->q = clCreateCommandQueue(c->ctx, c->dev, 0, &e);
    if (!m->q) goto fail;
    what = "the mesh kernel";
    if (!m->k && (e = MPR__CL_FAULT(c, 1)) == CL_SUCCESS) m->k = clCreateKernel(c->prog[0], "mpr__gp_k_mesh", &e);
    if (!m->k) goto fail;
    if (!m->buf || m->cap < dev_bytes) {
        if (m->buf) clReleaseMemObject(m->buf);
        m->buf = NULL;
        m->cap = 0;
        uint64_t want = dev_bytes + dev_bytes / 2;
        if (want > c->gp.dev.max_buffer) want = dev_bytes;
        what = "device memory for a mesh batch";
        if ((e = MPR__CL_FAULT(c, 1)) == CL_SUCCESS)
            m->buf = clCreateBuffer(c->ctx, CL_MEM_READ_WRITE, (size_t)want, NULL, &e);
        if (!m->buf) goto fail;
        m->cap = want;
        in_from = 0;
    }
    what = "uploading a mesh batch";
    if (in_from > in_bytes) in_from = in_bytes;
    if ((e = MPR__CL_FAULT(c, 0)) == CL_SUCCESS && in_bytes > in_from)
        e = clEnqueueWriteBuffer(m->q, m->buf, CL_FALSE, in_from, in_bytes - in_from, m->stage + in_from, 0, NULL,
                                 NULL);
    if (e != CL_SUCCESS) goto fail;
    what = "launching the mesh kernel";
    if ((e = MPR__CL_FAULT(c, 0)) == CL_SUCCESS) e = clSetKernelArg(m->k, 0, sizeof(cl_mem), &m->buf);
    if (e == CL_SUCCESS) e = clSetKernelArg(m->k, 1, sizeof *M, M);
    if (e == CL_SUCCESS) {
        const size_t local = threads, global = (size_t)groups * threads;
        e = clEnqueueNDRangeKernel(m->q, m->k, 1, NULL, &global, &local, 0, NULL, NULL);
    }
    if (e != CL_SUCCESS) goto fail;
    what = "reading a mesh batch";
    if ((e = MPR__CL_FAULT(c, 0)) == CL_SUCCESS)
        e = clEnqueueReadBuffer(m->q, m->buf, CL_TRUE, (size_t)M->off_out,
                                (size_t)(M->off_scratch - M->off_out), m->stage + M->off_out, 0, NULL, NULL);
    if (e != CL_SUCCESS) goto fail;
    return MPR_OK;
fail:
    if (m->q) clFinish(m->q);
    mpr__cl_mesh_msg(msg, cap, e, what);
    return e == CL_MEM_OBJECT_ALLOCATION_FAILURE || e == CL_OUT_OF_HOST_MEMORY ? MPR_ERR_NOMEM : MPR_ERR_DEVICE;
}

const mpr__gp_mesh_dev mpr__opencl_gp_mesh_dev = {
    .open = mpr__cl_mesh_open,
    .close = mpr__cl_mesh_close,
    .features = mpr__cl_mesh_features,
    .max_threads = mpr__cl_mesh_max_threads,
    .stage = mpr__cl_mesh_stage,
    .run = mpr__cl_mesh_run,
};

/* ---- frames kept on the device (mpr.h) ------------------------------ */

static mpr_status mpr__cl_fetch(mpr_backend *be, mpr_image *const im[4]) {
    mpr__cl *c = be->ctx;
    mpr_status st = MPR_OK;
    cl_int e;
    mpr__gp_frame r;
    mpr__gp_fetch_plan(&c->gp, &r);
    for (int i = 0; i < r.nops; i++) {
        const mpr__gp_op *o = &r.ops[i];
        if ((e = MPR__CL_FAULT(c, 0)) == CL_SUCCESS)
            e = clEnqueueReadBuffer(c->q, c->arena, CL_FALSE, (size_t)o->off, (size_t)o->bytes, c->stage + o->stage, 0, NULL,
                                    NULL);
        MPR__CL_TRY(e, "reading a kept frame");
    }
    if ((e = MPR__CL_FAULT(c, 0)) == CL_SUCCESS) e = clFinish(c->q);
    MPR__CL_TRY(e, "reading a kept frame");
    if (r.is3d) mpr__gp_write_3d(&r, c->stage, im[1], im[2], im[3]);
    else mpr__gp_write_2d(&r, c->stage, im[0]);
    return MPR_OK;
fail:
    clFinish(c->q);
    return st;
}

static mpr_status mpr__cl_device_image(mpr_backend *be, int which, mpr_device_image *out) {
    mpr__cl *c = be->ctx;
    uint64_t off = 0;
    size_t stride = 0;
    mpr__gp_kept_image(&c->gp, which, &off, &stride);
    out->api = MPR_DEVICE_OPENCL;
    out->buffer = (void *)c->arena;
    out->offset = (size_t)off;
    out->stride = stride;
    return MPR_OK;
}

const mpr__backend_iface mpr__opencl_iface = {
    .name = "opencl",
    .init = mpr__cl_init,
    .caps = mpr__cl_caps,
    .free = mpr__cl_free,
    .upload = mpr__cl_upload,
    .render_2d = mpr__cl_render_2d,
    .render_3d = mpr__cl_render_3d,
    .mesh = &mpr__opencl_mesh_evaluator,
    .fetch = mpr__cl_fetch,
    .device_image = mpr__cl_device_image,
    .bits2d = 1,
};
