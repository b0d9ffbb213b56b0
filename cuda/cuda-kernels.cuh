/*
 * cuda-kernels.cuh - the device side of the CUDA backend (included once, by
 * cuda-backend.cu). Op semantics come from mpr-math.h; sample positions
 * from mpr-sample.h. Nothing here re-implements an op.
 *
 * DEVICE TAPE FORMAT. The pool is an array of 8-byte cells (uint2). A tape
 * is one header cell followed by its clauses:
 *
 *   header   x: number of clauses      y: bits 0..15 result (slot or
 *                                         constant index), 16..30 slots used,
 *                                         bit 31 result is a constant
 *   clause   x: bits 0..7 op, 8..15 flags (MPR_ARG_*), 16..31 out slot
 *            y: bits 0..15 a, 16..31 b (slot or constant index; b = 0 for
 *               unary ops)
 *
 * A tape is named by the pool offset of its header. The root tape sits at
 * offset 0; shortened tapes are bump-allocated behind it. A shortened tape
 * is a subset of the root's clauses in the root's order (decided min/max
 * turned into COPY, or dropped); tapes written from wave tapes renumber the
 * slots they use densely (x, y, z stay 0..2), tapes written by the
 * per-thread levels keep their parent's numbering. Per-thread kernels size
 * their slot arrays by a bound from the previous frame; a tape above it
 * flags the frame, which is rendered again with a larger bound.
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


#define MPR__CU_REF_CONST 0x80000000u
#define MPR__CU_REF_NONE 0xffffffffu
#define MPR__CU_OUT_CONST 0x80000000u
/* Header y: result (bits 0..15), slots the tape uses (16..30), constant (31). */
#define MPR__CU_HOUT(y) ((y) & 0xffffu)
#define MPR__CU_HNS(y) (((y) >> 16) & 0x7fffu)
#define MPR__CU_HCONST(y) ((y) >> 31)

#define MPR__CU_OVF_POOL 1u
#define MPR__CU_OVF_LIST 2u
#define MPR__CU_OVF_SLOTS 4u      /* a tape uses more slots than this frame's bound */

/* Tile-list entry: tape offset and the tile's position in units of its
 * own edge. */
struct mpr__cu_tile {
    uint32_t tape;
    uint32_t xy;    /* x | y << 16 */
    uint32_t z;
    uint32_t wtape; /* wave tape (list 4 only) */
};

/* Device counters, zeroed before every frame. */
struct mpr__cu_counters {
    unsigned int pool_top;          /* cells allocated behind the root tape */
    unsigned int n[5];              /* list lengths (list l feeds level l; 4: warp level) */
    unsigned int overflow;          /* MPR__CU_OVF_* */
    unsigned int max_live;          /* longest live tape of an ambiguous root tile */
    unsigned int max_slots;         /* most slots a renumbered tape uses */
    unsigned long long tiles[4], filled[4], empty[4], amb[4], culled[4], tape_sum[4];
    unsigned long long points, point_clauses, interval_clauses;
};

struct mpr__cu_params {
    mpr__xform xf;
    uint32_t w, h, d;
    int is3d;
    int stats;
    /* tapes */
    uint2 *pool;
    uint32_t pool_cap;              /* cells */
    uint32_t root_cells;            /* cells of the root's two tapes */
    const float *consts;
    uint32_t nslots, nlive, nchw;   /* slot arrays of the per-thread kernels; live-mask
                                       words; choice words */
    uint32_t root_ns;               /* the root tape's slots */
    /* the root tape's wave form; which tiles take the warp-per-child path */
    uint32_t root_w, nclauses, root_out;
    uint32_t wave_min, wave_cap, wave_tiles;
    float2 *l0_val;                 /* global scratch for level 0, or NULL */
    uint8_t *l0_st;
    uint32_t tiles_x, tiles_y, tiles_z;
    mpr__cu_counters *ctr;
    mpr__cu_tile *list[5];               /* 1: long-tape root tiles go to 4 instead */
    uint32_t cap[5];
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

__device__ __forceinline__ mpr__iv mpr__cu_civ(float c) { return mpr__iv_norm(mpr__iv_make(c, c)); }

__device__ __forceinline__ void mpr__cu_decode(uint2 c, uint32_t &op, uint32_t &fl, uint32_t &o,
                                          uint32_t &a, uint32_t &b) {
    op = c.x & 0xffu;
    fl = (c.x >> 8) & 0xffu;
    o = c.x >> 16;
    a = c.y & 0xffffu;
    b = c.y >> 16;
}

/* Warp-aggregated statistics counter. */
__device__ __forceinline__ void mpr__cu_count(unsigned long long *p, unsigned v) {
    unsigned m = __activemask();
    unsigned s = __reduce_add_sync(m, v);
    if ((threadIdx.x & 31) == (unsigned)(__ffs(m) - 1) && s) atomicAdd(p, (unsigned long long)s);
}

__device__ __forceinline__ unsigned long long mpr__cu_hm_pack(uint32_t depth, uint32_t tape) {
    return ((unsigned long long)depth << 32) | tape;
}

/* Is a tile with top layer k1 (inclusive) at column (i, j) hidden by what
 * heightmaps 0..lvl already hold? */
__device__ __forceinline__ int mpr__cu_hidden(const mpr__cu_params &P, int lvl, uint32_t i, uint32_t j,
                                         uint32_t k1) {
    /* All loads first: they are independent, and a loop that returns
     * early would wait for each in turn. */
    unsigned long long v[4] = {0, 0, 0, 0};
#pragma unroll
    for (int l = 0; l < 4; l++) {
        const uint32_t sh = 6 - 2 * l;     /* edges 64, 16, 4, 1 */
        if (l <= lvl) v[l] = __ldcg(&P.hm[l][(size_t)(j >> sh) * P.hmw[l] + (i >> sh)]);
    }
    uint32_t m = 0;
#pragma unroll
    for (int l = 0; l < 4; l++) m = max(m, (uint32_t)(v[l] >> 32));
    return m > k1;
}

/* ---- wave tapes: SSA clauses grouped by DAG depth --------------------
 *
 * WAVE TAPE FORMAT (pool cells):
 *   cell 0      x: K entries       y: result reference
 *   cell 1      x: waves W         y: 0
 *   then        W + 1 wave offsets (u32, two a cell): wave w is entries
 *               [woff[w], woff[w+1])
 *   then        K entries of two cells: {op | choice << 8, root clause},
 *               {a, b}; a decided min/max is op COPY with its choice
 *               (1 a, 2 b) and the chosen reference in a
 *   then        K u32: the entries in root-clause order (entry indices)
 * References: 0..2 x, y, z; MPR__CU_REF_CONST | i constant i; MPR__CU_REF_NONE none;
 * 3 + q entry q. The root tape's wave tape is uploaded; root tiles with
 * long shortened tapes emit one for the warp-per-child level below.
 */

struct mpr__cu_wt {
    const uint32_t *woff, *r2q;
    const uint2 *ent;
    uint32_t K, res, nw;
};

__device__ __forceinline__ mpr__cu_wt mpr__cu_wt_get(const uint2 *pool, uint32_t off) {
    mpr__cu_wt t;
    const uint2 h0 = pool[off], h1 = pool[off + 1];
    t.K = h0.x; t.res = h0.y; t.nw = h1.x;
    t.woff = (const uint32_t *)(pool + off + 2);
    t.ent = pool + off + 2 + (t.nw + 2) / 2;
    t.r2q = (const uint32_t *)(t.ent + 2 * (size_t)t.K);
    return t;
}

/* Cells of a wave tape of K entries and W waves. */
__host__ __device__ __forceinline__ uint32_t mpr__cu_wt_cells(uint32_t K, uint32_t W) {
    return 2 + (W + 2) / 2 + 2 * K + (K + 1) / 2;
}

template <bool WARP> struct mpr__cu_grp {
    static __device__ __forceinline__ uint32_t rank() { return WARP ? (threadIdx.x & 31) : threadIdx.x; }
    static __device__ __forceinline__ uint32_t size() { return WARP ? 32u : blockDim.x; }
    static __device__ __forceinline__ void sync() { if (WARP) __syncwarp(); else __syncthreads(); }
};

__device__ __forceinline__ mpr__iv mpr__cu_ref_iv(uint32_t r, const float2 *val, mpr__iv bx, mpr__iv by,
                                            mpr__iv bz, const float *consts) {
    if (r < 3) return r == 0 ? bx : r == 1 ? by : bz;
    if (r & MPR__CU_REF_CONST) {
        if (r == MPR__CU_REF_NONE) return mpr__iv_make(0.0f, 0.0f);
        return mpr__cu_civ(consts[r & ~MPR__CU_REF_CONST]);
    }
    float2 v = val[r - 3];
    return mpr__iv_make(v.x, v.y);
}

__device__ __forceinline__ void mpr__cu_mark(uint8_t *st, uint32_t r) {
    if (r >= 3 && !(r & MPR__CU_REF_CONST)) st[r - 3] |= 4;
}

/* Interval values of all entries, wave by wave. st[q] gets the choice. */
template <int S, bool WARP>
__device__ __forceinline__ void mpr__cu_w_forward(const mpr__cu_params &P, const mpr__cu_wt &t, mpr__iv bx,
                                             mpr__iv by, mpr__iv bz, float2 *val, uint8_t *st) {
    typedef mpr__cu_grp<WARP> G;
    for (uint32_t w = 0; w < t.nw; w++) {
        const uint32_t e = t.woff[w + 1];
        for (uint32_t q = t.woff[w] + G::rank(); q < e; q += G::size()) {
            const uint2 A = t.ent[2 * q], B = t.ent[2 * q + 1];
            mpr__iv a = mpr__cu_ref_iv(B.x, val, bx, by, bz, P.consts);
            mpr__iv b = mpr__cu_ref_iv(B.y, val, bx, by, bz, P.consts);
            int ch = 0;
            mpr__iv v = mpr__iv_op((int)(A.x & 0xffu), a, b, S, &ch);
            val[q] = make_float2(v.lo, v.hi);
            st[q] = (uint8_t)ch;
        }
        G::sync();
    }
}

/* Marks the live entries (bit 2 of st), last wave first. */
template <bool WARP>
__device__ __forceinline__ void mpr__cu_w_live(const mpr__cu_wt &t, uint8_t *st) {
    typedef mpr__cu_grp<WARP> G;
    if (G::rank() == 0) mpr__cu_mark(st, t.res);
    G::sync();
    for (int w = (int)t.nw - 1; w >= 0; w--) {
        const uint32_t e = t.woff[w + 1];
        for (uint32_t q = t.woff[w] + G::rank(); q < e; q += G::size()) {
            const uint32_t s = st[q];
            if (!(s & 4)) continue;
            const uint2 B = t.ent[2 * q + 1];
            if ((s & 3) != 2) mpr__cu_mark(st, B.x);
            if ((s & 3) != 1 && B.y != MPR__CU_REF_NONE) mpr__cu_mark(st, B.y);
        }
        G::sync();
    }
}

/* The slot-form clause of the r-th entry in root order if it is live, or
 * 0 when it is dead or adds nothing (a decided min/max whose chosen operand
 * already sits in the output slot). ROOT: t is the root's wave tape,
 * whose r-th entry in root order is root clause r with no choice yet, so
 * the clause load need not wait for the entry's. */
template <bool ROOT>
__device__ __forceinline__ int mpr__cu_w_clause(const mpr__cu_params &P, const mpr__cu_wt &t, const uint8_t *st,
                                           uint32_t r, uint2 *emit) {
    uint2 c;
    uint32_t ch0 = 0, s;
    if (ROOT) {
        c = P.pool[1 + r];
        s = st[t.r2q[r]];
        if (!(s & 4)) return 0;
    } else {
        const uint32_t q = t.r2q[r];
        s = st[q];
        if (!(s & 4)) return 0;
        const uint2 A = t.ent[2 * q];
        c = P.pool[1 + A.y];                /* the root clause */
        ch0 = (A.x >> 8) & 3u;
    }
    uint32_t op, fl, o, a, b;
    mpr__cu_decode(c, op, fl, o, a, b);
    const uint32_t ch = ch0 ? ch0 : (s & 3u);
    if (mpr__op_is_choice((int)op) && ch) {
        const uint32_t src = ch == 1 ? a : b;
        const uint32_t sc = ch == 1 ? (fl & MPR__ARG_A_CONST) : (fl & MPR__ARG_B_CONST);
        if (!sc && src == o) return 0;
        c.x = (uint32_t)MPR_OP_COPY | ((sc ? MPR__ARG_A_CONST : 0u) << 8) | (o << 16);
        c.y = src;
    }
    *emit = c;
    return 1;
}

/* Exclusive scan over the group; *total gets the sum. `tmp` holds 33 words
 * (block only). */
template <bool WARP>
__device__ __forceinline__ uint32_t mpr__cu_scan(uint32_t v, uint32_t *tmp, uint32_t *total) {
    const uint32_t lane = threadIdx.x & 31;
    uint32_t x = v;
    for (int o = 1; o < 32; o <<= 1) {
        uint32_t y = __shfl_up_sync(0xffffffffu, x, o);
        if (lane >= (uint32_t)o) x += y;
    }
    if (WARP) {
        *total = __shfl_sync(0xffffffffu, x, 31);
        return x - v;
    }
    const uint32_t wid = threadIdx.x >> 5, nw = (blockDim.x + 31) >> 5;
    if (lane == 31) tmp[wid] = x;
    __syncthreads();
    if (threadIdx.x == 0) {
        uint32_t acc = 0;
        for (uint32_t w = 0; w < nw; w++) { uint32_t t = tmp[w]; tmp[w] = acc; acc += t; }
        tmp[32] = acc;
    }
    __syncthreads();
    *total = tmp[32];
    const uint32_t r = tmp[wid] + x - v;
    __syncthreads();            /* tmp may be reused right away */
    return r;
}

/* Leader's value to the whole group. */
template <bool WARP>
__device__ __forceinline__ uint32_t mpr__cu_bcast(uint32_t v, uint32_t *tmp) {
    if (WARP) return __shfl_sync(0xffffffffu, v, 0);
    if (threadIdx.x == 0) tmp[0] = v;
    __syncthreads();
    v = tmp[0];
    __syncthreads();
    return v;
}

/* Allocates `need` pool cells (leader only); 0xffffffff on overflow. */
__device__ __forceinline__ uint32_t mpr__cu_alloc(const mpr__cu_params &P, uint32_t need) {
    const uint32_t base = P.root_cells + atomicAdd(&P.ctr->pool_top, need);
    if ((unsigned long long)base + need > P.pool_cap) {
        atomicOr(&P.ctr->overflow, MPR__CU_OVF_POOL);
        return 0xffffffffu;
    }
    return base;
}


/* Writes the slot-form tape of the live entries, in root order, with the
 * slots it uses renumbered densely. `used` is group scratch of 3 bytes a
 * root slot. Returns the tape's offset, or 0xffffffff when the pool is
 * full. */
template <bool WARP, bool ROOT>
__device__ uint32_t mpr__cu_w_emit_slots(const mpr__cu_params &P, const mpr__cu_wt &t, const uint8_t *st,
                                    uint8_t *used, uint32_t *tmp) {
    typedef mpr__cu_grp<WARP> G;
    const uint32_t ns = P.root_ns;
    uint16_t *map = (uint16_t *)(used + ((ns + 1) & ~1u));
    const uint32_t out = P.root_out;
    for (uint32_t s = G::rank(); s < ns; s += G::size())
        used[s] = s < 3 || (!MPR__CU_HCONST(out) && s == MPR__CU_HOUT(out));
    G::sync();
    const uint32_t chunk = (t.K + G::size() - 1) / G::size();
    const uint32_t c0 = min(t.K, G::rank() * chunk), c1 = min(t.K, c0 + chunk);
    uint32_t cnt = 0;
    uint2 c;
    for (uint32_t r = c0; r < c1; r++) {
        if (!mpr__cu_w_clause<ROOT>(P, t, st, r, &c)) continue;
        cnt++;
        uint32_t op, fl, o, a, b;
        mpr__cu_decode(c, op, fl, o, a, b);
        used[o] = 1;
        if (!(fl & MPR__ARG_A_CONST)) used[a] = 1;
        if ((mpr__op_arity((int)op) == 2) && !(fl & MPR__ARG_B_CONST)) used[b] = 1;
    }
    uint32_t total;
    uint32_t pos = mpr__cu_scan<WARP>(cnt, tmp, &total);
    G::sync();
    /* Dense numbers for the used slots. */
    const uint32_t sch = (ns + G::size() - 1) / G::size();
    const uint32_t s0 = min(ns, G::rank() * sch), s1 = min(ns, s0 + sch);
    uint32_t u = 0;
    for (uint32_t q = s0; q < s1; q++) u += used[q];
    uint32_t nsn;
    uint32_t m = mpr__cu_scan<WARP>(u, tmp, &nsn);
    for (uint32_t q = s0; q < s1; q++) { map[q] = (uint16_t)m; m += used[q]; }
    uint32_t base = 0;
    if (G::rank() == 0) {
        base = mpr__cu_alloc(P, total + 1);
        atomicMax(&P.ctr->max_slots, nsn);
        if (nsn > P.nslots) atomicOr(&P.ctr->overflow, MPR__CU_OVF_SLOTS);
    }
    base = mpr__cu_bcast<WARP>(base, tmp);
    G::sync();                              /* the map before its use */
    if (base == 0xffffffffu) return base;
    for (uint32_t r = c0; r < c1; r++) {
        if (!mpr__cu_w_clause<ROOT>(P, t, st, r, &c)) continue;
        uint32_t op, fl, o, a, b;
        mpr__cu_decode(c, op, fl, o, a, b);
        o = map[o];
        if (!(fl & MPR__ARG_A_CONST)) a = map[a];
        if (!(mpr__op_arity((int)op) == 2)) b = 0;
        else if (!(fl & MPR__ARG_B_CONST)) b = map[b];
        P.pool[base + 1 + pos++] = make_uint2(op | (fl << 8) | (o << 16), a | (b << 16));
    }
    if (G::rank() == 0) {
        const uint32_t ro = MPR__CU_HCONST(out) ? MPR__CU_HOUT(out) : map[MPR__CU_HOUT(out)];
        P.pool[base] = make_uint2(total, ro | (nsn << 16) | (out & MPR__CU_OUT_CONST));
    }
    return base;
}

/* Block only: writes the wave tape of the live entries. `nps` is scratch
 * for K new positions (the values are dead by now). Returns the offset, or
 * 0xffffffff when the pool is full. */
__device__ uint32_t mpr__cu_w_emit_waves(const mpr__cu_params &P, const mpr__cu_wt &t, const uint8_t *st,
                                    uint32_t *nps, uint32_t *tmp) {
    typedef mpr__cu_grp<false> G;
    const uint32_t chunk = (t.K + G::size() - 1) / G::size();
    const uint32_t c0 = min(t.K, G::rank() * chunk), c1 = min(t.K, c0 + chunk);
    /* New positions in entry (wave) order. */
    uint32_t cnt = 0;
    for (uint32_t q = c0; q < c1; q++) cnt += (st[q] >> 2) & 1u;
    uint32_t KL;
    uint32_t pos = mpr__cu_scan<false>(cnt, tmp, &KL);
    for (uint32_t q = c0; q < c1; q++) { nps[q] = pos; pos += (st[q] >> 2) & 1u; }
    /* Ranks in root order. */
    cnt = 0;
    for (uint32_t r = c0; r < c1; r++) cnt += (st[t.r2q[r]] >> 2) & 1u;
    uint32_t KL2;
    uint32_t rk = mpr__cu_scan<false>(cnt, tmp, &KL2);
    uint32_t base = 0;
    const uint32_t need = mpr__cu_wt_cells(KL, t.nw);
    if (G::rank() == 0) base = mpr__cu_alloc(P, need);
    base = mpr__cu_bcast<false>(base, tmp);      /* also orders nps writes before reads */
    if (base == 0xffffffffu) return base;
    uint32_t *woff = (uint32_t *)(P.pool + base + 2);
    uint2 *ent = P.pool + base + 2 + (t.nw + 2) / 2;
    uint32_t *r2q = (uint32_t *)(ent + 2 * (size_t)KL);
#define MPR__CU_REMAP(r) (((r) >= 3 && !((r) & MPR__CU_REF_CONST)) ? 3 + nps[(r) - 3] : (r))
    for (uint32_t q = c0; q < c1; q++) {
        const uint32_t s = st[q];
        if (!(s & 4)) continue;
        uint2 A = t.ent[2 * q], B = t.ent[2 * q + 1];
        const uint32_t ch = (A.x >> 8) & 3u ? (A.x >> 8) & 3u : (s & 3u);
        const uint32_t op = A.x & 0xffu;
        if (mpr__op_is_choice((int)op) && ch) {
            A.x = (uint32_t)MPR_OP_COPY | (ch << 8);
            B.x = ch == 1 ? B.x : B.y;
            B.y = MPR__CU_REF_NONE;
        }
        B.x = MPR__CU_REMAP(B.x);
        if (B.y != MPR__CU_REF_NONE) B.y = MPR__CU_REMAP(B.y);
        ent[2 * nps[q]] = A;
        ent[2 * nps[q] + 1] = B;
    }
    for (uint32_t r = c0; r < c1; r++) {
        const uint32_t q = t.r2q[r];
        if (st[q] & 4) r2q[rk++] = nps[q];
    }
    for (uint32_t w = G::rank(); w <= t.nw; w += G::size())
        woff[w] = t.woff[w] < t.K ? nps[t.woff[w]] : KL;
    if (G::rank() == 0) P.pool[base] = make_uint2(KL, MPR__CU_REMAP(t.res));
    if (G::rank() == 0) P.pool[base + 1] = make_uint2(t.nw, 0);
#undef MPR__CU_REMAP
    return base;
}

/* ---- level 0: a block per root tile --------------------------------- */

template <int S>
__global__ void __launch_bounds__(1024, 1) mpr__cu_k_root(const __grid_constant__ mpr__cu_params P) {
    extern __shared__ __align__(16) unsigned char mpr__cu_smem[];
    __shared__ mpr__iv s_box[3];
    __shared__ uint32_t s_tmp[33];
    __shared__ uint32_t s_go;
    const mpr__cu_wt t = mpr__cu_wt_get(P.pool, P.root_w);
    const uint32_t n = t.K;
    float2 *val;
    uint8_t *st, *used;
    if (P.l0_val) {
        val = P.l0_val + (size_t)blockIdx.x * n;
        st = P.l0_st + (size_t)blockIdx.x * n;
        used = mpr__cu_smem;
    } else {
        val = (float2 *)mpr__cu_smem;
        st = (uint8_t *)(val + n);
        used = st + ((n + 7) & ~7u);
    }
    const uint32_t per = P.tiles_x * P.tiles_y, ntiles = per * P.tiles_z;
    for (uint32_t tile = blockIdx.x; tile < ntiles; tile += gridDim.x) {
        /* Nearest layer of root tiles first, so their heightmap entries
         * cull the farther ones scheduled later. */
        const uint32_t tz = P.tiles_z - 1 - tile / per, r = tile % per;
        const uint32_t tx = r % P.tiles_x, ty = r / P.tiles_x;
        const uint32_t i0 = tx * 64, j0 = ty * 64, k0 = tz * 64;
        const uint32_t i1 = min(i0 + 64, P.w) - 1, j1 = min(j0 + 64, P.h) - 1;
        const uint32_t k1 = P.is3d ? min(k0 + 64, P.d) - 1 : 0;
        __syncthreads();        /* the previous tile is done with shared memory */
        if (threadIdx.x == 0) {
            uint32_t go = 1;
            if (P.is3d && mpr__cu_hidden(P, 0, i0, j0, k1)) {
                go = 0;
                if (P.stats) atomicAdd(&P.ctr->culled[0], 1ull);
            } else {
                mpr__iv b[3];
                mpr__box(&P.xf, !P.is3d, i0, i1, j0, j1, k0, k1, b);
                for (int a = 0; a < 3; a++) s_box[a] = mpr__iv_norm(b[a]);
            }
            s_go = go;
        }
        __syncthreads();
        if (!s_go) continue;
        const mpr__iv bx = s_box[0], by = s_box[1], bz = s_box[2];
        mpr__cu_w_forward<S, false>(P, t, bx, by, bz, val, st);
        const mpr__iv res = mpr__cu_ref_iv(t.res, val, bx, by, bz, P.consts);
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
                atomicMax(&P.hm[0][(size_t)ty * P.hmw[0] + tx], mpr__cu_hm_pack(k1 + 1, 0));
            continue;
        }
        mpr__cu_w_live<false>(t, st);
        const uint32_t base = mpr__cu_w_emit_slots<false, true>(P, t, st, used, s_tmp);
        if (base == 0xffffffffu) continue;
        if (cls < 0) {
            if (threadIdx.x == 0)
                atomicMax(&P.hm[0][(size_t)ty * P.hmw[0] + tx], mpr__cu_hm_pack(k1 + 1, base));
            continue;
        }
        /* Long tapes go to the warp-per-child level, short ones to the
         * thread-per-child one. */
        uint32_t cnt = 0;
        for (uint32_t q = threadIdx.x; q < n; q += blockDim.x) cnt += (st[q] >> 2) & 1u;
        uint32_t KL;
        mpr__cu_scan<false>(cnt, s_tmp, &KL);
        uint32_t wbase = 0xffffffffu;
        if (KL >= P.wave_min && KL <= P.wave_cap && ntiles <= P.wave_tiles) {
            wbase = mpr__cu_w_emit_waves(P, t, st, (uint32_t *)val, s_tmp);
            if (wbase == 0xffffffffu) continue;
        }
        if (threadIdx.x == 0) {
            atomicMax(&P.ctr->max_live, KL);
            const int wave = wbase != 0xffffffffu;
            const int l = wave ? 4 : 1;
            const uint32_t idx = atomicAdd(&P.ctr->n[l], 1u);
            if (idx < P.cap[l]) {
                mpr__cu_tile e;
                e.tape = base; e.xy = tx | (ty << 16); e.z = tz; e.wtape = wbase;
                P.list[l][idx] = e;
            } else {
                atomicOr(&P.ctr->overflow, MPR__CU_OVF_LIST);
            }
        }
    }
}

/* ---- level 1 for long tapes: a warp per child ----------------------- */

/* Blocks of 4 warps; each warp evaluates one child (8x8 in 2D, 16^3 in
 * 3D) of a tile from list 4 with the tile's wave tape, in shared memory
 * sized for P.wave_cap entries. Outputs as mpr__cu_k_tiles at level 1. */
template <int S>
__global__ void __launch_bounds__(128) mpr__cu_k_wtiles(const __grid_constant__ mpr__cu_params P) {
    extern __shared__ __align__(16) unsigned char mpr__cu_smem[];
    const uint32_t warp = threadIdx.x >> 5, lane = threadIdx.x & 31;
    float2 *val = (float2 *)mpr__cu_smem + (size_t)warp * P.wave_cap;
    uint8_t *st = (uint8_t *)((float2 *)mpr__cu_smem + 4 * (size_t)P.wave_cap) + (size_t)warp * P.wave_cap;
    uint8_t *used = (uint8_t *)((float2 *)mpr__cu_smem + 4 * (size_t)P.wave_cap) + 4 * (size_t)P.wave_cap +
                    (size_t)warp * ((3 * P.root_ns + 8) & ~7u);
    const uint32_t ntile = min(P.ctr->n[4], P.cap[4]);
    const int is3d = P.is3d;
    const uint32_t csz = is3d ? 16 : 8;
    for (uint32_t task = blockIdx.x * 4 + warp; task < ntile * 64; task += gridDim.x * 4) {
        const uint32_t child = task & 63;
        const mpr__cu_tile e = P.list[4][task >> 6];
        const uint32_t cx = is3d ? (child & 3) : (child & 7);
        const uint32_t cy = is3d ? ((child >> 2) & 3) : (child >> 3);
        const uint32_t cz = is3d ? (child >> 4) : 0;
        const uint32_t i0 = (e.xy & 0xffffu) * 64 + cx * csz;
        const uint32_t j0 = (e.xy >> 16) * 64 + cy * csz;
        const uint32_t k0 = e.z * 64 + cz * csz;
        if (i0 >= P.w || j0 >= P.h || (is3d && k0 >= P.d)) continue;
        const uint32_t i1 = min(i0 + csz, P.w) - 1, j1 = min(j0 + csz, P.h) - 1;
        const uint32_t k1 = is3d ? min(k0 + csz, P.d) - 1 : 0;
        if (is3d && mpr__cu_hidden(P, 1, i0, j0, k1)) {
            if (P.stats && lane == 0) atomicAdd(&P.ctr->culled[1], 1ull);
            continue;
        }
        const mpr__cu_wt t = mpr__cu_wt_get(P.pool, e.wtape);
        mpr__iv b[3];
        mpr__box(&P.xf, !is3d, i0, i1, j0, j1, k0, k1, b);
        const mpr__iv bx = mpr__iv_norm(b[0]), by = mpr__iv_norm(b[1]), bz = mpr__iv_norm(b[2]);
        mpr__cu_w_forward<S, true>(P, t, bx, by, bz, val, st);
        const mpr__iv res = mpr__cu_ref_iv(t.res, val, bx, by, bz, P.consts);
        const int cls = res.hi < 0.0f ? -1 : (res.lo >= 0.0f ? 1 : 0);
        const uint32_t n = P.pool[e.tape].x;    /* the slot tape's length, as the stats count it */
        if (P.stats && lane == 0) {
            atomicAdd(&P.ctr->tiles[1], 1ull);
            atomicAdd(&P.ctr->tape_sum[1], (unsigned long long)n);
            atomicAdd(&P.ctr->interval_clauses, (unsigned long long)t.K);
            atomicAdd(cls < 0 ? &P.ctr->filled[1] : cls > 0 ? &P.ctr->empty[1] : &P.ctr->amb[1], 1ull);
        }
        if (!is3d && cls != 0) {
            if (lane < 8) P.bits[(size_t)(j0 + lane) * P.pitch + (i0 >> 3)] = cls < 0 ? 0xffu : 0u;
            continue;
        }
        if (cls > 0) continue;
        if (cls < 0) {
            if (lane == 0)
                atomicMax(&P.hm[1][(size_t)(j0 / csz) * P.hmw[1] + i0 / csz], mpr__cu_hm_pack(k1 + 1, e.tape));
            continue;
        }
        mpr__cu_w_live<true>(t, st);
        const uint32_t base = mpr__cu_w_emit_slots<true, false>(P, t, st, used, NULL);
        if (base == 0xffffffffu) continue;
        if (lane == 0) {
            const uint32_t idx = atomicAdd(&P.ctr->n[2], 1u);
            if (idx < P.cap[2]) {
                mpr__cu_tile ne;
                ne.tape = base;
                ne.xy = (i0 / csz) | ((j0 / csz) << 16);
                ne.z = k0 / csz;
                ne.wtape = 0xffffffffu;
                P.list[2][idx] = ne;
            } else {
                atomicOr(&P.ctr->overflow, MPR__CU_OVF_LIST);
            }
        }
    }
}

/* ---- lower interval levels: 64 threads, one child each -------------- */

__device__ __forceinline__ int mpr__cu_bit(const uint32_t *live, uint32_t s) {
    return (live[(s >> 5) * 64] >> (s & 31)) & 1u;
}
__device__ __forceinline__ void mpr__cu_set(uint32_t *live, uint32_t s) {
    live[(s >> 5) * 64] |= 1u << (s & 31);
}
__device__ __forceinline__ void mpr__cu_clr(uint32_t *live, uint32_t s) {
    live[(s >> 5) * 64] &= ~(1u << (s & 31));
}

/* Backward walk over a tape with this thread's choices: counts (EMIT
 * false) or writes (EMIT true, `total` from the counting pass) the clauses
 * of the shortened tape. `live` is this thread's column of the live-slot
 * mask, `chw` its column of the choice words, `nmm` the number of min/max
 * clauses the forward pass saw. */
template <bool EMIT>
__device__ uint32_t mpr__cu_shorten(const mpr__cu_params &P, const uint2 *c, uint32_t n, uint32_t out,
                               uint32_t nmm, const uint32_t *chw, uint32_t *live, uint2 *dst,
                               uint32_t total) {
    for (uint32_t w = 0; w < P.nlive; w++) live[w * 64] = 0;
    if (!MPR__CU_HCONST(out)) mpr__cu_set(live, MPR__CU_HOUT(out));
    uint32_t k = nmm, cur = 0xffffffffu, word = 0, cnt = 0;
    for (uint32_t i = n; i-- > 0;) {
        const uint2 cl = c[i];
        uint32_t op, fl, o, a, b;
        mpr__cu_decode(cl, op, fl, o, a, b);
        uint32_t ch = 0;
        if (mpr__op_is_choice((int)op)) {
            k--;
            if ((k >> 4) != cur) { cur = k >> 4; word = chw[cur * 64]; }
            ch = (word >> (2 * (k & 15))) & 3u;
        }
        if (!mpr__cu_bit(live, o)) continue;
        mpr__cu_clr(live, o);
        if (ch) {
            const uint32_t src = ch == 1 ? a : b;
            const uint32_t sc = ch == 1 ? (fl & MPR__ARG_A_CONST) : (fl & MPR__ARG_B_CONST);
            if (!sc) {
                mpr__cu_set(live, src);
                if (src == o) continue;    /* the operand already holds the result */
            }
            if (EMIT)
                dst[total - 1 - cnt] = make_uint2((uint32_t)MPR_OP_COPY | ((sc ? MPR__ARG_A_CONST : 0u) << 8) | (o << 16), src);
            cnt++;
        } else {
            if (!(fl & MPR__ARG_A_CONST)) mpr__cu_set(live, a);
            if (mpr__op_arity((int)op) == 2 && !(fl & MPR__ARG_B_CONST)) mpr__cu_set(live, b);
            if (EMIT) dst[total - 1 - cnt] = cl;
            cnt++;
        }
    }
    return cnt;
}

template <int S>
__global__ void __launch_bounds__(64) mpr__cu_k_tiles(const __grid_constant__ mpr__cu_params P, int level) {
    extern __shared__ __align__(16) unsigned char mpr__cu_smem[];
    float2 *sv = (float2 *)mpr__cu_smem;                         /* [nslots][64] */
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
        const mpr__cu_tile e = P.list[level][it];
        const uint32_t i0 = (e.xy & 0xffffu) * psz + cx * csz;
        const uint32_t j0 = (e.xy >> 16) * psz + cy * csz;
        const uint32_t k0 = e.z * psz + cz * csz;
        if (i0 >= P.w || j0 >= P.h || (is3d && k0 >= P.d)) continue;
        const uint32_t i1 = min(i0 + csz, P.w) - 1, j1 = min(j0 + csz, P.h) - 1;
        const uint32_t k1 = is3d ? min(k0 + csz, P.d) - 1 : 0;
        if (is3d && mpr__cu_hidden(P, level, i0, j0, k1)) {
            if (P.stats) mpr__cu_count(&P.ctr->culled[level], 1);
            continue;
        }
        const uint2 hd = P.pool[e.tape];
        const uint32_t n = hd.x, out = hd.y;
        const uint2 *c = P.pool + e.tape + 1;
        /* A tape above this frame's slot bound: the frame is flagged and
         * rendered again; skip it here. */
        if (MPR__CU_HNS(out) > P.nslots) continue;
        {
            mpr__iv b[3];
            mpr__box(&P.xf, !is3d, i0, i1, j0, j1, k0, k1, b);
            for (int a = 0; a < 3; a++) {
                mpr__iv v = mpr__iv_norm(b[a]);
                sv[a * 64 + tid] = make_float2(v.lo, v.hi);
            }
        }
        uint32_t k = 0, word = 0;
        uint2 next = n ? c[0] : make_uint2(0, 0);
        for (uint32_t i = 0; i < n; i++) {
            uint32_t op, fl, o, a, b;
            mpr__cu_decode(next, op, fl, o, a, b);
            if (i + 1 < n) next = c[i + 1];     /* the next clause's load overlaps this op */
            mpr__iv va, vb;
            if (fl & MPR__ARG_A_CONST) va = mpr__cu_civ(P.consts[a]);
            else { float2 x = sv[a * 64 + tid]; va = mpr__iv_make(x.x, x.y); }
            if (fl & MPR__ARG_B_CONST) vb = mpr__cu_civ(P.consts[b]);
            else { float2 y = sv[b * 64 + tid]; vb = mpr__iv_make(y.x, y.y); }
            int ch = 0;
            mpr__iv r = mpr__iv_op((int)op, va, vb, S, &ch);
            sv[o * 64 + tid] = make_float2(r.lo, r.hi);
            if (mpr__op_is_choice((int)op)) {
                word |= (uint32_t)ch << (2 * (k & 15));
                if ((k & 15) == 15) { chw[(k >> 4) * 64] = word; word = 0; }
                k++;
            }
        }
        if (k & 15) chw[(k >> 4) * 64] = word;
        mpr__iv res;
        if (MPR__CU_HCONST(out)) res = mpr__cu_civ(P.consts[MPR__CU_HOUT(out)]);
        else { float2 v = sv[MPR__CU_HOUT(out) * 64 + tid]; res = mpr__iv_make(v.x, v.y); }
        const int cls = res.hi < 0.0f ? -1 : (res.lo >= 0.0f ? 1 : 0);
        if (P.stats) {
            mpr__cu_count(&P.ctr->tiles[level], 1);
            mpr__cu_count(&P.ctr->tape_sum[level], n);
            mpr__cu_count(&P.ctr->interval_clauses, n);
            mpr__cu_count(&P.ctr->filled[level], cls < 0);
            mpr__cu_count(&P.ctr->empty[level], cls > 0);
            mpr__cu_count(&P.ctr->amb[level], cls == 0);
        }
        if (!is3d && cls != 0) {
            const uint8_t v = cls < 0 ? 0xffu : 0u;
            uint8_t *row = P.bits + (size_t)j0 * P.pitch + (i0 >> 3);
            for (int r = 0; r < 8; r++) row[(size_t)r * P.pitch] = v;
            continue;
        }
        if (cls > 0) continue;
        if (cls < 0) {
            atomicMax(&P.hm[level][(size_t)(j0 / csz) * P.hmw[level] + i0 / csz], mpr__cu_hm_pack(k1 + 1, e.tape));
            continue;
        }
        /* Ambiguous: shorten, unless that saves too little to be worth the
         * pool space. */
        const uint32_t cnt = mpr__cu_shorten<false>(P, c, n, out, k, chw, live, NULL, 0);
        uint32_t tape = e.tape;
        if (cnt * 16 < n * 15) {
            const uint32_t need = cnt + 1;
            const uint32_t base = P.root_cells + atomicAdd(&P.ctr->pool_top, need);
            if ((unsigned long long)base + need > P.pool_cap) {
                atomicOr(&P.ctr->overflow, MPR__CU_OVF_POOL);
                continue;
            }
            mpr__cu_shorten<true>(P, c, n, out, k, chw, live, P.pool + base + 1, cnt);
            P.pool[base] = make_uint2(cnt, out);
            tape = base;
        }
        const uint32_t idx = atomicAdd(&P.ctr->n[level + 1], 1u);
        if (idx < P.cap[level + 1]) {
            mpr__cu_tile ne;
            ne.tape = tape;
            ne.xy = (i0 / csz) | ((j0 / csz) << 16);
            ne.z = k0 / csz;
            ne.wtape = 0xffffffffu;
            P.list[level + 1][idx] = ne;
        } else {
            atomicOr(&P.ctr->overflow, MPR__CU_OVF_LIST);
        }
    }
}

/* ---- points: 64 threads, one pixel or voxel each --------------------- */

__device__ __forceinline__ float mpr__cu_walk_point(const mpr__cu_params &P, const uint2 *c, uint32_t n,
                                               uint32_t out, float *sp, uint32_t stride) {
    uint2 next = n ? c[0] : make_uint2(0, 0);
    for (uint32_t i = 0; i < n; i++) {
        uint32_t op, fl, o, a, b;
        mpr__cu_decode(next, op, fl, o, a, b);
        if (i + 1 < n) next = c[i + 1];
        float x, y;
        if (fl & MPR__ARG_A_CONST) x = P.consts[a]; else x = sp[a * stride];
        if (fl & MPR__ARG_B_CONST) y = P.consts[b]; else y = sp[b * stride];
        sp[o * stride] = mpr__pt_op((int)op, x, y);
    }
    return MPR__CU_HCONST(out) ? P.consts[MPR__CU_HOUT(out)] : sp[MPR__CU_HOUT(out) * stride];
}

__device__ __forceinline__ void mpr__cu_point(const mpr__cu_params &P, uint32_t i, uint32_t j, uint32_t k,
                                         float *p) {
    const double sz = P.is3d ? mpr__world(&P.xf, 2, k) : P.xf.z2d;
    mpr__point(&P.xf, mpr__world(&P.xf, 0, i), mpr__world(&P.xf, 1, j), sz, p);
}

__global__ void __launch_bounds__(64) mpr__cu_k_points(const __grid_constant__ mpr__cu_params P, int level) {
    extern __shared__ __align__(16) unsigned char mpr__cu_smem[];
    float *sp = (float *)mpr__cu_smem + threadIdx.x;               /* [nslots][64] */
    __shared__ int s_col[16];
    const uint32_t tid = threadIdx.x;
    const uint32_t nitems = min(P.ctr->n[level], P.cap[level]);
    const int is3d = P.is3d;
    for (uint32_t it = blockIdx.x; it < nitems; it += gridDim.x) {
        const mpr__cu_tile e = P.list[level][it];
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
        if (active && is3d && mpr__cu_hidden(P, 3, i, j, k)) active = 0;
        const uint2 hd = P.pool[e.tape];
        if (MPR__CU_HNS(hd.y) > P.nslots) active = 0;    /* flagged frame: see mpr__cu_k_tiles */
        float f = 1.0f;
        if (active) {
            float p[3];
            mpr__cu_point(P, i, j, k, p);
            sp[0] = p[0]; sp[64] = p[1]; sp[128] = p[2];
            f = mpr__cu_walk_point(P, P.pool + e.tape + 1, hd.x, hd.y, sp, 64);
        }
        if (P.stats) {
            mpr__cu_count(&P.ctr->points, active);
            mpr__cu_count(&P.ctr->point_clauses, active ? hd.x : 0);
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
            atomicMax(&P.hm[3][(size_t)j * P.w + i], mpr__cu_hm_pack((uint32_t)s_col[tid] + 1, e.tape));
    }
}

/* ---- brute force: every sample runs the whole tape ------------------- */

/* 2D: blocks of 32x4 pixels. */
__global__ void __launch_bounds__(128) mpr__cu_k_brute2d(const __grid_constant__ mpr__cu_params P) {
    extern __shared__ __align__(16) unsigned char mpr__cu_smem[];
    float *sp = (float *)mpr__cu_smem + threadIdx.x;               /* [nslots][128] */
    const uint32_t lane = threadIdx.x & 31, wid = threadIdx.x >> 5;
    const uint32_t i = blockIdx.x * 32 + lane, j = blockIdx.y * 4 + wid;
    const int active = i < P.w && j < P.h;
    float f = 1.0f;
    const uint2 hd = P.pool[0];
    if (active) {
        float p[3];
        mpr__cu_point(P, i, j, 0, p);
        sp[0] = p[0]; sp[128] = p[1]; sp[256] = p[2];
        f = mpr__cu_walk_point(P, P.pool + 1, hd.x, hd.y, sp, 128);
    }
    if (P.stats) {
        mpr__cu_count(&P.ctr->points, active);
        mpr__cu_count(&P.ctr->point_clauses, active ? hd.x : 0);
    }
    const uint32_t m = __ballot_sync(0xffffffffu, active && f < 0.0f);
    if (lane == 0) *(uint32_t *)(P.bits + (size_t)j * P.pitch + blockIdx.x * 4) = m;
}

/* 3D: a thread per pixel marches from the nearest layer down to the first
 * filled voxel. */
__global__ void __launch_bounds__(128) mpr__cu_k_brute3d(const __grid_constant__ mpr__cu_params P) {
    extern __shared__ __align__(16) unsigned char mpr__cu_smem[];
    float *sp = (float *)mpr__cu_smem + threadIdx.x;
    const uint32_t i = blockIdx.x * 32 + (threadIdx.x & 31), j = blockIdx.y * 4 + (threadIdx.x >> 5);
    if (i >= P.w || j >= P.h) return;
    const uint2 hd = P.pool[0];
    uint32_t evals = 0, depth = 0;
    for (uint32_t k = P.d; k-- > 0;) {
        float p[3];
        mpr__cu_point(P, i, j, k, p);
        sp[0] = p[0]; sp[128] = p[1]; sp[256] = p[2];
        const float f = mpr__cu_walk_point(P, P.pool + 1, hd.x, hd.y, sp, 128);
        evals++;
        if (f < 0.0f) { depth = k + 1; break; }
    }
    P.hm[3][(size_t)j * P.w + i] = mpr__cu_hm_pack(depth, 0);
    if (P.stats) {
        atomicAdd(&P.ctr->points, (unsigned long long)evals);
        atomicAdd(&P.ctr->point_clauses, (unsigned long long)evals * hd.x);
    }
}

/* ---- 3D output: depth, normals, shading ------------------------------ */

/* Blocks of 8x4 pixels (one warp), so the pixels of a warp mostly share
 * the tapes of a few 4x4 columns. */
__global__ void __launch_bounds__(32) mpr__cu_k_merge(const __grid_constant__ mpr__cu_params P) {
    extern __shared__ __align__(16) unsigned char mpr__cu_smem[];
    float4 *sd = (float4 *)mpr__cu_smem + threadIdx.x;            /* [nslots][32] */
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
        mpr__dv g;
        const uint32_t nq = MPR__CU_HNS(hd.y) > P.nslots ? 0 : hd.x;  /* flagged frame */
        for (uint32_t q = 0; q < nq; q++) {
            uint32_t op, fl, o, a, b;
            mpr__cu_decode(c[q], op, fl, o, a, b);
            mpr__dv va, vb;
            if (fl & MPR__ARG_A_CONST) va = mpr__dv_make(P.consts[a], 0.0f, 0.0f, 0.0f);
            else { float4 t = sd[a * 32]; va = mpr__dv_make(t.x, t.y, t.z, t.w); }
            if (fl & MPR__ARG_B_CONST) vb = mpr__dv_make(P.consts[b], 0.0f, 0.0f, 0.0f);
            else { float4 t = sd[b * 32]; vb = mpr__dv_make(t.x, t.y, t.z, t.w); }
            mpr__dv r = mpr__dv_op((int)op, va, vb);
            sd[o * 32] = make_float4(r.v, r.dx, r.dy, r.dz);
        }
        if (nq != hd.x) g = mpr__dv_make(0.0f, 0.0f, 0.0f, 0.0f);
        else if (MPR__CU_HCONST(hd.y)) g = mpr__dv_make(P.consts[MPR__CU_HOUT(hd.y)], 0.0f, 0.0f, 0.0f);
        else { float4 t = sd[MPR__CU_HOUT(hd.y) * 32]; g = mpr__dv_make(t.x, t.y, t.z, t.w); }
        mpr__normal(g.dx, g.dy, g.dz, n);
    }
    if (P.o_norm) {
        uint8_t *q = P.o_norm + 3 * px;
        for (int c = 0; c < 3; c++)
            q[c] = depth ? mpr__normal_byte(n[c]) : 0;
    }
    if (P.o_shade) {
        const uint8_t g = depth ? mpr__shade_byte(n, P.light) : 0;
        if (P.shade_rgb) { uint8_t *q = P.o_shade + 3 * px; q[0] = q[1] = q[2] = g; }
        else P.o_shade[px] = g;
    }
}
