/*
 * gp-space.inc - the kernels for one real type (gp-kernels.inc) and one
 * memory space of their slot arrays: MPR__GS is MPR__L (group memory, the
 * fast path) or MPR__G (device memory: scratch columns in the arena, for
 * tapes whose slots do not fit group memory). No include guard.
 *
 * Kernel names: mpr__gp_k_<kind>_<real><space>, real f or d, space l or g
 * (e.g. mpr__gp_k_root_s_fl: root level, sound rules, float, group memory).
 */

#define MPR__GSN(x) MPR__GP_XCAT4(mpr__gp_, x, MPR__GRS, MPR__GSS)
/* The points kernel's barriers (none in its barrier-free variant). */
#if defined(MPR__GP_POINTS_SERIAL) && !defined(MPR__GP_CUDA)
#  define MPR__GP_POINTS_BARRIER() do { } while (0)
#else
#  define MPR__GP_POINTS_BARRIER() MPR__BARRIER()
#endif
#define MPR__GKN(kind) MPR__GP_XCAT5(mpr__gp_k_, kind, _, MPR__GRS, MPR__GSS)

#if defined(__OPENCL_VERSION__)
#  define MPR__GP_XF(P) mpr__xform mpr__xf_ = (P)->xf; const MPR__PRIVATE mpr__xform *xf = &mpr__xf_
#  define MPR__GP_LB(n)
#  define MPR__GP_LB_TILES
#  define MPR__GP_U4Z ((uint4)(0u, 0u, 0u, 0u))
#else
#  define MPR__GP_XF(P) const mpr__xform *xf = &(P)->xf
#  define MPR__GP_LB(n) __launch_bounds__(n)
/* The per-thread tile levels: at least MPR__GP_TILES_MINB groups of 64
 * resident (12: at most 85 registers), or registers rather than group
 * memory bound their occupancy. */
#  ifndef MPR__GP_TILES_MINB
#    define MPR__GP_TILES_MINB 12
#  endif
#  define MPR__GP_LB_TILES __launch_bounds__(64, MPR__GP_TILES_MINB)
#  define MPR__GP_U4Z make_uint4(0u, 0u, 0u, 0u)
#endif

/* ---- references of the root's wave schedule ------------------------- */

MPR__DEV MPR__GIV MPR__GSN(wref_)(uint32_t r, MPR__GS const MPR__GR2 *val, MPR__GIV bx, MPR__GIV by,
                                   MPR__GIV bz, MPR__G const MPR__GR *consts) {
    if (r < 3u) return r == 0u ? bx : (r == 1u ? by : bz);
    if (r & MPR__GP_REF_CONST) return MPR__GRN(civ_)(consts[r & ~MPR__GP_REF_CONST]);
    return MPR__GRN(iv2_)(val[r - 3u]);
}

/* Root clause r as it goes into a shortened tape, given its state byte
 * (choice | live << 2): 0 when it is dead or adds nothing (a decided
 * min/max whose chosen operand already sits in its output slot). */
MPR__DEV int MPR__GSN(emit_)(MPR__G const uint2 *pool, MPR__GS const uint8_t *st, uint32_t r,
                              MPR__PRIVATE uint2 *out) {
    const uint32_t s = st[r];
    if (!(s & 4u)) return 0;
    uint2 c = pool[1u + r];
    const uint32_t op = c.x & 0xffu, ch = s & 3u;
    if (ch && mpr__op_is_choice((int)op)) {
        const uint32_t fl = (c.x >> 8) & 0xffu, o = c.x >> 16;
        const uint32_t src = ch == 1u ? (c.y & 0xffffu) : (c.y >> 16);
        const uint32_t sc = ch == 1u ? (fl & MPR__ARG_A_CONST) : (fl & MPR__ARG_B_CONST);
        if (!sc && src == o) return 0;
        c = MPR__U2((uint32_t)MPR_OP_COPY | ((sc ? MPR__ARG_A_CONST : 0u) << 8) | (o << 16), src);
    }
    *out = c;
    return 1;
}

MPR__DEV uint32_t MPR__GSN(remap_)(MPR__L const uint32_t *used, MPR__L const uint32_t *pre, uint32_t s) {
    return pre[s >> 5] + MPR__POPC(used[s >> 5] & ((1u << (s & 31u)) - 1u));
}

/* Pieces of writing a shortened tape, shared by emit_live_ and emit_wt_. */

/* Marks the slots clause c uses in `used`. */
MPR__DEV void MPR__GSN(mark_used_)(MPR__L uint32_t *used, uint2 c) {
    uint32_t op, fl, o, a, b;
    mpr__gp_decode(c, &op, &fl, &o, &a, &b);
    MPR__ATOM_OR(&used[o >> 5], 1u << (o & 31u));
    if (!(fl & MPR__ARG_A_CONST)) MPR__ATOM_OR(&used[a >> 5], 1u << (a & 31u));
    if (mpr__op_arity((int)op) == 2 && !(fl & MPR__ARG_B_CONST)) MPR__ATOM_OR(&used[b >> 5], 1u << (b & 31u));
}

/* Thread 0, once `used` is complete: the slots' prefix counts, then the
 * tape's cells (unless `against` rules it out, see emit_live_) into
 * sflag[1] and its slot count into sflag[2]. */
MPR__DEV void MPR__GSN(place_)(MPR__G uint8_t *arena, MPR__PC mpr__gp_params *P, MPR__L const uint32_t *used,
                                MPR__L uint32_t *pre, MPR__L uint32_t *sflag, uint32_t total, uint32_t against) {
    MPR__G mpr__gp_counters *ctr = mpr__gp_ctr(arena, P);
    const uint32_t nsw = (P->root_ns + 31u) / 32u;
    uint32_t acc = 0;
    for (uint32_t q = 0; q < nsw; q++) {
        pre[q] = acc;
        acc += MPR__POPC(used[q]);
    }
    const int want = !against || (uint64_t)total * P->min_keep < (uint64_t)against * (P->min_keep - 1u);
    const uint32_t base = want ? mpr__gp_alloc(arena, P, total + 1u) : MPR__GP_NONE;
    sflag[1] = base;
    sflag[2] = acc;
    if (base != MPR__GP_NONE) {
        MPR__ATOM_MAX(&ctr->max_slots, acc);
        if (acc > P->nslots) MPR__ATOM_OR(&ctr->overflow, MPR__GP_OVF_SLOTS);
    }
}

/* Clause c with its slots renumbered densely. */
MPR__DEV uint2 MPR__GSN(renumber_)(MPR__L const uint32_t *used, MPR__L const uint32_t *pre, uint2 c) {
    uint32_t op, fl, o, a, b;
    mpr__gp_decode(c, &op, &fl, &o, &a, &b);
    o = MPR__GSN(remap_)(used, pre, o);
    if (!(fl & MPR__ARG_A_CONST)) a = MPR__GSN(remap_)(used, pre, a);
    if (mpr__op_arity((int)op) != 2) b = 0u;
    else if (!(fl & MPR__ARG_B_CONST)) b = MPR__GSN(remap_)(used, pre, b);
    return MPR__U2(op | (fl << 8) | (o << 16), a | (b << 16));
}

/* The tape's header: clauses, the renumbered result, the slots used. */
MPR__DEV uint2 MPR__GSN(header_)(MPR__PC mpr__gp_params *P, MPR__L const uint32_t *used,
                                  MPR__L const uint32_t *pre, uint32_t total, uint32_t nsn) {
    const uint32_t rout = P->root_out;
    const uint32_t ro = MPR__GP_HCONST(rout) ? MPR__GP_HOUT(rout) : MPR__GSN(remap_)(used, pre, MPR__GP_HOUT(rout));
    return MPR__U2(total, ro | (nsn << 16) | (rout & MPR__GP_OUT_CONST));
}

/* The shortened tape of the root clauses marked live in st (bit 2; bits
 * 0..1 the choice), in root order, each thread a run of them, the slots
 * they use renumbered densely (x, y, z stay 0..2). `used` must hold the
 * slots x, y, z and the result's on entry. When `against` is not 0 the
 * tape is written only if it drops 1/min_keep of that many clauses (else
 * *total is set and MPR__GP_NONE returned, as for a full pool). Returns
 * the tape's cell. Every thread of the group calls it. */
MPR__DEV uint32_t MPR__GSN(emit_live_)(MPR__G uint8_t *arena, MPR__PC mpr__gp_params *P, MPR__GS const uint8_t *st,
                                        MPR__L uint32_t *used, MPR__L uint32_t *pre, MPR__L uint32_t *stmp,
                                        MPR__L uint32_t *sflag, uint32_t against,
                                        MPR__PRIVATE uint32_t *total_out) {
    const uint32_t T = MPR__LSIZE(), lid = MPR__LID(), n = P->root_n;
    MPR__G uint2 *pool = mpr__gp_pool(arena, P);
    const uint32_t chunk = (n + T - 1u) / T;
    const uint32_t r0 = lid * chunk < n ? lid * chunk : n, r1 = r0 + chunk < n ? r0 + chunk : n;
    uint32_t cnt = 0;
    for (uint32_t r = r0; r < r1; r++) {
        uint2 c;
        if (!MPR__GSN(emit_)(pool, st, r, &c)) continue;
        cnt++;
        MPR__GSN(mark_used_)(used, c);
    }
    uint32_t total;
    uint32_t pos = mpr__gp_scan(cnt, stmp, &total);    /* its barriers also order `used` */
    if (lid == 0u) MPR__GSN(place_)(arena, P, used, pre, sflag, total, against);
    MPR__BARRIER();
    const uint32_t base = sflag[1], nsn = sflag[2];
    for (uint32_t r = r0; base != MPR__GP_NONE && r < r1; r++) {
        uint2 c;
        if (MPR__GSN(emit_)(pool, st, r, &c)) pool[base + 1u + pos++] = MPR__GSN(renumber_)(used, pre, c);
    }
    if (lid == 0u && base != MPR__GP_NONE) pool[base] = MPR__GSN(header_)(P, used, pre, total, nsn);
    *total_out = total;
    return base;
}

/* coop: the child's shortened tape from the live entries of its wave tape
 * (`eb`, K backward entries), in root order: `em` (group memory, a bit a
 * root clause, cleared by the caller) marks the clauses written, `emp`
 * gets each word's prefix count, so a clause finds its place without a
 * walk over the whole root tape. Otherwise as emit_live_. */
MPR__DEV uint32_t MPR__GSN(emit_wt_)(MPR__G uint8_t *arena, MPR__PC mpr__gp_params *P, MPR__GS const uint8_t *st,
                                      MPR__G const uint4 *eb, uint32_t K, MPR__L uint32_t *used, MPR__L uint32_t *pre,
                                      MPR__L uint32_t *em, MPR__L uint32_t *emp, MPR__L uint32_t *stmp,
                                      MPR__L uint32_t *sflag, uint32_t against, MPR__PRIVATE uint32_t *total_out) {
    const uint32_t G = MPR__LSIZE(), lid = MPR__LID(), nw = (P->root_n + 31u) / 32u;
    MPR__G uint2 *pool = mpr__gp_pool(arena, P);
    for (uint32_t q = lid; q < K; q += G) {
        const uint32_t r = eb[q].x;
        uint2 c;
        if (!MPR__GSN(emit_)(pool, st, r, &c)) continue;
        MPR__ATOM_OR(&em[r >> 5], 1u << (r & 31u));
        MPR__GSN(mark_used_)(used, c);
    }
    MPR__BARRIER();
    const uint32_t C = (nw + G - 1u) / G;
    const uint32_t w0 = lid * C < nw ? lid * C : nw, w1 = w0 + C < nw ? w0 + C : nw;
    uint32_t cnt = 0;
    for (uint32_t w = w0; w < w1; w++) cnt += MPR__POPC(em[w]);
    uint32_t total;
    uint32_t at = mpr__gp_scan(cnt, stmp, &total);
    for (uint32_t w = w0; w < w1; w++) {
        emp[w] = at;
        at += MPR__POPC(em[w]);
    }
    if (lid == 0u) MPR__GSN(place_)(arena, P, used, pre, sflag, total, against);
    MPR__BARRIER();
    const uint32_t base = sflag[1], nsn = sflag[2];
    for (uint32_t q = lid; base != MPR__GP_NONE && q < K; q += G) {
        const uint32_t r = eb[q].x;
        uint2 c;
        if (!MPR__GSN(emit_)(pool, st, r, &c)) continue;
        const uint32_t pos = emp[r >> 5] + MPR__POPC(em[r >> 5] & ((1u << (r & 31u)) - 1u));
        pool[base + 1u + pos] = MPR__GSN(renumber_)(used, pre, c);
    }
    if (lid == 0u && base != MPR__GP_NONE) pool[base] = MPR__GSN(header_)(P, used, pre, total, nsn);
    *total_out = total;
    return base;
}

/* Root, for the group-per-child level 1: this tile's live schedule
 * entries as a wave tape (format in gp-format.h). A min/max the tile
 * decided becomes COPY of its chosen operand, the choice kept in the
 * entry's clause word so the child's shortening sees it. `wc` is group
 * memory of sched_waves + 1 words. Returns the wave tape's cell, or
 * MPR__GP_NONE when the pool is full. Every thread of the group calls
 * it. */
MPR__DEV uint32_t MPR__GSN(wave_tape_)(MPR__G uint8_t *arena, MPR__PC mpr__gp_params *P, MPR__GS const uint8_t *st,
                                        MPR__G const uint4 *fwd, MPR__G const uint4 *bwd, MPR__G const uint32_t *bar,
                                        MPR__L uint32_t *wc, MPR__L uint32_t *stmp, MPR__L uint32_t *sflag) {
    const uint32_t T = MPR__LSIZE(), lid = MPR__LID(), nsteps = P->sched_steps, W = P->sched_waves;
    MPR__G uint2 *pool = mpr__gp_pool(arena, P);
    for (uint32_t q = lid; q <= W; q += T) wc[q] = 0u;
    MPR__BARRIER();
    uint32_t w = 0;
    for (uint32_t s = 0; s < nsteps; s++) {
        const uint32_t r = bwd[(size_t)s * T + lid].x;
        if (r != MPR__GP_NONE && (st[r] & 4u)) MPR__ATOM_ADD(&wc[w], 1u);
        w += bar[s] ? 1u : 0u;
    }
    MPR__BARRIER();
    /* Wave counts to offsets: each thread a run of waves. */
    const uint32_t C = (W + T - 1u) / T;
    const uint32_t q0 = lid * C < W ? lid * C : W, q1 = q0 + C < W ? q0 + C : W;
    uint32_t sum = 0;
    for (uint32_t q = q0; q < q1; q++) sum += wc[q];
    uint32_t K;
    uint32_t at = mpr__gp_scan(sum, stmp, &K);
    for (uint32_t q = q0; q < q1; q++) {
        const uint32_t t = wc[q];
        wc[q] = at;
        at += t;
    }
    const uint32_t hc = MPR__GP_WT_HEAD(W);
    if (lid == 0u) {
        wc[W] = K;
        const uint32_t b = mpr__gp_alloc(arena, P, hc + 4u * K + 1u);
        sflag[3] = b == MPR__GP_NONE ? b : ((b + 1u) & ~1u);     /* entries at an even cell */
    }
    MPR__BARRIER();
    const uint32_t wt = sflag[3];
    if (wt == MPR__GP_NONE) return wt;
    MPR__G uint32_t *woff = (MPR__G uint32_t *)(pool + wt + 1u);
    for (uint32_t q = lid; q <= W; q += T) woff[q] = wc[q];
    if (lid == 0u) pool[wt] = MPR__U2(K, W);
    MPR__BARRIER();             /* wc now serves as the waves' cursors */
    MPR__G uint4 *ef = (MPR__G uint4 *)(pool + wt + hc);
    MPR__G uint4 *eb = ef + K;
    w = 0;
    for (uint32_t s = 0; s < nsteps; s++) {
        const uint4 b = bwd[(size_t)s * T + lid];
        if (b.x != MPR__GP_NONE && (st[b.x] & 4u)) {
            uint4 c = fwd[(size_t)s * T + lid];
            const uint32_t ch = st[b.x] & 3u;
            if (ch && mpr__op_is_choice((int)(c.x & 0xffu))) {
                c.x = (uint32_t)MPR_OP_COPY | (c.x & 0xffff0000u);
                if (ch == 2u) c.y = c.z;
                c.z = MPR__GP_NONE;
                c.w |= ch << 30;        /* (the backward entry keeps both operands: the choice picks) */
            }
            const uint32_t p = MPR__ATOM_ADD(&wc[w], 1u);
            ef[p] = c;
            eb[p] = b;
        }
        w += bar[s] ? 1u : 0u;
    }
    return wt;
}

/* The rank of live bit `bit` among the set ones (`lpre`: each word's
 * prefix count). */
MPR__DEV uint32_t MPR__GSN(lrank_)(MPR__L const uint32_t *live, MPR__L const uint32_t *lpre, uint32_t bit) {
    return lpre[bit >> 5] + MPR__POPC(live[bit >> 5] & ((1u << (bit & 31u)) - 1u));
}

/* Root, for the compact coop kernel: this tile's live schedule entries as
 * a compact wave tape (gp-format.h). An entry's place is the rank of its
 * live bit, so places follow the waves and the references can be
 * renumbered from the producers' live bits. `live` is the tile's live
 * bits (the root's backward pass), `wc` group memory of (sched_waves + 4
 * rounded down to 4) + 2 (n + 31) / 32 + sched_bits / 32 words. Returns
 * the wave tape's cell, or MPR__GP_NONE when the pool is full or the tape
 * has more than coop_k entries. Every thread of the group calls it. */
MPR__DEV uint32_t MPR__GSN(wave_tape2_)(MPR__G uint8_t *arena, MPR__PC mpr__gp_params *P, MPR__GS const uint8_t *st,
                                         MPR__G const uint4 *fwd, MPR__G const uint4 *bwd, MPR__G const uint32_t *bar,
                                         MPR__L const uint32_t *live, MPR__L uint32_t *wc, MPR__L uint32_t *stmp,
                                         MPR__L uint32_t *sflag) {
    const uint32_t T = MPR__LSIZE(), lid = MPR__LID(), nsteps = P->sched_steps, W = P->sched_waves;
    const uint32_t n = P->root_n, nw = (n + 31u) / 32u, nlw = P->sched_bits / 32u;
    MPR__L uint32_t *em = wc + ((W + 4u) & ~3u), *emp = em + nw, *lpre = emp + nw;
    MPR__G uint2 *pool = mpr__gp_pool(arena, P);
    for (uint32_t q = lid; q <= W; q += T) wc[q] = 0u;
    /* The root clauses the tile's tape holds (as emit_live_ wrote it). */
    for (uint32_t q = lid; q < nw; q += T) {
        uint32_t m = 0;
        for (uint32_t b = 0; b < 32u && q * 32u + b < n; b++) {
            uint2 c;
            if (MPR__GSN(emit_)(pool, st, q * 32u + b, &c)) m |= 1u << b;
        }
        em[q] = m;
    }
    MPR__BARRIER();
    uint32_t w = 0;
    for (uint32_t s = 0; s < nsteps; s++) {
        const uint32_t r = bwd[(size_t)s * T + lid].x;
        if (r != MPR__GP_NONE && (st[r] & 4u)) MPR__ATOM_ADD(&wc[w], 1u);
        w += bar[s] ? 1u : 0u;
    }
    /* Prefix counts of the tape's clauses and of the live bits, then the
     * waves' offsets: each thread a run of words (the scans' barriers
     * order the counts above). */
    {
        const uint32_t C = (nw + T - 1u) / T;
        const uint32_t q0 = lid * C < nw ? lid * C : nw, q1 = q0 + C < nw ? q0 + C : nw;
        uint32_t cnt = 0, tot;
        for (uint32_t q = q0; q < q1; q++) cnt += MPR__POPC(em[q]);
        uint32_t at = mpr__gp_scan(cnt, stmp, &tot);
        for (uint32_t q = q0; q < q1; q++) {
            emp[q] = at;
            at += MPR__POPC(em[q]);
        }
    }
    {
        const uint32_t C = (nlw + T - 1u) / T;
        const uint32_t q0 = lid * C < nlw ? lid * C : nlw, q1 = q0 + C < nlw ? q0 + C : nlw;
        uint32_t cnt = 0, tot;
        for (uint32_t q = q0; q < q1; q++) cnt += MPR__POPC(live[q]);
        uint32_t at = mpr__gp_scan(cnt, stmp, &tot);
        for (uint32_t q = q0; q < q1; q++) {
            lpre[q] = at;
            at += MPR__POPC(live[q]);
        }
    }
    const uint32_t C = (W + T - 1u) / T;
    const uint32_t q0 = lid * C < W ? lid * C : W, q1 = q0 + C < W ? q0 + C : W;
    uint32_t sum = 0;
    for (uint32_t q = q0; q < q1; q++) sum += wc[q];
    uint32_t K;
    uint32_t at = mpr__gp_scan(sum, stmp, &K);
    for (uint32_t q = q0; q < q1; q++) {
        const uint32_t t = wc[q];
        wc[q] = at;
        at += t;
    }
    if (lid == 0u) MPR__ATOM_MAX(&mpr__gp_ctr(arena, P)->wt_kmax, K);     /* (the host sizes coop_k by it) */
    if (K > P->coop_k) return MPR__GP_NONE;      /* (K is the group's: uniform) */
    const uint32_t hc = MPR__GP_WT2_HEAD(W);
    if (lid == 0u) {
        wc[W] = K;
        const uint32_t b = mpr__gp_alloc(arena, P, hc + 4u * K + 1u);
        sflag[3] = b == MPR__GP_NONE ? b : ((b + 1u) & ~1u);     /* entries at an even cell */
    }
    MPR__BARRIER();
    const uint32_t wt = sflag[3];
    if (wt == MPR__GP_NONE) return wt;
    MPR__G uint32_t *woff = (MPR__G uint32_t *)(pool + wt + 2u);
    for (uint32_t q = lid; q <= W; q += T) woff[q] = wc[q];
    if (lid == 0u) {
        const uint32_t rb = P->sched_resbit;
        pool[wt] = MPR__U2(K, W);
        const uint32_t rp = rb == MPR__GP_NONE ? MPR__GP_NONE : MPR__GSN(lrank_)(live, lpre, rb);
        pool[wt + 1u] = MPR__U2(rp == MPR__GP_NONE || P->coop_vw ? P->sched_res : 3u + rp, rp);
    }
    MPR__G uint4 *ef = (MPR__G uint4 *)(pool + wt + hc);
    MPR__G uint4 *eb = ef + K;
    for (uint32_t s = 0; s < nsteps; s++) {
        const uint4 b = bwd[(size_t)s * T + lid];
        if (b.x == MPR__GP_NONE || !(st[b.x] & 4u)) continue;
        const uint4 c = fwd[(size_t)s * T + lid];
        const uint32_t p = MPR__GSN(lrank_)(live, lpre, b.y), ch = st[b.x] & 3u, r = b.x;
        uint32_t pa = b.z == MPR__GP_NONE ? MPR__GP_NONE : MPR__GSN(lrank_)(live, lpre, b.z);
        uint32_t pb = b.w == MPR__GP_NONE ? MPR__GP_NONE : MPR__GSN(lrank_)(live, lpre, b.w);
        /* values by entry, or (coop_vw) by the root's wave slots */
        const uint32_t vw = P->coop_vw, v = vw ? c.x >> 16 : p;
        uint32_t ra = pa == MPR__GP_NONE || vw ? c.y : 3u + pa, rb = pb == MPR__GP_NONE || vw ? c.z : 3u + pb;
        uint32_t x = (c.x & 0xffffu) | (v << 16), cw = p;
        if (ch && mpr__op_is_choice((int)(c.x & 0xffu))) {
            /* decided: COPY of the chosen operand; only its producer is
             * marked by a child (whose state keeps this choice) */
            x = (uint32_t)MPR_OP_COPY | (c.x & 0xff00u) | (v << 16);
            if (ch == 2u) { ra = rb; pa = MPR__GP_NONE; }
            else pb = MPR__GP_NONE;
            rb = MPR__GP_NONE;
            cw |= ch << 30;
        }
        const uint32_t pp = ((em[r >> 5] >> (r & 31u)) & 1u)
                                ? emp[r >> 5] + MPR__POPC(em[r >> 5] & ((1u << (r & 31u)) - 1u)) : MPR__GP_NONE;
        const uint2 rc = pool[1u + r];
        ef[p] = MPR__U4(x, ra, rb, cw);
        eb[p] = MPR__U4(rc.x, rc.y, (pa & 0xffffu) | (pb << 16), pp);
    }
    return wt;
}

/* ---- level 0: a group per root tile --------------------------------- */

/* A root tile's choices (st, a byte per clause) as the generated code's
 * choice words (codegen.h: 2 bits the k-th min/max, clause map[k]); thread
 * lid of T writes its share of the `words` words at jw. */
MPR__DEV void MPR__GSN(jit_words_)(MPR__G const uint32_t *map, MPR__GS const uint8_t *st, MPR__G uint32_t *jw,
                                    uint32_t words, uint32_t lid, uint32_t T) {
    for (uint32_t q = lid; q < words; q += T) {
        uint32_t wd = 0u;
        for (uint32_t b = 0; b < 16u; b++) {
            const uint32_t r = map[16u * q + b];
            if (r != MPR__GP_NONE) wd |= ((uint32_t)st[r] & 3u) << (2u * b);
        }
        jw[q] = wd;
    }
}

MPR__DEV void MPR__GSN(root_)(MPR__G uint8_t *arena, MPR__PC mpr__gp_params *P, MPR__L uint8_t *smem,
                               const int S) {
    const uint32_t T = MPR__LSIZE(), lid = MPR__LID();
    MPR__G uint2 *pool = mpr__gp_pool(arena, P);
    MPR__G const MPR__GR *consts = MPR__GRN(consts_)(arena, P);
    MPR__G mpr__gp_counters *ctr = mpr__gp_ctr(arena, P);
    const uint32_t n = P->root_n, ns = P->root_ns, nsteps = P->sched_steps, nbits = P->sched_bits;
    const uint32_t nsw = (ns + 31u) / 32u;
    MPR__G const uint4 *fwd = (MPR__G const uint4 *)(pool + P->sched);
    MPR__G const uint4 *bwd = fwd + (size_t)nsteps * T;
    MPR__G const uint32_t *bar = (MPR__G const uint32_t *)(bwd + (size_t)nsteps * T);
    MPR__L MPR__GR2 *sbox = (MPR__L MPR__GR2 *)smem;
    MPR__L uint32_t *sflag = (MPR__L uint32_t *)(smem + 48);
    MPR__L uint32_t *stmp = (MPR__L uint32_t *)(smem + 64);
    MPR__L uint32_t *live = (MPR__L uint32_t *)(smem + MPR__GP_ROOT_OFF_LIVE);
    MPR__L uint32_t *used = (MPR__L uint32_t *)(smem + MPR__GP_ROOT_OFF_USED(nbits));
    MPR__L uint32_t *pre = (MPR__L uint32_t *)(smem + MPR__GP_ROOT_OFF_PRE(nbits, ns));
#ifdef MPR__GS_GLOBAL
    MPR__G uint8_t *gs = arena + P->off_scratch +
                         (size_t)MPR__GROUP() * MPR__GP_ROOT_SCRATCH(n, P->sched_wslots, sizeof(MPR__GR2));
    MPR__G uint8_t *st = gs;
    MPR__G MPR__GR2 *val = (MPR__G MPR__GR2 *)(gs + ((n + 15u) & ~15u));
#else
    MPR__L uint8_t *st = smem + MPR__GP_ROOT_OFF_ST(nbits, ns);
    MPR__L MPR__GR2 *val = (MPR__L MPR__GR2 *)(smem + MPR__GP_ROOT_OFF_VAL(nbits, ns, n));
#endif
    const uint32_t ntx = P->ntiles[0], nty = P->ntiles[1], ntz = P->ntiles[2];
    const uint32_t per = ntx * nty, ntot = per * ntz, E = P->edge[0];
    const int is3d = (int)P->is3d;
    const uint32_t rout = P->root_out;
    MPR__GP_XF(P);
    for (uint32_t tile = MPR__GROUP(); tile < ntot; tile += MPR__NGROUPS()) {
        /* Nearest layer of root tiles first: their heightmap entries cull
         * the farther ones scheduled later. */
        const uint32_t tz = ntz - 1u - tile / per, rr = tile % per, tx = rr % ntx, ty = rr / ntx;
        const uint32_t i0 = tx * E, j0 = ty * E, k0 = tz * E;
        const uint32_t i1 = (i0 + E < P->w ? i0 + E : P->w) - 1u;
        const uint32_t j1 = (j0 + E < P->h ? j0 + E : P->h) - 1u;
        const uint32_t k1 = is3d ? (k0 + E < P->d ? k0 + E : P->d) - 1u : 0u;
        MPR__BARRIER();         /* the previous tile is done with group memory */
        if (lid == 0u) {
            uint32_t go = 1u;
            if (is3d && mpr__gp_hidden(arena, P, 0u, i0, j0, k1)) {
                go = 0u;
                if (P->stats) MPR__ATOM_ADD64(&ctr->culled[0], (uint64_t)1);
            } else {
                MPR__GIV b[3];
                MPR__GRN(box_)(xf, is3d, i0, i1, j0, j1, k0, k1, b);
                for (int a = 0; a < 3; a++) sbox[a] = MPR__GRN(v2_)(b[a]);
            }
            sflag[0] = go;
        }
        MPR__BARRIER();
        if (!sflag[0]) continue;
        const MPR__GIV bx = MPR__GRN(iv2_)(sbox[0]), by = MPR__GRN(iv2_)(sbox[1]), bz = MPR__GRN(iv2_)(sbox[2]);

        /* Forward: interval values wave by wave; st[r] = the choice. */
        uint4 e = nsteps ? fwd[lid] : MPR__GP_U4Z;
        for (uint32_t s = 0; s < nsteps; s++) {
            const uint4 c = e;
            if (s + 1u < nsteps) e = fwd[(size_t)(s + 1u) * T + lid];   /* overlaps this step */
            if (c.w != MPR__GP_NONE) {
                const MPR__GIV a = MPR__GSN(wref_)(c.y, val, bx, by, bz, consts);
                const MPR__GIV b = c.z == MPR__GP_NONE ? MPR__GM(iv_make)(0, 0)
                                                       : MPR__GSN(wref_)(c.z, val, bx, by, bz, consts);
                int ch = 0;
                const MPR__GIV r = MPR__GM(iv_op)((int)(c.x & 0xffu), a, b, S, &ch);
                val[c.x >> 16] = MPR__GRN(v2_)(r);
                st[c.w] = (uint8_t)MPR__GRN(dem_)(P->demand == 1u, c.x, a, b, ch);
            }
            MPR__GP_WAVE_BARRIER(bar[s]);
        }
        const MPR__GIV res = MPR__GSN(wref_)(P->sched_res, val, bx, by, bz, consts);
        const int cls = res.hi < 0 ? -1 : (res.lo >= 0 ? 1 : 0);
        if (lid == 0u && P->stats) {
            MPR__ATOM_ADD64(&ctr->tiles[0], (uint64_t)1);
            MPR__ATOM_ADD64(&ctr->tape_sum[0], (uint64_t)n);
            MPR__ATOM_ADD64(&ctr->interval_clauses, (uint64_t)n);
            if (cls < 0) MPR__ATOM_ADD64(&ctr->filled[0], (uint64_t)1);
            else if (cls > 0) MPR__ATOM_ADD64(&ctr->empty[0], (uint64_t)1);
            else MPR__ATOM_ADD64(&ctr->amb[0], (uint64_t)1);
        }
        if (P->leaf.words) {
            /* Compiled leaves (2D): an ambiguous tile's choices as the
             * generated code's words, 2 bits the k-th min/max; no lower
             * levels (the compiled kernel evaluates its pixels). */
            MPR__BARRIER();                 /* every choice written */
            MPR__G const uint32_t *map = (MPR__G const uint32_t *)(pool + P->jit_map);
            MPR__G uint32_t *jw = (MPR__G uint32_t *)(arena + P->leaf.off_jw) + (size_t)tile * P->leaf.words;
            if (lid == 0u) ((MPR__G uint32_t *)(arena + P->leaf.off_jcls))[tile] = cls == 0 ? 1u : 0u;
            if (cls == 0) MPR__GSN(jit_words_)(map, st, jw, P->leaf.words, lid, T);
        }
        if (is3d && P->leaf3.words && cls <= 0) {
            /* Compiled 3D points and merge: a filled or ambiguous tile's
             * choices as the generated code's words (index by position,
             * so that a voxel finds its root tile's); the levels below
             * run as usual. */
            MPR__BARRIER();                 /* every choice written */
            MPR__G const uint32_t *map = (MPR__G const uint32_t *)(pool + P->jit_map);
            MPR__G uint32_t *jw = (MPR__G uint32_t *)(arena + P->leaf3.off_jw) +
                                  (size_t)((tz * nty + ty) * ntx + tx) * P->leaf3.words;
            MPR__GSN(jit_words_)(map, st, jw, P->leaf3.words, lid, T);
        }
        if (!is3d && (cls != 0 || P->leaf.words)) {
            if (cls != 0) mpr__gp_fill_bits(arena, P, i0, j0, E, cls < 0, lid, T);
            continue;
        }
        if (cls > 0) continue;
        if (cls < 0 && !P->want_normals) {
            if (lid == 0u)
                MPR__ATOM_MAX64(mpr__gp_hm(arena, P, 0) + (size_t)ty * P->hmw[0] + tx, mpr__gp_hm_pack(k1 + 1u, 0u));
            continue;
        }

        /* Backward: live clauses, last wave first. */
        for (uint32_t q = lid; q < nbits / 32u; q += T) live[q] = 0u;
        for (uint32_t q = lid; q < nsw; q += T) used[q] = 0u;
        MPR__BARRIER();
        if (lid == 0u) {
            if (P->sched_resbit != MPR__GP_NONE) live[P->sched_resbit >> 5] = 1u << (P->sched_resbit & 31u);
            used[0] |= 7u;                       /* x, y, z keep slots 0..2 */
            if (!MPR__GP_HCONST(rout)) used[MPR__GP_HOUT(rout) >> 5] |= 1u << (MPR__GP_HOUT(rout) & 31u);
        }
        MPR__BARRIER();
        uint4 eb = nsteps ? bwd[(size_t)(nsteps - 1u) * T + lid] : MPR__GP_U4Z;
        for (uint32_t s = nsteps; s-- > 0u;) {
            MPR__GP_WAVE_BARRIER(s + 1u < nsteps && bar[s]);
            const uint4 b = eb;
            if (s > 0u) eb = bwd[(size_t)(s - 1u) * T + lid];
            if (b.x != MPR__GP_NONE && ((live[b.y >> 5] >> (b.y & 31u)) & 1u)) {
                const uint32_t c = st[b.x], ch = c & 3u;
                st[b.x] = (uint8_t)(c | 4u);
                if (b.z != MPR__GP_NONE && ch != 2u) MPR__ATOM_OR(&live[b.z >> 5], 1u << (b.z & 31u));
                if (b.w != MPR__GP_NONE && ch != 1u) MPR__ATOM_OR(&live[b.w >> 5], 1u << (b.w & 31u));
            }
        }
        MPR__BARRIER();

        uint32_t total;
        const uint32_t base = MPR__GSN(emit_live_)(arena, P, st, used, pre, stmp, sflag, 0u, &total);
        /* Long tapes of ambiguous tiles go to the group-per-child level 1
         * with their wave tape (MPR__GP_NONE: the thread-per-child one). */
        uint32_t wt = MPR__GP_NONE;
        if (cls == 0 && base != MPR__GP_NONE && total >= P->coop_min) {
            MPR__L uint32_t *wc = (MPR__L uint32_t *)(smem + P->root_off_wc);
            wt = P->coop_fmt ? MPR__GSN(wave_tape2_)(arena, P, st, fwd, bwd, bar, live, wc, stmp, sflag)
                             : MPR__GSN(wave_tape_)(arena, P, st, fwd, bwd, bar, wc, stmp, sflag);
        }
        /* (No `continue` from here on: PoCL 3.1 mis-runs one that ends an
         * iteration after the last barrier.) */
        if (lid == 0u) {
            /* A full pool leaves the root tape (cell 0), valid here too
             * (slower; the host grows the pool for the next frame). */
            const uint32_t tape = base == MPR__GP_NONE ? 0u : base;
            if (cls < 0)
                MPR__ATOM_MAX64(mpr__gp_hm(arena, P, 0) + (size_t)ty * P->hmw[0] + tx, mpr__gp_hm_pack(k1 + 1u, tape));
            else if (wt != MPR__GP_NONE)
                mpr__gp_push_wt(arena, P, MPR__GP_LIST_COOP, tape, wt, tx, ty, tz);
            else
                mpr__gp_push(arena, P, 1u, tape, tape, tx, ty, tz);    /* (its own value tape) */
        }
        MPR__BARRIER();         /* (PoCL needs a loop with barriers to end with one) */
    }
}

/* ---- lower levels: a thread per child tile --------------------------- */

/* Backward walk over a tape with this thread's choices: counts (emit 0) or
 * writes (emit 1, `total` from the counting walk) the shortened tape's
 * clauses, in the parent's slot numbering. `live` is this thread's column
 * of the live-slot mask (stride apart), `chw` its choice words. */
MPR__DEV uint32_t MPR__GSN(shorten_)(MPR__G const uint2 *c, uint32_t n, uint32_t out, uint32_t nmm,
                                      MPR__G const uint32_t *chw, size_t cstride, MPR__GS uint32_t *live,
                                      size_t stride, uint32_t nlive, MPR__G uint2 *dst, uint32_t total,
                                      const int emit) {
    for (uint32_t w = 0; w < nlive; w++) live[w * stride] = 0u;
    if (!MPR__GP_HCONST(out)) live[(MPR__GP_HOUT(out) >> 5) * stride] |= 1u << (MPR__GP_HOUT(out) & 31u);
    uint32_t k = nmm, cur = MPR__GP_NONE, word = 0, cnt = 0;
    for (uint32_t i = n; i-- > 0u;) {
        const uint2 cl = c[i];
        uint32_t op, fl, o, a, b;
        mpr__gp_decode(cl, &op, &fl, &o, &a, &b);
        uint32_t ch = 0;
        if (mpr__op_is_choice((int)op)) {
            k--;
            if ((k >> 4) != cur) { cur = k >> 4; word = chw[cur * cstride]; }
            ch = (word >> (2u * (k & 15u))) & 3u;
        }
        MPR__GS uint32_t *lw = live + (o >> 5) * stride;
        if (!((*lw >> (o & 31u)) & 1u)) continue;
        *lw &= ~(1u << (o & 31u));
        if (ch) {
            const uint32_t src = ch == 1u ? a : b;
            const uint32_t sc = ch == 1u ? (fl & MPR__ARG_A_CONST) : (fl & MPR__ARG_B_CONST);
            if (!sc) {
                live[(src >> 5) * stride] |= 1u << (src & 31u);
                if (src == o) continue;        /* the operand already holds the result */
            }
            if (emit)
                dst[total - 1u - cnt] = MPR__U2((uint32_t)MPR_OP_COPY | ((sc ? MPR__ARG_A_CONST : 0u) << 8) | (o << 16), src);
            cnt++;
        } else {
            if (!(fl & MPR__ARG_A_CONST)) live[(a >> 5) * stride] |= 1u << (a & 31u);
            if (mpr__op_arity((int)op) == 2 && !(fl & MPR__ARG_B_CONST)) live[(b >> 5) * stride] |= 1u << (b & 31u);
            if (emit) dst[total - 1u - cnt] = cl;
            cnt++;
        }
    }
    return cnt;
}

MPR__DEV void MPR__GSN(tiles_)(MPR__G uint8_t *arena, MPR__PC mpr__gp_params *P, MPR__L uint8_t *smem,
                                const int S, uint32_t level) {
    const uint32_t lid = MPR__LID();
    const uint32_t gid = MPR__GROUP() * 64u + lid;
    const size_t cstride = (size_t)MPR__NGROUPS() * 64u;
    MPR__G uint2 *pool = mpr__gp_pool(arena, P);
    MPR__G const MPR__GR *consts = MPR__GRN(consts_)(arena, P);
    MPR__G mpr__gp_counters *ctr = mpr__gp_ctr(arena, P);
    const uint32_t nslots = P->nslots, nlive = P->nlive;
#ifdef MPR__GS_GLOBAL
    const size_t stride = P->scratch_stride;
    MPR__G MPR__GR2 *sv = (MPR__G MPR__GR2 *)(arena + P->off_scratch) + gid;
    MPR__G uint32_t *live = (MPR__G uint32_t *)(arena + P->off_scratch + (size_t)nslots * stride * sizeof(MPR__GR2)) + gid;
#else
    const size_t stride = 64u;
    MPR__L MPR__GR2 *sv = (MPR__L MPR__GR2 *)smem + lid;
    MPR__L uint32_t *live = (MPR__L uint32_t *)(smem + (size_t)nslots * 64u * sizeof(MPR__GR2)) + lid;
#endif
    MPR__G uint32_t *chw = (MPR__G uint32_t *)(arena + P->off_chw) + gid;
    MPR__G const mpr__gp_tile *list = mpr__gp_list(arena, P, level);
    const uint32_t pe = P->edge[level - 1u], ce = P->edge[level], f = pe / ce;
    const int is3d = (int)P->is3d;
    const uint32_t cpp = is3d ? f * f * f : f * f, ppg = 64u / cpp;
    const uint32_t n1 = ctr->n[level] < P->cap[level] ? ctr->n[level] : P->cap[level];
    uint32_t nitems = n1;
    MPR__G const mpr__gp_tile *listc = mpr__gp_list(arena, P, MPR__GP_LIST_COOP);
    if (level == 1u && P->coop_min != MPR__GP_NONE) {
        /* the coop list too when it has more children than coop_max (the
         * group-per-child kernel then leaves it, see there) */
        const uint32_t nc = ctr->n[MPR__GP_LIST_COOP] < P->cap[MPR__GP_LIST_COOP] ? ctr->n[MPR__GP_LIST_COOP]
                                                                                   : P->cap[MPR__GP_LIST_COOP];
        if ((uint64_t)nc * cpp > P->coop_max) nitems += nc;
    }
    MPR__GP_XF(P);
    for (uint32_t it = MPR__GROUP() * ppg; it < nitems; it += MPR__NGROUPS() * ppg) {
        const uint32_t item = it + lid / cpp, cc = lid % cpp;
        if (item >= nitems) continue;
        const mpr__gp_tile e = item < n1 ? list[item] : listc[item - n1];
        /* the value tape for the heightmaps (demand 2): a coop entry's pad
         * is its wave tape, and its own tape the root tile's */
        const uint32_t vt = item < n1 ? e.pad : e.tape;
        const uint32_t cx = cc % f, cy = (cc / f) % f, cz = is3d ? cc / (f * f) : 0u;
        const uint32_t i0 = (e.xy & 0xffffu) * pe + cx * ce, j0 = (e.xy >> 16) * pe + cy * ce;
        const uint32_t k0 = e.z * pe + cz * ce;
        if (i0 >= P->w || j0 >= P->h || (is3d && k0 >= P->d)) continue;
        const uint32_t i1 = (i0 + ce < P->w ? i0 + ce : P->w) - 1u, j1 = (j0 + ce < P->h ? j0 + ce : P->h) - 1u;
        const uint32_t k1 = is3d ? (k0 + ce < P->d ? k0 + ce : P->d) - 1u : 0u;
        if (is3d && mpr__gp_hidden(arena, P, level, i0, j0, k1)) {
            if (P->stats) mpr__gp_count(&ctr->culled[level], 1u);
            continue;
        }
        const uint2 hd = pool[e.tape];
        const uint32_t n = hd.x, out = hd.y;
        if (MPR__GP_HNS(out) > nslots) {
            MPR__ATOM_OR(&ctr->overflow, MPR__GP_OVF_SLOTS);
            continue;
        }
        MPR__G const uint2 *c = pool + e.tape + 1u;
        {
            MPR__GIV b[3];
            MPR__GRN(box_)(xf, is3d, i0, i1, j0, j1, k0, k1, b);
            for (int a = 0; a < 3; a++) sv[(size_t)a * stride] = MPR__GRN(v2_)(b[a]);
        }
        uint32_t k = 0, word = 0;
        uint2 next = n ? c[0] : MPR__U2(0u, 0u);
        for (uint32_t i = 0; i < n; i++) {
            uint32_t op, fl, o, a, b;
            mpr__gp_decode(next, &op, &fl, &o, &a, &b);
            if (i + 1u < n) next = c[i + 1u];       /* the next clause's load overlaps this op */
            const MPR__GIV va = (fl & MPR__ARG_A_CONST) ? MPR__GRN(civ_)(consts[a]) : MPR__GRN(iv2_)(sv[(size_t)a * stride]);
            const MPR__GIV vb = (fl & MPR__ARG_B_CONST) ? MPR__GRN(civ_)(consts[b]) : MPR__GRN(iv2_)(sv[(size_t)b * stride]);
            int ch = 0;
            const MPR__GIV r = MPR__GM(iv_op)((int)op, va, vb, S, &ch);
            sv[(size_t)o * stride] = MPR__GRN(v2_)(r);
            if (mpr__op_is_choice((int)op)) {
                ch = MPR__GRN(dem_)(P->demand != 0u, op | (fl << 8), va, vb, ch);
                word |= (uint32_t)ch << (2u * (k & 15u));
                if ((k & 15u) == 15u) { chw[(size_t)(k >> 4) * cstride] = word; word = 0u; }
                k++;
            }
        }
        if (k & 15u) chw[(size_t)(k >> 4) * cstride] = word;
        MPR__GIV res;
        if (MPR__GP_HCONST(out)) res = MPR__GRN(civ_)(consts[MPR__GP_HOUT(out)]);
        else res = MPR__GRN(iv2_)(sv[(size_t)MPR__GP_HOUT(out) * stride]);
        const int cls = res.hi < 0 ? -1 : (res.lo >= 0 ? 1 : 0);
        if (P->stats) {
            mpr__gp_count(&ctr->tiles[level], 1u);
            mpr__gp_count(&ctr->tape_sum[level], n);
            mpr__gp_count(&ctr->interval_clauses, n);
            mpr__gp_count(&ctr->filled[level], cls < 0);
            mpr__gp_count(&ctr->empty[level], cls > 0);
            mpr__gp_count(&ctr->amb[level], cls == 0);
        }
        if (!is3d && cls != 0) {
            mpr__gp_fill_bits(arena, P, i0, j0, ce, cls < 0, 0u, 1u);
            continue;
        }
        if (cls > 0) continue;
        if (cls < 0) {
            MPR__ATOM_MAX64(mpr__gp_hm(arena, P, level) + (size_t)(j0 / ce) * P->hmw[level] + i0 / ce,
                            mpr__gp_hm_pack(k1 + 1u, P->demand == 2u ? vt : e.tape));
            continue;
        }
        /* (compiled 3D points on a compiled last interval level, jit3d=2:
         * the children's tapes go unread, so none is written) */
        if (P->leaf3.mode == 2u && level + 2u == P->nlev) {
            mpr__gp_push(arena, P, level + 1u, e.tape, vt, i0 / ce, j0 / ce, k0 / ce);
            continue;
        }
        /* Ambiguous: shorten, unless that saves too little to be worth the
         * pool space (the parent's tape is valid here too). */
        const uint32_t cnt = MPR__GSN(shorten_)(c, n, out, k, chw, cstride, live, stride, nlive, pool, 0u, 0);
        uint32_t tape = e.tape;
        if ((uint64_t)cnt * P->min_keep < (uint64_t)n * (P->min_keep - 1u)) {
            const uint32_t base = mpr__gp_alloc(arena, P, cnt + 1u);
            if (base != MPR__GP_NONE) {     /* else the parent's tape (the pool is full) */
                MPR__GSN(shorten_)(c, n, out, k, chw, cstride, live, stride, nlive, pool + base + 1u, cnt, 1);
                pool[base] = MPR__U2(cnt, out);
                tape = base;
            }
        }
        mpr__gp_push(arena, P, level + 1u, tape, vt, i0 / ce, j0 / ce, k0 / ce);
    }
}

/* ---- level 1 for long tapes: a group per child ---------------------- */

/* A group per child tile of a root tile from the coop list, walking the
 * root's wave tape of that tile (gp-format.h) a wave at a time, the
 * group's threads splitting each wave, then marking live entries last
 * wave first and writing the child's shortened tape as the root level
 * does (same group memory layout). A thread walking a 700-clause tape
 * alone is a chain of 700 dependent steps; here it is about as many
 * steps as the tape has waves. Outputs as the per-thread level 1. */
MPR__DEV void MPR__GSN(coop_)(MPR__G uint8_t *arena, MPR__PC mpr__gp_params *P, MPR__L uint8_t *smem,
                               const int S) {
    const uint32_t G = MPR__LSIZE(), lid = MPR__LID();
    MPR__G uint2 *pool = mpr__gp_pool(arena, P);
    MPR__G const MPR__GR *consts = MPR__GRN(consts_)(arena, P);
    MPR__G mpr__gp_counters *ctr = mpr__gp_ctr(arena, P);
    const uint32_t n = P->root_n, ns = P->root_ns, nbits = P->sched_bits;
    const uint32_t nsw = (ns + 31u) / 32u, rout = P->root_out;
    MPR__L MPR__GR2 *sbox = (MPR__L MPR__GR2 *)smem;
    MPR__L uint32_t *sflag = (MPR__L uint32_t *)(smem + 48);
    MPR__L uint32_t *stmp = (MPR__L uint32_t *)(smem + 64);
    MPR__L uint32_t *live = (MPR__L uint32_t *)(smem + MPR__GP_ROOT_OFF_LIVE);
    MPR__L uint32_t *used = (MPR__L uint32_t *)(smem + MPR__GP_ROOT_OFF_USED(nbits));
    MPR__L uint32_t *pre = (MPR__L uint32_t *)(smem + MPR__GP_ROOT_OFF_PRE(nbits, ns));
#ifdef MPR__GS_GLOBAL
    MPR__G uint8_t *gs = arena + P->off_scratch +
                         (size_t)MPR__GROUP() * MPR__GP_ROOT_SCRATCH(n, P->sched_wslots, sizeof(MPR__GR2));
    MPR__G uint8_t *st = gs;
    MPR__G MPR__GR2 *val = (MPR__G MPR__GR2 *)(gs + ((n + 15u) & ~15u));
#else
    MPR__L uint8_t *st = smem + MPR__GP_ROOT_OFF_ST(nbits, ns);
    MPR__L MPR__GR2 *val = (MPR__L MPR__GR2 *)(smem + MPR__GP_ROOT_OFF_VAL(nbits, ns, n));
#endif
    MPR__G const mpr__gp_tile *list = mpr__gp_list(arena, P, MPR__GP_LIST_COOP);
    const uint32_t pe = P->edge[0], ce = P->edge[1], f = pe / ce;
    const int is3d = (int)P->is3d;
    const uint32_t cpp = is3d ? f * f * f : f * f;
    const uint32_t nitems = ctr->n[MPR__GP_LIST_COOP] < P->cap[MPR__GP_LIST_COOP] ? ctr->n[MPR__GP_LIST_COOP]
                                                                                  : P->cap[MPR__GP_LIST_COOP];
    /* Too many children for a group each: the per-thread level 1 takes
     * this list too (mpr__gp_tiles_, decided alike from the same count). */
    if ((uint64_t)nitems * cpp > P->coop_max) return;
    const uint32_t ntask = nitems * cpp;
    MPR__L uint32_t *em = (MPR__L uint32_t *)(smem + P->root_off_wc), *emp = em + (n + 31u) / 32u;
    MPR__GP_XF(P);
    for (uint32_t task = MPR__GROUP(); task < ntask; task += MPR__NGROUPS()) {
        const mpr__gp_tile e = list[task / cpp];
        const uint32_t cc = task % cpp;
        const uint32_t cx = cc % f, cy = (cc / f) % f, cz = is3d ? cc / (f * f) : 0u;
        const uint32_t i0 = (e.xy & 0xffffu) * pe + cx * ce, j0 = (e.xy >> 16) * pe + cy * ce;
        const uint32_t k0 = e.z * pe + cz * ce;
        const int inside = i0 < P->w && j0 < P->h && (!is3d || k0 < P->d);
        const uint32_t i1 = inside ? (i0 + ce < P->w ? i0 + ce : P->w) - 1u : i0;
        const uint32_t j1 = inside ? (j0 + ce < P->h ? j0 + ce : P->h) - 1u : j0;
        const uint32_t k1 = is3d && inside ? (k0 + ce < P->d ? k0 + ce : P->d) - 1u : k0;
        MPR__BARRIER();         /* the previous child is done with group memory */
        if (lid == 0u) {
            uint32_t go = (uint32_t)inside;
            if (go && is3d && mpr__gp_hidden(arena, P, 1u, i0, j0, k1)) {
                go = 0u;
                if (P->stats) MPR__ATOM_ADD64(&ctr->culled[1], (uint64_t)1);
            } else if (go) {
                MPR__GIV b[3];
                MPR__GRN(box_)(xf, is3d, i0, i1, j0, j1, k0, k1, b);
                for (int a = 0; a < 3; a++) sbox[a] = MPR__GRN(v2_)(b[a]);
            }
            sflag[0] = go;
        }
        MPR__BARRIER();
        if (!sflag[0]) continue;
        const MPR__GIV bx = MPR__GRN(iv2_)(sbox[0]), by = MPR__GRN(iv2_)(sbox[1]), bz = MPR__GRN(iv2_)(sbox[2]);
        const uint2 hw = pool[e.pad];
        const uint32_t W = hw.y, hc = MPR__GP_WT_HEAD(W);
        MPR__G const uint32_t *woff = (MPR__G const uint32_t *)(pool + e.pad + 1u);
        MPR__G const uint4 *ef = (MPR__G const uint4 *)(pool + e.pad + hc);
        MPR__G const uint4 *eb = ef + hw.x;

        /* Forward, a wave at a time; each wave's first entry of this
         * thread is loaded during the wave before. (Only entries of the
         * wave tape are written in st, and only they are read after.) */
        uint32_t qa = woff[0], qb = W ? woff[1] : 0u;
        uint4 pf = qa + lid < qb ? ef[qa + lid] : MPR__GP_U4Z;
        for (uint32_t w = 0; w < W; w++) {
            const uint4 first = pf;
            const uint32_t qn = w + 2u <= W ? woff[w + 2u] : qb;
            if (qb + lid < qn) pf = ef[qb + lid];
            for (uint32_t q = qa + lid; q < qb; q += G) {
                const uint4 c = q == qa + lid ? first : ef[q];
                const MPR__GIV a = MPR__GSN(wref_)(c.y, val, bx, by, bz, consts);
                const MPR__GIV b = c.z == MPR__GP_NONE ? MPR__GM(iv_make)(0, 0)
                                                       : MPR__GSN(wref_)(c.z, val, bx, by, bz, consts);
                int ch = 0;
                const MPR__GIV r = MPR__GM(iv_op)((int)(c.x & 0xffu), a, b, S, &ch);
                val[c.x >> 16] = MPR__GRN(v2_)(r);
                st[c.w & 0x3fffffffu] = (uint8_t)((uint32_t)MPR__GRN(dem_)(P->demand != 0u, c.x, a, b, ch) | (c.w >> 30));
            }
            qa = qb;
            qb = qn;
            MPR__BARRIER();
        }
        const MPR__GIV res = MPR__GSN(wref_)(P->sched_res, val, bx, by, bz, consts);
        const int cls = res.hi < 0 ? -1 : (res.lo >= 0 ? 1 : 0);
        const uint32_t np = pool[e.tape].x;     /* the parent's tape, as the stats count it */
        if (lid == 0u && P->stats) {
            MPR__ATOM_ADD64(&ctr->tiles[1], (uint64_t)1);
            MPR__ATOM_ADD64(&ctr->tape_sum[1], (uint64_t)np);
            MPR__ATOM_ADD64(&ctr->interval_clauses, (uint64_t)np);
            if (cls < 0) MPR__ATOM_ADD64(&ctr->filled[1], (uint64_t)1);
            else if (cls > 0) MPR__ATOM_ADD64(&ctr->empty[1], (uint64_t)1);
            else MPR__ATOM_ADD64(&ctr->amb[1], (uint64_t)1);
        }
        if (!is3d && cls != 0) {
            mpr__gp_fill_bits(arena, P, i0, j0, ce, cls < 0, lid, G);
            continue;
        }
        if (cls > 0) continue;
        if (cls < 0) {
            if (lid == 0u)
                MPR__ATOM_MAX64(mpr__gp_hm(arena, P, 1u) + (size_t)(j0 / ce) * P->hmw[1] + i0 / ce,
                                mpr__gp_hm_pack(k1 + 1u, e.tape));
            continue;
        }

        /* Backward: live entries, last wave first. */
        for (uint32_t q = lid; q < nbits / 32u; q += G) live[q] = 0u;
        for (uint32_t q = lid; q < nsw; q += G) used[q] = 0u;
        for (uint32_t q = lid; q < (n + 31u) / 32u; q += G) em[q] = 0u;
        MPR__BARRIER();
        if (lid == 0u) {
            if (P->sched_resbit != MPR__GP_NONE) live[P->sched_resbit >> 5] = 1u << (P->sched_resbit & 31u);
            used[0] |= 7u;
            if (!MPR__GP_HCONST(rout)) used[MPR__GP_HOUT(rout) >> 5] |= 1u << (MPR__GP_HOUT(rout) & 31u);
        }
        MPR__BARRIER();
        for (uint32_t w = W; w-- > 0u;) {
            const uint32_t q1 = woff[w + 1u];
            for (uint32_t q = woff[w] + lid; q < q1; q += G) {
                const uint4 b = eb[q];
                if (!((live[b.y >> 5] >> (b.y & 31u)) & 1u)) continue;
                const uint32_t c = st[b.x], ch = c & 3u;
                st[b.x] = (uint8_t)(c | 4u);
                if (b.z != MPR__GP_NONE && ch != 2u) MPR__ATOM_OR(&live[b.z >> 5], 1u << (b.z & 31u));
                if (b.w != MPR__GP_NONE && ch != 1u) MPR__ATOM_OR(&live[b.w >> 5], 1u << (b.w & 31u));
            }
            MPR__BARRIER();
        }

        /* The child's tape, unless it saves too little over the parent's. */
        uint32_t total;
        const uint32_t base = MPR__GSN(emit_wt_)(arena, P, st, eb, hw.x, used, pre, em, emp, stmp, sflag, np, &total);
        if (lid == 0u)
            mpr__gp_push(arena, P, 2u, base == MPR__GP_NONE ? e.tape : base, e.tape, i0 / ce, j0 / ce, k0 / ce);
        MPR__BARRIER();         /* (see the root kernel) */
    }
}

/* ---- level 1 for long tapes: a group per coop_c children -------------- */

/* References of a compact wave tape (gp-format.h), values in group memory. */
MPR__DEV MPR__GIV MPR__GSN(cref_)(uint32_t r, MPR__L const MPR__GR2 *val, MPR__GIV bx, MPR__GIV by,
                                   MPR__GIV bz, MPR__G const MPR__GR *consts) {
    if (r < 3u) return r == 0u ? bx : (r == 1u ? by : bz);
    if (r & MPR__GP_REF_CONST) return MPR__GRN(civ_)(consts[r & ~MPR__GP_REF_CONST]);
    return MPR__GRN(iv2_)(val[r - 3u]);
}

/* Root clause c as it goes into a shortened tape, given its state (choice
 * | live << 2); as emit_. */
MPR__DEV int MPR__GSN(emit_s_)(uint2 c, uint32_t s, MPR__PRIVATE uint2 *out) {
    if (!(s & 4u)) return 0;
    const uint32_t op = c.x & 0xffu, ch = s & 3u;
    if (ch && mpr__op_is_choice((int)op)) {
        const uint32_t fl = (c.x >> 8) & 0xffu, o = c.x >> 16;
        const uint32_t src = ch == 1u ? (c.y & 0xffffu) : (c.y >> 16);
        const uint32_t sc = ch == 1u ? (fl & MPR__ARG_A_CONST) : (fl & MPR__ARG_B_CONST);
        if (!sc && src == o) return 0;
        c = MPR__U2((uint32_t)MPR_OP_COPY | ((sc ? MPR__ARG_A_CONST : 0u) << 8) | (o << 16), src);
    }
    *out = c;
    return 1;
}

/* The compact form of the group-per-child level 1 (coop_fmt 1): a group
 * takes coop_c children of one root tile from the coop list at once and
 * walks the tile's compact wave tape (gp-format.h) a wave at a time, the
 * group's threads splitting the wave's entries x children, so an entry is
 * loaded once for all of them and a barrier serves them all; then marks
 * live entries last wave first and writes each ambiguous child's tape,
 * in the root tile's tape order, with the clauses and slot numbering the
 * other form writes. A child's state has the wave tape's K places (at
 * most coop_k), not a byte per root clause, and its values K places too
 * where the root's schedule has more wave slots (coop_vw), so more
 * children fit a multiprocessor. Outputs as the per-thread level 1. */
MPR__DEV void MPR__GSN(coop2_)(MPR__G uint8_t *arena, MPR__PC mpr__gp_params *P, MPR__L uint8_t *smem,
                                const int S) {
    const uint32_t G = MPR__LSIZE(), lid = MPR__LID();
    MPR__G uint2 *pool = mpr__gp_pool(arena, P);
    MPR__G const MPR__GR *consts = MPR__GRN(consts_)(arena, P);
    MPR__G mpr__gp_counters *ctr = mpr__gp_ctr(arena, P);
    const uint32_t ns = P->root_ns, nsw = (ns + 31u) / 32u, rout = P->root_out;
    const uint32_t NC = P->coop_c, cs = NC >= 8u ? 3u : (NC >= 4u ? 2u : (NC >= 2u ? 1u : 0u));
    const uint32_t Kc = P->coop_k, nkw = (Kc + 31u) / 32u;
    const uint32_t nv = P->coop_vw ? P->sched_wslots : Kc;      /* values a child */
    const uint32_t B = MPR__GP_COOP2_BLOCK(nsw, Kc, nv, (uint32_t)sizeof(MPR__GR2));
    const uint32_t o_st = MPR__GP_COOP2_OFF_ST(nsw, nkw), o_val = MPR__GP_COOP2_OFF_VAL(nsw, nkw, Kc);
    MPR__L uint8_t *blk = smem + 64;            /* (the first 64 bytes: flags, unused here) */
#define MPR__GP_C2_BOX(c) ((MPR__L MPR__GR2 *)(blk + (size_t)(c) * B))
#define MPR__GP_C2_CF(c) ((MPR__L uint32_t *)(blk + (size_t)(c) * B + 48u))
#define MPR__GP_C2_USED(c) ((MPR__L uint32_t *)(blk + (size_t)(c) * B + MPR__GP_COOP2_OFF_USED))
#define MPR__GP_C2_PRE(c) (MPR__GP_C2_USED(c) + nsw)
#define MPR__GP_C2_EM(c) (MPR__GP_C2_USED(c) + 2u * nsw)
#define MPR__GP_C2_EMP(c) (MPR__GP_C2_EM(c) + nkw)
#define MPR__GP_C2_ST(c) ((MPR__L uint32_t *)(blk + (size_t)(c) * B + o_st))
#define MPR__GP_C2_VAL(c) ((MPR__L MPR__GR2 *)(blk + (size_t)(c) * B + o_val))
    MPR__G const mpr__gp_tile *list = mpr__gp_list(arena, P, MPR__GP_LIST_COOP);
    const uint32_t pe = P->edge[0], ce = P->edge[1], f = pe / ce;
    const int is3d = (int)P->is3d;
    const uint32_t cpp = is3d ? f * f * f : f * f, gpp = cpp >> cs;
    const uint32_t nitems = ctr->n[MPR__GP_LIST_COOP] < P->cap[MPR__GP_LIST_COOP] ? ctr->n[MPR__GP_LIST_COOP]
                                                                                  : P->cap[MPR__GP_LIST_COOP];
    /* Too many children for a group each: the per-thread level 1 takes
     * this list too (mpr__gp_tiles_, decided alike from the same count). */
    if ((uint64_t)nitems * cpp > P->coop_max) return;
    const uint32_t ntask = nitems * gpp;
    MPR__GP_XF(P);
    for (uint32_t task = MPR__GROUP(); task < ntask; task += MPR__NGROUPS()) {
        const mpr__gp_tile e = list[task / gpp];
        const uint32_t cc0 = (task % gpp) << cs;
        MPR__BARRIER();         /* the previous children are done with group memory */
        if (lid < NC) {
            /* thread c: child c's box, and whether it is to be done */
            const uint32_t cc = cc0 + lid;
            const uint32_t cx = cc % f, cy = (cc / f) % f, cz = is3d ? cc / (f * f) : 0u;
            const uint32_t i0 = (e.xy & 0xffffu) * pe + cx * ce, j0 = (e.xy >> 16) * pe + cy * ce;
            const uint32_t k0 = e.z * pe + cz * ce;
            uint32_t go = i0 < P->w && j0 < P->h && (!is3d || k0 < P->d);
            const uint32_t i1 = go ? (i0 + ce < P->w ? i0 + ce : P->w) - 1u : i0;
            const uint32_t j1 = go ? (j0 + ce < P->h ? j0 + ce : P->h) - 1u : j0;
            const uint32_t k1 = is3d && go ? (k0 + ce < P->d ? k0 + ce : P->d) - 1u : k0;
            if (go && is3d && mpr__gp_hidden(arena, P, 1u, i0, j0, k1)) {
                go = 0u;
                if (P->stats) MPR__ATOM_ADD64(&ctr->culled[1], (uint64_t)1);
            } else if (go) {
                MPR__GIV b[3];
                MPR__GRN(box_)(xf, is3d, i0, i1, j0, j1, k0, k1, b);
                for (int a = 0; a < 3; a++) MPR__GP_C2_BOX(lid)[a] = MPR__GRN(v2_)(b[a]);
            }
            MPR__GP_C2_CF(lid)[2] = go;
        }
        MPR__BARRIER();
        uint32_t gm = 0;
        for (uint32_t c = 0; c < NC; c++) gm |= MPR__GP_C2_CF(c)[2] << c;
        const uint2 hw = pool[e.pad];
        const uint32_t W = hw.y, K = hw.x, hc = MPR__GP_WT2_HEAD(W), resref = pool[e.pad + 1u].x;
        const uint32_t resp = pool[e.pad + 1u].y;
        MPR__G const uint32_t *woff = (MPR__G const uint32_t *)(pool + e.pad + 2u);
        MPR__G const uint4 *ef = (MPR__G const uint4 *)(pool + e.pad + hc);
        MPR__G const uint4 *eb = ef + K;
        const uint32_t np = pool[e.tape].x;     /* the parent's tape, as the stats count it */

        /* Forward, a wave at a time: item p is entry qa + p / coop_c of
         * child p % coop_c (the children of an entry load it together). */
        uint32_t qa = W ? woff[0] : 0u, qb = W ? woff[1] : 0u;
        const uint32_t pf_on = P->coop_pf, lq = lid >> cs;
        uint4 pf = pf_on && gm && qa + lq < qb ? ef[qa + lq] : MPR__GP_U4Z;
        for (uint32_t w = 0; gm && w < W; w++) {
            const uint32_t qn = w + 2u <= W ? woff[w + 2u] : qb;
            const uint4 first = pf;
            if (pf_on && qb + lq < qn) pf = ef[qb + lq];   /* the next wave's first item, during this one */
            for (uint32_t p = lid; p < ((qb - qa) << cs); p += G) {
                const uint32_t c = p & (NC - 1u);
                if (!((gm >> c) & 1u)) continue;
                const uint4 x = pf_on && p == lid ? first : ef[qa + (p >> cs)];
                MPR__L const MPR__GR2 *sb = MPR__GP_C2_BOX(c);
                MPR__L MPR__GR2 *val = MPR__GP_C2_VAL(c);
                const MPR__GIV bx = MPR__GRN(iv2_)(sb[0]), by = MPR__GRN(iv2_)(sb[1]), bz = MPR__GRN(iv2_)(sb[2]);
                const MPR__GIV a = MPR__GSN(cref_)(x.y, val, bx, by, bz, consts);
                const MPR__GIV b = x.z == MPR__GP_NONE ? MPR__GM(iv_make)(0, 0)
                                                       : MPR__GSN(cref_)(x.z, val, bx, by, bz, consts);
                int ch = 0;
                const MPR__GIV r = MPR__GM(iv_op)((int)(x.x & 0xffu), a, b, S, &ch);
                val[x.x >> 16] = MPR__GRN(v2_)(r);
                MPR__GP_C2_ST(c)[x.w & 0x3fffffffu] = (uint32_t)MPR__GRN(dem_)(P->demand != 0u, x.x, a, b, ch) | (x.w >> 30);
            }
            qa = qb;
            qb = qn;
            MPR__BARRIER();
        }
        /* Thread c: child c's class and its outputs other than a tape. */
        if (lid < NC && ((gm >> lid) & 1u)) {
            MPR__L const MPR__GR2 *sb = MPR__GP_C2_BOX(lid);
            const MPR__GIV res = MPR__GSN(cref_)(resref, MPR__GP_C2_VAL(lid), MPR__GRN(iv2_)(sb[0]), MPR__GRN(iv2_)(sb[1]),
                                                  MPR__GRN(iv2_)(sb[2]), consts);
            const int cls = res.hi < 0 ? -1 : (res.lo >= 0 ? 1 : 0);
            if (P->stats) {
                MPR__ATOM_ADD64(&ctr->tiles[1], (uint64_t)1);
                MPR__ATOM_ADD64(&ctr->tape_sum[1], (uint64_t)np);
                MPR__ATOM_ADD64(&ctr->interval_clauses, (uint64_t)np);
                if (cls < 0) MPR__ATOM_ADD64(&ctr->filled[1], (uint64_t)1);
                else if (cls > 0) MPR__ATOM_ADD64(&ctr->empty[1], (uint64_t)1);
                else MPR__ATOM_ADD64(&ctr->amb[1], (uint64_t)1);
            }
            const uint32_t cc = cc0 + lid;
            const uint32_t cx = cc % f, cy = (cc / f) % f, cz = is3d ? cc / (f * f) : 0u;
            const uint32_t i0 = (e.xy & 0xffffu) * pe + cx * ce, j0 = (e.xy >> 16) * pe + cy * ce;
            const uint32_t k0 = e.z * pe + cz * ce;
            const uint32_t k1 = is3d ? (k0 + ce < P->d ? k0 + ce : P->d) - 1u : 0u;
            if (is3d && cls < 0)
                MPR__ATOM_MAX64(mpr__gp_hm(arena, P, 1u) + (size_t)(j0 / ce) * P->hmw[1] + i0 / ce,
                                mpr__gp_hm_pack(k1 + 1u, e.tape));
            /* state: 1 filled, 2 empty (2D: to fill), 3 ambiguous */
            MPR__GP_C2_CF(lid)[2] = cls < 0 ? 1u : (cls > 0 ? 2u : 3u);
        }
        MPR__BARRIER();
        uint32_t am = 0;
        for (uint32_t c = 0; c < NC; c++) {
            if (!((gm >> c) & 1u)) continue;
            const uint32_t k = MPR__GP_C2_CF(c)[2];
            if (k == 3u) am |= 1u << c;
            else if (!is3d) {
                const uint32_t cc = cc0 + c, cx = cc % f, cy = (cc / f) % f;
                mpr__gp_fill_bits(arena, P, (e.xy & 0xffffu) * pe + cx * ce, (e.xy >> 16) * pe + cy * ce, ce,
                                  k == 1u, lid, G);
            }
        }
        /* Backward: live entries, last wave first, for the ambiguous
         * children. (Every thread runs every barrier below, with empty
         * loops when no child is ambiguous: PoCL 3.1 ran a thread-0 block
         * of an `if` that held barriers on other threads.) */
        const uint32_t npw = am ? (np + 31u) / 32u : 0u;
        for (uint32_t p = lid; p < (nsw + npw) << cs; p += G) {
            const uint32_t c = p & (NC - 1u), q = p >> cs;
            if (!((am >> c) & 1u)) continue;
            if (q < nsw) MPR__GP_C2_USED(c)[q] = 0u;
            else MPR__GP_C2_EM(c)[q - nsw] = 0u;
        }
        MPR__BARRIER();
        if (lid < NC && ((am >> lid) & 1u)) {
            MPR__L uint32_t *used = MPR__GP_C2_USED(lid);
            used[0] |= 7u;
            if (!MPR__GP_HCONST(rout)) used[MPR__GP_HOUT(rout) >> 5] |= 1u << (MPR__GP_HOUT(rout) & 31u);
            if (resp != MPR__GP_NONE) MPR__GP_C2_ST(lid)[resp] |= 4u;
        }
        MPR__BARRIER();
        for (uint32_t w = am ? W : 0u; w-- > 0u;) {
            const uint32_t q0 = woff[w], q1 = woff[w + 1u];
            for (uint32_t p = lid; p < ((q1 - q0) << cs); p += G) {
                const uint32_t c = p & (NC - 1u), q = q0 + (p >> cs);
                if (!((am >> c) & 1u)) continue;
                MPR__L uint32_t *stc = MPR__GP_C2_ST(c);
                const uint32_t s = stc[q], ch = s & 3u;
                if (!(s & 4u)) continue;
                const uint32_t pr = eb[q].z, pa = pr & 0xffffu, pb = pr >> 16;
                if (pa != 0xffffu && ch != 2u) MPR__ATOM_OR(&stc[pa], 4u);
                if (pb != 0xffffu && ch != 1u) MPR__ATOM_OR(&stc[pb], 4u);
            }
            MPR__BARRIER();
        }
        /* The children's tapes: the clauses each writes, marked by
         * their place in the parent's tape, and the slots they use. */
        for (uint32_t p = lid; p < (K << cs); p += G) {
            const uint32_t c = p & (NC - 1u), q = p >> cs;
            if (!((am >> c) & 1u)) continue;
            const uint32_t s = MPR__GP_C2_ST(c)[q];
            if (!(s & 4u)) continue;
            const uint4 b = eb[q];
            uint2 cl;
            if (b.w == MPR__GP_NONE || !MPR__GSN(emit_s_)(MPR__U2(b.x, b.y), s, &cl)) continue;
            MPR__ATOM_OR(&MPR__GP_C2_EM(c)[b.w >> 5], 1u << (b.w & 31u));
            MPR__GSN(mark_used_)(MPR__GP_C2_USED(c), cl);
        }
        MPR__BARRIER();
        if (lid < NC && ((am >> lid) & 1u)) {
            /* thread c: child c's places, slots and cells (as place_) */
            MPR__L uint32_t *em = MPR__GP_C2_EM(lid), *emp = MPR__GP_C2_EMP(lid);
            MPR__L uint32_t *used = MPR__GP_C2_USED(lid), *pre = MPR__GP_C2_PRE(lid), *cf = MPR__GP_C2_CF(lid);
            uint32_t total = 0, acc = 0;
            for (uint32_t q = 0; q < npw; q++) {
                emp[q] = total;
                total += MPR__POPC(em[q]);
            }
            for (uint32_t q = 0; q < nsw; q++) {
                pre[q] = acc;
                acc += MPR__POPC(used[q]);
            }
            const int want = (uint64_t)total * P->min_keep < (uint64_t)np * (P->min_keep - 1u);
            const uint32_t base = want ? mpr__gp_alloc(arena, P, total + 1u) : MPR__GP_NONE;
            if (base != MPR__GP_NONE) {
                MPR__ATOM_MAX(&ctr->max_slots, acc);
                if (acc > P->nslots) MPR__ATOM_OR(&ctr->overflow, MPR__GP_OVF_SLOTS);
            }
            cf[0] = base;
            cf[1] = acc;
            cf[3] = total;
        }
        MPR__BARRIER();
        for (uint32_t p = lid; p < (K << cs); p += G) {
            const uint32_t c = p & (NC - 1u), q = p >> cs;
            if (!((am >> c) & 1u)) continue;
            const uint32_t base = MPR__GP_C2_CF(c)[0];
            const uint32_t s = MPR__GP_C2_ST(c)[q];
            if (base == MPR__GP_NONE || !(s & 4u)) continue;
            const uint4 b = eb[q];
            uint2 cl;
            if (b.w == MPR__GP_NONE || !MPR__GSN(emit_s_)(MPR__U2(b.x, b.y), s, &cl)) continue;
            MPR__L const uint32_t *em = MPR__GP_C2_EM(c);
            const uint32_t pos = MPR__GP_C2_EMP(c)[b.w >> 5] + MPR__POPC(em[b.w >> 5] & ((1u << (b.w & 31u)) - 1u));
            pool[base + 1u + pos] = MPR__GSN(renumber_)(MPR__GP_C2_USED(c), MPR__GP_C2_PRE(c), cl);
        }
        MPR__BARRIER();
        if (lid < NC && ((am >> lid) & 1u)) {
            MPR__L uint32_t *cf = MPR__GP_C2_CF(lid);
            const uint32_t base = cf[0];
            if (base != MPR__GP_NONE)
                pool[base] = MPR__GSN(header_)(P, MPR__GP_C2_USED(lid), MPR__GP_C2_PRE(lid), cf[3], cf[1]);
            const uint32_t cc = cc0 + lid;
            const uint32_t cx = cc % f, cy = (cc / f) % f, cz = is3d ? cc / (f * f) : 0u;
            const uint32_t i0 = (e.xy & 0xffffu) * pe + cx * ce, j0 = (e.xy >> 16) * pe + cy * ce;
            const uint32_t k0 = e.z * pe + cz * ce;
            mpr__gp_push(arena, P, 2u, base == MPR__GP_NONE ? e.tape : base, e.tape, i0 / ce, j0 / ce, k0 / ce);
        }
        MPR__BARRIER();         /* (see the root kernel) */
    }
#undef MPR__GP_C2_BOX
#undef MPR__GP_C2_CF
#undef MPR__GP_C2_USED
#undef MPR__GP_C2_PRE
#undef MPR__GP_C2_EM
#undef MPR__GP_C2_EMP
#undef MPR__GP_C2_ST
#undef MPR__GP_C2_VAL
}

/* ---- points: a thread per pixel or voxel ----------------------------- */

MPR__DEV MPR__GR MPR__GSN(walk_pt_)(MPR__G const uint2 *c, uint32_t n, uint32_t out,
                                    MPR__G const MPR__GR *consts, MPR__GS MPR__GR *sp, size_t stride) {
    uint2 next = n ? c[0] : MPR__U2(0u, 0u);
    for (uint32_t i = 0; i < n; i++) {
        uint32_t op, fl, o, a, b;
        mpr__gp_decode(next, &op, &fl, &o, &a, &b);
        if (i + 1u < n) next = c[i + 1u];
        const MPR__GR x = (fl & MPR__ARG_A_CONST) ? consts[a] : sp[(size_t)a * stride];
        const MPR__GR y = (fl & MPR__ARG_B_CONST) ? consts[b] : sp[(size_t)b * stride];
        sp[(size_t)o * stride] = MPR__GM(pt_op)((int)op, x, y);
    }
    return MPR__GP_HCONST(out) ? consts[MPR__GP_HOUT(out)] : sp[(size_t)MPR__GP_HOUT(out) * stride];
}

/* Forward-mode derivatives along a tape (n clauses, header y `out`): the
 * seeds are in slots 0..2 of sd (value and its three partials), the
 * result's value and gradient come back. */
MPR__DEV MPR__GDV MPR__GSN(walk_dv_)(MPR__G const uint2 *c, uint32_t n, uint32_t out,
                                     MPR__G const MPR__GR *consts, MPR__GS MPR__GR4 *sd, size_t stride) {
    for (uint32_t q = 0; q < n; q++) {
        uint32_t op, fl, o, a, b;
        mpr__gp_decode(c[q], &op, &fl, &o, &a, &b);
        MPR__GDV va, vb;
        if (fl & MPR__ARG_A_CONST) va = MPR__GM(dv_make)(consts[a], 0, 0, 0);
        else { const MPR__GR4 t = sd[(size_t)a * stride]; va = MPR__GM(dv_make)(t.x, t.y, t.z, t.w); }
        if (fl & MPR__ARG_B_CONST) vb = MPR__GM(dv_make)(consts[b], 0, 0, 0);
        else { const MPR__GR4 t = sd[(size_t)b * stride]; vb = MPR__GM(dv_make)(t.x, t.y, t.z, t.w); }
        const MPR__GDV r = MPR__GM(dv_op)((int)op, va, vb);
        sd[(size_t)o * stride] = MPR__GR4M(r.v, r.dx, r.dy, r.dz);
    }
    if (MPR__GP_HCONST(out)) return MPR__GM(dv_make)(consts[MPR__GP_HOUT(out)], 0, 0, 0);
    const MPR__GR4 t = sd[(size_t)MPR__GP_HOUT(out) * stride];
    return MPR__GM(dv_make)(t.x, t.y, t.z, t.w);
}

/* Groups of 64: one 8x8 leaf tile (2D) or 4x4x4 (3D). Brute force (2D):
 * the 8x8 blocks of the whole image, with the root tape. */
MPR__DEV void MPR__GSN(points_)(MPR__G uint8_t *arena, MPR__PC mpr__gp_params *P, MPR__L uint8_t *smem) {
    const uint32_t lid = MPR__LID();
    const uint32_t gid = MPR__GROUP() * 64u + lid;
    MPR__G uint2 *pool = mpr__gp_pool(arena, P);
    MPR__G const MPR__GR *consts = MPR__GRN(consts_)(arena, P);
    MPR__G mpr__gp_counters *ctr = mpr__gp_ctr(arena, P);
#if !defined(MPR__GP_CUDA)
    MPR__L uint32_t *sw = (MPR__L uint32_t *)smem;          /* 64 words (CUDA: a ballot instead) */
#endif
#ifdef MPR__GS_GLOBAL
    const size_t stride = P->scratch_stride;
    MPR__G MPR__GR *sp = (MPR__G MPR__GR *)(arena + P->off_scratch) + gid;
#else
    const size_t stride = 64u;
    MPR__L MPR__GR *sp = (MPR__L MPR__GR *)(smem + 256) + lid;
    (void)gid;
#endif
    const int is3d = (int)P->is3d;
    const uint32_t lev = P->nlev;
    const uint32_t nbx = (P->w + 7u) / 8u;
    const uint32_t nitems = P->brute ? nbx * ((P->h + 7u) / 8u)
                                     : (ctr->n[lev] < P->cap[lev] ? ctr->n[lev] : P->cap[lev]);
    MPR__G const mpr__gp_tile *list = mpr__gp_list(arena, P, lev);
    MPR__GP_XF(P);
    for (uint32_t it = MPR__GROUP(); it < nitems; it += MPR__NGROUPS()) {
        mpr__gp_tile e;
        if (P->brute) { e.tape = 0u; e.xy = (it % nbx) | ((it / nbx) << 16); e.z = 0u; e.pad = 0u; }
        else e = list[it];
        uint32_t i, j, k = 0;
        if (is3d) {
            i = (e.xy & 0xffffu) * 4u + (lid & 3u);
            j = (e.xy >> 16) * 4u + ((lid >> 2) & 3u);
            k = e.z * 4u + (lid >> 4);
        } else {
            i = (e.xy & 0xffffu) * 8u + (lid & 7u);
            j = (e.xy >> 16) * 8u + (lid >> 3);
        }
#if defined(MPR__GP_POINTS_SERIAL) && !defined(MPR__GP_CUDA)
        /* The barrier-free variant (OpenCL on CPU devices, where a work
         * item runs alone anyway, and whose compilers may mishandle the
         * barriers below: PoCL 5.0 aborts on them): in 2D the first 8
         * threads each take a row of the 8x8 block, 8 samples in turn,
         * and write its byte. */
        if (!is3d) {
            if (lid < 8u) {
                const uint2 hd = pool[e.tape];
                const int fits = MPR__GP_HNS(hd.y) <= P->nslots;
                const uint32_t row = (e.xy >> 16) * 8u + lid;
                uint32_t byte = 0, evals = 0;
                for (uint32_t q = 0; q < 8u; q++) {
                    const uint32_t col = (e.xy & 0xffffu) * 8u + q;
                    if (col >= P->w || row >= P->h) continue;
                    if (!fits) { MPR__ATOM_OR(&ctr->overflow, MPR__GP_OVF_SLOTS); continue; }
                    MPR__GR p[3];
                    MPR__GRN(point_)(xf, 0, col, row, 0u, p);
                    sp[0] = p[0]; sp[stride] = p[1]; sp[2u * stride] = p[2];
                    const MPR__GR f = MPR__GSN(walk_pt_)(pool + e.tape + 1u, hd.x, hd.y, consts, sp, stride);
                    evals++;
                    byte |= (uint32_t)(f < 0) << q;
                }
                if (P->stats) {
                    mpr__gp_count(&ctr->points, evals);
                    mpr__gp_count(&ctr->point_clauses, evals * hd.x);
                }
                (arena + P->off_bits)[(size_t)row * P->pitch + (e.xy & 0xffffu)] = (uint8_t)byte;
            }
            continue;
        }
        (void)sw;
#endif
        int active = i < P->w && j < P->h && (!is3d || k < P->d);
        if (active && is3d && mpr__gp_hidden(arena, P, lev, i, j, k)) active = 0;
        const uint2 hd = pool[e.tape];
        if (MPR__GP_HNS(hd.y) > P->nslots) {
            if (active) MPR__ATOM_OR(&ctr->overflow, MPR__GP_OVF_SLOTS);
            active = 0;
        }
        MPR__GR f = 1;
        if (active) {
            MPR__GR p[3];
            MPR__GRN(point_)(xf, is3d, i, j, k, p);
            sp[0] = p[0]; sp[stride] = p[1]; sp[2u * stride] = p[2];
            f = MPR__GSN(walk_pt_)(pool + e.tape + 1u, hd.x, hd.y, consts, sp, stride);
        }
        if (P->stats) {
            mpr__gp_count(&ctr->points, (uint32_t)active);
            mpr__gp_count(&ctr->point_clauses, active ? hd.x : 0u);
        }
        const uint32_t in = active && f < 0;
        if (!is3d) {
            MPR__G uint8_t *bits = arena + P->off_bits;
#if defined(MPR__GP_CUDA)
            /* Warp w holds rows 4w .. 4w + 3 of the 8x8 block, 8 lanes a row. */
            const uint32_t m = __ballot_sync(0xffffffffu, in);
            const uint32_t lane = lid & 31u;
            if (lane < 4u) bits[(size_t)((e.xy >> 16) * 8u + (lid >> 5) * 4u + lane) * P->pitch + (e.xy & 0xffffu)] = (uint8_t)(m >> (8u * lane));
#else
            sw[lid] = in;
            MPR__GP_POINTS_BARRIER();
            if (lid < 8u) {
                uint32_t byte = 0;
                for (uint32_t q = 0; q < 8u; q++) byte |= sw[lid * 8u + q] << q;
                bits[(size_t)((e.xy >> 16) * 8u + lid) * P->pitch + (e.xy & 0xffffu)] = (uint8_t)byte;
            }
            MPR__GP_POINTS_BARRIER();
#endif
            continue;
        }
        /* 3D: the highest filled voxel of each column, straight into the
         * pixels' heightmap. (A reduction over the 16 columns in group
         * memory first was mis-run by PoCL 3.1.) */
        if (in) MPR__ATOM_MAX64(mpr__gp_hm(arena, P, lev) + (size_t)j * P->w + i,
                                mpr__gp_hm_pack(k + 1u, P->demand == 2u ? e.pad : e.tape));
        MPR__GP_POINTS_BARRIER();         /* (see the root kernel) */
    }
}

/* 3D brute force: a thread per pixel marches from the nearest layer down
 * to the first filled voxel. Groups of 64 = 8x8 pixels. */
MPR__DEV void MPR__GSN(brute3d_)(MPR__G uint8_t *arena, MPR__PC mpr__gp_params *P, MPR__L uint8_t *smem) {
    const uint32_t lid = MPR__LID();
    const uint32_t gid = MPR__GROUP() * 64u + lid;
    MPR__G uint2 *pool = mpr__gp_pool(arena, P);
    MPR__G const MPR__GR *consts = MPR__GRN(consts_)(arena, P);
    MPR__G mpr__gp_counters *ctr = mpr__gp_ctr(arena, P);
#ifdef MPR__GS_GLOBAL
    const size_t stride = P->scratch_stride;
    MPR__G MPR__GR *sp = (MPR__G MPR__GR *)(arena + P->off_scratch) + gid;
    (void)smem;
#else
    const size_t stride = 64u;
    MPR__L MPR__GR *sp = (MPR__L MPR__GR *)(smem + 256) + lid;
    (void)gid;
#endif
    const uint32_t nbx = (P->w + 7u) / 8u, nb = nbx * ((P->h + 7u) / 8u);
    const uint2 hd = pool[0];
    MPR__GP_XF(P);
    for (uint32_t it = MPR__GROUP(); it < nb; it += MPR__NGROUPS()) {
        const uint32_t i = (it % nbx) * 8u + (lid & 7u), j = (it / nbx) * 8u + (lid >> 3);
        if (i >= P->w || j >= P->h) continue;
        uint32_t evals = 0, depth = 0;
        for (uint32_t k = P->d; k-- > 0u;) {
            MPR__GR p[3];
            MPR__GRN(point_)(xf, 1, i, j, k, p);
            sp[0] = p[0]; sp[stride] = p[1]; sp[2u * stride] = p[2];
            const MPR__GR f = MPR__GSN(walk_pt_)(pool + 1u, hd.x, hd.y, consts, sp, stride);
            evals++;
            if (f < 0) { depth = k + 1u; break; }
        }
        mpr__gp_hm(arena, P, P->nlev)[(size_t)j * P->w + i] = mpr__gp_hm_pack(depth, 0u);
        if (P->stats) {
            MPR__ATOM_ADD64(&ctr->points, (uint64_t)evals);
            MPR__ATOM_ADD64(&ctr->point_clauses, (uint64_t)evals * hd.x);
        }
    }
}

/* ---- 3D output: depth, normals, shading ------------------------------ */

/* Groups of 64 = 8x8 pixels; the normal at the visible voxel with the
 * tape of the tile it lies in, seeded with the view's Jacobian as the CPU
 * backend does (the gradient comes out in screen-aligned coordinates). */
MPR__DEV void MPR__GSN(merge_)(MPR__G uint8_t *arena, MPR__PC mpr__gp_params *P, MPR__L uint8_t *smem) {
    const uint32_t lid = MPR__LID();
    const uint32_t gid = MPR__GROUP() * 64u + lid;
    MPR__G uint2 *pool = mpr__gp_pool(arena, P);
    MPR__G const MPR__GR *consts = MPR__GRN(consts_)(arena, P);
#ifdef MPR__GS_GLOBAL
    const size_t stride = P->scratch_stride;
    MPR__G MPR__GR4 *sd = (MPR__G MPR__GR4 *)(arena + P->off_scratch) + gid;
    (void)smem;
#else
    const size_t stride = 64u;
    MPR__L MPR__GR4 *sd = (MPR__L MPR__GR4 *)smem + lid;
    (void)gid;
#endif
    const uint32_t nbx = (P->w + 7u) / 8u, nb = nbx * ((P->h + 7u) / 8u);
    MPR__G uint16_t *o_depth = P->off_depth ? (MPR__G uint16_t *)(arena + P->off_depth) : 0;
    MPR__G uint8_t *o_norm = P->off_norm ? arena + P->off_norm : 0;
    MPR__G uint8_t *o_shade = P->off_shade ? arena + P->off_shade : 0;
    float light[3];
    light[0] = P->light[0]; light[1] = P->light[1]; light[2] = P->light[2];
    MPR__GP_XF(P);
    for (uint32_t it = MPR__GROUP(); it < nb; it += MPR__NGROUPS()) {
        const uint32_t i = (it % nbx) * 8u + (lid & 7u), j = (it / nbx) * 8u + (lid >> 3);
        if (i >= P->w || j >= P->h) continue;
        uint64_t h = mpr__gp_hm(arena, P, P->nlev)[(size_t)j * P->w + i];
        for (uint32_t l = 0; l < P->nlev; l++) {
            const uint64_t v = mpr__gp_hm(arena, P, l)[(size_t)(j / P->edge[l]) * P->hmw[l] + i / P->edge[l]];
            h = v > h ? v : h;
        }
        const uint32_t depth = (uint32_t)(h >> 32), tape = (uint32_t)h;
        const size_t px = (size_t)(P->h - 1u - j) * P->w + i;
        if (o_depth) o_depth[px] = (uint16_t)depth;
        if (!P->want_normals) continue;
        float nrm[3];
        nrm[0] = 0.0f; nrm[1] = 0.0f; nrm[2] = 1.0f;
        if (depth) {
            const uint32_t k = depth - 1u;
            const double sx = mpr__world(xf, 0, i), sy = mpr__world(xf, 1, j), sz = mpr__world(xf, 2, k);
            MPR__GR p[3];
            float J[9];
            MPR__GPOINT(xf, sx, sy, sz, p);
            mpr__jacobian(xf, sx, sy, sz, J);
            sd[0] = MPR__GR4M(p[0], J[0], J[1], J[2]);
            sd[stride] = MPR__GR4M(p[1], J[3], J[4], J[5]);
            sd[2u * stride] = MPR__GR4M(p[2], J[6], J[7], J[8]);
            const uint2 hd = pool[tape];
            /* A tape above the slot bound cannot occur: the frame that made
             * it was flagged and is rendered again; skip it to be safe. */
            const MPR__GDV g = MPR__GP_HNS(hd.y) > P->nslots ? MPR__GM(dv_make)(0, 0, 0, 0)
                               : MPR__GSN(walk_dv_)(pool + tape + 1u, hd.x, hd.y, consts, sd, stride);
            MPR__GNORMAL(g.dx, g.dy, g.dz, nrm);
        }
        if (o_norm)
            for (int q = 0; q < 3; q++) o_norm[3 * px + q] = depth ? mpr__normal_byte(nrm[q]) : (uint8_t)0u;
        if (o_shade) {
            const uint8_t g = depth ? mpr__shade_byte(nrm, light) : (uint8_t)0u;
            if (P->shade_rgb) { o_shade[3 * px] = g; o_shade[3 * px + 1] = g; o_shade[3 * px + 2] = g; }
            else o_shade[px] = g;
        }
    }
}

/* ---- the kernels ----------------------------------------------------- */

MPR__GP_KERNEL void MPR__GP_LB(1024) MPR__GKN(root_s)(MPR__KERNEL_ARGS) {
    MPR__SMEM_DECL
    MPR__GSN(root_)(arena, P, MPR__SMEM, 1);
}
MPR__GP_KERNEL void MPR__GP_LB_TILES MPR__GKN(tiles_s)(MPR__G uint8_t *arena, MPR__PC mpr__gp_params *P,
                                                     uint32_t level MPR__SMEM_PARAM) {
    MPR__SMEM_DECL
    MPR__GSN(tiles_)(arena, P, MPR__SMEM, 1, level);
}
#ifndef MPR__GP_DOUBLE
MPR__GP_KERNEL void MPR__GP_LB(1024) MPR__GKN(root_f)(MPR__KERNEL_ARGS) {
    MPR__SMEM_DECL
    MPR__GSN(root_)(arena, P, MPR__SMEM, 0);
}
MPR__GP_KERNEL void MPR__GP_LB_TILES MPR__GKN(tiles_f)(MPR__G uint8_t *arena, MPR__PC mpr__gp_params *P,
                                                     uint32_t level MPR__SMEM_PARAM) {
    MPR__SMEM_DECL
    MPR__GSN(tiles_)(arena, P, MPR__SMEM, 0, level);
}
#endif
MPR__GP_KERNEL void MPR__GP_LB(1024) MPR__GKN(coop_s)(MPR__KERNEL_ARGS) {
    MPR__SMEM_DECL
    if (P->coop_fmt) MPR__GSN(coop2_)(arena, P, MPR__SMEM, 1);
    else MPR__GSN(coop_)(arena, P, MPR__SMEM, 1);
}
#ifndef MPR__GP_DOUBLE
MPR__GP_KERNEL void MPR__GP_LB(1024) MPR__GKN(coop_f)(MPR__KERNEL_ARGS) {
    MPR__SMEM_DECL
    if (P->coop_fmt) MPR__GSN(coop2_)(arena, P, MPR__SMEM, 0);
    else MPR__GSN(coop_)(arena, P, MPR__SMEM, 0);
}
#endif
MPR__GP_KERNEL void MPR__GP_LB(64) MPR__GKN(points)(MPR__KERNEL_ARGS) {
    MPR__SMEM_DECL
    MPR__GSN(points_)(arena, P, MPR__SMEM);
}
MPR__GP_KERNEL void MPR__GP_LB(64) MPR__GKN(brute3d)(MPR__KERNEL_ARGS) {
    MPR__SMEM_DECL
    MPR__GSN(brute3d_)(arena, P, MPR__SMEM);
}
MPR__GP_KERNEL void MPR__GP_LB(64) MPR__GKN(merge)(MPR__KERNEL_ARGS) {
    MPR__SMEM_DECL
    MPR__GSN(merge_)(arena, P, MPR__SMEM);
}

#undef MPR__GSN
#undef MPR__GKN
#undef MPR__GP_POINTS_BARRIER
#undef MPR__GP_XF
#undef MPR__GP_LB
#undef MPR__GP_LB_TILES
#undef MPR__GP_U4Z
