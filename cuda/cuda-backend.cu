/*
 * cuda-backend.cu - the CUDA backend (mpr__cuda_iface).
 *
 * A frame is a fixed sequence of launches on the backend's own stream,
 * with no host round trip between levels:
 *
 *   2D  memset counters | root tiles 64^2 | 8^2 tiles | pixels | copy back
 *   3D  memset counters, heightmaps | root tiles 64^3 | 16^3 | 4^3 |
 *       voxels | depth + normals + shading | copy back
 *
 * Each level after the first reads its work count from a device counter
 * and loops over it with a grid sized to fill the GPU. The host waits once,
 * for the copy back, which brings the counters with the image; if a tape
 * pool or tile list overflowed, the buffer grows and the frame is rendered
 * again (so an image is never wrong, and a second frame of the same scene
 * never overflows). All device memory is plain cudaMalloc, sized to the
 * scene and kept across frames. The 2D mask travels as one bit per pixel
 * and is widened on the host.
 *
 * See cuda-kernels.cuh for the device tape format and the kernels.
 */
#include "config.h"

#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <pthread.h>
#include <unistd.h>

#include <cuda_runtime.h>

extern "C" {
#include "backend/backend.h"
}

#include "cuda-kernels.cuh"

/* Default size of the tape pool; MPR_CUDA_POOL_BYTES overrides it (tests
 * make it tiny), MPR_CUDA_POOL_FIXED=1 forbids growing it. */
#define MPR__CU_POOL_DEFAULT (32u << 20)

typedef struct mpr__cu_ctx {
    int dev, nsm;
    size_t smem_optin;
    size_t mem_total;
    cudaStream_t stream;
    cudaEvent_t ev0, ev1;
    char devname[128];

    /* the uploaded tape */
    uint32_t nclauses, nslots, nconsts, nmm, nwaves, maxwidth, root_out;
    uint2 *h_root;                  /* slot tape, then wave tape: pool cells 0.. */
    size_t root_cells;
    float *d_consts;
    int have_tape;
    /* warp-per-child level 1: tapes of wave_min..wave_cap entries */
    uint32_t wave_min, wave_cap, wave_capmax, occ_wcap, wave_tiles;
    int occ_wtiles;

    /* launch shapes: the per-thread kernels' slot arrays hold slot_bound
     * slots (the most a tape used last frame; the root's at first) */
    size_t smem_root, smem_tiles, smem_points, smem_merge, smem_brute;
    uint32_t root_threads, slot_bound, occ_bound;
    int occ_tiles[2], occ_points;

    /* device buffers, kept across frames */
    uint2 *d_pool; size_t pool_cap;              /* cells */
    size_t pool_init;
    int pool_fixed;
    mpr__cu_counters *d_ctr;
    mpr__cu_tile *d_list[5]; size_t list_cap[5];
    uint32_t *d_chw; size_t chw_cap;             /* words */
    float2 *d_l0val; size_t l0val_cap;           /* level-0 scratch when shared is too small */
    uint8_t *d_l0st; size_t l0st_cap;
    uint8_t *d_bits; size_t bits_cap;
    unsigned long long *d_hm; size_t hm_cap;     /* entries */
    uint8_t *d_img; size_t img_cap;
    uint8_t *h_stage; size_t stage_cap;          /* pinned */

    uint64_t lut[256];                           /* byte of mask bits -> 8 pixels */
} mpr__cu_ctx;

static mpr_status mpr__cu_fail(mpr_backend *be, cudaError_t e, const char *what) {
    cudaGetLastError();             /* clear a sticky launch error */
    return mpr__be_fail(be, e == cudaErrorMemoryAllocation ? MPR_ERR_NOMEM : MPR_ERR_DEVICE,
                        "CUDA: %s: %s", what, cudaGetErrorString(e));
}

#define MPR__CU_TRY(call, what)                                  \
    do {                                                    \
        cudaError_t mpr__cu_e_ = (call);                         \
        if (mpr__cu_e_ != cudaSuccess) { st = mpr__cu_fail(be, mpr__cu_e_, what); goto fail; } \
    } while (0)

/* (Re)allocates a device buffer to hold at least `bytes`; contents are
 * not kept. */
static mpr_status mpr__cu_reserve(mpr_backend *be, void **p, size_t *cap, size_t bytes, size_t unit,
                             const char *what) {
    if (*cap * unit >= bytes && *p) return MPR_OK;
    if (*p) cudaFree(*p);
    *p = NULL;
    *cap = 0;
    cudaError_t e = cudaMalloc(p, bytes ? bytes : unit);
    if (e != cudaSuccess) {
        *p = NULL;
        cudaGetLastError();
        return mpr__be_fail(be, MPR_ERR_NOMEM, "CUDA: cannot allocate %zu bytes for %s: %s",
                            bytes, what, cudaGetErrorString(e));
    }
    *cap = (bytes ? bytes : unit) / unit;
    return MPR_OK;
}

static mpr_status mpr__cu_reserve_host(mpr_backend *be, mpr__cu_ctx *c, size_t bytes) {
    if (c->stage_cap >= bytes && c->h_stage) return MPR_OK;
    if (c->h_stage) cudaFreeHost(c->h_stage);
    c->h_stage = NULL;
    c->stage_cap = 0;
    cudaError_t e = cudaHostAlloc((void **)&c->h_stage, bytes, cudaHostAllocDefault);
    if (e != cudaSuccess) {
        c->h_stage = NULL;
        cudaGetLastError();
        return mpr__be_fail(be, MPR_ERR_NOMEM, "CUDA: cannot allocate %zu bytes of pinned "
                            "host memory: %s", bytes, cudaGetErrorString(e));
    }
    c->stage_cap = bytes;
    return MPR_OK;
}

/* One clause of the root tape in SSA form (upload only). */
struct mpr__cu_ssa {
    uint32_t op, a, b, orig;
};

static_assert(sizeof(mpr__cu_counters) <= 256, "counters fit the staging header");

static void mpr__cu_drop_tape(mpr__cu_ctx *c) {
    cudaFree(c->d_consts);
    c->d_consts = NULL;
    mpr__free(c->h_root);
    c->h_root = NULL;
    c->have_tape = 0;
}

static void mpr__cu_free(mpr_backend *be) {
    mpr__cu_ctx *c = (mpr__cu_ctx *)be->ctx;
    if (!c) return;
    cudaSetDevice(c->dev);
    if (c->stream) cudaStreamSynchronize(c->stream);
    mpr__cu_drop_tape(c);
    cudaFree(c->d_pool); cudaFree(c->d_ctr); cudaFree(c->d_chw);
    cudaFree(c->d_l0val); cudaFree(c->d_l0st);
    cudaFree(c->d_bits); cudaFree(c->d_hm); cudaFree(c->d_img);
    for (int l = 0; l < 5; l++) cudaFree(c->d_list[l]);
    if (c->h_stage) cudaFreeHost(c->h_stage);
    if (c->ev0) cudaEventDestroy(c->ev0);
    if (c->ev1) cudaEventDestroy(c->ev1);
    if (c->stream) cudaStreamDestroy(c->stream);
    cudaGetLastError();
    mpr__free(c);
    be->ctx = NULL;
}


static mpr_status mpr__cu_init(mpr_backend *be, const mpr_backend_options *opts) {
    const int device = opts->device;
    mpr_status st = MPR_OK;
    int count = 0;
    cudaError_t e = cudaGetDeviceCount(&count);
    if (e != cudaSuccess || count == 0) {
        cudaGetLastError();
        return mpr__be_fail(be, MPR_ERR_NOBACKEND, "CUDA: no usable device (%s)",
                            e != cudaSuccess ? cudaGetErrorString(e) : "none found");
    }
    int dev = device < 0 ? 0 : device;
    if (dev >= count)
        return mpr__be_fail(be, MPR_ERR_NOBACKEND, "CUDA: device %d asked for, %d present", dev, count);
    cudaDeviceProp prop;
    e = cudaGetDeviceProperties(&prop, dev);
    if (e != cudaSuccess) return mpr__cu_fail(be, e, "cudaGetDeviceProperties");
    if (prop.major < 9)
        return mpr__be_fail(be, MPR_ERR_NOBACKEND, "CUDA: device %d (%s) is compute capability "
                            "%d.%d; this build has code for 9.0 and later", dev, prop.name,
                            prop.major, prop.minor);
    mpr__cu_ctx *c = (mpr__cu_ctx *)mpr__calloc(1, sizeof *c);
    if (!c) return mpr__be_fail(be, MPR_ERR_NOMEM, "out of memory");
    be->ctx = c;
    c->dev = dev;
    c->nsm = prop.multiProcessorCount;
    c->smem_optin = prop.sharedMemPerBlockOptin;
    snprintf(c->devname, sizeof c->devname, "%.127s", prop.name);
    c->pool_init = (opts->pool_bytes ? opts->pool_bytes : MPR__CU_POOL_DEFAULT) / sizeof(uint2);
    if (c->pool_init < 1) c->pool_init = 1;
    c->pool_fixed = opts->pool_fixed != 0;
    c->mem_total = prop.totalGlobalMem;
    /* The warp-per-child level pays off only where a thread per child
     * would leave the GPU idle: small images with long tapes. */
    c->wave_min = 128;
    c->wave_tiles = 64;
    for (int b = 0; b < 256; b++) {
        uint64_t v = 0;
        for (int i = 0; i < 8; i++)
            if (b & (1 << i)) v |= (uint64_t)0xff << (8 * i);
        c->lut[b] = v;   /* little-endian: byte i of v is pixel i */
    }
    MPR__CU_TRY(cudaSetDevice(dev), "cudaSetDevice");
    MPR__CU_TRY(cudaStreamCreateWithFlags(&c->stream, cudaStreamNonBlocking), "cudaStreamCreate");
    MPR__CU_TRY(cudaEventCreate(&c->ev0), "cudaEventCreate");
    MPR__CU_TRY(cudaEventCreate(&c->ev1), "cudaEventCreate");
    MPR__CU_TRY(cudaMalloc((void **)&c->d_ctr, sizeof(mpr__cu_counters)), "allocating counters");
    {
        const void *ks[] = {(const void *)mpr__cu_k_root<1>, (const void *)mpr__cu_k_root<0>,
                            (const void *)mpr__cu_k_tiles<1>, (const void *)mpr__cu_k_tiles<0>,
                            (const void *)mpr__cu_k_wtiles<1>, (const void *)mpr__cu_k_wtiles<0>,
                            (const void *)mpr__cu_k_points, (const void *)mpr__cu_k_merge,
                            (const void *)mpr__cu_k_brute2d, (const void *)mpr__cu_k_brute3d};
        for (size_t k = 0; k < sizeof ks / sizeof *ks; k++)
            MPR__CU_TRY(cudaFuncSetAttribute(ks[k], cudaFuncAttributeMaxDynamicSharedMemorySize,
                                        (int)c->smem_optin - 1024),
                   "cudaFuncSetAttribute");
    }
    snprintf(be->device, sizeof be->device, "%.200s (sm_%d%d, %d SMs, %.0f GiB)", prop.name,
             prop.major, prop.minor, prop.multiProcessorCount,
             (double)prop.totalGlobalMem / (1024.0 * 1024.0 * 1024.0));
    return MPR_OK;
fail:
    mpr__cu_free(be);
    return st;
}

/* ---- upload: the root tape in device format, and its SSA waves ------- */

static mpr_status mpr__cu_upload(mpr_backend *be, const mpr_tape *tape) {
    mpr__cu_ctx *c = (mpr__cu_ctx *)be->ctx;
    const mpr__tape *t = mpr__tape_get(tape);
    mpr_status st = MPR_OK;
    uint32_t n = t->n_clauses;
    uint32_t *writer = NULL, *depth = NULL, *o2p = NULL, *woff = NULL, *fill = NULL;
    mpr__cu_ssa *ssa = NULL;
    cudaSetDevice(c->dev);
    cudaStreamSynchronize(c->stream);
    mpr__cu_drop_tape(c);
    if (t->n_slots > 32767 || t->n_consts > 65535 || n > 0x7ffffff0u)
        return mpr__be_fail(be, MPR_ERR_LIMIT, "CUDA: tape too large (%u slots, %u constants, %u "
                            "clauses; the device format holds 32767 slots and 65535 constants)",
                            t->n_slots, t->n_consts, n);
    uint32_t nslots = t->n_slots < 3 ? 3 : t->n_slots;
    uint32_t nlive = (nslots + 31) / 32;
    (void)nlive;
    c->smem_brute = (size_t)nslots * 4 * 128;
    size_t lim = c->smem_optin - 1024;
    if ((size_t)nslots * 8 * 64 + (size_t)(nslots + 31) / 32 * 4 * 64 > lim ||
        (size_t)nslots * 16 * 32 > lim || c->smem_brute > lim)
        return mpr__be_fail(be, MPR_ERR_LIMIT, "CUDA: the tape needs %u slots; this device holds "
                            "the slots of 64 tiles in %zu bytes of shared memory, enough for about "
                            "%zu", nslots, lim, lim / (8 * 64 + 8));

    c->h_root = (uint2 *)mpr__malloc((size_t)(n + 1) * sizeof(uint2));
    writer = (uint32_t *)mpr__malloc(nslots * sizeof *writer);
    depth = (uint32_t *)mpr__malloc((n ? n : 1) * sizeof *depth);
    o2p = (uint32_t *)mpr__malloc((n ? n : 1) * sizeof *o2p);
    ssa = (mpr__cu_ssa *)mpr__malloc((n ? n : 1) * sizeof *ssa);
    if (!c->h_root || !writer || !depth || !o2p || !ssa) {
        st = mpr__be_fail(be, MPR_ERR_NOMEM, "out of memory converting a tape");
        goto fail;
    }
    {
        /* SSA producers and depths. */
        const uint32_t NOWR = 0xffffffffu;
        for (uint32_t s = 0; s < nslots; s++) writer[s] = NOWR;
        uint32_t maxd = 0, nmm = 0;
        for (uint32_t i = 0; i < n; i++) {
            const mpr__clause *cl = &t->clauses[i];
            int binary = mpr_op_arity(cl->op) == 2;
            uint32_t ref[2] = {MPR__CU_REF_NONE, MPR__CU_REF_NONE};
            uint32_t d = 0;
            for (int k = 0; k < 1 + binary; k++) {
                uint32_t v = k ? cl->b : cl->a;
                int isc = (cl->flags & (k ? MPR__ARG_B_CONST : MPR__ARG_A_CONST)) != 0;
                if (isc) { ref[k] = MPR__CU_REF_CONST | v; continue; }
                if (v >= nslots) { st = mpr__be_fail(be, MPR_ERR_INTERNAL, "CUDA: clause %u reads slot %u of %u", i, v, nslots); goto fail; }
                if (writer[v] == NOWR) {
                    if (v >= 3) { st = mpr__be_fail(be, MPR_ERR_INTERNAL, "CUDA: clause %u reads unwritten slot %u", i, v); goto fail; }
                    ref[k] = v;
                } else {
                    ref[k] = 3 + writer[v];     /* clause index for now */
                    if (depth[writer[v]] + 1 > d) d = depth[writer[v]] + 1;
                }
            }
            if (cl->out >= nslots || cl->out < 3) { st = mpr__be_fail(be, MPR_ERR_INTERNAL, "CUDA: clause %u writes slot %u", i, cl->out); goto fail; }
            depth[i] = d;
            if (d > maxd) maxd = d;
            writer[cl->out] = i;
            ssa[i].op = cl->op; ssa[i].a = ref[0]; ssa[i].b = ref[1]; ssa[i].orig = i;
            if (mpr__op_is_choice(cl->op)) nmm++;
            c->h_root[1 + i].x = (uint32_t)cl->op | ((uint32_t)cl->flags << 8) | (cl->out << 16);
            c->h_root[1 + i].y = (cl->a & 0xffffu) | ((binary ? cl->b & 0xffffu : 0u) << 16);
        }
        uint32_t nw = n ? maxd + 1 : 0;
        woff = (uint32_t *)mpr__calloc(nw + 2, sizeof *woff);
        fill = (uint32_t *)mpr__calloc(nw + 1, sizeof *fill);
        if (!woff || !fill) { st = mpr__be_fail(be, MPR_ERR_NOMEM, "out of memory converting a tape"); goto fail; }
        for (uint32_t i = 0; i < n; i++) woff[depth[i] + 1]++;
        uint32_t maxw = 0;
        for (uint32_t w = 0; w < nw; w++) { if (woff[w + 1] > maxw) maxw = woff[w + 1]; woff[w + 1] += woff[w]; }
        for (uint32_t i = 0; i < n; i++) o2p[i] = woff[depth[i]] + fill[depth[i]]++;
        /* Permute into wave order and map producer references. */
        mpr__cu_ssa *perm = (mpr__cu_ssa *)mpr__malloc((n ? n : 1) * sizeof *perm);
        if (!perm) { st = mpr__be_fail(be, MPR_ERR_NOMEM, "out of memory converting a tape"); goto fail; }
        for (uint32_t i = 0; i < n; i++) {
            mpr__cu_ssa s = ssa[i];
            if (s.a >= 3 && !(s.a & MPR__CU_REF_CONST)) s.a = 3 + o2p[s.a - 3];
            if (s.b >= 3 && !(s.b & MPR__CU_REF_CONST)) s.b = 3 + o2p[s.b - 3];
            perm[o2p[i]] = s;
        }
        mpr__free(ssa);
        ssa = perm;
        /* The result. */
        uint32_t rref;
        if (t->out_is_const) rref = MPR__CU_REF_CONST | t->out;
        else if (t->out < nslots && writer[t->out] != NOWR) rref = 3 + o2p[writer[t->out]];
        else if (t->out < 3) rref = t->out;
        else { st = mpr__be_fail(be, MPR_ERR_INTERNAL, "CUDA: tape result is unwritten slot %u", t->out); goto fail; }
        c->h_root[0].x = n;
        c->h_root[0].y = (t->out_is_const ? (MPR__CU_OUT_CONST | t->out) : t->out) | (nslots << 16);
        c->nclauses = n; c->nslots = nslots; c->nconsts = t->n_consts; c->nmm = nmm;
        c->nwaves = nw; c->maxwidth = maxw; c->root_out = c->h_root[0].y;
        /* The wave tape behind the slot tape (format in cuda-kernels.cuh). */
        size_t wcells = mpr__cu_wt_cells(n, nw);
        c->root_cells = (size_t)n + 1 + wcells;
        if (c->root_cells > 0x7fffffffu) { st = mpr__be_fail(be, MPR_ERR_LIMIT, "CUDA: tape too large"); goto fail; }
        uint2 *grown = (uint2 *)mpr__realloc(c->h_root, c->root_cells * sizeof(uint2));
        if (!grown) { st = mpr__be_fail(be, MPR_ERR_NOMEM, "out of memory converting a tape"); goto fail; }
        c->h_root = grown;
        uint2 *w = c->h_root + n + 1;
        memset(w, 0, wcells * sizeof(uint2));
        w[0] = make_uint2(n, rref);
        w[1] = make_uint2(nw, 0);
        memcpy(w + 2, woff, (nw + 1) * sizeof(uint32_t));
        uint2 *ent = w + 2 + (nw + 2) / 2;
        for (uint32_t q = 0; q < n; q++) {
            ent[2 * q] = make_uint2(ssa[q].op, ssa[q].orig);
            ent[2 * q + 1] = make_uint2(ssa[q].a, ssa[q].b);
        }
        memcpy(ent + 2 * (size_t)n, o2p, n * sizeof(uint32_t));

        size_t nc = t->n_consts ? t->n_consts : 1;
        MPR__CU_TRY(cudaMalloc((void **)&c->d_consts, nc * sizeof(float)), "allocating constants");
        if (t->n_consts)
            MPR__CU_TRY(cudaMemcpy(c->d_consts, t->consts, t->n_consts * sizeof(float), cudaMemcpyHostToDevice), "uploading constants");
    }
    {
        /* Level 0: a block per tile, enough threads for the widest wave. */
        uint32_t th = (c->maxwidth + 31) / 32 * 32;
        c->root_threads = th < 64 ? 64 : th > 1024 ? 1024 : th;
        /* Values and states in shared memory when they fit (else global
         * scratch), then 3 bytes a slot for renumbering. */
        size_t ren = (size_t)3 * nslots + 16;
        c->smem_root = ((size_t)n * sizeof(float2) + ((n + 7) & ~7u)) + ren;
        if (c->smem_root > lim) c->smem_root = ren;
        if (c->smem_root > lim) { st = mpr__be_fail(be, MPR_ERR_LIMIT, "CUDA: tape has too many slots"); goto fail; }
        c->slot_bound = nslots;
        c->occ_bound = 0;
        size_t wl = c->smem_optin - 1024 - 4 * (((size_t)3 * nslots + 8) & ~(size_t)7);
        c->wave_capmax = (uint32_t)(wl / (4 * (sizeof(float2) + 1))) & ~15u;
    }
    /* The root tape opens the pool. */
    {
        size_t need = c->root_cells;
        size_t cap = c->pool_init > need * 2 ? c->pool_init : need * 2;
        if (cap > 0xfffffff0u) cap = 0xfffffff0u;
        if (!c->d_pool || c->pool_cap < need) {
            if ((st = mpr__cu_reserve(be, (void **)&c->d_pool, &c->pool_cap, cap * sizeof(uint2), sizeof(uint2), "the tape pool"))) goto fail;
        }
        MPR__CU_TRY(cudaMemcpy(c->d_pool, c->h_root, need * sizeof(uint2), cudaMemcpyHostToDevice), "uploading the tape");
    }
    {
        /* First frames route every long tile to the warp level; later
         * ones size its shared memory by what the last frame needed. */
        uint32_t cap = 64;
        while (cap < n && cap < c->wave_capmax) cap *= 2;
        c->wave_cap = cap < c->wave_capmax ? cap : c->wave_capmax;
        c->occ_wcap = 0;
    }
    c->have_tape = 1;
    mpr__free(writer); mpr__free(depth); mpr__free(o2p); mpr__free(ssa); mpr__free(woff); mpr__free(fill);
    return MPR_OK;
fail:
    mpr__free(writer); mpr__free(depth); mpr__free(o2p); mpr__free(ssa); mpr__free(woff); mpr__free(fill);
    mpr__cu_drop_tape(c);
    return st;
}

/* ---- rendering ------------------------------------------------------- */

static uint32_t mpr__cu_grid(const mpr__cu_ctx *c, int occ, size_t bound) {
    size_t g = (size_t)occ * c->nsm;
    if (g > bound) g = bound;
    return g ? (uint32_t)g : 1;
}

/* Grows the pool to hold `need` cells (keeping the root tape). */
static mpr_status mpr__cu_grow_pool(mpr_backend *be, mpr__cu_ctx *c, size_t need) {
    if (c->pool_fixed)
        return mpr__be_fail(be, MPR_ERR_LIMIT, "CUDA: the tape pool of %zu bytes is exhausted "
                            "(this frame needs at least %zu; MPR_CUDA_POOL_FIXED forbids growing it)",
                            c->pool_cap * sizeof(uint2), need * sizeof(uint2));
    size_t cap = c->pool_cap * 2 > need + need / 4 ? c->pool_cap * 2 : need + need / 4;
    if (cap > 0xfffffff0u) cap = 0xfffffff0u;
    if (cap < need)
        return mpr__be_fail(be, MPR_ERR_LIMIT, "CUDA: this frame needs %zu bytes of tapes, more "
                            "than the pool's limit of 32 GiB", need * sizeof(uint2));
    cudaFree(c->d_pool);
    c->d_pool = NULL; c->pool_cap = 0;
    mpr_status st = mpr__cu_reserve(be, (void **)&c->d_pool, &c->pool_cap, cap * sizeof(uint2),
                               sizeof(uint2), "the tape pool");
    if (st) return st;
    cudaError_t e = cudaMemcpy(c->d_pool, c->h_root, c->root_cells * sizeof(uint2),
                               cudaMemcpyHostToDevice);
    if (e != cudaSuccess) return mpr__cu_fail(be, e, "uploading the tape");
    return MPR_OK;
}

static void mpr__cu_params_init(mpr__cu_ctx *c, mpr__cu_params *P, const mpr__xform *xf, const mpr_view *v,
                           const mpr_render_params *params, int is3d) {
    memset(P, 0, sizeof *P);
    P->xf = *xf;
    P->w = v->width; P->h = v->height; P->d = is3d ? v->depth : 1;
    P->is3d = is3d;
    P->stats = params->stats != NULL;
    P->consts = c->d_consts;
    P->nslots = params->brute ? c->nslots : c->slot_bound;
    P->nlive = (P->nslots + 31) / 32;
    P->root_ns = c->nslots;
    P->nchw = (c->nmm + 15) / 16 + 1;
    P->root_w = c->nclauses + 1;
    P->nclauses = c->nclauses;
    P->root_out = c->root_out;
    P->root_cells = (uint32_t)c->root_cells;
    P->wave_min = c->wave_min;
    P->wave_cap = c->wave_cap;
    P->wave_tiles = c->wave_tiles;
    P->tiles_x = (P->w + 63) / 64; P->tiles_y = (P->h + 63) / 64;
    P->tiles_z = is3d ? (P->d + 63) / 64 : 1;
    P->ctr = c->d_ctr;
}

/* Shared memory and occupancy of the per-thread kernels for slot arrays
 * of `ns` slots (recomputed when the bound changes). */
static mpr_status mpr__cu_shapes(mpr_backend *be, mpr__cu_ctx *c, uint32_t ns) {
    c->smem_tiles = (size_t)ns * 8 * 64 + (size_t)(ns + 31) / 32 * 4 * 64;
    c->smem_points = (size_t)ns * 4 * 64;
    c->smem_merge = (size_t)ns * 16 * 32;
    if (c->occ_bound == ns) return MPR_OK;
    int o;
    cudaError_t e;
    if ((e = cudaOccupancyMaxActiveBlocksPerMultiprocessor(&o, mpr__cu_k_tiles<1>, 64, c->smem_tiles))) return mpr__cu_fail(be, e, "occupancy");
    c->occ_tiles[1] = o > 0 ? o : 1;
    if ((e = cudaOccupancyMaxActiveBlocksPerMultiprocessor(&o, mpr__cu_k_tiles<0>, 64, c->smem_tiles))) return mpr__cu_fail(be, e, "occupancy");
    c->occ_tiles[0] = o > 0 ? o : 1;
    if ((e = cudaOccupancyMaxActiveBlocksPerMultiprocessor(&o, mpr__cu_k_points, 64, c->smem_points))) return mpr__cu_fail(be, e, "occupancy");
    c->occ_points = o > 0 ? o : 1;
    c->occ_bound = ns;
    return MPR_OK;
}

/* Buffers every frame needs: lists, choice scratch, level-0 scratch. */
static mpr_status mpr__cu_frame_buffers(mpr_backend *be, mpr__cu_ctx *c, mpr__cu_params *P, uint32_t *grid0,
                                   uint32_t *grid_t, int S) {
    mpr_status st;
    uint32_t ntiles = P->tiles_x * P->tiles_y * P->tiles_z;
    P->nslots = P->nslots == c->nslots ? c->nslots : c->slot_bound;
    P->nlive = (P->nslots + 31) / 32;
    if ((st = mpr__cu_shapes(be, c, P->nslots))) return st;
    size_t want1 = ntiles, want2 = (size_t)ntiles * 64;
    if ((st = mpr__cu_reserve(be, (void **)&c->d_list[1], &c->list_cap[1], want1 * sizeof(mpr__cu_tile), sizeof(mpr__cu_tile), "a tile list"))) return st;
    if ((st = mpr__cu_reserve(be, (void **)&c->d_list[2], &c->list_cap[2], want2 * sizeof(mpr__cu_tile), sizeof(mpr__cu_tile), "a tile list"))) return st;
    if ((st = mpr__cu_reserve(be, (void **)&c->d_list[4], &c->list_cap[4], want1 * sizeof(mpr__cu_tile), sizeof(mpr__cu_tile), "a tile list"))) return st;
    if (P->is3d) {
        size_t want3 = ((size_t)(P->w / 4 + 1) * (P->h / 4 + 1)) * 8;
        if (want3 < 65536) want3 = 65536;
        if (c->list_cap[3] > want3) want3 = c->list_cap[3];
        if ((st = mpr__cu_reserve(be, (void **)&c->d_list[3], &c->list_cap[3], want3 * sizeof(mpr__cu_tile), sizeof(mpr__cu_tile), "a tile list"))) return st;
    }
    for (int l = 1; l < 5; l++) {
        P->list[l] = c->d_list[l];
        size_t cap = c->list_cap[l];
        P->cap[l] = cap > 0xffffffffu ? 0xffffffffu : (uint32_t)cap;
    }
    /* Grids: level 0 a block per root tile (bounded when using global
     * scratch); the others fill the GPU. */
    if (c->smem_root > 3 * (size_t)c->nslots + 16 || c->nclauses == 0) {
        *grid0 = ntiles;
    } else {
        uint32_t g = (uint32_t)c->nsm * 2;
        *grid0 = g < ntiles ? g : ntiles;
        if ((st = mpr__cu_reserve(be, (void **)&c->d_l0val, &c->l0val_cap, (size_t)*grid0 * c->nclauses * sizeof(float2), sizeof(float2), "level-0 scratch"))) return st;
        if ((st = mpr__cu_reserve(be, (void **)&c->d_l0st, &c->l0st_cap, (size_t)*grid0 * c->nclauses, 1, "level-0 scratch"))) return st;
        P->l0_val = c->d_l0val;
        P->l0_st = c->d_l0st;
    }
    /* The per-tile levels loop over their lists with at most this many
     * blocks, each with its own choice scratch. */
    *grid_t = mpr__cu_grid(c, c->occ_tiles[S], want2);
    size_t words = (size_t)*grid_t * P->nchw * 64;
    if ((st = mpr__cu_reserve(be, (void **)&c->d_chw, &c->chw_cap, words * 4, 4, "choice scratch"))) return st;
    P->chw = c->d_chw;
    P->pool = c->d_pool;
    P->pool_cap = (uint32_t)c->pool_cap;
    return MPR_OK;
}

/* The warp-per-child level: shared memory for 4 warps of wave_cap
 * entries; occupancy recomputed when wave_cap changes. */
static mpr_status mpr__cu_launch_wtiles(mpr_backend *be, mpr__cu_ctx *c, const mpr__cu_params *P, int S) {
    size_t smem = 4 * (size_t)c->wave_cap * (sizeof(float2) + 1) +
                  4 * (((size_t)3 * c->nslots + 8) & ~(size_t)7);
    if (c->occ_wcap != c->wave_cap) {
        int o = 0;
        cudaError_t e = S ? cudaOccupancyMaxActiveBlocksPerMultiprocessor(&o, mpr__cu_k_wtiles<1>, 128, smem)
                          : cudaOccupancyMaxActiveBlocksPerMultiprocessor(&o, mpr__cu_k_wtiles<0>, 128, smem);
        if (e != cudaSuccess) return mpr__cu_fail(be, e, "occupancy");
        c->occ_wtiles = o > 0 ? o : 1;
        c->occ_wcap = c->wave_cap;
    }
    /* Children of at most cap[4] tiles, four a block. */
    uint32_t g = mpr__cu_grid(c, c->occ_wtiles, ((size_t)P->cap[4] * 64 + 3) / 4);
    if (S) mpr__cu_k_wtiles<1><<<g, 128, smem, c->stream>>>(*P);
    else mpr__cu_k_wtiles<0><<<g, 128, smem, c->stream>>>(*P);
    cudaError_t e = cudaGetLastError();
    return e == cudaSuccess ? MPR_OK : mpr__cu_fail(be, e, "launching the warp-per-child level");
}

/* After a frame: overflow means grow and render again. Returns 1 to
 * retry, 0 if done, -1 with the status in *st on failure. */
static int mpr__cu_check_overflow(mpr_backend *be, mpr__cu_ctx *c, const mpr__cu_counters *h, mpr_status *st) {
    /* Slot arrays for the tapes this scene makes (a little headroom). */
    uint32_t b = (h->max_slots + 4) & ~3u;
    if (b < 4) b = 4;
    if (b > c->nslots) b = c->nslots;
    if (!h->overflow) {
        /* Size the warp level's shared memory for this scene's tapes. */
        uint32_t cap = 64;
        while (cap < h->max_live && cap < c->wave_capmax) cap *= 2;
        c->wave_cap = cap < c->wave_capmax ? cap : c->wave_capmax;
        if (h->max_slots) c->slot_bound = b;
        return 0;
    }
    if (h->overflow & MPR__CU_OVF_SLOTS) c->slot_bound = b > c->slot_bound ? b : c->nslots;
    if (h->overflow & MPR__CU_OVF_POOL) {
        size_t need = c->root_cells + h->pool_top;
        if ((*st = mpr__cu_grow_pool(be, c, need))) return -1;
    }
    if (h->overflow & MPR__CU_OVF_LIST) {
        for (int l = 1; l < 5; l++) {
            if (h->n[l] <= c->list_cap[l]) continue;
            size_t want = c->list_cap[l] * 2 > (size_t)h->n[l] * 5 / 4 ? c->list_cap[l] * 2 : (size_t)h->n[l] * 5 / 4;
            cudaFree(c->d_list[l]);
            c->d_list[l] = NULL; c->list_cap[l] = 0;
            if ((*st = mpr__cu_reserve(be, (void **)&c->d_list[l], &c->list_cap[l], want * sizeof(mpr__cu_tile), sizeof(mpr__cu_tile), "a tile list"))) return -1;
        }
    }
    return 1;
}

static void mpr__cu_fill_stats(const mpr__cu_ctx *c, const mpr__cu_counters *h, const mpr_view *v, int is3d,
                          float ms, mpr_stats *s) {
    if (!s) return;
    memset(s, 0, sizeof *s);
    s->levels = is3d ? 3 : 2;
    s->tile_size[0] = 64;
    s->tile_size[1] = is3d ? 16 : 8;
    if (is3d) s->tile_size[2] = 4;
    for (int l = 0; l < MPR_STATS_LEVELS; l++) {
        s->tiles[l] = h->tiles[l]; s->filled[l] = h->filled[l]; s->empty[l] = h->empty[l];
        s->ambiguous[l] = h->amb[l]; s->culled[l] = h->culled[l];
        s->tape_sum[l] = (double)h->tape_sum[l];
    }
    s->points = h->points;
    s->point_clauses = (double)h->point_clauses;
    s->interval_clauses = (double)h->interval_clauses;
    s->root_clauses = c->nclauses;
    s->samples = (uint64_t)v->width * v->height * (is3d ? v->depth : 1);
    s->device_ms = ms;
}

static mpr_status mpr__cu_check_tape(mpr_backend *be, mpr__cu_ctx *c, const mpr_tape *tape,
                                const mpr_render_params *params) {
    (void)params;
    /* The wrappers upload a tape whose serial differs; a tape the backend
     * dropped (an earlier upload failed) is uploaded again here. */
    if (!c->have_tape) return mpr__cu_upload(be, tape);
    return MPR_OK;
}

/* Copying results into the caller's images is host memory bandwidth
 * bound (16 MB for a 4096^2 mask); large images are split into bands of
 * rows over a few threads. */
typedef struct mpr__cu_out {
    const mpr__cu_ctx *c;
    const uint8_t *src;            /* staging: mask bits or tight images */
    size_t pitch;                  /* mask: bytes per bit row */
    uint32_t w, h, r0, r1;
    mpr_image *mask, *depth, *normals, *shaded;
    size_t off_d, off_n, off_s;
} mpr__cu_out;

static void mpr__cu_out_rows(const mpr__cu_out *o) {
    const uint32_t w = o->w, h = o->h;
    for (uint32_t r = o->r0; r < o->r1; r++) {
        if (o->mask) {
            /* The mask's rows run bottom up; image row 0 is the top. */
            const uint8_t *src = o->src + (size_t)(h - 1 - r) * o->pitch;
            uint8_t *dst = (uint8_t *)o->mask->data + (size_t)r * o->mask->stride;
            const uint32_t nb = w / 8;
            for (uint32_t b = 0; b < nb; b++) memcpy(dst + 8 * (size_t)b, &o->c->lut[src[b]], 8);
            for (uint32_t i = nb * 8; i < w; i++) dst[i] = ((src[i >> 3] >> (i & 7)) & 1) ? 255 : 0;
        }
        if (o->depth)
            memcpy((uint8_t *)o->depth->data + r * o->depth->stride,
                   o->src + o->off_d + (size_t)r * w * 2, (size_t)w * 2);
        if (o->normals)
            memcpy((uint8_t *)o->normals->data + r * o->normals->stride,
                   o->src + o->off_n + (size_t)r * w * 3, (size_t)w * 3);
        if (o->shaded) {
            size_t ps = o->shaded->format == MPR_PIXEL_RGB8 ? 3 : 1;
            memcpy((uint8_t *)o->shaded->data + r * o->shaded->stride,
                   o->src + o->off_s + (size_t)r * w * ps, (size_t)w * ps);
        }
    }
}

static void *mpr__cu_out_main(void *arg) {
    mpr__cu_out_rows((const mpr__cu_out *)arg);
    return NULL;
}

/* Writes all rows; `bytes` is what lands in the caller's images. */
static void mpr__cu_out_all(const mpr__cu_out *o, size_t bytes) {
    enum { MAXT = 8 };
    long ncpu = sysconf(_SC_NPROCESSORS_ONLN);
    unsigned nt = (unsigned)(bytes >> 21);            /* a thread per 2 MB */
    if (nt > MAXT) nt = MAXT;
    if (ncpu > 0 && nt > (unsigned)ncpu) nt = (unsigned)ncpu;
    if (nt > o->h) nt = o->h;
    if (nt < 2) { mpr__cu_out_rows(o); return; }
    mpr__cu_out part[MAXT];
    pthread_t th[MAXT];
    int started[MAXT] = {0};
    for (unsigned t = 0; t < nt; t++) {
        part[t] = *o;
        part[t].r0 = (uint32_t)((uint64_t)o->h * t / nt);
        part[t].r1 = (uint32_t)((uint64_t)o->h * (t + 1) / nt);
        /* Band 0 runs here; a band whose thread cannot start runs here too. */
        if (t > 0) started[t] = pthread_create(&th[t], NULL, mpr__cu_out_main, &part[t]) == 0;
    }
    mpr__cu_out_rows(&part[0]);
    for (unsigned t = 1; t < nt; t++) {
        if (started[t]) pthread_join(th[t], NULL);
        else mpr__cu_out_rows(&part[t]);
    }
}

static mpr_status mpr__cu_render_2d(mpr_backend *be, const mpr_tape *tape, const mpr__xform *xf,
                               const mpr_view *view, const mpr_render_params *params,
                               mpr_image *mask) {
    mpr__cu_ctx *c = (mpr__cu_ctx *)be->ctx;
    mpr_status st = MPR_OK;
    mpr__cu_params P;
    uint32_t grid0 = 0, gridt = 0;
    const int S = params->precision != MPR_PRECISION_FAST;
    size_t bits_bytes, mask_bytes;
    const mpr__cu_counters *hc;
    float ms = 0.0f;
    cudaSetDevice(c->dev);
    if ((st = mpr__cu_check_tape(be, c, tape, params))) return st;
    mpr__cu_params_init(c, &P, xf, view, params, 0);
    P.pitch = P.tiles_x * 8;
    bits_bytes = (size_t)P.pitch * P.tiles_y * 64;
    mask_bytes = (size_t)P.pitch * P.h;
    if ((st = mpr__cu_reserve(be, (void **)&c->d_bits, &c->bits_cap, bits_bytes, 1, "the mask"))) goto fail;
    if ((st = mpr__cu_reserve_host(be, c, 256 + mask_bytes))) goto fail;
    for (int attempt = 0;; attempt++) {
        if ((st = mpr__cu_frame_buffers(be, c, &P, &grid0, &gridt, S))) goto fail;
        P.bits = c->d_bits;
        MPR__CU_TRY(cudaEventRecord(c->ev0, c->stream), "cudaEventRecord");
        MPR__CU_TRY(cudaMemsetAsync(c->d_ctr, 0, sizeof(mpr__cu_counters), c->stream), "cudaMemsetAsync");
        if (params->brute) {
            dim3 g((P.w + 31) / 32, (P.h + 3) / 4);
            mpr__cu_k_brute2d<<<g, 128, c->smem_brute, c->stream>>>(P);
        } else {
            /* 2D has few root tiles: as many threads as the widest wave;
             * 3D has many, so more blocks a multiprocessor instead. */
            const uint32_t th0 = P.is3d && c->root_threads > 256 ? 256 : c->root_threads;
            if (S) mpr__cu_k_root<1><<<grid0, th0, c->smem_root, c->stream>>>(P);
            else mpr__cu_k_root<0><<<grid0, th0, c->smem_root, c->stream>>>(P);
            MPR__CU_TRY(cudaGetLastError(), "launching the root tiles");
            uint32_t g1 = gridt < P.cap[1] ? gridt : P.cap[1];
            if (S) mpr__cu_k_tiles<1><<<g1, 64, c->smem_tiles, c->stream>>>(P, 1);
            else mpr__cu_k_tiles<0><<<g1, 64, c->smem_tiles, c->stream>>>(P, 1);
            MPR__CU_TRY(cudaGetLastError(), "launching the subtiles");
            if ((st = mpr__cu_launch_wtiles(be, c, &P, S))) goto fail;
            uint32_t gp = mpr__cu_grid(c, c->occ_points, P.cap[2]);
            mpr__cu_k_points<<<gp, 64, c->smem_points, c->stream>>>(P, 2);
        }
        MPR__CU_TRY(cudaGetLastError(), "launching the pixels");
        MPR__CU_TRY(cudaMemcpyAsync(c->h_stage, c->d_ctr, sizeof(mpr__cu_counters), cudaMemcpyDeviceToHost, c->stream), "copying counters");
        MPR__CU_TRY(cudaMemcpyAsync(c->h_stage + 256, c->d_bits, mask_bytes, cudaMemcpyDeviceToHost, c->stream), "copying the mask");
        MPR__CU_TRY(cudaEventRecord(c->ev1, c->stream), "cudaEventRecord");
        MPR__CU_TRY(cudaStreamSynchronize(c->stream), "rendering");
        hc = (const mpr__cu_counters *)c->h_stage;
        int r = mpr__cu_check_overflow(be, c, hc, &st);
        if (r < 0) goto fail;
        if (r == 0) break;
        if (attempt >= 8) { st = mpr__be_fail(be, MPR_ERR_INTERNAL, "CUDA: buffers still overflow after %d attempts", attempt + 1); goto fail; }
    }
    cudaEventElapsedTime(&ms, c->ev0, c->ev1);
    {
        mpr__cu_out o;
        memset(&o, 0, sizeof o);
        o.c = c; o.src = c->h_stage + 256; o.pitch = P.pitch;
        o.w = P.w; o.h = P.h; o.r0 = 0; o.r1 = P.h;
        o.mask = mask;
        mpr__cu_out_all(&o, (size_t)P.w * P.h);
    }
    mpr__cu_fill_stats(c, hc, view, 0, ms, params->stats);
    return MPR_OK;
fail:
    return st;
}

static mpr_status mpr__cu_render_3d(mpr_backend *be, const mpr_tape *tape, const mpr__xform *xf,
                               const mpr_view *view, const mpr_render_params *params,
                               mpr_image *depth, mpr_image *normals, mpr_image *shaded) {
    mpr__cu_ctx *c = (mpr__cu_ctx *)be->ctx;
    mpr_status st = MPR_OK;
    mpr__cu_params P;
    uint32_t grid0 = 0, gridt = 0;
    const int S = params->precision != MPR_PRECISION_FAST;
    size_t npix, hmn[4], hm_total = 0, off_d = 0, off_n = 0, off_s = 0, img_bytes = 0;
    const mpr__cu_counters *hc;
    float ms = 0.0f;
    cudaSetDevice(c->dev);
    if ((st = mpr__cu_check_tape(be, c, tape, params))) return st;
    mpr__cu_params_init(c, &P, xf, view, params, 1);
    npix = (size_t)P.w * P.h;
    {
        const uint32_t sz[4] = {64, 16, 4, 1};
        for (int l = 0; l < 4; l++) {
            P.hmw[l] = (P.w + sz[l] - 1) / sz[l];
            hmn[l] = (size_t)P.hmw[l] * ((P.h + sz[l] - 1) / sz[l]);
            hm_total += hmn[l];
        }
    }
    if ((st = mpr__cu_reserve(be, (void **)&c->d_hm, &c->hm_cap, hm_total * 8, 8, "heightmaps"))) goto fail;
    {
        size_t o = 0;
        for (int l = 0; l < 4; l++) { P.hm[l] = c->d_hm + o; o += hmn[l]; }
    }
    /* Output images, tight, in one buffer: depth, normals, shading. */
    if (depth) { off_d = img_bytes; img_bytes += (npix * 2 + 15) & ~(size_t)15; }
    if (normals) { off_n = img_bytes; img_bytes += (npix * 3 + 15) & ~(size_t)15; }
    if (shaded) {
        off_s = img_bytes;
        img_bytes += (npix * (shaded->format == MPR_PIXEL_RGB8 ? 3 : 1) + 15) & ~(size_t)15;
    }
    if ((st = mpr__cu_reserve(be, (void **)&c->d_img, &c->img_cap, img_bytes ? img_bytes : 16, 1, "output images"))) goto fail;
    if ((st = mpr__cu_reserve_host(be, c, 256 + img_bytes))) goto fail;
    P.o_depth = depth ? (uint16_t *)(c->d_img + off_d) : NULL;
    P.o_norm = normals ? c->d_img + off_n : NULL;
    P.o_shade = shaded ? c->d_img + off_s : NULL;
    P.shade_rgb = shaded && shaded->format == MPR_PIXEL_RGB8;
    P.want_normals = normals || shaded;
    mpr__light_dir(params, P.light);
    for (int attempt = 0;; attempt++) {
        if ((st = mpr__cu_frame_buffers(be, c, &P, &grid0, &gridt, S))) goto fail;
        MPR__CU_TRY(cudaEventRecord(c->ev0, c->stream), "cudaEventRecord");
        MPR__CU_TRY(cudaMemsetAsync(c->d_ctr, 0, sizeof(mpr__cu_counters), c->stream), "cudaMemsetAsync");
        MPR__CU_TRY(cudaMemsetAsync(c->d_hm, 0, hm_total * 8, c->stream), "cudaMemsetAsync");
        if (params->brute) {
            dim3 g((P.w + 31) / 32, (P.h + 3) / 4);
            mpr__cu_k_brute3d<<<g, 128, c->smem_brute, c->stream>>>(P);
        } else {
            /* 2D has few root tiles: as many threads as the widest wave;
             * 3D has many, so more blocks a multiprocessor instead. */
            const uint32_t th0 = P.is3d && c->root_threads > 256 ? 256 : c->root_threads;
            if (S) mpr__cu_k_root<1><<<grid0, th0, c->smem_root, c->stream>>>(P);
            else mpr__cu_k_root<0><<<grid0, th0, c->smem_root, c->stream>>>(P);
            MPR__CU_TRY(cudaGetLastError(), "launching the root tiles");
            for (int lvl = 1; lvl <= 2; lvl++) {
                uint32_t g = gridt < P.cap[lvl] ? gridt : P.cap[lvl];
                if (S) mpr__cu_k_tiles<1><<<g, 64, c->smem_tiles, c->stream>>>(P, lvl);
                else mpr__cu_k_tiles<0><<<g, 64, c->smem_tiles, c->stream>>>(P, lvl);
                MPR__CU_TRY(cudaGetLastError(), "launching the subtiles");
                if (lvl == 1 && (st = mpr__cu_launch_wtiles(be, c, &P, S))) goto fail;
            }
            uint32_t gp = mpr__cu_grid(c, c->occ_points, P.cap[3]);
            mpr__cu_k_points<<<gp, 64, c->smem_points, c->stream>>>(P, 3);
        }
        MPR__CU_TRY(cudaGetLastError(), "launching the voxels");
        if (img_bytes) {
            dim3 g((P.w + 7) / 8, (P.h + 3) / 4);
            mpr__cu_k_merge<<<g, 32, P.want_normals ? c->smem_merge : 0, c->stream>>>(P);
            MPR__CU_TRY(cudaGetLastError(), "launching the shading");
        }
        MPR__CU_TRY(cudaMemcpyAsync(c->h_stage, c->d_ctr, sizeof(mpr__cu_counters), cudaMemcpyDeviceToHost, c->stream), "copying counters");
        if (img_bytes)
            MPR__CU_TRY(cudaMemcpyAsync(c->h_stage + 256, c->d_img, img_bytes, cudaMemcpyDeviceToHost, c->stream), "copying images");
        MPR__CU_TRY(cudaEventRecord(c->ev1, c->stream), "cudaEventRecord");
        MPR__CU_TRY(cudaStreamSynchronize(c->stream), "rendering");
        hc = (const mpr__cu_counters *)c->h_stage;
        int r = mpr__cu_check_overflow(be, c, hc, &st);
        if (r < 0) goto fail;
        if (r == 0) break;
        if (attempt >= 8) { st = mpr__be_fail(be, MPR_ERR_INTERNAL, "CUDA: buffers still overflow after %d attempts", attempt + 1); goto fail; }
    }
    cudaEventElapsedTime(&ms, c->ev0, c->ev1);
    {
        mpr__cu_out o;
        memset(&o, 0, sizeof o);
        o.c = c; o.src = c->h_stage + 256;
        o.w = P.w; o.h = P.h; o.r0 = 0; o.r1 = P.h;
        o.depth = depth; o.normals = normals; o.shaded = shaded;
        o.off_d = off_d; o.off_n = off_n; o.off_s = off_s;
        mpr__cu_out_all(&o, img_bytes);
    }
    mpr__cu_fill_stats(c, hc, view, 1, ms, params->stats);
    return MPR_OK;
fail:
    return st;
}

static void mpr__cu_caps(mpr_backend *be, mpr_backend_caps *caps) {
    mpr__cu_ctx *c = (mpr__cu_ctx *)be->ctx;
    size_t fr = 0, tot = 0;
    cudaSetDevice(c->dev);
    if (cudaMemGetInfo(&fr, &tot) != cudaSuccess) { cudaGetLastError(); fr = 0; tot = c->mem_total; }
    caps->memory_bytes = tot;
    caps->memory_free_bytes = fr;
    caps->parallelism = (unsigned)c->nsm;
}

extern "C" const mpr__backend_iface mpr__cuda_iface = {
    "cuda",
    mpr__cu_init,
    mpr__cu_caps,
    mpr__cu_free,
    mpr__cu_upload,
    mpr__cu_render_2d,
    mpr__cu_render_3d,
};
