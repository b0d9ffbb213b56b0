/*
 * cuda-kernels.cuh - the device side of the CUDA backend (included once, by
 * cuda-backend.cu). Op semantics come from mpr-math.h; sample positions
 * from mpr-sample.h. Nothing here re-implements an op.
 *
 * DEVICE TAPE FORMAT. The pool is an array of 8-byte cells (uint2). A tape
 * is one header cell followed by its clauses:
 *
 *   header   x: number of clauses      y: bits 0..30 result (slot or
 *                                         constant index), bit 31 constant
 *   clause   x: bits 0..7 op, 8..15 flags (MPR_ARG_*), 16..31 out slot
 *            y: bits 0..15 a, 16..31 b (slot or constant index; b = 0 for
 *               unary ops)
 *
 * A tape is named by the pool offset of its header. The root tape sits at
 * offset 0; shortened tapes are bump-allocated behind it. Shortened tapes
 * keep the root's slot numbering (a subset of the root's clauses in the
 * root's order, decided min/max turned into COPY or dropped), so every tape
 * runs with the root's slot count.
 *
 * ROOT TILES (level 0) are evaluated by a block per tile on an SSA form of
 * the root tape, clauses grouped into waves of equal depth in the DAG, so
 * the threads of a block split every wave (the text model: 6056 clauses in
 * 22 waves). The backward pass that finds the live clauses runs the waves
 * in reverse; a block-wide scan then writes the shortened tape.
 *
 * LOWER LEVELS: a block of 64 threads takes one parent tile from a list;
 * thread t evaluates child t (8x8 of a 64x64 tile in 2D, 4x4x4 of a tile
 * in 3D) with the parent's tape, all threads walking the same clauses.
 * Per-thread slot arrays live in shared memory, [slot][thread], so a warp's
 * access to one slot is one conflict-free row. Min/max choices, two bits
 * each, go to a per-block scratch in global memory; an ambiguous child then
 * walks the tape backwards twice (count, emit) with a per-thread live-slot
 * bitmask, and appends itself with its new tape (or its parent's, when
 * shortening saved less than 1/16) to the next list.
 *
 * Every kernel after the first reads its work count from device memory: no
 * host round trip between levels. Pool and list overflows set a flag and
 * skip the work; the host sees the flag after the frame, grows the buffer
 * and renders again.
 */

#define CU_OP_MIN 44u
#define CU_OP_MAX 45u
#define CU_OP_COPY 30u

#define CU_REF_CONST 0x80000000u
#define CU_REF_NONE 0xffffffffu
#define CU_OUT_CONST 0x80000000u

#define CU_OVF_POOL 1u
#define CU_OVF_LIST 2u

/* Tile-list entry: tape offset and the tile's position in units of its
 * own edge. */
struct cu_tile {
    uint32_t tape;
    uint32_t xy;    /* x | y << 16 */
    uint32_t z;
};

/* One SSA clause of the root tape (level 0 only). Operand references:
 * 0..2 x, y, z; CU_REF_CONST | i constant i; CU_REF_NONE nothing; else
 * 3 + position of the producing clause in wave order. */
struct cu_ssa {
    uint32_t op;
    uint32_t a, b;
    uint32_t orig;  /* index of the clause in the root tape */
};

/* Device counters, zeroed before every frame. */
struct cu_counters {
    unsigned int pool_top;          /* cells allocated behind the root tape */
    unsigned int n[4];              /* list lengths (list l feeds level l) */
    unsigned int overflow;          /* CU_OVF_* */
    unsigned int pad[2];
    unsigned long long tiles[4], filled[4], empty[4], amb[4], culled[4], tape_sum[4];
    unsigned long long points, point_clauses, interval_clauses;
};

struct cu_params {
    mpr__xform xf;
    uint32_t w, h, d;
    int is3d;
    int stats;
    /* tapes */
    uint2 *pool;
    uint32_t pool_cap;              /* cells */
    uint32_t root_cells;            /* the root tape's cells (header included) */
    const float *consts;
    uint32_t nslots, nlive, nchw;   /* slots; live-mask words; choice words */
    /* the root tape as SSA waves */
    const cu_ssa *ssa;
    const uint32_t *o2p;            /* clause index -> SSA position */
    const uint32_t *woff;           /* wave w = positions [woff[w], woff[w+1]) */
    uint32_t nwaves, nclauses, root_ref, root_out;
    float2 *l0_val;                 /* global scratch for level 0, or NULL */
    uint8_t *l0_st;
    uint32_t tiles_x, tiles_y, tiles_z;
    cu_counters *ctr;
    cu_tile *list[4];
    uint32_t cap[4];
    uint32_t *chw;                  /* choice scratch: grid x nchw x 64 */
    /* 2D output: one bit per pixel, rows by sample index j (bottom up) */
    uint8_t *bits;
    uint32_t pitch;
    /* 3D: heightmaps per level (64^3, 16^3, 4^3 columns, pixels), each
     * entry (z index + 1) << 32 | tape of the voxel's tile */
    unsigned long long *hm[4];
    uint32_t hmw[4];
    int want_normals;               /* normals or shading wanted */
    uint16_t *o_depth;              /* tight images, row 0 at the top */
    uint8_t *o_norm;
    uint8_t *o_shade;
    int shade_rgb;
    float light[3];
};

__device__ __forceinline__ mpr_iv cu_civ(float c) { return mpr_iv_norm(mpr_iv_make(c, c)); }

__device__ __forceinline__ void cu_decode(uint2 c, uint32_t &op, uint32_t &fl, uint32_t &o,
                                          uint32_t &a, uint32_t &b) {
    op = c.x & 0xffu;
    fl = (c.x >> 8) & 0xffu;
    o = c.x >> 16;
    a = c.y & 0xffffu;
    b = c.y >> 16;
}

/* Warp-aggregated statistics counter. */
__device__ __forceinline__ void cu_count(unsigned long long *p, unsigned v) {
    unsigned m = __activemask();
    unsigned s = __reduce_add_sync(m, v);
    if ((threadIdx.x & 31) == (unsigned)(__ffs(m) - 1) && s) atomicAdd(p, (unsigned long long)s);
}

__device__ __forceinline__ unsigned long long cu_hm_pack(uint32_t depth, uint32_t tape) {
    return ((unsigned long long)depth << 32) | tape;
}

/* Is a tile with top layer k1 (inclusive) at column (i, j) hidden by what
 * heightmaps 0..lvl already hold? */
__device__ __forceinline__ int cu_hidden(const cu_params &P, int lvl, uint32_t i, uint32_t j,
                                         uint32_t k1) {
    for (int l = 0; l <= lvl; l++) {
        const uint32_t sh = 6 - 2 * l;     /* edges 64, 16, 4, 1 */
        unsigned long long v = P.hm[l][(size_t)(j >> sh) * P.hmw[l] + (i >> sh)];
        if ((uint32_t)(v >> 32) > k1) return 1;
    }
    return 0;
}

/* ---- level 0: a block per root tile, SSA waves ---------------------- */

__device__ __forceinline__ mpr_iv cu_ref_iv(uint32_t r, const float2 *val, const mpr_iv *box,
                                            const float *consts) {
    if (r < 3) return box[r];
    if (r & CU_REF_CONST) {
        if (r == CU_REF_NONE) return mpr_iv_make(0.0f, 0.0f);
        return cu_civ(consts[r & ~CU_REF_CONST]);
    }
    float2 v = val[r - 3];
    return mpr_iv_make(v.x, v.y);
}

__device__ __forceinline__ void cu_mark(uint8_t *st, uint32_t r) {
    if (r >= 3 && !(r & CU_REF_CONST)) st[r - 3] |= 4;
}

/* Should root clause i stay in a tile's tape? (live, and not a decided
 * min/max whose chosen operand already sits in the output slot). */
__device__ __forceinline__ int cu_keep(const cu_params &P, const uint8_t *st, uint32_t i,
                                       uint2 *emit) {
    uint32_t s = st[P.o2p[i]];
    if (!(s & 4)) return 0;
    uint2 c = P.pool[1 + i];
    uint32_t op, fl, o, a, b;
    cu_decode(c, op, fl, o, a, b);
    uint32_t ch = s & 3;
    if ((op == CU_OP_MIN || op == CU_OP_MAX) && ch) {
        uint32_t src = ch == 1 ? a : b;
        uint32_t sc = ch == 1 ? (fl & MPR_ARG_A_CONST) : (fl & MPR_ARG_B_CONST);
        if (!sc && src == o) return 0;
        c.x = CU_OP_COPY | ((sc ? MPR_ARG_A_CONST : 0u) << 8) | (o << 16);
        c.y = src;
    }
    *emit = c;
    return 1;
}

/* Block-wide exclusive scan of v (blockDim.x <= 1024); *total gets the sum. */
__device__ __forceinline__ uint32_t cu_block_scan(uint32_t v, uint32_t *warp_sums, uint32_t *total) {
    const uint32_t lane = threadIdx.x & 31, wid = threadIdx.x >> 5, nw = (blockDim.x + 31) >> 5;
    uint32_t x = v;
    for (int o = 1; o < 32; o <<= 1) {
        uint32_t y = __shfl_up_sync(0xffffffffu, x, o);
        if (lane >= (uint32_t)o) x += y;
    }
    if (lane == 31) warp_sums[wid] = x;
    __syncthreads();
    if (threadIdx.x == 0) {
        uint32_t acc = 0;
        for (uint32_t w = 0; w < nw; w++) { uint32_t t = warp_sums[w]; warp_sums[w] = acc; acc += t; }
        warp_sums[32] = acc;
    }
    __syncthreads();
    *total = warp_sums[32];
    return warp_sums[wid] + x - v;
}

template <int S>
__global__ void __launch_bounds__(256) cu_k_root(const __grid_constant__ cu_params P) {
    extern __shared__ __align__(16) unsigned char cu_smem[];
    __shared__ mpr_iv s_box[3];
    __shared__ uint32_t s_sums[33];
    __shared__ uint32_t s_go, s_base;
    const uint32_t n = P.nclauses;
    float2 *val;
    uint8_t *st;
    if (P.l0_val) {
        val = P.l0_val + (size_t)blockIdx.x * n;
        st = P.l0_st + (size_t)blockIdx.x * n;
    } else {
        val = (float2 *)cu_smem;
        st = (uint8_t *)(val + n);
    }
    const uint32_t per = P.tiles_x * P.tiles_y, ntiles = per * P.tiles_z;
    for (uint32_t t = blockIdx.x; t < ntiles; t += gridDim.x) {
        /* Nearest layer of root tiles first, so their heightmap entries
         * cull the farther ones scheduled later. */
        const uint32_t tz = P.tiles_z - 1 - t / per, r = t % per;
        const uint32_t tx = r % P.tiles_x, ty = r / P.tiles_x;
        const uint32_t i0 = tx * 64, j0 = ty * 64, k0 = tz * 64;
        const uint32_t i1 = min(i0 + 64, P.w) - 1, j1 = min(j0 + 64, P.h) - 1;
        const uint32_t k1 = P.is3d ? min(k0 + 64, P.d) - 1 : 0;
        __syncthreads();        /* the previous tile is done with shared memory */
        if (threadIdx.x == 0) {
            uint32_t go = 1;
            if (P.is3d && cu_hidden(P, 0, i0, j0, k1)) {
                go = 0;
                if (P.stats) atomicAdd(&P.ctr->culled[0], 1ull);
            } else {
                mpr_iv b[3];
                mpr__box(&P.xf, !P.is3d, i0, i1, j0, j1, k0, k1, b);
                for (int a = 0; a < 3; a++) s_box[a] = mpr_iv_norm(b[a]);
            }
            s_go = go;
        }
        __syncthreads();
        if (!s_go) continue;
        for (uint32_t w = 0; w < P.nwaves; w++) {
            const uint32_t e = P.woff[w + 1];
            for (uint32_t p = P.woff[w] + threadIdx.x; p < e; p += blockDim.x) {
                const cu_ssa s = P.ssa[p];
                mpr_iv a = cu_ref_iv(s.a, val, s_box, P.consts);
                mpr_iv b = cu_ref_iv(s.b, val, s_box, P.consts);
                int ch = 0;
                mpr_iv v = mpr__iv_op((int)s.op, a, b, S, &ch);
                val[p] = make_float2(v.lo, v.hi);
                st[p] = (uint8_t)ch;
            }
            __syncthreads();
        }
        const mpr_iv res = cu_ref_iv(P.root_ref, val, s_box, P.consts);
        const int cls = res.hi < 0.0f ? -1 : (res.lo >= 0.0f ? 1 : 0);
        if (threadIdx.x == 0 && P.stats) {
            atomicAdd(&P.ctr->tiles[0], 1ull);
            atomicAdd(&P.ctr->tape_sum[0], (unsigned long long)n);
            atomicAdd(&P.ctr->interval_clauses, (unsigned long long)n);
            atomicAdd(cls < 0 ? &P.ctr->filled[0] : cls > 0 ? &P.ctr->empty[0] : &P.ctr->amb[0], 1ull);
        }
        if (!P.is3d && cls != 0) {
            /* 64 rows of 64 pixels: one aligned 8-byte word per row. */
            if (threadIdx.x < 64)
                *(unsigned long long *)(P.bits + (size_t)(j0 + threadIdx.x) * P.pitch + tx * 8) =
                    cls < 0 ? ~0ull : 0ull;
            continue;
        }
        if (cls > 0) continue;
        if (cls < 0 && !P.want_normals) {
            if (threadIdx.x == 0)
                atomicMax(&P.hm[0][(size_t)ty * P.hmw[0] + tx], cu_hm_pack(k1 + 1, 0));
            continue;
        }
        /* Live clauses, last wave first. */
        if (threadIdx.x == 0) cu_mark(st, P.root_ref);
        __syncthreads();
        for (int w = (int)P.nwaves - 1; w >= 0; w--) {
            const uint32_t e = P.woff[w + 1];
            for (uint32_t p = P.woff[w] + threadIdx.x; p < e; p += blockDim.x) {
                const uint32_t s = st[p];
                if (!(s & 4)) continue;
                const cu_ssa c = P.ssa[p];
                if ((s & 3) != 2) cu_mark(st, c.a);
                if ((s & 3) != 1) cu_mark(st, c.b);
            }
            __syncthreads();
        }
        /* Compaction in root order: each thread a contiguous chunk. */
        const uint32_t chunk = (n + blockDim.x - 1) / blockDim.x;
        const uint32_t c0 = min(n, threadIdx.x * chunk), c1 = min(n, c0 + chunk);
        uint32_t cnt = 0;
        uint2 tmp;
        for (uint32_t i = c0; i < c1; i++) cnt += cu_keep(P, st, i, &tmp);
        uint32_t total;
        uint32_t pos = cu_block_scan(cnt, s_sums, &total);
        if (threadIdx.x == 0) {
            const uint32_t need = total + 1;
            uint32_t base = P.root_cells + atomicAdd(&P.ctr->pool_top, need);
            if ((unsigned long long)base + need > P.pool_cap) {
                atomicOr(&P.ctr->overflow, CU_OVF_POOL);
                base = 0xffffffffu;
            }
            s_base = base;
        }
        __syncthreads();
        const uint32_t base = s_base;
        if (base == 0xffffffffu) continue;
        for (uint32_t i = c0; i < c1; i++) {
            uint2 c;
            if (cu_keep(P, st, i, &c)) P.pool[base + 1 + pos++] = c;
        }
        if (threadIdx.x == 0) {
            P.pool[base] = make_uint2(total, P.root_out);
            if (cls < 0) {
                atomicMax(&P.hm[0][(size_t)ty * P.hmw[0] + tx], cu_hm_pack(k1 + 1, base));
            } else {
                const uint32_t idx = atomicAdd(&P.ctr->n[1], 1u);
                if (idx < P.cap[1]) {
                    cu_tile e;
                    e.tape = base; e.xy = tx | (ty << 16); e.z = tz;
                    P.list[1][idx] = e;
                } else {
                    atomicOr(&P.ctr->overflow, CU_OVF_LIST);
                }
            }
        }
    }
}

/* ---- lower interval levels: 64 threads, one child each -------------- */

__device__ __forceinline__ int cu_bit(const uint32_t *live, uint32_t s) {
    return (live[(s >> 5) * 64] >> (s & 31)) & 1u;
}
__device__ __forceinline__ void cu_set(uint32_t *live, uint32_t s) {
    live[(s >> 5) * 64] |= 1u << (s & 31);
}
__device__ __forceinline__ void cu_clr(uint32_t *live, uint32_t s) {
    live[(s >> 5) * 64] &= ~(1u << (s & 31));
}

/* Backward walk over a tape with this thread's choices: counts (EMIT
 * false) or writes (EMIT true, `total` from the counting pass) the clauses
 * of the shortened tape. `live` is this thread's column of the live-slot
 * mask, `chw` its column of the choice words, `nmm` the number of min/max
 * clauses the forward pass saw. */
template <bool EMIT>
__device__ uint32_t cu_shorten(const cu_params &P, const uint2 *c, uint32_t n, uint32_t out,
                               uint32_t nmm, const uint32_t *chw, uint32_t *live, uint2 *dst,
                               uint32_t total) {
    for (uint32_t w = 0; w < P.nlive; w++) live[w * 64] = 0;
    if (!(out & CU_OUT_CONST)) cu_set(live, out);
    uint32_t k = nmm, cur = 0xffffffffu, word = 0, cnt = 0;
    for (uint32_t i = n; i-- > 0;) {
        const uint2 cl = c[i];
        uint32_t op, fl, o, a, b;
        cu_decode(cl, op, fl, o, a, b);
        uint32_t ch = 0;
        if (op == CU_OP_MIN || op == CU_OP_MAX) {
            k--;
            if ((k >> 4) != cur) { cur = k >> 4; word = chw[cur * 64]; }
            ch = (word >> (2 * (k & 15))) & 3u;
        }
        if (!cu_bit(live, o)) continue;
        cu_clr(live, o);
        if (ch) {
            const uint32_t src = ch == 1 ? a : b;
            const uint32_t sc = ch == 1 ? (fl & MPR_ARG_A_CONST) : (fl & MPR_ARG_B_CONST);
            if (!sc) {
                cu_set(live, src);
                if (src == o) continue;    /* the operand already holds the result */
            }
            if (EMIT)
                dst[total - 1 - cnt] = make_uint2(CU_OP_COPY | ((sc ? MPR_ARG_A_CONST : 0u) << 8) | (o << 16), src);
            cnt++;
        } else {
            if (!(fl & MPR_ARG_A_CONST)) cu_set(live, a);
            if (op >= 40 && !(fl & MPR_ARG_B_CONST)) cu_set(live, b);
            if (EMIT) dst[total - 1 - cnt] = cl;
            cnt++;
        }
    }
    return cnt;
}

template <int S>
__global__ void __launch_bounds__(64) cu_k_tiles(const __grid_constant__ cu_params P, int level) {
    extern __shared__ __align__(16) unsigned char cu_smem[];
    float2 *sv = (float2 *)cu_smem;                         /* [nslots][64] */
    uint32_t *live = (uint32_t *)(sv + (size_t)P.nslots * 64) + threadIdx.x;
    const uint32_t tid = threadIdx.x;
    uint32_t *chw = P.chw + (size_t)blockIdx.x * P.nchw * 64 + tid;
    const uint32_t nitems = min(P.ctr->n[level], P.cap[level]);
    const int is3d = P.is3d;
    const uint32_t psz = (is3d && level == 2) ? 16 : 64;
    const uint32_t csz = is3d ? psz / 4 : 8;
    const uint32_t cx = is3d ? (tid & 3) : (tid & 7);
    const uint32_t cy = is3d ? ((tid >> 2) & 3) : (tid >> 3);
    const uint32_t cz = is3d ? (tid >> 4) : 0;
    for (uint32_t it = blockIdx.x; it < nitems; it += gridDim.x) {
        const cu_tile e = P.list[level][it];
        const uint32_t i0 = (e.xy & 0xffffu) * psz + cx * csz;
        const uint32_t j0 = (e.xy >> 16) * psz + cy * csz;
        const uint32_t k0 = e.z * psz + cz * csz;
        if (i0 >= P.w || j0 >= P.h || (is3d && k0 >= P.d)) continue;
        const uint32_t i1 = min(i0 + csz, P.w) - 1, j1 = min(j0 + csz, P.h) - 1;
        const uint32_t k1 = is3d ? min(k0 + csz, P.d) - 1 : 0;
        if (is3d && cu_hidden(P, level, i0, j0, k1)) {
            if (P.stats) cu_count(&P.ctr->culled[level], 1);
            continue;
        }
        const uint2 hd = P.pool[e.tape];
        const uint32_t n = hd.x, out = hd.y;
        const uint2 *c = P.pool + e.tape + 1;
        {
            mpr_iv b[3];
            mpr__box(&P.xf, !is3d, i0, i1, j0, j1, k0, k1, b);
            for (int a = 0; a < 3; a++) {
                mpr_iv v = mpr_iv_norm(b[a]);
                sv[a * 64 + tid] = make_float2(v.lo, v.hi);
            }
        }
        uint32_t k = 0, word = 0;
        uint2 next = n ? c[0] : make_uint2(0, 0);
        for (uint32_t i = 0; i < n; i++) {
            uint32_t op, fl, o, a, b;
            cu_decode(next, op, fl, o, a, b);
            if (i + 1 < n) next = c[i + 1];     /* the next clause's load overlaps this op */
            mpr_iv va, vb;
            if (fl & MPR_ARG_A_CONST) va = cu_civ(P.consts[a]);
            else { float2 x = sv[a * 64 + tid]; va = mpr_iv_make(x.x, x.y); }
            if (fl & MPR_ARG_B_CONST) vb = cu_civ(P.consts[b]);
            else { float2 y = sv[b * 64 + tid]; vb = mpr_iv_make(y.x, y.y); }
            int ch = 0;
            mpr_iv r = mpr__iv_op((int)op, va, vb, S, &ch);
            sv[o * 64 + tid] = make_float2(r.lo, r.hi);
            if (op == CU_OP_MIN || op == CU_OP_MAX) {
                word |= (uint32_t)ch << (2 * (k & 15));
                if ((k & 15) == 15) { chw[(k >> 4) * 64] = word; word = 0; }
                k++;
            }
        }
        if (k & 15) chw[(k >> 4) * 64] = word;
        mpr_iv res;
        if (out & CU_OUT_CONST) res = cu_civ(P.consts[out & ~CU_OUT_CONST]);
        else { float2 v = sv[out * 64 + tid]; res = mpr_iv_make(v.x, v.y); }
        const int cls = res.hi < 0.0f ? -1 : (res.lo >= 0.0f ? 1 : 0);
        if (P.stats) {
            cu_count(&P.ctr->tiles[level], 1);
            cu_count(&P.ctr->tape_sum[level], n);
            cu_count(&P.ctr->interval_clauses, n);
            cu_count(&P.ctr->filled[level], cls < 0);
            cu_count(&P.ctr->empty[level], cls > 0);
            cu_count(&P.ctr->amb[level], cls == 0);
        }
        if (!is3d && cls != 0) {
            const uint8_t v = cls < 0 ? 0xffu : 0u;
            uint8_t *row = P.bits + (size_t)j0 * P.pitch + (i0 >> 3);
            for (int r = 0; r < 8; r++) row[(size_t)r * P.pitch] = v;
            continue;
        }
        if (cls > 0) continue;
        if (cls < 0) {
            atomicMax(&P.hm[level][(size_t)(j0 / csz) * P.hmw[level] + i0 / csz], cu_hm_pack(k1 + 1, e.tape));
            continue;
        }
        /* Ambiguous: shorten, unless that saves too little to be worth the
         * pool space. */
        const uint32_t cnt = cu_shorten<false>(P, c, n, out, k, chw, live, NULL, 0);
        uint32_t tape = e.tape;
        if (cnt * 16 < n * 15) {
            const uint32_t need = cnt + 1;
            const uint32_t base = P.root_cells + atomicAdd(&P.ctr->pool_top, need);
            if ((unsigned long long)base + need > P.pool_cap) {
                atomicOr(&P.ctr->overflow, CU_OVF_POOL);
                continue;
            }
            cu_shorten<true>(P, c, n, out, k, chw, live, P.pool + base + 1, cnt);
            P.pool[base] = make_uint2(cnt, out);
            tape = base;
        }
        const uint32_t idx = atomicAdd(&P.ctr->n[level + 1], 1u);
        if (idx < P.cap[level + 1]) {
            cu_tile ne;
            ne.tape = tape;
            ne.xy = (i0 / csz) | ((j0 / csz) << 16);
            ne.z = k0 / csz;
            P.list[level + 1][idx] = ne;
        } else {
            atomicOr(&P.ctr->overflow, CU_OVF_LIST);
        }
    }
}

/* ---- points: 64 threads, one pixel or voxel each --------------------- */

__device__ __forceinline__ float cu_walk_point(const cu_params &P, const uint2 *c, uint32_t n,
                                               uint32_t out, float *sp, uint32_t stride) {
    uint2 next = n ? c[0] : make_uint2(0, 0);
    for (uint32_t i = 0; i < n; i++) {
        uint32_t op, fl, o, a, b;
        cu_decode(next, op, fl, o, a, b);
        if (i + 1 < n) next = c[i + 1];
        float x, y;
        if (fl & MPR_ARG_A_CONST) x = P.consts[a]; else x = sp[a * stride];
        if (fl & MPR_ARG_B_CONST) y = P.consts[b]; else y = sp[b * stride];
        sp[o * stride] = mpr__pt_op((int)op, x, y);
    }
    return (out & CU_OUT_CONST) ? P.consts[out & ~CU_OUT_CONST] : sp[out * stride];
}

__device__ __forceinline__ void cu_point(const cu_params &P, uint32_t i, uint32_t j, uint32_t k,
                                         float *p) {
    const double sz = P.is3d ? mpr__world(&P.xf, 2, k) : P.xf.z2d;
    mpr__point(&P.xf, mpr__world(&P.xf, 0, i), mpr__world(&P.xf, 1, j), sz, p);
}

__global__ void __launch_bounds__(64) cu_k_points(const __grid_constant__ cu_params P, int level) {
    extern __shared__ __align__(16) unsigned char cu_smem[];
    float *sp = (float *)cu_smem + threadIdx.x;               /* [nslots][64] */
    __shared__ int s_col[16];
    const uint32_t tid = threadIdx.x;
    const uint32_t nitems = min(P.ctr->n[level], P.cap[level]);
    const int is3d = P.is3d;
    for (uint32_t it = blockIdx.x; it < nitems; it += gridDim.x) {
        const cu_tile e = P.list[level][it];
        uint32_t i, j, k = 0;
        if (is3d) {
            i = (e.xy & 0xffffu) * 4 + (tid & 3);
            j = (e.xy >> 16) * 4 + ((tid >> 2) & 3);
            k = e.z * 4 + (tid >> 4);
        } else {
            i = (e.xy & 0xffffu) * 8 + (tid & 7);
            j = (e.xy >> 16) * 8 + (tid >> 3);
        }
        int active = i < P.w && j < P.h && (!is3d || k < P.d);
        if (active && is3d && cu_hidden(P, 3, i, j, k)) active = 0;
        const uint2 hd = P.pool[e.tape];
        float f = 1.0f;
        if (active) {
            float p[3];
            cu_point(P, i, j, k, p);
            sp[0] = p[0]; sp[64] = p[1]; sp[128] = p[2];
            f = cu_walk_point(P, P.pool + e.tape + 1, hd.x, hd.y, sp, 64);
        }
        if (P.stats) {
            cu_count(&P.ctr->points, active);
            cu_count(&P.ctr->point_clauses, active ? hd.x : 0);
        }
        const int in = active && f < 0.0f;
        if (!is3d) {
            /* Warp w holds rows 4w..4w+3 of the 8x8 block, 8 lanes a row. */
            const uint32_t m = __ballot_sync(0xffffffffu, in);
            const uint32_t lane = tid & 31;
            if (lane < 4) {
                const uint32_t row = (tid >> 5) * 4 + lane;
                P.bits[(size_t)((e.xy >> 16) * 8 + row) * P.pitch + (e.xy & 0xffffu)] =
                    (uint8_t)(m >> (8 * lane));
            }
            continue;
        }
        __syncthreads();
        if (tid < 16) s_col[tid] = -1;
        __syncthreads();
        if (in) atomicMax(&s_col[tid & 15], (int)k);
        __syncthreads();
        if (tid < 16 && s_col[tid] >= 0 && i < P.w && j < P.h)
            atomicMax(&P.hm[3][(size_t)j * P.w + i], cu_hm_pack((uint32_t)s_col[tid] + 1, e.tape));
    }
}

/* ---- brute force: every sample runs the whole tape ------------------- */

/* 2D: blocks of 32x4 pixels. */
__global__ void __launch_bounds__(128) cu_k_brute2d(const __grid_constant__ cu_params P) {
    extern __shared__ __align__(16) unsigned char cu_smem[];
    float *sp = (float *)cu_smem + threadIdx.x;               /* [nslots][128] */
    const uint32_t lane = threadIdx.x & 31, wid = threadIdx.x >> 5;
    const uint32_t i = blockIdx.x * 32 + lane, j = blockIdx.y * 4 + wid;
    const int active = i < P.w && j < P.h;
    float f = 1.0f;
    const uint2 hd = P.pool[0];
    if (active) {
        float p[3];
        cu_point(P, i, j, 0, p);
        sp[0] = p[0]; sp[128] = p[1]; sp[256] = p[2];
        f = cu_walk_point(P, P.pool + 1, hd.x, hd.y, sp, 128);
    }
    if (P.stats) {
        cu_count(&P.ctr->points, active);
        cu_count(&P.ctr->point_clauses, active ? hd.x : 0);
    }
    const uint32_t m = __ballot_sync(0xffffffffu, active && f < 0.0f);
    if (lane == 0) *(uint32_t *)(P.bits + (size_t)j * P.pitch + blockIdx.x * 4) = m;
}

/* 3D: a thread per pixel marches from the nearest layer down to the first
 * filled voxel. */
__global__ void __launch_bounds__(128) cu_k_brute3d(const __grid_constant__ cu_params P) {
    extern __shared__ __align__(16) unsigned char cu_smem[];
    float *sp = (float *)cu_smem + threadIdx.x;
    const uint32_t i = blockIdx.x * 32 + (threadIdx.x & 31), j = blockIdx.y * 4 + (threadIdx.x >> 5);
    if (i >= P.w || j >= P.h) return;
    const uint2 hd = P.pool[0];
    uint32_t evals = 0, depth = 0;
    for (uint32_t k = P.d; k-- > 0;) {
        float p[3];
        cu_point(P, i, j, k, p);
        sp[0] = p[0]; sp[128] = p[1]; sp[256] = p[2];
        const float f = cu_walk_point(P, P.pool + 1, hd.x, hd.y, sp, 128);
        evals++;
        if (f < 0.0f) { depth = k + 1; break; }
    }
    P.hm[3][(size_t)j * P.w + i] = cu_hm_pack(depth, 0);
    if (P.stats) {
        atomicAdd(&P.ctr->points, (unsigned long long)evals);
        atomicAdd(&P.ctr->point_clauses, (unsigned long long)evals * hd.x);
    }
}

/* ---- 3D output: depth, normals, shading ------------------------------ */

/* Blocks of 8x4 pixels (one warp), so the pixels of a warp mostly share
 * the tapes of a few 4x4 columns. */
__global__ void __launch_bounds__(32) cu_k_merge(const __grid_constant__ cu_params P) {
    extern __shared__ __align__(16) unsigned char cu_smem[];
    float4 *sd = (float4 *)cu_smem + threadIdx.x;            /* [nslots][32] */
    const uint32_t i = blockIdx.x * 8 + (threadIdx.x & 7), j = blockIdx.y * 4 + (threadIdx.x >> 3);
    if (i >= P.w || j >= P.h) return;
    unsigned long long h = P.hm[3][(size_t)j * P.w + i];
    for (int l = 0; l < 3; l++) {
        const uint32_t sh = 6 - 2 * l;
        unsigned long long v = P.hm[l][(size_t)(j >> sh) * P.hmw[l] + (i >> sh)];
        h = v > h ? v : h;
    }
    const uint32_t depth = (uint32_t)(h >> 32), tape = (uint32_t)h;
    const size_t px = (size_t)(P.h - 1 - j) * P.w + i;
    if (P.o_depth) P.o_depth[px] = (uint16_t)depth;
    if (!P.want_normals) return;
    float n[3] = {0.0f, 0.0f, 1.0f};
    if (depth) {
        const uint32_t k = depth - 1;
        const double sx = mpr__world(&P.xf, 0, i), sy = mpr__world(&P.xf, 1, j);
        const double sz3 = mpr__world(&P.xf, 2, k);
        float p[3], J[9];
        mpr__point(&P.xf, sx, sy, sz3, p);
        mpr__jacobian(&P.xf, sx, sy, sz3, J);
        /* Seeds d(model)/d(world): the gradient comes out in world
         * (screen-aligned) coordinates, J^T grad. */
        sd[0] = make_float4(p[0], J[0], J[1], J[2]);
        sd[32] = make_float4(p[1], J[3], J[4], J[5]);
        sd[64] = make_float4(p[2], J[6], J[7], J[8]);
        const uint2 hd = P.pool[tape];
        const uint2 *c = P.pool + tape + 1;
        mpr_dv g;
        for (uint32_t q = 0; q < hd.x; q++) {
            uint32_t op, fl, o, a, b;
            cu_decode(c[q], op, fl, o, a, b);
            mpr_dv va, vb;
            if (fl & MPR_ARG_A_CONST) va = mpr__dv(P.consts[a], 0.0f, 0.0f, 0.0f);
            else { float4 t = sd[a * 32]; va = mpr__dv(t.x, t.y, t.z, t.w); }
            if (fl & MPR_ARG_B_CONST) vb = mpr__dv(P.consts[b], 0.0f, 0.0f, 0.0f);
            else { float4 t = sd[b * 32]; vb = mpr__dv(t.x, t.y, t.z, t.w); }
            mpr_dv r = mpr__dv_op((int)op, va, vb);
            sd[o * 32] = make_float4(r.v, r.dx, r.dy, r.dz);
        }
        if (hd.y & CU_OUT_CONST) g = mpr__dv(P.consts[hd.y & ~CU_OUT_CONST], 0.0f, 0.0f, 0.0f);
        else { float4 t = sd[hd.y * 32]; g = mpr__dv(t.x, t.y, t.z, t.w); }
        mpr__normal(g.dx, g.dy, g.dz, n);
    }
    if (P.o_norm) {
        uint8_t *q = P.o_norm + 3 * px;
        for (int c = 0; c < 3; c++)
            q[c] = depth ? (uint8_t)((n[c] + 1.0f) * 0.5f * 255.0f + 0.5f) : 0;
    }
    if (P.o_shade) {
        const uint8_t g = depth ? (uint8_t)(mpr__shade(n, P.light) * 255.0f + 0.5f) : 0;
        if (P.shade_rgb) { uint8_t *q = P.o_shade + 3 * px; q[0] = q[1] = q[2] = g; }
        else P.o_shade[px] = g;
    }
}
