/*
 * cuda-backend.cu - the CUDA backend "cuda": the shared GPU pipeline
 * (gpu/gp-*.h, compiled here by nvcc) executed on one stream. (Until
 * 2026-12-23 "cuda" had kernels of its own and this backend was "cuda-gp",
 * still accepted as a name; bench/RESULTS.md measures the two side by
 * side.)
 *
 * gpu/gp-host.c plans each frame (hierarchy, arena layout, launches); this
 * file owns the device: one arena (cudaMalloc) holding the parameter
 * block, counters, tapes and every buffer of the frame; a pinned staging
 * buffer for what comes back; the stream. A frame is the plan's steps
 * enqueued back to back (or replayed as one CUDA graph, see below) with
 * one host wait at the end. When a list or the slot bound overflowed the
 * frame is rendered again with what grew; a full tape pool only slows the
 * frame (tiles keep their parents' tapes) and grows for the next one.
 *
 * Graphs: the steps of a frame are captured once into a CUDA graph and
 * replayed while the plan's shape (launch sizes, arena, staging) stays
 * the same; the parameters travel in the graph's first copy from a pinned
 * host block, so a new view needs no new graph. (tuning graph=0 turns it
 * off.)
 */
#include "config.h"

/* Double-precision rules and kernels (the f64 mode). */
#define MPR__WANT_F64 1
#define MPR__GP_WANT_F64 1

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <pthread.h>

#include <cuda_runtime.h>

extern "C" {
#include "gp-host.h"
#include "cuda-jit.h"
}

#include "gp-pipeline.h"

typedef struct mpr__cu_ctx {
    int dev, nsm;
    size_t smem_optin, mem_total;
    cudaStream_t stream;
    cudaEvent_t ev0, ev1;
    mpr__gp gp;
    const void *fn[MPR__GP_NK];          /* the kernels, by gp-host.h id */

    uint8_t *arena;
    uint64_t arena_bytes;
    int arena_has_root;
    uint8_t *stage;                      /* pinned: parameters at 0, results behind */
    uint8_t *stage_dev;                  /* the same memory as the device sees it (mapped), or
                                            NULL: results come by the copy engine only */
    size_t stage_cap;

    /* the captured frame */
    cudaGraphExec_t graph;
    mpr__gp_op gops[MPR__GP_MAXOPS];
    int gnops;
    uint8_t *garena, *gstage;

    /* compiled leaves (tuning jit; see "Compiled leaves" below) */
    mpr__cuda_jit *jit;
    mpr__cuda_jit_mod *jmod;             /* the uploaded tape's module, or NULL */
    cudaKernel_t jk;                     /* its kernel, once READY and loaded */
    cudaKernel_t jrk[7];                 /* its root kernels (tuning jroot 1, 2, 3), if it has them,
                                            the sub-tile leaves (leaf_sub), the 3D points and
                                            merge (jit3d) and the 3D last interval level (jit3d=2) */
    int jdead;                           /* NVRTC missing or a module failed: interpret */
    int jtime;                           /* auto: this frame's device time is wanted (a turn or
                                            a path tried again; not the settled best path's) */
    uint32_t jframes;                    /* 2D frames of this tape so far */
    struct { uint32_t w, h, d; int prec, last; float ms[3]; uint32_t n[3], count; } jvs[2];   /* auto: the view's times
                                            per path, 2D and 3D */

    /* the mesher's worker states, kept for the next mesh (streams, device
     * and pinned buffers cost milliseconds to make) */
    pthread_mutex_t mesh_lock;
    int mesh_lock_ok;
    struct mpr__cu_mesh *mesh_kept[64];
    int n_mesh_kept;
} mpr__cu_ctx;

static void mpr__cu_mesh_destroy(struct mpr__cu_mesh *m);

/* ---- compiled leaves: the kernel text ------------------------------------ */

/* The compiled leaves (tuning jit): a tape's module is its guided point
 * function (libmpr/core/codegen.h, PT | GUIDED, compiled by NVRTC through
 * cuda-jit.c) and this kernel. A 2D frame drawn by them runs the root
 * level only (which writes each ambiguous root tile's choice words,
 * gp-space.inc) and then this kernel: T threads a block (256, or tuning
 * leaf_threads), E * E / T blocks a root tile of edge E (16, 32 or 64), a
 * thread a pixel, so decided branches of the tile are skipped in compiled
 * code (uniform over the block) and the tile's pixels are set in the mask
 * bits as the points kernel sets them: lane b < 4 of a warp writes the
 * byte of threads 8b .. 8b + 7 of its ballot (within one row when E >= 32;
 * a warp spans 32 / E rows when E is 16). mpr__gp_leaf is gp-format.h's,
 * checked here. */
extern "C" const char mpr__cuda_leaf_text[] =
    "typedef struct mpr__gp_leaf {\n"
    "    unsigned long long off_jw, off_jcls, off_bits;\n"
    "    unsigned w, h, edge, ntx, words, pitch;\n"
    "    unsigned long long off_ctr;\n"
    "    unsigned stats, maxlev;\n"
    "} mpr__gp_leaf;\n"
    "static_assert(sizeof(mpr__gp_leaf) == 64, \"mpr__gp_leaf of gpu/gp-format.h\");\n"
    "static __device__ __forceinline__ void mpr__leaf_run(const mpr__xform *xfp, const mpr__gp_leaf *L, unsigned char *arena,\n"
    "                                                     int brute) {\n"
    "    const unsigned E = L->edge, rows = blockDim.x / E, per = E / rows;\n"
    "    const unsigned tile = blockIdx.x / per, part = blockIdx.x % per;\n"
    "    if (!brute && !((const unsigned *)(arena + L->off_jcls))[tile]) return;\n"
    "    const unsigned tx = tile % L->ntx, ty = tile / L->ntx;\n"
    "    const unsigned c = threadIdx.x % E, i = tx * E + c, j = ty * E + part * rows + threadIdx.x / E;\n"
    "    int in = 0;\n"
    "    if (i < L->w && j < L->h) {\n"
    "        const mpr__xform xf = *xfp;\n"
    "        float q[3];\n"
    "        mpr__point(&xf, mpr__world(&xf, 0, (double)i), mpr__world(&xf, 1, (double)j), xf.z2d, q);\n"
    "        const mpr__u32 *cw = (const mpr__u32 *)(arena + L->off_jw) + (unsigned long long)tile * L->words;\n"
    "        in = (brute ? mpr__cg_pt(q[0], q[1], q[2]) : mpr__cg_pt_g(q[0], q[1], q[2], cw, 1u)) < 0.0f;\n"
    "    }\n"
    "    const unsigned m = __ballot_sync(0xffffffffu, in), lane = threadIdx.x & 31u;\n"
    "    if (lane < 4u) {\n"
    "        const unsigned t8 = (threadIdx.x & ~31u) + 8u * lane, j8 = ty * E + part * rows + t8 / E;\n"
    "        arena[L->off_bits + (unsigned long long)j8 * L->pitch + (tx * E + t8 % E) / 8u] = (unsigned char)(m >> (8u * lane));\n"
    "    }\n"
    "}\n"
    "extern \"C\" __global__ void __launch_bounds__(256)\n"
    "mpr__leaf_k2d(const mpr__xform *xfp, const mpr__gp_leaf *L, unsigned char *arena) { mpr__leaf_run(xfp, L, arena, 0); }\n"
    "#ifdef MPR__GP_LEAFSUB\n"
    "/* a block an ambiguous root tile (edge E, 32 or 64), cut into 4 x 8\n"
    " * sub-tiles of E/4 x E/8 pixels: warp 0, a lane a sub-tile, runs the\n"
    " * guided interval code (the tile's words in, the sub-tile's words out,\n"
    " * interleaved in sw); decided sub-tiles are set as bytes, each\n"
    " * ambiguous one is drawn by one warp with its own words */\n"
    "extern \"C\" __global__ void __launch_bounds__(256)\n"
    "mpr__leafs_k2d(const mpr__xform *xfp, const mpr__gp_leaf *L, unsigned char *arena) {\n"
    "    __shared__ mpr__u32 sw[32u * mpr__cg_CHOICE_WORDS + 1u];\n"
    "    __shared__ unsigned samb, sfill;\n"
    "    __shared__ unsigned char slist[32];\n"
    "    const unsigned tile = blockIdx.x;\n"
    "    if (!((const unsigned *)(arena + L->off_jcls))[tile]) return;\n"
    "    const unsigned E = L->edge, SW = E / 4u, SH = E / 8u, tx = tile % L->ntx, ty = tile / L->ntx;\n"
    "    const unsigned lane = threadIdx.x & 31u, warp = threadIdx.x >> 5;\n"
    "    const mpr__xform xf = *xfp;\n"
    "    if (warp == 0u) {\n"
    "        const unsigned i0 = tx * E + (lane & 3u) * SW, j0 = ty * E + (lane >> 2) * SH;\n"
    "        int cls = 1;\n"
    "        unsigned npx = 0u;\n"
    "        if (i0 < L->w && j0 < L->h) {\n"
    "            const unsigned i1 = (i0 + SW < L->w ? i0 + SW : L->w) - 1u, j1 = (j0 + SH < L->h ? j0 + SH : L->h) - 1u;\n"
    "            npx = (i1 - i0 + 1u) * (j1 - j0 + 1u);\n"
    "            mpr__iv b[3];\n"
    "            mpr__box(&xf, 1, (double)i0, (double)i1, (double)j0, (double)j1, 0.0, 0.0, b);\n"
    "            for (int a = 0; a < 3; a++) b[a] = mpr__iv_norm(b[a]);\n"
    "            const mpr__u32 *cw = (const mpr__u32 *)(arena + L->off_jw) + (unsigned long long)tile * L->words;\n"
    "            const mpr__iv r = mpr__cg_iv_g(b[0], b[1], b[2], cw, 1u, sw + lane, 32u);\n"
    "            cls = r.hi < 0.0f ? -1 : (r.lo >= 0.0f ? 1 : 0);\n"
    "        }\n"
    "        const unsigned amb = __ballot_sync(0xffffffffu, cls == 0), fill = __ballot_sync(0xffffffffu, cls < 0);\n"
    "        if (cls == 0) slist[__popc(amb & ((1u << lane) - 1u))] = (unsigned char)lane;\n"
    "        if (lane == 0u) { samb = amb; sfill = fill; }\n"
    "        /* (statistics: the pixels drawn as points) */\n"
    "        if (L->stats && cls == 0) atomicAdd((unsigned long long *)(arena + L->off_ctr) + 6u * L->maxlev, (unsigned long long)npx);\n"
    "    }\n"
    "    __syncthreads();\n"
    "    const unsigned amb = samb, fill = sfill, bpr = E / 8u;\n"
    "    /* the decided sub-tiles' bytes (SW / 8 a row of a sub-tile) */\n"
    "    for (unsigned q = threadIdx.x; q < E * bpr; q += blockDim.x) {\n"
    "        const unsigned row = q / bpr, bc = q % bpr, s = (row / SH) * 4u + bc / (SW / 8u);\n"
    "        if (!((amb >> s) & 1u))\n"
    "            arena[L->off_bits + (unsigned long long)(ty * E + row) * L->pitch + tx * bpr + bc] =\n"
    "                ((fill >> s) & 1u) ? 0xffu : 0u;\n"
    "    }\n"
    "    const unsigned na = __popc(amb), rpp = 32u / SW;\n"
    "    for (unsigned k = warp; k < na; k += blockDim.x >> 5) {\n"
    "        const unsigned s = slist[k], i0 = tx * E + (s & 3u) * SW, j0 = ty * E + (s >> 2) * SH;\n"
    "        for (unsigned r0 = 0u; r0 < SH; r0 += rpp) {\n"
    "            const unsigned i = i0 + lane % SW, j = j0 + r0 + lane / SW;\n"
    "            int in = 0;\n"
    "            if (i < L->w && j < L->h) {\n"
    "                float q[3];\n"
    "                mpr__point(&xf, mpr__world(&xf, 0, (double)i), mpr__world(&xf, 1, (double)j), xf.z2d, q);\n"
    "                in = mpr__cg_pt_g(q[0], q[1], q[2], sw + s, 32u) < 0.0f;\n"
    "            }\n"
    "            const unsigned m = __ballot_sync(0xffffffffu, in);\n"
    "            if (lane < 4u) {\n"
    "                const unsigned t8 = 8u * lane;\n"
    "                arena[L->off_bits + (unsigned long long)(j0 + r0 + t8 / SW) * L->pitch + (i0 + t8 % SW) / 8u] =\n"
    "                    (unsigned char)(m >> t8);\n"
    "            }\n"
    "        }\n"
    "    }\n"
    "}\n"
    "#endif\n"
    "#ifdef MPR__GP_LEAF3D\n"
    "typedef struct mpr__gp_leaf3 {\n"
    "    unsigned long long off_jw, off_list, off_plist, off_n, off_points;\n"
    "    unsigned long long off_hm[5];\n"
    "    unsigned long long off_depth, off_norm, off_shade, off_ctr, off_w;\n"
    "    unsigned w, h, d, nlev;\n"
    "    unsigned edge[4];\n"
    "    unsigned hmw[5], mode;\n"
    "    unsigned ntx, nty, words, cap;\n"
    "    unsigned stats, want_normals, shade_rgb, pcap;\n"
    "    float light[3], pad2;\n"
    "} mpr__gp_leaf3;\n"
    "static_assert(sizeof(mpr__gp_leaf3) == 224, \"mpr__gp_leaf3 of gpu/gp-format.h\");\n"
    "typedef struct mpr__l3_tile { unsigned tape, xy, z, pad; } mpr__l3_tile;   /* gp-format.h's mpr__gp_tile */\n"
    "/* the choice words of the root tile holding voxel (i, j, k) */\n"
    "static __device__ __forceinline__ const mpr__u32 *mpr__l3_words(const mpr__gp_leaf3 *L, const unsigned char *arena,\n"
    "                                                               unsigned i, unsigned j, unsigned k) {\n"
    "    const unsigned E = L->edge[0];\n"
    "    return (const mpr__u32 *)(arena + L->off_jw) + (unsigned long long)(((k / E) * L->nty + j / E) * L->ntx + i / E) * L->words;\n"
    "}\n"
    "/* the pipeline's mpr__gp_hidden: does a heightmap already hold a depth above layer k? */\n"
    "static __device__ __forceinline__ int mpr__l3_hidden_upto(const mpr__gp_leaf3 *L, const unsigned char *arena, unsigned upto,\n"
    "                                                          unsigned i, unsigned j, unsigned k) {\n"
    "    unsigned m = 0u;\n"
    "    for (unsigned l = 0u; l <= upto; l++) {\n"
    "        const unsigned e = l < L->nlev ? L->edge[l] : 1u;\n"
    "        const volatile unsigned long long *hm = (const volatile unsigned long long *)(arena + L->off_hm[l]);\n"
    "        const unsigned d = (unsigned)(hm[(unsigned long long)(j / e) * L->hmw[l] + i / e] >> 32);\n"
    "        m = d > m ? d : m;\n"
    "    }\n"
    "    return m > k;\n"
    "}\n"
    "static __device__ __forceinline__ int mpr__l3_hidden(const mpr__gp_leaf3 *L, const unsigned char *arena, unsigned i,\n"
    "                                                     unsigned j, unsigned k) {\n"
    "    return mpr__l3_hidden_upto(L, arena, L->nlev, i, j, k);\n"
    "}\n"
    "/* the points of 3D frames (gp-space.inc's points_): a block of 64 a 4^3\n"
    " * tile of the last level's list, a thread a voxel, the guided point code\n"
    " * with its root tile's words; the filled voxels into the per-pixel\n"
    " * heightmap (depth only: the merge finds the words by position) */\n"
    "extern \"C\" __global__ void __launch_bounds__(64)\n"
    "mpr__leaf_k3d(const mpr__xform *xfp, const mpr__gp_leaf3 *L, unsigned char *arena) {\n"
    "    const unsigned lid = threadIdx.x, n = *(const unsigned *)(arena + L->off_n);\n"
    "    const unsigned nitems = n < L->cap ? n : L->cap;\n"
    "    const mpr__l3_tile *list = (const mpr__l3_tile *)(arena + L->off_list);\n"
    "    unsigned long long *hm = (unsigned long long *)(arena + L->off_hm[L->nlev]);\n"
    "    const mpr__xform xf = *xfp;\n"
    "    for (unsigned it = blockIdx.x; it < nitems; it += gridDim.x) {\n"
    "        const mpr__l3_tile e = list[it];\n"
    "        const unsigned i = (e.xy & 0xffffu) * 4u + (lid & 3u), j = (e.xy >> 16) * 4u + ((lid >> 2) & 3u), k = e.z * 4u + (lid >> 4);\n"
    "        int active = i < L->w && j < L->h && k < L->d;\n"
    "        if (active && mpr__l3_hidden(L, arena, i, j, k)) active = 0;\n"
    "        int in = 0;\n"
    "        if (active) {\n"
    "            float q[3];\n"
    "            mpr__point(&xf, mpr__world(&xf, 0, (double)i), mpr__world(&xf, 1, (double)j), mpr__world(&xf, 2, (double)k), q);\n"
    "            const mpr__u32 *cw = L->mode == 2u ? (const mpr__u32 *)(arena + L->off_w) + (unsigned long long)e.tape * L->words\n"
    "                                               : mpr__l3_words(L, arena, i, j, k);\n"
    "            in = mpr__cg_pt_g(q[0], q[1], q[2], cw, 1u) < 0.0f;\n"
    "        }\n"
    "        if (L->stats) {\n"
    "            const unsigned m = __ballot_sync(0xffffffffu, active);\n"
    "            if ((lid & 31u) == 0u && m) atomicAdd((unsigned long long *)(arena + L->off_points), (unsigned long long)__popc(m));\n"
    "        }\n"
    "        if (in) atomicMax(hm + (unsigned long long)j * L->w + i, (unsigned long long)(k + 1u) << 32);\n"
    "    }\n"
    "}\n"
    "#ifdef MPR__GP_LEAF3D_IV\n"
    "/* mode 2: the last interval level (gp-space.inc's tiles_ at level nlev - 1):\n"
    " * a block of 64 a parent tile of list nlev - 1, a thread one of its 4^3\n"
    " * children, the guided interval code with the root tile's words; an\n"
    " * ambiguous child goes to list nlev with its refined words (its entry's\n"
    " * tape: their slot), a filled one into heightmap nlev - 1 */\n"
    "extern \"C\" __global__ void __launch_bounds__(64)\n"
    "mpr__tiles_k3d(const mpr__xform *xfp, const mpr__gp_leaf3 *L, unsigned char *arena) {\n"
    "    extern __shared__ mpr__u32 sw[];               /* words x 64, interleaved */\n"
    "    const unsigned lid = threadIdx.x, lev = L->nlev - 1u, pe = L->edge[lev - 1u], ce = L->edge[lev];\n"
    "    const unsigned pn = *(const unsigned *)(arena + L->off_n - 4u);\n"
    "    const unsigned nitems = pn < L->pcap ? pn : L->pcap;\n"
    "    const mpr__l3_tile *plist = (const mpr__l3_tile *)(arena + L->off_plist);\n"
    "    mpr__l3_tile *list = (mpr__l3_tile *)(arena + L->off_list);\n"
    "    unsigned long long *ctr = (unsigned long long *)(arena + L->off_ctr);\n"
    "    unsigned *n = (unsigned *)(arena + L->off_n), *ovf = (unsigned *)(arena + L->off_ctr + 220u);\n"
    "    unsigned long long *hm = (unsigned long long *)(arena + L->off_hm[lev]);\n"
    "    const mpr__xform xf = *xfp;\n"
    "    const unsigned f = pe / ce, cx = lid % f, cy = (lid / f) % f, cz = lid / (f * f);   /* (f: 4 or 2) */\n"
    "    for (unsigned it = blockIdx.x; it < nitems; it += gridDim.x) {\n"
    "        const mpr__l3_tile e = plist[it];\n"
    "        const unsigned i0 = (e.xy & 0xffffu) * pe + cx * ce, j0 = (e.xy >> 16) * pe + cy * ce, k0 = e.z * pe + cz * ce;\n"
    "        if (lid >= f * f * f || i0 >= L->w || j0 >= L->h || k0 >= L->d) continue;\n"
    "        const unsigned i1 = (i0 + ce < L->w ? i0 + ce : L->w) - 1u, j1 = (j0 + ce < L->h ? j0 + ce : L->h) - 1u;\n"
    "        const unsigned k1 = (k0 + ce < L->d ? k0 + ce : L->d) - 1u;\n"
    "        if (mpr__l3_hidden_upto(L, arena, lev, i0, j0, k1)) {\n"
    "            if (L->stats) atomicAdd(ctr + 16u + lev, 1ull);\n"
    "            continue;\n"
    "        }\n"
    "        mpr__iv b[3];\n"
    "        mpr__box(&xf, 0, (double)i0, (double)i1, (double)j0, (double)j1, (double)k0, (double)k1, b);\n"
    "        for (int a = 0; a < 3; a++) b[a] = mpr__iv_norm(b[a]);\n"
    "        const mpr__iv r = mpr__cg_iv_g(b[0], b[1], b[2], mpr__l3_words(L, arena, i0, j0, k0), 1u, sw + lid, 64u);\n"
    "        const int cls = r.hi < 0.0f ? -1 : (r.lo >= 0.0f ? 1 : 0);\n"
    "        if (L->stats) {\n"
    "            atomicAdd(ctr + lev, 1ull);\n"
    "            atomicAdd(ctr + (cls < 0 ? 4u : cls > 0 ? 8u : 12u) + lev, 1ull);\n"
    "        }\n"
    "        if (cls > 0) continue;\n"
    "        if (cls < 0) {\n"
    "            atomicMax(hm + (unsigned long long)(j0 / ce) * L->hmw[lev] + i0 / ce, (unsigned long long)(k1 + 1u) << 32);\n"
    "            continue;\n"
    "        }\n"
    "        const unsigned idx = atomicAdd(n, 1u);\n"
    "        if (idx >= L->cap) { atomicOr(ovf, 2u); continue; }\n"
    "        mpr__u32 *wd = (mpr__u32 *)(arena + L->off_w) + (unsigned long long)idx * L->words;\n"
    "        for (unsigned q = 0u; q < L->words; q++) wd[q] = sw[q * 64u + lid];\n"
    "        mpr__l3_tile t;\n"
    "        t.tape = idx; t.xy = (i0 / ce) | ((j0 / ce) << 16); t.z = k0 / ce; t.pad = 0u;\n"
    "        list[idx] = t;\n"
    "    }\n"
    "}\n"
    "#endif\n"
    "/* the 3D output (gp-space.inc's merge_): a block of 64 = 8 x 8 pixels,\n"
    " * the depth from the heightmaps, the normal at the visible voxel by the\n"
    " * guided derivative code with its root tile's words, seeded with the\n"
    " * view's Jacobian */\n"
    "extern \"C\" __global__ void __launch_bounds__(64)\n"
    "mpr__merge_k3d(const mpr__xform *xfp, const mpr__gp_leaf3 *L, unsigned char *arena) {\n"
    "    const unsigned lid = threadIdx.x, nbx = (L->w + 7u) / 8u, nb = nbx * ((L->h + 7u) / 8u);\n"
    "    unsigned short *o_depth = L->off_depth ? (unsigned short *)(arena + L->off_depth) : 0;\n"
    "    unsigned char *o_norm = L->off_norm ? arena + L->off_norm : 0;\n"
    "    unsigned char *o_shade = L->off_shade ? arena + L->off_shade : 0;\n"
    "    const mpr__xform xf = *xfp;\n"
    "    float light[3];\n"
    "    light[0] = L->light[0]; light[1] = L->light[1]; light[2] = L->light[2];\n"
    "    for (unsigned it = blockIdx.x; it < nb; it += gridDim.x) {\n"
    "        const unsigned i = (it % nbx) * 8u + (lid & 7u), j = (it / nbx) * 8u + (lid >> 3);\n"
    "        if (i >= L->w || j >= L->h) continue;\n"
    "        unsigned long long h = ((const unsigned long long *)(arena + L->off_hm[L->nlev]))[(unsigned long long)j * L->w + i];\n"
    "        for (unsigned l = 0u; l < L->nlev; l++) {\n"
    "            const unsigned long long v = ((const unsigned long long *)(arena + L->off_hm[l]))\n"
    "                [(unsigned long long)(j / L->edge[l]) * L->hmw[l] + i / L->edge[l]];\n"
    "            h = v > h ? v : h;\n"
    "        }\n"
    "        const unsigned depth = (unsigned)(h >> 32);\n"
    "        const unsigned long long px = (unsigned long long)(L->h - 1u - j) * L->w + i;\n"
    "        if (o_depth) o_depth[px] = (unsigned short)depth;\n"
    "        if (!L->want_normals) continue;\n"
    "        float nrm[3];\n"
    "        nrm[0] = 0.0f; nrm[1] = 0.0f; nrm[2] = 1.0f;\n"
    "        if (depth) {\n"
    "            const unsigned k = depth - 1u;\n"
    "            const double sx = mpr__world(&xf, 0, (double)i), sy = mpr__world(&xf, 1, (double)j), sz = mpr__world(&xf, 2, (double)k);\n"
    "            float p[3], J[9];\n"
    "            mpr__point(&xf, sx, sy, sz, p);\n"
    "            mpr__jacobian(&xf, sx, sy, sz, J);\n"
    "            const mpr__dv g = mpr__cg_dv_g(mpr__dv_make(p[0], J[0], J[1], J[2]), mpr__dv_make(p[1], J[3], J[4], J[5]),\n"
    "                                           mpr__dv_make(p[2], J[6], J[7], J[8]), mpr__l3_words(L, arena, i, j, k), 1u);\n"
    "            mpr__normal(g.dx, g.dy, g.dz, nrm);\n"
    "        }\n"
    "        if (o_norm)\n"
    "            for (int q = 0; q < 3; q++) o_norm[3u * px + q] = depth ? mpr__normal_byte(nrm[q]) : (unsigned char)0u;\n"
    "        if (o_shade) {\n"
    "            const unsigned char s = depth ? mpr__shade_byte(nrm, light) : (unsigned char)0u;\n"
    "            if (L->shade_rgb) { o_shade[3u * px] = s; o_shade[3u * px + 1u] = s; o_shade[3u * px + 2u] = s; }\n"
    "            else o_shade[px] = s;\n"
    "        }\n"
    "    }\n"
    "}\n"
    "#endif\n"
    "#ifdef MPR__GP_JROOT\n"
    "extern \"C\" __global__ void __launch_bounds__(256)\n"
    "mpr__jbrute_k2d(const mpr__xform *xfp, const mpr__gp_leaf *L, unsigned char *arena) { mpr__leaf_run(xfp, L, arena, 1); }\n"
    "static __device__ __forceinline__ void mpr__jroot_box(const mpr__xform *xf, const mpr__gp_leaf *L, unsigned tx,\n"
    "                                                      unsigned ty, mpr__iv *b) {\n"
    "    const unsigned E = L->edge, i0 = tx * E, j0 = ty * E;\n"
    "    const unsigned i1 = (i0 + E < L->w ? i0 + E : L->w) - 1u, j1 = (j0 + E < L->h ? j0 + E : L->h) - 1u;\n"
    "    mpr__box(xf, 1, (double)i0, (double)i1, (double)j0, (double)j1, 0.0, 0.0, b);\n"
    "    for (int a = 0; a < 3; a++) b[a] = mpr__iv_norm(b[a]);\n"
    "}\n"
    "static __device__ __forceinline__ void mpr__jroot_fill(const mpr__gp_leaf *L, unsigned char *arena, unsigned tx,\n"
    "                                                       unsigned ty, unsigned char v, unsigned t, unsigned nt) {\n"
    "    const unsigned E = L->edge, bpr = E / 8u;\n"
    "    for (unsigned q = t; q < E * bpr; q += nt)\n"
    "        arena[L->off_bits + (unsigned long long)(ty * E + q / bpr) * L->pitch + tx * bpr + q % bpr] = v;\n"
    "}\n"
    "static __device__ __forceinline__ void mpr__jroot_count(const mpr__gp_leaf *L, unsigned char *arena, int cls) {\n"
    "    if (!L->stats) return;\n"
    "    unsigned long long *c = (unsigned long long *)(arena + L->off_ctr);\n"
    "    const unsigned M = L->maxlev;\n"
    "    atomicAdd(c, 1ull);\n"
    "    atomicAdd(c + (cls < 0 ? M : cls > 0 ? 2u * M : 3u * M), 1ull);\n"
    "    atomicAdd(c + 5u * M, (unsigned long long)mpr__cg_CLAUSES);\n"
    "    atomicAdd(c + 6u * M + 2u, (unsigned long long)mpr__cg_CLAUSES);\n"
    "}\n"
    "extern \"C\" __global__ void __launch_bounds__(32)\n"
    "mpr__jroot_k2d(const mpr__xform *xfp, const mpr__gp_leaf *L, unsigned char *arena) {\n"
    "    const unsigned E = L->edge, ntx = L->ntx, nty = (L->h + E - 1u) / E;\n"
    "    const unsigned tile = blockIdx.x * blockDim.x + threadIdx.x;\n"
    "    if (tile >= ntx * nty) return;\n"
    "    const unsigned tx = tile % ntx, ty = tile / ntx;\n"
    "    const mpr__xform xf = *xfp;\n"
    "    mpr__iv b[3];\n"
    "    mpr__jroot_box(&xf, L, tx, ty, b);\n"
    "    mpr__u32 *cw = (mpr__u32 *)(arena + L->off_jw) + (unsigned long long)tile * L->words;\n"
    "    const mpr__iv r = mpr__cg_iv(b[0], b[1], b[2], cw, 1u);\n"
    "    const int cls = r.hi < 0.0f ? -1 : (r.lo >= 0.0f ? 1 : 0);\n"
    "    ((unsigned *)(arena + L->off_jcls))[tile] = cls == 0 ? 1u : 0u;\n"
    "    mpr__jroot_count(L, arena, cls);\n"
    "    if (cls != 0) mpr__jroot_fill(L, arena, tx, ty, cls < 0 ? 0xffu : 0u, 0u, 1u);\n"
    "}\n"
    "extern \"C\" __global__ void __launch_bounds__(256)\n"
    "mpr__jfused_k2d(const mpr__xform *xfp, const mpr__gp_leaf *L, unsigned char *arena) {\n"
    "    __shared__ mpr__u32 sw[mpr__cg_CHOICE_WORDS + 1u];\n"
    "    __shared__ int scls;\n"
    "    const unsigned E = L->edge, tile = blockIdx.x, tx = tile % L->ntx, ty = tile / L->ntx;\n"
    "    const mpr__xform xf = *xfp;\n"
    "    if (threadIdx.x == 0u) {\n"
    "        mpr__iv b[3];\n"
    "        mpr__jroot_box(&xf, L, tx, ty, b);\n"
    "        const mpr__iv r = mpr__cg_iv(b[0], b[1], b[2], sw, 1u);\n"
    "        scls = r.hi < 0.0f ? -1 : (r.lo >= 0.0f ? 1 : 0);\n"
    "        mpr__jroot_count(L, arena, scls);\n"
    "    }\n"
    "    __syncthreads();\n"
    "    const int cls = scls;\n"
    "    if (cls != 0) {\n"
    "        mpr__jroot_fill(L, arena, tx, ty, cls < 0 ? 0xffu : 0u, threadIdx.x, blockDim.x);\n"
    "        return;\n"
    "    }\n"
    "    const unsigned lane = threadIdx.x & 31u;\n"
    "    for (unsigned p0 = threadIdx.x & ~31u; p0 < E * E; p0 += blockDim.x) {\n"
    "        const unsigned p = p0 + lane, i = tx * E + p % E, j = ty * E + p / E;\n"
    "        int in = 0;\n"
    "        if (i < L->w && j < L->h) {\n"
    "            float q[3];\n"
    "            mpr__point(&xf, mpr__world(&xf, 0, (double)i), mpr__world(&xf, 1, (double)j), xf.z2d, q);\n"
    "            in = mpr__cg_pt_g(q[0], q[1], q[2], sw, 1u) < 0.0f;\n"
    "        }\n"
    "        const unsigned m = __ballot_sync(0xffffffffu, in);\n"
    "        if (lane < 4u) {\n"
    "            const unsigned t8 = p0 + 8u * lane;\n"
    "            arena[L->off_bits + (unsigned long long)(ty * E + t8 / E) * L->pitch + (tx * E + t8 % E) / 8u] =\n"
    "                (unsigned char)(m >> (8u * lane));\n"
    "        }\n"
    "    }\n"
    "}\n"
    "#endif\n";
static_assert(sizeof(mpr__gp_leaf) == 64, "the leaf kernel's view of mpr__gp_leaf");
static_assert(sizeof(mpr__gp_leaf3) == 224 && MPR__GP_MAXLEV == 4 && offsetof(mpr__gp_leaf3, w) == 120 &&
              offsetof(mpr__gp_leaf3, ntx) == 176 && offsetof(mpr__gp_leaf3, light) == 208,
              "the 3D kernels' view of mpr__gp_leaf3");
/* (mpr__tiles_k3d's view of the counters and the list-overflow flag) */
static_assert(offsetof(mpr__gp_counters, culled) == 32 * MPR__GP_MAXLEV && offsetof(mpr__gp_counters, overflow) == 220 &&
              offsetof(mpr__gp_counters, n) == 228 && MPR__GP_OVF_LIST == 2u, "mpr__gp_counters for mpr__tiles_k3d");
static_assert(offsetof(mpr__gp_leaf, w) == 24 && offsetof(mpr__gp_leaf, pitch) == 44 &&
              offsetof(mpr__gp_leaf, off_ctr) == 48 && offsetof(mpr__gp_leaf, maxlev) == 60, "mpr__gp_leaf layout");
/* (the root kernels' view of the counters: mpr__jroot_count) */
static_assert(offsetof(mpr__gp_counters, filled) == 8 * MPR__GP_MAXLEV &&
              offsetof(mpr__gp_counters, empty) == 16 * MPR__GP_MAXLEV &&
              offsetof(mpr__gp_counters, amb) == 24 * MPR__GP_MAXLEV &&
              offsetof(mpr__gp_counters, tape_sum) == 40 * MPR__GP_MAXLEV &&
              offsetof(mpr__gp_counters, interval_clauses) == 48 * MPR__GP_MAXLEV + 16, "mpr__gp_counters layout");

/* Parameters ride at the start of the pinned staging buffer; results
 * follow at MPR__CU_STAGE_RES. */
#define MPR__CU_STAGE_RES 4096u

/* ---- errors ----------------------------------------------------------- */

static mpr_status mpr__cu_fail(mpr_backend *be, cudaError_t e, const char *what) {
    cudaGetLastError();             /* clear a sticky launch error */
    return mpr__be_fail(be, e == cudaErrorMemoryAllocation ? MPR_ERR_NOMEM : MPR_ERR_DEVICE,
                        "CUDA: %s: %s", what, cudaGetErrorString(e));
}

/* The test hook: a device operation that is made to fail (tuning fault=N). */
#define MPR__CU_FAULT(c, alloc) (mpr__gp_fault(&(c)->gp) ? ((alloc) ? cudaErrorMemoryAllocation : cudaErrorLaunchFailure) : cudaSuccess)

#define MPR__CU_TRY(call, what)                                                             \
    do {                                                                                    \
        cudaError_t mpr__cu_e_ = MPR__CU_FAULT(c, 0);                                        \
        if (mpr__cu_e_ == cudaSuccess) mpr__cu_e_ = (call);                                  \
        if (mpr__cu_e_ != cudaSuccess) { st = mpr__cu_fail(be, mpr__cu_e_, what); goto fail; } \
    } while (0)

/* ---- kernels ------------------------------------------------------------ */

/* A frame's result into the mapped staging buffer (tuning readk): n bytes
 * from src to dst, both 16-byte aligned. For the small reads of a 2D frame
 * a kernel's stores across the bus finish sooner than a copy-engine node
 * of the graph (bench/RESULTS.md "Results through mapped memory"). */
__global__ void __launch_bounds__(256) mpr__cu_k_read(const uint8_t *src, uint8_t *dst, unsigned long long n) {
    const unsigned long long n16 = n / 16u, step = (unsigned long long)gridDim.x * blockDim.x;
    const unsigned long long i = (unsigned long long)blockIdx.x * blockDim.x + threadIdx.x;
    for (unsigned long long k = i; k < n16; k += step) ((uint4 *)dst)[k] = ((const uint4 *)src)[k];
    for (unsigned long long k = n16 * 16u + i; k < n; k += step) dst[k] = src[k];
}

/* Every kernel of gp-pipeline.h by its gp-host.h id. */
static void mpr__cu_kernels(const void **fn) {
#define MPR__CU_K(kind, dbl, gl, f) fn[MPR__GP_KID(kind, dbl, gl)] = (const void *)(f)
    MPR__CU_K(MPR__GP_K_ROOT_S, 0, 0, mpr__gp_k_root_s_fl);   MPR__CU_K(MPR__GP_K_ROOT_S, 0, 1, mpr__gp_k_root_s_fg);
    MPR__CU_K(MPR__GP_K_ROOT_F, 0, 0, mpr__gp_k_root_f_fl);   MPR__CU_K(MPR__GP_K_ROOT_F, 0, 1, mpr__gp_k_root_f_fg);
    MPR__CU_K(MPR__GP_K_TILES_S, 0, 0, mpr__gp_k_tiles_s_fl); MPR__CU_K(MPR__GP_K_TILES_S, 0, 1, mpr__gp_k_tiles_s_fg);
    MPR__CU_K(MPR__GP_K_TILES_F, 0, 0, mpr__gp_k_tiles_f_fl); MPR__CU_K(MPR__GP_K_TILES_F, 0, 1, mpr__gp_k_tiles_f_fg);
    MPR__CU_K(MPR__GP_K_POINTS, 0, 0, mpr__gp_k_points_fl);   MPR__CU_K(MPR__GP_K_POINTS, 0, 1, mpr__gp_k_points_fg);
    MPR__CU_K(MPR__GP_K_BRUTE3D, 0, 0, mpr__gp_k_brute3d_fl); MPR__CU_K(MPR__GP_K_BRUTE3D, 0, 1, mpr__gp_k_brute3d_fg);
    MPR__CU_K(MPR__GP_K_MERGE, 0, 0, mpr__gp_k_merge_fl);     MPR__CU_K(MPR__GP_K_MERGE, 0, 1, mpr__gp_k_merge_fg);
    MPR__CU_K(MPR__GP_K_COOP_S, 0, 0, mpr__gp_k_coop_s_fl);   MPR__CU_K(MPR__GP_K_COOP_S, 0, 1, mpr__gp_k_coop_s_fg);
    MPR__CU_K(MPR__GP_K_COOP_F, 0, 0, mpr__gp_k_coop_f_fl);   MPR__CU_K(MPR__GP_K_COOP_F, 0, 1, mpr__gp_k_coop_f_fg);
    MPR__CU_K(MPR__GP_K_ROOT_S, 1, 0, mpr__gp_k_root_s_dl);   MPR__CU_K(MPR__GP_K_ROOT_S, 1, 1, mpr__gp_k_root_s_dg);
    MPR__CU_K(MPR__GP_K_TILES_S, 1, 0, mpr__gp_k_tiles_s_dl); MPR__CU_K(MPR__GP_K_TILES_S, 1, 1, mpr__gp_k_tiles_s_dg);
    MPR__CU_K(MPR__GP_K_POINTS, 1, 0, mpr__gp_k_points_dl);   MPR__CU_K(MPR__GP_K_POINTS, 1, 1, mpr__gp_k_points_dg);
    MPR__CU_K(MPR__GP_K_BRUTE3D, 1, 0, mpr__gp_k_brute3d_dl); MPR__CU_K(MPR__GP_K_BRUTE3D, 1, 1, mpr__gp_k_brute3d_dg);
    MPR__CU_K(MPR__GP_K_MERGE, 1, 0, mpr__gp_k_merge_dl);     MPR__CU_K(MPR__GP_K_MERGE, 1, 1, mpr__gp_k_merge_dg);
    MPR__CU_K(MPR__GP_K_COOP_S, 1, 0, mpr__gp_k_coop_s_dl);   MPR__CU_K(MPR__GP_K_COOP_S, 1, 1, mpr__gp_k_coop_s_dg);
#undef MPR__CU_K
    fn[MPR__GP_K_WIDEN] = (const void *)mpr__gp_k_widen;
}

static int mpr__cu_occupancy(void *user, int k, uint32_t threads, size_t smem) {
    mpr__cu_ctx *c = (mpr__cu_ctx *)user;
    int n = 0;
    if (!c->fn[k] || cudaOccupancyMaxActiveBlocksPerMultiprocessor(&n, c->fn[k], (int)threads, smem) != cudaSuccess) {
        cudaGetLastError();
        return 0;
    }
    return n;
}

/* ---- life cycle --------------------------------------------------------- */

static void mpr__cu_drop_graph(mpr__cu_ctx *c) {
    if (c->graph) cudaGraphExecDestroy(c->graph);
    c->graph = NULL;
    c->gnops = 0;
}

static void mpr__cu_free(mpr_backend *be) {
    mpr__cu_ctx *c = (mpr__cu_ctx *)be->ctx;
    if (!c) return;
    cudaSetDevice(c->dev);
    for (int i = 0; i < c->n_mesh_kept; i++) mpr__cu_mesh_destroy(c->mesh_kept[i]);
    c->n_mesh_kept = 0;
    if (c->mesh_lock_ok) pthread_mutex_destroy(&c->mesh_lock);
    if (c->stream) cudaStreamSynchronize(c->stream);
    mpr__cu_drop_graph(c);
    mpr__cuda_jit_release(c->jmod);
    mpr__cuda_jit_free(c->jit);
    cudaFree(c->arena);
    if (c->stage) cudaFreeHost(c->stage);
    if (c->ev0) cudaEventDestroy(c->ev0);
    if (c->ev1) cudaEventDestroy(c->ev1);
    if (c->stream) cudaStreamDestroy(c->stream);
    cudaGetLastError();
    mpr__gp_release(&c->gp);
    mpr__free(c);
    be->ctx = NULL;
}

static mpr_status mpr__cu_init(mpr_backend *be, const mpr_backend_options *opts) {
    int count = 0;
    cudaError_t e = cudaGetDeviceCount(&count);
    if (e != cudaSuccess || count == 0) {
        cudaGetLastError();
        return mpr__be_fail(be, MPR_ERR_NOBACKEND, "CUDA: no usable device (%s)",
                            e != cudaSuccess ? cudaGetErrorString(e) : "none found");
    }
    const int dev = opts->device < 0 ? 0 : opts->device;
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
    mpr_status st = MPR_OK;
    if ((st = mpr__gp_init(be, &c->gp, opts)) != MPR_OK) goto fail;
    if (pthread_mutex_init(&c->mesh_lock, NULL) != 0) {
        st = mpr__be_fail(be, MPR_ERR_NOMEM, "CUDA: cannot make a mutex");
        goto fail;
    }
    c->mesh_lock_ok = 1;
    c->dev = dev;
    c->nsm = prop.multiProcessorCount;
    c->smem_optin = prop.sharedMemPerBlockOptin;
    c->mem_total = prop.totalGlobalMem;
    mpr__cu_kernels(c->fn);
    if (c->gp.tune.jit != 0) c->gp.jit_extra = mpr__cuda_leaf_text;
    c->gp.jit_eager = c->gp.tune.jit == 1 || c->gp.tune.jit_wait != 0;
    MPR__CU_TRY(cudaSetDevice(dev), "cudaSetDevice");
    MPR__CU_TRY(cudaStreamCreateWithFlags(&c->stream, cudaStreamNonBlocking), "cudaStreamCreate");
    MPR__CU_TRY(cudaEventCreate(&c->ev0), "cudaEventCreate");
    MPR__CU_TRY(cudaEventCreate(&c->ev1), "cudaEventCreate");
    for (int k = 0; k < MPR__GP_NK; k++) {
        if (!c->fn[k]) continue;
        cudaFuncAttributes fa;
        MPR__CU_TRY(cudaFuncSetAttribute(c->fn[k], cudaFuncAttributeMaxDynamicSharedMemorySize,
                                         (int)c->smem_optin - 1024), "cudaFuncSetAttribute");
        MPR__CU_TRY(cudaFuncGetAttributes(&fa, c->fn[k]), "cudaFuncGetAttributes");
        c->gp.dev.max_group[k] = (uint32_t)fa.maxThreadsPerBlock;
    }
    c->gp.dev.nsm = (uint32_t)c->nsm;
    c->gp.dev.smem_max = c->smem_optin - 1024;
    c->gp.dev.max_buffer = c->mem_total;
    c->gp.dev.f64 = 1;
    c->gp.dev.occupancy = mpr__cu_occupancy;
    c->gp.dev.user = c;
    snprintf(be->device, sizeof be->device, "%.200s (sm_%d%d, %d SMs, %.0f GiB)", prop.name,
             prop.major, prop.minor, prop.multiProcessorCount,
             (double)prop.totalGlobalMem / (1024.0 * 1024.0 * 1024.0));
    return MPR_OK;
fail:
    mpr__cu_free(be);
    return st;
}

static void mpr__cu_caps(mpr_backend *be, mpr_backend_caps *caps) {
    mpr__cu_ctx *c = (mpr__cu_ctx *)be->ctx;
    size_t fr = 0, tot = 0;
    cudaSetDevice(c->dev);
    if (cudaMemGetInfo(&fr, &tot) != cudaSuccess) { cudaGetLastError(); fr = 0; tot = c->mem_total; }
    caps->precisions |= 1u << MPR_PRECISION_F64;
    caps->features |= MPR_CAP_DEVICE_FRAMES;
    caps->memory_bytes = tot;
    caps->memory_free_bytes = fr;
    caps->parallelism = (unsigned)c->nsm;
}

/* ---- the tape ----------------------------------------------------------- */

static mpr_status mpr__cu_leaf_submit(mpr_backend *be, mpr__cu_ctx *c);

static mpr_status mpr__cu_upload(mpr_backend *be, const mpr_tape *tape) {
    mpr__cu_ctx *c = (mpr__cu_ctx *)be->ctx;
    cudaSetDevice(c->dev);
    cudaStreamSynchronize(c->stream);
    c->arena_has_root = 0;
    mpr__cu_drop_graph(c);
    mpr_status st = mpr__gp_upload(be, &c->gp, tape);
    mpr__cuda_jit_release(c->jmod);
    c->jmod = NULL;
    c->jk = NULL;
    memset(c->jrk, 0, sizeof c->jrk);
    c->jframes = 0;
    memset(c->jvs, 0, sizeof c->jvs);
    if (st != MPR_OK || !mpr__gp_leaf_able(&c->gp)) return st;
    /* auto compiles a tape once it has drawn a few frames (a one-off
     * render never waits for NVRTC at exit); asked for, at once */
    if (c->gp.tune.jit == 1 || c->gp.tune.jit_wait != 0) return mpr__cu_leaf_submit(be, c);
    return MPR_OK;
}

/* The root region and constants, copied on the frame stream and waited
 * for. (Not cudaMemcpy: from pageable memory it may return before its DMA
 * has landed, and on the legacy default stream nothing orders it before
 * the frame's kernels on this non-blocking stream; a frame then read the
 * previous tape's schedule tail: bench/RESULTS.md, issue 16.) */
static mpr_status mpr__cu_put_root(mpr_backend *be, mpr__cu_ctx *c) {
    mpr_status st = MPR_OK;
    const mpr__gp *g = &c->gp;
    const size_t nc = g->nconsts ? g->nconsts : 1;
    MPR__CU_TRY(cudaMemcpyAsync(c->arena + mpr__gp_off_consts(g), g->consts_f, nc * sizeof(float), cudaMemcpyHostToDevice,
                                c->stream), "uploading the constants");
    MPR__CU_TRY(cudaMemcpyAsync(c->arena + mpr__gp_off_consts_d(g), g->consts_d, nc * sizeof(double), cudaMemcpyHostToDevice,
                                c->stream), "uploading the constants");
    MPR__CU_TRY(cudaMemcpyAsync(c->arena + mpr__gp_off_pool(g), g->root, g->root_cells * 8, cudaMemcpyHostToDevice,
                                c->stream), "uploading the tape");
    MPR__CU_TRY(cudaStreamSynchronize(c->stream), "uploading the tape");
    c->arena_has_root = 1;
    return MPR_OK;
fail:
    cudaStreamSynchronize(c->stream);
    cudaGetLastError();
    return st;
}

/* ---- compiled leaves: when to use them ------------------------------------ */

/* Submits the uploaded tape's module (the jit and its worker thread are
 * made on first use). NVRTC missing or a failed submit turns the leaves
 * off for this backend (frames interpret, as without them), except with
 * jit=1, where it is an error. */
static mpr_status mpr__cu_leaf_submit(mpr_backend *be, mpr__cu_ctx *c) {
    if (c->jdead || !mpr__gp_leaf_able(&c->gp) || c->jmod) return MPR_OK;
    mpr_status st = mpr__gp_leaf_make(&c->gp);
    if (st != MPR_OK) {
        c->jdead = 1;
        if (c->gp.tune.jit == 1) return mpr__be_fail(be, st, "CUDA: writing the tape's code: %s", mpr_errmsg());
        return MPR_OK;
    }
    if (!c->jit) {
        mpr__cuda_jit_config cfg;
        memset(&cfg, 0, sizeof cfg);
        if (mpr__cuda_jit_new(&cfg, &c->jit) != MPR_OK || !mpr__cuda_jit_available(c->jit, NULL)) {
            c->jdead = 1;
            if (c->gp.tune.jit == 1)
                return mpr__be_fail(be, MPR_ERR_UNSUPPORTED, "CUDA: tuning jit=1 needs NVRTC (libnvrtc.so), "
                                    "which was not found");
            return MPR_OK;
        }
    }
    st = mpr__cuda_jit_submit(c->jit, c->gp.jit_src, c->gp.jit_len, &c->jmod);
    if (st != MPR_OK) {
        c->jmod = NULL;
        c->jdead = 1;
        if (c->gp.tune.jit == 1) return mpr__be_fail(be, st, "CUDA: compiling the tape: %s", mpr_errmsg());
        return MPR_OK;
    }
    if (c->gp.tune.jit_wait != 0) {
        st = mpr__cuda_jit_wait(c->jmod, c->gp.tune.jit_wait < 0 ? -1.0 : (double)c->gp.tune.jit_wait);
        /* asked for (jit=1): a module that failed is an error, not a
         * silent fallback */
        if (st != MPR_OK && st != MPR_ERR_LIMIT && c->gp.tune.jit == 1)
            return mpr__be_fail(be, st, "CUDA: compiling the tape: %s", mpr_errmsg());
    }
    return MPR_OK;
}

/* auto: the times kept are the last view's; a new view starts afresh. */
#define jv jvs[is3d ? 1 : 0]
static void mpr__cu_leaf_view(mpr__cu_ctx *c, const mpr_view *v, const mpr_render_params *p, int is3d) {
    const uint32_t d = is3d ? v->depth : 0u;
    if (c->jv.w == v->width && c->jv.h == v->height && c->jv.d == d && c->jv.prec == (int)p->precision) return;
    memset(&c->jv, 0, sizeof c->jv);
    c->jv.w = v->width;
    c->jv.h = v->height;
    c->jv.d = d;
    c->jv.prec = (int)p->precision;
}

/* Should the compiled leaves draw this frame? (2D, float, not brute
 * force, the module ready.) 0: no, the interpreter; 1: yes; 2: yes, with
 * no root level (the leaf kernel unguided on every tile, as jroot=3).
 * jit=1: 1 whenever they can; auto: the fastest path by this view's
 * device times. Once the module is ready the paths take turns, frame by
 * frame, until each has MPR__CU_PICK_N timed frames (a compiled path's
 * first frame, which loads its kernels, not timed), so that the GPU's
 * clocks rising over the first frames favour none of them; then the
 * fastest by its least time draws, and another one every 64 frames gets
 * another chance.
 * (The device time excludes a new path's graph capture: mpr__cu_run.)
 * Path 2 is one of them when jroot is auto and the module has the
 * compiled root (a small tape, sound frames): for small views of small
 * tapes the unguided leaves beat any root level (hello-world 512^2 on an
 * H200: 0.023 ms against the compiled root's 0.035), and lose from 2048^2. */
#define MPR__CU_PICK_N 3u
static int mpr__cu_leaf_pick(mpr_backend *be, mpr__cu_ctx *c, const mpr_view *v, const mpr_render_params *p,
                             int is3d, mpr_status *st) {
    *st = MPR_OK;
    if (p->precision == MPR_PRECISION_F64 || p->brute || !mpr__gp_leaf_able(&c->gp) || c->jdead) return 0;
    /* (3D: unless tuning jit3d=0, where the module has the 3D kernels) */
    if (is3d && (c->gp.tune.jit3d == 0 || !c->gp.jit_3d)) return 0;
    if (!c->jmod && c->gp.tune.jit < 0 && ++c->jframes >= 3) *st = mpr__cu_leaf_submit(be, c);
    if (*st != MPR_OK || !c->jmod) return 0;
    if (!c->jk) {
        const mpr__jit_state js = mpr__cuda_jit_poll(c->jmod);
        if (js == MPR__JIT_FAILED) {
            if (c->gp.tune.jit == 1) {
                *st = mpr__be_fail(be, MPR_ERR_DEVICE, "CUDA: compiling the tape failed: %.300s", mpr__cuda_jit_log(c->jmod));
                return 0;
            }
            c->jdead = 1;
            return 0;
        }
        if (js != MPR__JIT_READY) return 0;
        if (mpr__cuda_jit_kernel(c->jmod, "mpr__leaf_k2d", &c->jk) != MPR_OK) {
            c->jk = NULL;
            if (c->gp.tune.jit == 1) {
                *st = mpr__be_fail(be, MPR_ERR_DEVICE, "CUDA: loading the compiled tape: %s", mpr_errmsg());
                return 0;
            }
            c->jdead = 1;
            return 0;
        }
        /* a small tape's module has the compiled root too (tuning jroot);
         * without its kernels frames keep the interpreted root (an error
         * when jit=1 and jroot >= 1 asked for it; auto falls back) */
        if (c->gp.jit_root && (mpr__cuda_jit_kernel(c->jmod, "mpr__jroot_k2d", &c->jrk[0]) != MPR_OK ||
                               mpr__cuda_jit_kernel(c->jmod, "mpr__jfused_k2d", &c->jrk[1]) != MPR_OK ||
                               mpr__cuda_jit_kernel(c->jmod, "mpr__jbrute_k2d", &c->jrk[2]) != MPR_OK)) {
            c->jrk[0] = c->jrk[1] = c->jrk[2] = NULL;
            c->gp.jit_root = 0;
            if (c->gp.tune.jit == 1 && c->gp.tune.jroot > 0) {
                *st = mpr__be_fail(be, MPR_ERR_DEVICE, "CUDA: loading the compiled root: %s", mpr_errmsg());
                return 0;
            }
        }
        /* the sub-tile leaves (tuning leaf_sub), where the module has them */
        if (c->gp.jit_sub && mpr__cuda_jit_kernel(c->jmod, "mpr__leafs_k2d", &c->jrk[3]) != MPR_OK) {
            c->jrk[3] = NULL;
            c->gp.jit_sub = 0;
            if (c->gp.tune.jit == 1 && c->gp.tune.leaf_sub > 0) {
                *st = mpr__be_fail(be, MPR_ERR_DEVICE, "CUDA: loading the sub-tile leaves: %s", mpr_errmsg());
                return 0;
            }
        }
        /* the 3D points and merge (tuning jit3d), where the module has them */
        if (c->gp.jit_3d && (mpr__cuda_jit_kernel(c->jmod, "mpr__leaf_k3d", &c->jrk[4]) != MPR_OK ||
                             mpr__cuda_jit_kernel(c->jmod, "mpr__merge_k3d", &c->jrk[5]) != MPR_OK)) {
            c->jrk[4] = c->jrk[5] = NULL;
            c->gp.jit_3d = 0;
            if (c->gp.tune.jit3d >= 1) {
                *st = mpr__be_fail(be, MPR_ERR_DEVICE, "CUDA: loading the compiled 3D kernels: %s", mpr_errmsg());
                return 0;
            }
        }
        if (c->gp.jit_3d == 2 && mpr__cuda_jit_kernel(c->jmod, "mpr__tiles_k3d", &c->jrk[6]) != MPR_OK) {
            c->jrk[6] = NULL;
            c->gp.jit_3d = 1;
            if (c->gp.tune.jit3d == 2) {
                *st = mpr__be_fail(be, MPR_ERR_DEVICE, "CUDA: loading the compiled 3D interval level: %s", mpr_errmsg());
                return 0;
            }
        }
        /* (auto: the interpreted frames so far ran as the clocks rose;
         * every path is timed afresh, in turns) */
        memset(c->jvs, 0, sizeof c->jvs);
    }
    /* 3D: two paths, the interpreted one (0) and the compiled points and
     * merge (1; on the compiled last interval level where the module has
     * it, sound frames), timed in turns per view as in 2D when jit3d is
     * auto */
    if (is3d && (!c->gp.jit_3d || !c->jrk[4] || !c->jrk[5])) return 0;
    if (is3d ? c->gp.tune.jit3d >= 1 : c->gp.tune.jit == 1) return 1;
    mpr__cu_leaf_view(c, v, p, is3d);
    c->jv.count++;
    const int np = !is3d && c->gp.jit_root && c->gp.tune.jroot < 0 && p->precision == MPR_PRECISION_SOUND ? 3 : 2;
    /* (turns: 1, 2, 0, 1, ... among the paths still short of frames) */
    c->jtime = 1;
    for (int k = 1; k <= np; k++) {
        const int q = (c->jv.last + k) % np;
        if (c->jv.n[q] < MPR__CU_PICK_N + (q ? 1u : 0u)) return c->jv.last = q;
    }
    int best = c->jv.ms[1] <= c->jv.ms[0] ? 1 : 0;
    if (np == 3 && c->jv.ms[2] < c->jv.ms[best]) best = 2;
    /* (the settled best path's frames go untimed: its least time could
     * only drop, and two event records cost a few microseconds a frame,
     * text 1024^2 on an H100 0.159 ms end to end against jit=1's 0.153) */
    if (c->jv.count % 64u != 0) { c->jtime = 0; return best; }
    /* (another path again: the others in turn) */
    return (int)((best + 1 + (c->jv.count / 64u) % (uint32_t)(np - 1)) % (uint32_t)np);
}

/* auto: the frame's device time for its path (0, 1, 2: see
 * mpr__cu_leaf_pick). */
static void mpr__cu_leaf_note(mpr__cu_ctx *c, const mpr_view *v, const mpr_render_params *p, int is3d, int path) {
    if (!mpr__gp_leaf_able(&c->gp)) return;
    mpr__cu_leaf_view(c, v, p, is3d);
    float ms = 0.0f;
    if (cudaEventElapsedTime(&ms, c->ev0, c->ev1) != cudaSuccess) { cudaGetLastError(); return; }
    const uint32_t n = c->jv.n[path]++;
    if (path && n == 0) return;                 /* (the kernels' load) */
    /* the least of the path's times: what delays a frame (a new graph's
     * upload, clocks still rising, another process) only adds to it */
    if ((path ? n == 1 : n == 0) || ms < c->jv.ms[path]) c->jv.ms[path] = ms;
}
#undef jv

/* ---- frames -------------------------------------------------------------- */

static mpr_status mpr__cu_arena(mpr_backend *be, mpr__cu_ctx *c, uint64_t bytes) {
    if (c->arena && c->arena_bytes >= bytes) return MPR_OK;
    mpr_status st = MPR_OK;
    mpr__cu_drop_graph(c);
    cudaStreamSynchronize(c->stream);
    cudaFree(c->arena);
    c->arena = NULL;
    c->arena_bytes = 0;
    c->arena_has_root = 0;
    /* Half again as much, so a series of larger frames does not
     * reallocate every time (but never more than the device has). */
    uint64_t want = bytes + bytes / 2;
    size_t fr = 0, tot = 0;
    if (cudaMemGetInfo(&fr, &tot) == cudaSuccess && want > fr) want = bytes;
    cudaGetLastError();
    cudaError_t e = MPR__CU_FAULT(c, 1);
    if (e == cudaSuccess) e = cudaMalloc((void **)&c->arena, (size_t)want);
    if (e != cudaSuccess) {
        c->arena = NULL;
        cudaGetLastError();
        return mpr__be_fail(be, MPR_ERR_NOMEM, "CUDA: this render needs %llu bytes of device "
                            "memory: %s", (unsigned long long)bytes, cudaGetErrorString(e));
    }
    c->arena_bytes = want;
    return st;
}

static mpr_status mpr__cu_stage(mpr_backend *be, mpr__cu_ctx *c, size_t bytes) {
    bytes += MPR__CU_STAGE_RES;
    if (c->stage && c->stage_cap >= bytes) return MPR_OK;
    mpr__cu_drop_graph(c);
    cudaStreamSynchronize(c->stream);
    if (c->stage) cudaFreeHost(c->stage);
    c->stage = NULL;
    c->stage_dev = NULL;
    c->stage_cap = 0;
    cudaError_t e = MPR__CU_FAULT(c, 1);
    if (e == cudaSuccess) e = cudaHostAlloc((void **)&c->stage, bytes, cudaHostAllocMapped);
    if (e != cudaSuccess) {
        c->stage = NULL;
        cudaGetLastError();
        return mpr__be_fail(be, MPR_ERR_NOMEM, "CUDA: cannot allocate %zu bytes of pinned host "
                            "memory: %s", bytes, cudaGetErrorString(e));
    }
    /* (no device address: every read by the copy engine) */
    if (cudaHostGetDevicePointer((void **)&c->stage_dev, c->stage, 0) != cudaSuccess) {
        c->stage_dev = NULL;
        cudaGetLastError();
    }
    c->stage_cap = bytes;
    return MPR_OK;
}

/* Enqueues the frame's steps on the stream (also while capturing). */
static cudaError_t mpr__cu_enqueue(mpr__cu_ctx *c, const mpr__gp_frame *f) {
    cudaError_t e = MPR__CU_FAULT(c, 0);
    if (e == cudaSuccess)
        e = cudaMemcpyAsync(c->arena + MPR__GP_OFF_PARAMS, c->stage, sizeof(mpr__gp_params),
                            cudaMemcpyHostToDevice, c->stream);
    for (int i = 0; i < f->nops && e == cudaSuccess; i++) {
        const mpr__gp_op *o = &f->ops[i];
        if ((e = MPR__CU_FAULT(c, 0)) != cudaSuccess) break;
        switch (o->kind) {
        case MPR__GP_OP_CLEAR:
            e = cudaMemsetAsync(c->arena + o->off, 0, (size_t)o->bytes, c->stream);
            break;
        case MPR__GP_OP_READ: {
            const uint8_t *src = c->arena + o->off;
            uint8_t *dst = c->stage_dev ? c->stage_dev + MPR__CU_STAGE_RES + o->stage : NULL;
            const long rk = c->gp.tune.readk;
            if (dst && !(((uintptr_t)src | (uintptr_t)dst) & 15u) && o->bytes &&
                (rk == 1 || (rk < 0 && o->bytes <= MPR__GP_READK_MAX))) {
                const uint64_t n16 = (o->bytes + 15u) / 16u, most = (uint64_t)c->nsm * 4u;
                const uint64_t groups = (n16 + 255u) / 256u < most ? (n16 + 255u) / 256u : most;
                unsigned long long n = (unsigned long long)o->bytes;
                void *args[3] = {&src, &dst, &n};
                e = cudaLaunchKernel((const void *)mpr__cu_k_read, dim3((unsigned)groups), dim3(256), args, 0, c->stream);
            } else {
                e = cudaMemcpyAsync(c->stage + MPR__CU_STAGE_RES + o->stage, src, (size_t)o->bytes,
                                    cudaMemcpyDeviceToHost, c->stream);
            }
            break;
        }
        case MPR__GP_OP_LEAF: {
            uint8_t *arena = c->arena;
            const void *xfp = c->arena + MPR__GP_OFF_PARAMS + offsetof(mpr__gp_params, xf);
            const void *lp = c->arena + MPR__GP_OFF_PARAMS +
                             (o->level >= 5 ? offsetof(mpr__gp_params, leaf3) : offsetof(mpr__gp_params, leaf));
            void *args[3] = {&xfp, &lp, &arena};
            const cudaKernel_t k = o->level == 0 ? c->jk : o->level <= 7 ? c->jrk[o->level - 1] : NULL;
            e = k ? cudaLaunchKernel((const void *)k, dim3(o->groups), dim3(o->threads), args,
                                     o->level == 7 ? o->smem : 0, c->stream)
                  : cudaErrorInvalidDeviceFunction;
            break;
        }
        default: {
            uint8_t *arena = c->arena;
            const mpr__gp_params *P = (const mpr__gp_params *)(c->arena + MPR__GP_OFF_PARAMS);
            uint32_t level = o->level;
            void *args[3] = {&arena, &P, &level};
            e = cudaLaunchKernel(c->fn[o->kernel], dim3(o->groups), dim3(o->threads), args, o->smem, c->stream);
            break;
        }
        }
    }
    return e;
}

/* Is the captured graph this frame's? (Same steps, arena, staging.) */
static int mpr__cu_graph_fits(const mpr__cu_ctx *c, const mpr__gp_frame *f) {
    return c->graph && c->gnops == f->nops && c->garena == c->arena && c->gstage == c->stage &&
           !memcmp(c->gops, f->ops, sizeof(mpr__gp_op) * (size_t)f->nops);
}

/* timed: record the events around the frame (statistics' device time,
 * jit auto's timing); a frame nobody times skips them, two driver calls. */
static mpr_status mpr__cu_run(mpr_backend *be, mpr__cu_ctx *c, const mpr__gp_frame *f, int timed) {
    mpr_status st = MPR_OK;
    memcpy(c->stage, &f->P, sizeof f->P);
    const int use_graph = c->gp.tune.graph != 0 && c->gp.tune.fault == 0;
    /* (with graphs ev0 follows a new frame's capture, so that the device
     * time, which jit auto compares between paths, holds no host work) */
    if (!use_graph && timed) MPR__CU_TRY(cudaEventRecord(c->ev0, c->stream), "cudaEventRecord");
    if (use_graph) {
        if (!mpr__cu_graph_fits(c, f)) {
            mpr__cu_drop_graph(c);
            cudaGraph_t g = NULL;
            MPR__CU_TRY(cudaStreamBeginCapture(c->stream, cudaStreamCaptureModeThreadLocal), "capturing a frame");
            cudaError_t e = mpr__cu_enqueue(c, f), e2 = cudaStreamEndCapture(c->stream, &g);
            if (e == cudaSuccess) e = e2;
            if (e == cudaSuccess) e = cudaGraphInstantiate(&c->graph, g, 0);
            if (g) cudaGraphDestroy(g);
            if (e != cudaSuccess) { c->graph = NULL; st = mpr__cu_fail(be, e, "capturing a frame"); goto fail; }
            memcpy(c->gops, f->ops, sizeof(mpr__gp_op) * (size_t)f->nops);
            c->gnops = f->nops;
            c->garena = c->arena;
            c->gstage = c->stage;
        }
        if (timed) MPR__CU_TRY(cudaEventRecord(c->ev0, c->stream), "cudaEventRecord");
        MPR__CU_TRY(cudaGraphLaunch(c->graph, c->stream), "launching a frame");
    } else {
        cudaError_t e = mpr__cu_enqueue(c, f);
        if (e != cudaSuccess) { st = mpr__cu_fail(be, e, "enqueueing a frame"); goto fail; }
    }
    if (timed) MPR__CU_TRY(cudaEventRecord(c->ev1, c->stream), "cudaEventRecord");
    MPR__CU_TRY(cudaStreamSynchronize(c->stream), "rendering");
    return MPR_OK;
fail:
    cudaStreamSynchronize(c->stream);
    cudaGetLastError();
    return st;
}

static mpr_status mpr__cu_render(mpr_backend *be, const mpr__xform *xf, const mpr_view *view,
                                 const mpr_render_params *params, int is3d, mpr_image *mask,
                                 mpr_image *depth, mpr_image *normals, mpr_image *shaded) {
    mpr__cu_ctx *c = (mpr__cu_ctx *)be->ctx;
    mpr_status st = MPR_OK;
    mpr__gp_frame f;
    cudaSetDevice(c->dev);
    if (!c->gp.have_tape) return mpr__be_fail(be, MPR_ERR_INTERNAL, "CUDA: no tape uploaded");
    c->jtime = 0;
    c->gp.jit_frame = mpr__cu_leaf_pick(be, c, view, params, is3d, &st);
    if (st != MPR_OK) return st;
    /* (jit auto times the 2D frames whose times it compares) */
    const int timed = params->stats != NULL || c->jtime;
    for (int attempt = 0;; attempt++) {
        if ((st = mpr__gp_plan(be, &c->gp, &f, xf, view, params, is3d, depth, normals, shaded))) return st;
        if ((st = mpr__cu_arena(be, c, f.arena_bytes)) || (st = mpr__cu_stage(be, c, f.stage_bytes))) return st;
        if (!c->arena_has_root && (st = mpr__cu_put_root(be, c))) return st;
        if ((st = mpr__cu_run(be, c, &f, timed))) return st;
        int r = mpr__gp_after(be, &c->gp, &f, c->stage + MPR__CU_STAGE_RES, &st);
        if (r < 0) return st;
        if (r == 0) break;
        if (attempt >= 8) {
            char what[160];
            mpr__gp_overflow_what(&f, c->stage + MPR__CU_STAGE_RES, what, sizeof what);
            return mpr__be_fail(be, MPR_ERR_INTERNAL, "CUDA: buffers still overflow after %d attempts (%s)", attempt + 1, what);
        }
    }
    if (c->jtime) mpr__cu_leaf_note(c, view, params, is3d, f.leaf || f.leaf3 ? c->gp.jit_frame : 0);
    if (params->on_device) mpr__gp_keep(&c->gp, &f);
    if (is3d) mpr__gp_write_3d(&f, c->stage + MPR__CU_STAGE_RES, depth, normals, shaded);
    else mpr__gp_write_2d(&f, c->stage + MPR__CU_STAGE_RES, mask);
    if (params->stats) {
        float ms = 0.0f;
        mpr__gp_stats(&c->gp, &f, c->stage + MPR__CU_STAGE_RES, view, params->stats);
        if (cudaEventElapsedTime(&ms, c->ev0, c->ev1) != cudaSuccess) { cudaGetLastError(); ms = 0.0f; }
        params->stats->device_ms = ms;
    }
    return MPR_OK;
}

static mpr_status mpr__cu_render_2d(mpr_backend *be, const mpr_tape *tape, const mpr__xform *xf,
                                    const mpr_view *view, const mpr_render_params *params,
                                    mpr_image *mask) {
    (void)tape;
    return mpr__cu_render(be, xf, view, params, 0, mask, NULL, NULL, NULL);
}

static mpr_status mpr__cu_render_3d(mpr_backend *be, const mpr_tape *tape, const mpr__xform *xf,
                                    const mpr_view *view, const mpr_render_params *params,
                                    mpr_image *depth, mpr_image *normals, mpr_image *shaded) {
    (void)tape;
    return mpr__cu_render(be, xf, view, params, 1, NULL, depth, normals, shaded);
}

/* ---- frames kept on the device (mpr.h) ----------------------------------- */

static mpr_status mpr__cu_fetch(mpr_backend *be, mpr_image *const im[4]) {
    mpr__cu_ctx *c = (mpr__cu_ctx *)be->ctx;
    mpr_status st = MPR_OK;
    mpr__gp_frame r;
    cudaSetDevice(c->dev);
    mpr__gp_fetch_plan(&c->gp, &r);
    for (int i = 0; i < r.nops; i++) {
        const mpr__gp_op *o = &r.ops[i];
        MPR__CU_TRY(cudaMemcpyAsync(c->stage + MPR__CU_STAGE_RES + o->stage, c->arena + o->off, (size_t)o->bytes,
                                    cudaMemcpyDeviceToHost, c->stream), "reading a kept frame");
    }
    MPR__CU_TRY(cudaStreamSynchronize(c->stream), "reading a kept frame");
    if (r.is3d) mpr__gp_write_3d(&r, c->stage + MPR__CU_STAGE_RES, im[1], im[2], im[3]);
    else mpr__gp_write_2d(&r, c->stage + MPR__CU_STAGE_RES, im[0]);
    return MPR_OK;
fail:
    cudaStreamSynchronize(c->stream);
    cudaGetLastError();
    return st;
}

static mpr_status mpr__cu_device_image(mpr_backend *be, int which, mpr_device_image *out) {
    mpr__cu_ctx *c = (mpr__cu_ctx *)be->ctx;
    uint64_t off = 0;
    size_t stride = 0;
    mpr__gp_kept_image(&c->gp, which, &off, &stride);
    out->api = MPR_DEVICE_CUDA;
    out->buffer = c->arena + off;
    out->offset = 0;
    out->stride = stride;
    return MPR_OK;
}

/* ---- the mesher's points (gpu/gp-mesh.c packs the batches) ------------- */

/* One mesher worker's device state: its own stream, device buffer and
 * pinned staging, so workers' batches overlap. */
typedef struct mpr__cu_mesh {
    mpr__cu_ctx *c;
    cudaStream_t stream;
    uint8_t *dbuf;
    uint64_t dcap;
    uint8_t *stage;
    size_t scap;
} mpr__cu_mesh;

static void mpr__cu_mesh_msg(char *msg, size_t cap, cudaError_t e, const char *what) {
    snprintf(msg, cap, "CUDA: %s: %s", what, cudaGetErrorString(e));
    cudaGetLastError();
}

static void mpr__cu_mesh_destroy(struct mpr__cu_mesh *m) {
    cudaSetDevice(m->c->dev);
    if (m->stream) cudaStreamSynchronize(m->stream);
    cudaFree(m->dbuf);
    if (m->stage) cudaFreeHost(m->stage);
    if (m->stream) cudaStreamDestroy(m->stream);
    cudaGetLastError();
    mpr__free(m);
}

/* A kept state if there is one (the backend's mutex: workers open and
 * close theirs on their own threads). */
static void *mpr__cu_mesh_open(mpr_backend *be) {
    mpr__cu_ctx *c = (mpr__cu_ctx *)be->ctx;
    mpr__cu_mesh *m = NULL;
    pthread_mutex_lock(&c->mesh_lock);
    if (c->n_mesh_kept > 0) m = c->mesh_kept[--c->n_mesh_kept];
    pthread_mutex_unlock(&c->mesh_lock);
    if (!m && (m = (mpr__cu_mesh *)mpr__calloc(1, sizeof *m)) != NULL) m->c = c;
    return m;
}

static void mpr__cu_mesh_close(void *d) {
    mpr__cu_mesh *m = (mpr__cu_mesh *)d;
    if (!m) return;
    mpr__cu_ctx *c = m->c;
    int kept = 0;
    cudaSetDevice(c->dev);
    /* A state whose stream saw an error is not kept. */
    if (m->stream && cudaStreamSynchronize(m->stream) != cudaSuccess) { cudaGetLastError(); }
    else {
        pthread_mutex_lock(&c->mesh_lock);
        if (c->n_mesh_kept < (int)(sizeof c->mesh_kept / sizeof *c->mesh_kept)) {
            c->mesh_kept[c->n_mesh_kept++] = m;
            kept = 1;
        }
        pthread_mutex_unlock(&c->mesh_lock);
    }
    if (!kept) mpr__cu_mesh_destroy(m);
}

/* (auto: none of the device passes yet: they have run on PoCL only, not
 * on a CUDA device; tuning mesh=3 turns them on) */
static uint32_t mpr__cu_mesh_features(mpr_backend *be) {
    /* (default: both device passes, as on opencl: identical meshes and
     * 0.78-0.95x the time at 512 cells on an H200, bench/RESULTS.md) */
    const int m = ((mpr__cu_ctx *)be->ctx)->gp.tune.mesh;
    return m < 0 ? 3u : (uint32_t)m;
}

static uint32_t mpr__cu_mesh_max_threads(void *d) {
    return (uint32_t)((mpr__cu_mesh *)d)->c->nsm * 1024u;
}

static uint8_t *mpr__cu_mesh_stage(void *d, size_t bytes, size_t keep, char *msg, size_t cap) {
    mpr__cu_mesh *m = (mpr__cu_mesh *)d;
    if (m->stage && m->scap >= bytes) return m->stage;
    cudaSetDevice(m->c->dev);
    if (m->stream) cudaStreamSynchronize(m->stream);
    uint8_t *old = m->stage, *nw = NULL;
    const size_t want = bytes + bytes / 2;
    cudaError_t e = MPR__CU_FAULT(m->c, 1);
    if (e == cudaSuccess) e = cudaHostAlloc((void **)&nw, want, cudaHostAllocDefault);
    if (e != cudaSuccess) {
        if (old) cudaFreeHost(old);
        m->stage = NULL;
        m->scap = 0;
        mpr__cu_mesh_msg(msg, cap, e, "pinned host memory for a mesh batch");
        return NULL;
    }
    if (old && keep) memcpy(nw, old, keep < m->scap ? keep : m->scap);
    if (old) cudaFreeHost(old);
    m->stage = nw;
    m->scap = want;
    return m->stage;
}

static mpr_status mpr__cu_mesh_run(void *d, size_t in_from, size_t in_bytes, uint64_t dev_bytes, const mpr__gp_mesh_params *M,
                                   uint32_t groups, uint32_t threads, char *msg, size_t cap) {
    mpr__cu_mesh *m = (mpr__cu_mesh *)d;
    mpr__cu_ctx *c = m->c;
    cudaError_t e = cudaSetDevice(c->dev);
    if (e == cudaSuccess && !m->stream) e = cudaStreamCreateWithFlags(&m->stream, cudaStreamNonBlocking);
    if (e != cudaSuccess) { mpr__cu_mesh_msg(msg, cap, e, "a stream for the mesher"); return MPR_ERR_DEVICE; }
    if (!m->dbuf || m->dcap < dev_bytes) {
        cudaStreamSynchronize(m->stream);
        cudaFree(m->dbuf);
        m->dbuf = NULL;
        m->dcap = 0;
        uint64_t want = dev_bytes + dev_bytes / 2;
        size_t fr = 0, tot = 0;
        if (cudaMemGetInfo(&fr, &tot) == cudaSuccess && want > fr) want = dev_bytes;
        cudaGetLastError();
        e = MPR__CU_FAULT(c, 1);
        if (e == cudaSuccess) e = cudaMalloc((void **)&m->dbuf, (size_t)want);
        if (e != cudaSuccess) {
            m->dbuf = NULL;
            mpr__cu_mesh_msg(msg, cap, e, "device memory for a mesh batch");
            snprintf(msg + strlen(msg), cap - strlen(msg), " (%llu bytes)", (unsigned long long)dev_bytes);
            return MPR_ERR_NOMEM;
        }
        m->dcap = want;
        in_from = 0;
    }
    const size_t out_bytes = (size_t)(M->off_scratch - M->off_out);
    const char *what = "uploading a mesh batch";
    if (in_from > in_bytes) in_from = in_bytes;
    if ((e = MPR__CU_FAULT(c, 0)) == cudaSuccess)
        e = cudaMemcpyAsync(m->dbuf + in_from, m->stage + in_from, in_bytes - in_from, cudaMemcpyHostToDevice,
                            m->stream);
    if (e == cudaSuccess) {
        what = "launching the mesh kernel";
        if ((e = MPR__CU_FAULT(c, 0)) == cudaSuccess) {
            mpr__gp_k_mesh<<<groups, threads, 0, m->stream>>>(m->dbuf, *M);
            e = cudaGetLastError();
        }
    }
    if (e == cudaSuccess) {
        what = "reading a mesh batch";
        if ((e = MPR__CU_FAULT(c, 0)) == cudaSuccess)
            e = cudaMemcpyAsync(m->stage + M->off_out, m->dbuf + M->off_out, out_bytes, cudaMemcpyDeviceToHost,
                                m->stream);
    }
    if (e == cudaSuccess) {
        what = "evaluating a mesh batch";
        e = cudaStreamSynchronize(m->stream);
    }
    if (e != cudaSuccess) {
        cudaStreamSynchronize(m->stream);
        mpr__cu_mesh_msg(msg, cap, e, what);
        return e == cudaErrorMemoryAllocation ? MPR_ERR_NOMEM : MPR_ERR_DEVICE;
    }
    return MPR_OK;
}

extern "C" const mpr__gp_mesh_dev mpr__cuda_mesh_dev = {
    mpr__cu_mesh_open,
    mpr__cu_mesh_close,
    mpr__cu_mesh_features,
    mpr__cu_mesh_max_threads,
    mpr__cu_mesh_stage,
    mpr__cu_mesh_run,
};

extern "C" const mpr__backend_iface mpr__cuda_iface = {
    "cuda",
    mpr__cu_init,
    mpr__cu_caps,
    mpr__cu_free,
    mpr__cu_upload,
    mpr__cu_render_2d,
    mpr__cu_render_3d,
    &mpr__cuda_mesh_evaluator,
    mpr__cu_fetch,
    mpr__cu_device_image,
    1,                          /* bits2d: BIT1 masks are the device's bits */
};
