/*
 * gp-pipeline.h - the GPU pipeline, written once for CUDA and OpenCL C
 * (see gp-dialect.h for the words it is written in, gp-format.h for its
 * data). The CUDA backend compiles it with nvcc; the OpenCL backend embeds
 * this text (opencl/opencl-embed.sh) and its driver compiles it. Op rules
 * come from libmpr/math (mpr-math.h), sample positions from mpr-sample.h:
 * nothing here re-implements an op; it schedules.
 *
 * ONE FRAME is a fixed sequence of launches with no host round trip:
 *
 *   root     a group per root tile (64^2 / 64^3, or larger for big
 *            views): the threads split each wave of the root tape's wave
 *            schedule, a barrier per wave; a backward pass over the waves
 *            marks the clauses that feed the result; the live clauses are
 *            written in root order as the tile's shortened tape (slots
 *            renumbered densely).
 *   coop     (level 1, root tiles whose shortened tape is long) a group
 *            per child tile, or (compact wave tapes, the default) per
 *            coop_c children of one root tile, the threads splitting each
 *            wave of the root's schedule restricted to the tile's live
 *            clauses (its "wave tape", written by the root) x the
 *            children, then shortening as the root does.
 *   tiles    (once per lower level) a thread per child tile, the threads
 *            of a group walking their parent's tape together; a child
 *            that stays ambiguous shortens the tape by two backward walks
 *            (count, write) with its own live-slot mask.
 *   points   a thread per pixel (2D) or voxel (3D) of the last level's
 *            ambiguous tiles.
 *   merge    (3D) depth as the maximum over the levels' heightmaps, the
 *            normal there by forward-mode derivatives with the tape of the
 *            tile the voxel lies in, shading.
 *
 * Every level after the root reads its work count from the counter block
 * and loops over it with however many groups the host launched, so the
 * host never waits between levels. A full tape pool, a full list or a tape
 * with more slots than this frame's slot arrays sets an overflow flag and
 * skips that work; the host then grows what overflowed and renders the
 * frame again, so an image is never wrong.
 *
 * The kernels are instantiated (gp-kernels.inc) per real type (float for
 * the sound and fast modes, double for f64 when MPR__GP_WANT_F64 is
 * defined) and per memory space of their slot arrays (group memory, or
 * device memory for tapes too large for it).
 */
#ifndef MPR_GP_PIPELINE_H
#define MPR_GP_PIPELINE_H

#include "gp-dialect.h"
#ifndef __OPENCL_VERSION__
#  include "math/mpr-math.h"
#  include "math/mpr-sample.h"
#  include "math/mpr-shade.h"
#  include "mesh/mesh-refine.h"
#endif
#include "gp-format.h"

/* Token pasting for the instantiated names. */
#define MPR__GP_CAT3(a, b, c) a##b##c
#define MPR__GP_XCAT3(a, b, c) MPR__GP_CAT3(a, b, c)
#define MPR__GP_CAT4(a, b, c, d) a##b##c##d
#define MPR__GP_XCAT4(a, b, c, d) MPR__GP_CAT4(a, b, c, d)
#define MPR__GP_CAT5(a, b, c, d, e) a##b##c##d##e
#define MPR__GP_XCAT5(a, b, c, d, e) MPR__GP_CAT5(a, b, c, d, e)

/* ---- shared helpers ------------------------------------------------ */

MPR__DEV void mpr__gp_decode(uint2 c, MPR__PRIVATE uint32_t *op, MPR__PRIVATE uint32_t *fl,
                             MPR__PRIVATE uint32_t *o, MPR__PRIVATE uint32_t *a,
                             MPR__PRIVATE uint32_t *b) {
    *op = c.x & 0xffu;
    *fl = (c.x >> 8) & 0xffu;
    *o = c.x >> 16;
    *a = c.y & 0xffffu;
    *b = c.y >> 16;
}

MPR__DEV MPR__G mpr__gp_counters *mpr__gp_ctr(MPR__G uint8_t *arena, MPR__PC mpr__gp_params *P) {
    return (MPR__G mpr__gp_counters *)(arena + P->off_ctr);
}

MPR__DEV MPR__G uint2 *mpr__gp_pool(MPR__G uint8_t *arena, MPR__PC mpr__gp_params *P) {
    return (MPR__G uint2 *)(arena + P->off_pool);
}

MPR__DEV MPR__G mpr__gp_tile *mpr__gp_list(MPR__G uint8_t *arena, MPR__PC mpr__gp_params *P, uint32_t l) {
    return (MPR__G mpr__gp_tile *)(arena + P->off_list[l]);
}

MPR__DEV MPR__G uint64_t *mpr__gp_hm(MPR__G uint8_t *arena, MPR__PC mpr__gp_params *P, uint32_t l) {
    return (MPR__G uint64_t *)(arena + P->off_hm[l]);
}

/* A statistics counter (only when the frame asked for statistics). */
MPR__DEV void mpr__gp_count(MPR__G uint64_t *p, uint32_t v) {
#if defined(MPR__GP_CUDA)
    /* Warp-aggregated: one atomic per warp. */
    const unsigned m = __activemask();
    const unsigned s = __reduce_add_sync(m, v);
    if ((threadIdx.x & 31) == (unsigned)(__ffs(m) - 1) && s) atomicAdd((unsigned long long *)p, (unsigned long long)s);
#else
    if (v) MPR__ATOM_ADD64(p, (uint64_t)v);
#endif
}

/* Heightmap entries: (z index + 1) << 32 | tape of the tile. */
MPR__DEV uint64_t mpr__gp_hm_pack(uint32_t depth, uint32_t tape) {
    return ((uint64_t)depth << 32) | (uint64_t)tape;
}

/* 3D: is a block with top layer k1 (inclusive) at sample column (i, j)
 * hidden by what heightmaps 0 .. upto already hold? (Culling only skips
 * work that cannot change the image; what it sees depends on timing.) */
MPR__DEV int mpr__gp_hidden(MPR__G uint8_t *arena, MPR__PC mpr__gp_params *P, uint32_t upto,
                            uint32_t i, uint32_t j, uint32_t k1) {
    uint32_t m = 0;
    for (uint32_t l = 0; l <= upto; l++) {
        const uint32_t e = l < P->nlev ? P->edge[l] : 1u;
        const MPR__G volatile uint64_t *hm = mpr__gp_hm(arena, P, l);
        const uint64_t v = hm[(size_t)(j / e) * P->hmw[l] + i / e];
        const uint32_t d = (uint32_t)(v >> 32);
        m = d > m ? d : m;
    }
    return m > k1;
}

/* Allocates `need` pool cells; MPR__GP_NONE (and the overflow flag) when
 * the pool is full. */
MPR__DEV uint32_t mpr__gp_alloc(MPR__G uint8_t *arena, MPR__PC mpr__gp_params *P, uint32_t need) {
    MPR__G mpr__gp_counters *ctr = mpr__gp_ctr(arena, P);
    const uint32_t top = MPR__ATOM_ADD(&ctr->pool_top, need);
    if ((uint64_t)P->root_cells + top + need > (uint64_t)P->pool_cap) {
        MPR__ATOM_OR(&ctr->overflow, MPR__GP_OVF_POOL);
        return MPR__GP_NONE;
    }
    return P->root_cells + top;
}

/* Appends a tile to list l (the overflow flag when it is full); `wt` is
 * its wave tape (the coop list) or, in the other lists, the value tape
 * its normals take (mpr__gp_params.demand 2: its root tile's tape). */
MPR__DEV void mpr__gp_push_wt(MPR__G uint8_t *arena, MPR__PC mpr__gp_params *P, uint32_t l,
                              uint32_t tape, uint32_t wt, uint32_t x, uint32_t y, uint32_t z) {
    MPR__G mpr__gp_counters *ctr = mpr__gp_ctr(arena, P);
    const uint32_t idx = MPR__ATOM_ADD(&ctr->n[l], 1u);
    if (idx >= P->cap[l]) {
        MPR__ATOM_OR(&ctr->overflow, MPR__GP_OVF_LIST);
        return;
    }
    MPR__G mpr__gp_tile *t = mpr__gp_list(arena, P, l) + idx;
    t->tape = tape;
    t->xy = x | (y << 16);
    t->z = z;
    t->pad = wt;
}

MPR__DEV void mpr__gp_push(MPR__G uint8_t *arena, MPR__PC mpr__gp_params *P, uint32_t l,
                           uint32_t tape, uint32_t vtape, uint32_t x, uint32_t y, uint32_t z) {
    mpr__gp_push_wt(arena, P, l, tape, vtape, x, y, z);
}

/* 2D: sets an e x e block of mask bits (e a multiple of 8) at sample
 * (i0, j0) to all ones or zeros; thread `t` of `nt` does its share. The
 * bit buffer covers whole root tiles, so no bounds are needed. */
MPR__DEV void mpr__gp_fill_bits(MPR__G uint8_t *arena, MPR__PC mpr__gp_params *P, uint32_t i0,
                                uint32_t j0, uint32_t e, int filled, uint32_t t, uint32_t nt) {
    MPR__G uint8_t *bits = arena + P->off_bits;
    const uint32_t bpr = e / 8;
    const uint8_t v = filled ? (uint8_t)0xffu : (uint8_t)0u;
    for (uint32_t q = t; q < e * bpr; q += nt)
        bits[(size_t)(j0 + q / bpr) * P->pitch + i0 / 8 + q % bpr] = v;
}

/* Exclusive prefix sum over the group (at most 1024 threads) of v;
 * *total gets the sum. `tmp` is group memory of MPR__GP_SCAN_WORDS words.
 * Every thread of the group must call it. */
#define MPR__GP_SCAN_WORDS 1060
MPR__DEV uint32_t mpr__gp_scan(uint32_t v, MPR__L uint32_t *tmp, MPR__PRIVATE uint32_t *total) {
    const uint32_t lid = MPR__LID(), n = MPR__LSIZE();
#if defined(MPR__GP_CUDA)
    const uint32_t lane = lid & 31, wid = lid >> 5, nw = (n + 31) >> 5;
    uint32_t x = v;
    for (int o = 1; o < 32; o <<= 1) {
        const uint32_t y = __shfl_up_sync(0xffffffffu, x, o);
        if (lane >= (uint32_t)o) x += y;
    }
    if (lane == 31 || lid == n - 1) tmp[wid] = x;
    __syncthreads();
    if (lid < 32) {
        const uint32_t s = lid < nw ? tmp[lid] : 0u;
        uint32_t y = s;
        for (int o = 1; o < 32; o <<= 1) {
            const uint32_t z = __shfl_up_sync(0xffffffffu, y, o);
            if (lid >= (uint32_t)o) y += z;
        }
        tmp[32 + lid] = y - s;
        if (lid == 31) tmp[64] = y;
    }
    __syncthreads();
    *total = tmp[64];
    const uint32_t r = tmp[32 + wid] + x - v;
    __syncthreads();            /* tmp may be reused at once */
    return r;
#else
    /* 32 chunks: chunk sums, their scan, then each thread's offset within
     * its chunk. Three barriers, n / 32 additions a thread. */
    const uint32_t C = (n + 31) / 32;
    tmp[lid] = v;
    MPR__BARRIER();
    if (lid < 32) {
        uint32_t s = 0;
        const uint32_t e = (lid + 1) * C < n ? (lid + 1) * C : n;
        for (uint32_t k = lid * C; k < e; k++) s += tmp[k];
        tmp[1024 + lid] = s;
    }
    MPR__BARRIER();
    if (lid == 0) {
        uint32_t acc = 0;
        for (uint32_t k = 0; k < 32; k++) {
            const uint32_t t = tmp[1024 + k];
            tmp[1024 + k] = acc;
            acc += t;
        }
        tmp[1056] = acc;
    }
    MPR__BARRIER();
    const uint32_t c = lid / C;
    uint32_t r = tmp[1024 + c];
    for (uint32_t k = c * C; k < lid; k++) r += tmp[k];
    *total = tmp[1056];
    MPR__BARRIER();
    return r;
#endif
}

/* 2D into a device image: mask bits to GRAY8 (row 0 at the top), a
 * thread per byte of bits (8 pixels). */
MPR__GP_KERNEL void mpr__gp_k_widen(MPR__KERNEL_ARGS) {
    const uint32_t nb = (P->w + 7u) / 8u, per = MPR__LSIZE() * MPR__NGROUPS();
    MPR__G const uint8_t *bits = arena + P->off_bits;
    MPR__G uint8_t *gray = arena + P->off_gray;
    for (uint32_t q = MPR__GROUP() * MPR__LSIZE() + MPR__LID(); q < nb * P->h; q += per) {
        const uint32_t bx = q % nb, j = q / nb;
        const uint32_t v = bits[(size_t)j * P->pitch + bx];
        MPR__G uint8_t *row = gray + (size_t)(P->h - 1u - j) * P->gray_stride;
        for (uint32_t b = 0; b < 8u && bx * 8u + b < P->w; b++) row[bx * 8u + b] = ((v >> b) & 1u) ? (uint8_t)255u : (uint8_t)0u;
    }
}

/* The layout check (gp-format.h): group 0's first thread writes the
 * device compiler's offsets and sizes of the shared structs (the structs
 * are placed at the buffer's start for their addresses only, nothing is
 * read there), then copies the parameter block it was given, word by
 * word, to MPR__GP_LAYOUT_COPY, so the host sees that it reads what was
 * written. */
#define MPR__GP_LAYOUT_OFF(T, f) \
    out[q++] = (uint64_t)((MPR__G uint8_t *)&((MPR__G T *)arena)->f - arena);
#define MPR__GP_LAYOUT_SIZE(T) out[q++] = (uint64_t)sizeof(T);
MPR__GP_KERNEL void mpr__gp_k_layout(MPR__KERNEL_ARGS) {
    MPR__G uint64_t *out = (MPR__G uint64_t *)(arena + MPR__GP_LAYOUT_OUT);
    uint32_t q = 0;
    if (MPR__GROUP() != 0u || MPR__LID() != 0u) return;
    MPR__GP_LAYOUT(MPR__GP_LAYOUT_OFF, MPR__GP_LAYOUT_SIZE)
    MPR__G uint32_t *copy = (MPR__G uint32_t *)(arena + MPR__GP_LAYOUT_COPY);
    MPR__PC uint32_t *words = (MPR__PC uint32_t *)P;
    for (uint32_t w = 0; w < (uint32_t)(sizeof(mpr__gp_params) / 4u); w++) copy[w] = words[w];
}
#undef MPR__GP_LAYOUT_OFF
#undef MPR__GP_LAYOUT_SIZE

#include "gp-kernels.inc"   /* float */

/* ---- the mesher's points (gp-format.h) ------------------------------ */

/* A thread per point (grid-stride): f, or f and its gradient, with the
 * shortened tape of the point's leaf block; slots in device memory. The
 * same walks as the renderer's points and normals, so values round as the
 * CPU's do (mpr__pt_* / mpr__dv_* rules, no fused multiply-add). A
 * crossing (mode crossings) takes the steps of libmpr/mesh/mesh-refine.h
 * that its steps word asks for, each with f at its guess, exactly as the
 * CPU's octree does them one call per step, then f and the gradient at
 * the last guess. */
/* The interval of f over a box with a tape (slots: float2 columns,
 * `stride` apart; the box in slots 0..2), the choice of every min/max
 * clause q into ch[64 q]. Sound rules. */
MPR__DEV mpr__iv mpr__gp_mesh_walk_iv(MPR__G const uint2 *c, uint32_t n, uint32_t out, MPR__G const float *consts,
                                      MPR__G float2 *sv, size_t stride, MPR__G uint8_t *ch) {
    for (uint32_t i = 0; i < n; i++) {
        uint32_t op, fl, o, a, b;
        mpr__gp_decode(c[i], &op, &fl, &o, &a, &b);
        const mpr__iv va = (fl & MPR__ARG_A_CONST) ? mpr__gp_civ_f(consts[a]) : mpr__gp_iv2_f(sv[(size_t)a * stride]);
        const mpr__iv vb = (fl & MPR__ARG_B_CONST) ? mpr__gp_civ_f(consts[b]) : mpr__gp_iv2_f(sv[(size_t)b * stride]);
        int choice = 0;
        const mpr__iv r = mpr__iv_op((int)op, va, vb, 1, &choice);
        sv[(size_t)o * stride] = mpr__gp_v2_f(r);
        if (mpr__op_is_choice((int)op)) ch[64u * (size_t)i] = (uint8_t)choice;
    }
    return MPR__GP_HCONST(out) ? mpr__gp_civ_f(consts[MPR__GP_HOUT(out)]) : mpr__gp_iv2_f(sv[(size_t)MPR__GP_HOUT(out) * stride]);
}

MPR__GP_KERNEL void mpr__gp_k_mesh(MPR__G uint8_t *buf, const mpr__gp_mesh_params M) {
    const uint32_t nt = MPR__LSIZE() * MPR__NGROUPS(), gid = MPR__GROUP() * MPR__LSIZE() + MPR__LID();
    MPR__G const float *consts = (MPR__G const float *)(buf + M.off_consts);
    MPR__G const uint2 *tapes = (MPR__G const uint2 *)(buf + M.off_tapes);
    MPR__G const uint32_t *tape_of = (MPR__G const uint32_t *)(buf + M.off_tape_of);
    MPR__G const float *xyz = (MPR__G const float *)(buf + M.off_xyz);
    MPR__G const float *aux = (MPR__G const float *)(buf + M.off_aux);
    MPR__G float *out = (MPR__G float *)(buf + M.off_out);
    const uint32_t n = M.n_points;
    const size_t S = M.stride;
    for (uint32_t i = gid; i < n; i += nt) {
        const uint32_t tp = tape_of[i];
        const uint2 hd = tapes[tp];
        float p[3];
        p[0] = xyz[i]; p[1] = xyz[(size_t)n + i]; p[2] = xyz[2u * (size_t)n + i];
        if (M.mode == MPR__GP_MESH_INTERVALS) {
            MPR__G float2 *sv = (MPR__G float2 *)(buf + M.off_scratch) + gid;
            MPR__G uint8_t *ch = buf + M.off_ch + ((MPR__G const uint32_t *)aux)[3u * (size_t)n + i];
            sv[0] = MPR__F2(p[0], aux[i]);
            sv[S] = MPR__F2(p[1], aux[(size_t)n + i]);
            sv[2u * S] = MPR__F2(p[2], aux[2u * (size_t)n + i]);
            const mpr__iv r = mpr__gp_mesh_walk_iv(tapes + tp + 1u, hd.x, hd.y, consts, sv, S, ch);
            out[2u * (size_t)i] = r.lo;
            out[2u * (size_t)i + 1u] = r.hi;
            continue;
        }
        if (M.mode == MPR__GP_MESH_VALUES) {
            MPR__G float *sp = (MPR__G float *)(buf + M.off_scratch) + gid;
            sp[0] = p[0]; sp[S] = p[1]; sp[2u * S] = p[2];
            out[i] = mpr__gp_walk_pt_fg(tapes + tp + 1u, hd.x, hd.y, consts, sp, S);
            continue;
        }
        MPR__G float4 *sd = (MPR__G float4 *)(buf + M.off_scratch) + gid;
        if (M.mode == MPR__GP_MESH_CROSSINGS) {
            /* The value walks use the x components of the float4 columns. */
            MPR__G float *sp = (MPR__G float *)sd;
            const float p0 = aux[i], p1 = aux[(size_t)n + i];
            float t = aux[2u * (size_t)n + i], lo = 0.0f, hi = 1.0f;
            float flo = aux[3u * (size_t)n + i], fhi = aux[4u * (size_t)n + i];
            const uint32_t meta = ((MPR__G const uint32_t *)aux)[5u * (size_t)n + i];
            const uint32_t a = meta & 3u;
            uint32_t steps = meta >> 8;
            for (uint32_t step = 0; (steps & 0x7fu) > step; step++) {
                sp[0] = p[0]; sp[4u * S] = p[1]; sp[8u * S] = p[2];
                const float f = mpr__gp_walk_pt_fg(tapes + tp + 1u, hd.x, hd.y, consts, sp, 4u * S);
                const float nt2 = mpr__mesh_refine_step(f, t, &lo, &hi, &flo, &fhi);
                p[a] = mpr__mesh_along(p0, p1, nt2);
                steps = mpr__mesh_refine_more(steps, step, t, nt2);
                t = nt2;
            }
        }
        sd[0] = MPR__F4(p[0], 1.0f, 0.0f, 0.0f);
        sd[S] = MPR__F4(p[1], 0.0f, 1.0f, 0.0f);
        sd[2u * S] = MPR__F4(p[2], 0.0f, 0.0f, 1.0f);
        const mpr__dv g = mpr__gp_walk_dv_fg(tapes + tp + 1u, hd.x, hd.y, consts, sd, S);
        const uint32_t u = M.mode == MPR__GP_MESH_CROSSINGS ? 8u : 4u;
        out[u * (size_t)i] = g.v;
        out[u * (size_t)i + 1u] = g.dx;
        out[u * (size_t)i + 2u] = g.dy;
        out[u * (size_t)i + 3u] = g.dz;
        if (u == 8u) {
            out[8u * (size_t)i + 4u] = p[0];
            out[8u * (size_t)i + 5u] = p[1];
            out[8u * (size_t)i + 6u] = p[2];
            out[8u * (size_t)i + 7u] = 0.0f;
        }
    }
}

#ifdef MPR__GP_WANT_F64
#  define MPR__GP_DOUBLE 1
#  include "gp-kernels.inc"   /* double */
#  undef MPR__GP_DOUBLE
#endif

#endif /* MPR_GP_PIPELINE_H */
