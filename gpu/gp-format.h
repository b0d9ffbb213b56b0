/*
 * gp-format.h - the data the GPU pipeline's host side and its kernels
 * share: the per-frame parameter block, the counter block, tile lists and
 * the device tape format. Plain C with fixed-width types and doubles only,
 * laid out so that C, nvcc and OpenCL C agree on every offset (8-byte
 * fields first; the host checks sizes with static assertions).
 *
 * THE ARENA. A backend keeps all its device memory in one allocation, the
 * arena; the parameter block gives each buffer's byte offset in it:
 *
 *   pool      tapes, in 8-byte cells (uint2): the root tape at cell 0, the
 *             root's wave schedules behind it, shortened tapes behind those
 *             (bump-allocated by the kernels; pool_top counts them)
 *   consts    the root tape's constants (float, and double for f64)
 *   lists     per level, the tiles that level evaluates (mpr__gp_tile)
 *   chw       per-thread min/max choices of the per-thread levels
 *   scratch   slot arrays of kernels whose slots do not fit group memory
 *   bits      2D: one bit per pixel
 *   hm        3D: heightmaps, one per tile level and one per pixel
 *   images    3D: depth, normals, shading (tight, row 0 at the top)
 *
 * DEVICE TAPE FORMAT (pool cells, uint2). A tape is named by the cell
 * index of its header.
 *   header   x: number of clauses
 *            y: bits 0..15 the result (slot, or constant index), 16..30
 *               the slots the tape uses, 31 the result is a constant
 *   clause   x: bits 0..7 op, 8..15 flags (MPR__ARG_*_CONST, and at a
 *               min/max MPR__GP_FL_LT / _GT: the sign demand), 16..31 out
 *            y: bits 0..15 a, 16..31 b (slot or constant; b = 0 if unary)
 * A shortened tape is a subset of the root's clauses in the root's order
 * (a decided min/max becomes COPY of the chosen operand, or disappears
 * when that operand already sits in the output slot). Tapes written by the
 * root level renumber the slots they use densely (x, y, z stay 0..2);
 * lower levels keep their parent's numbering.
 *
 * ROOT WAVE SCHEDULE (pool cells, see libmpr/core/waves.h): steps x
 * threads entries of two cells each, forward then backward, then one
 * 32-bit barrier flag per step.
 *   forward   op | flags << 8 | wave slot << 16;  a;  b;  root clause
 *   backward  root clause;  live bit of itself;  of a's producer;  of b's
 * WAVE TAPE (pool cells; written by the root for a tile of the coop list,
 * read by the group-per-child level 1): the tile's live schedule entries
 * grouped by wave.
 *   cell 0   x: entries K, y: waves W
 *   then     W + 1 wave offsets (u32, two a cell): wave w is entries
 *            [off[w], off[w + 1]); padded to MPR__GP_WT_HEAD(W) cells
 *   then     K forward entries (two cells each), then K backward entries,
 *            as in the root's schedule, except that a min/max the tile
 *            decided is COPY of its chosen operand (b none) with the
 *            choice in bits 30..31 of the forward entry's clause word (its
 *            backward entry is unchanged: the choice picks the operand).
 * References of the forward entries: 0..2 x, y, z; MPR__GP_REF_CONST | k;
 * 3 + wave slot.
 * COMPACT WAVE TAPE (coop_fmt 1): a child's state is numbered by entry,
 * and so are its values unless the root's schedule has fewer wave slots
 * than coop_k (coop_vw: then by wave slot, as above), so its arrays have
 * K places, not a byte per root clause; the entries of a wave are in
 * live-bit order.
 *   cell 0   x: entries K, y: waves W;  cell 1: x the result's reference,
 *            y its entry (MPR__GP_NONE when the result is no clause)
 *   then     W + 1 wave offsets from cell 2, padded to MPR__GP_WT2_HEAD(W)
 *   forward  op | flags << 8 | value << 16;  a;  b;  entry | choice << 30
 *            (values and references by entry: 0..2, MPR__GP_REF_CONST | k,
 *            3 + producer entry; coop_vw: by wave slot, as above)
 *   backward the root clause (its two cells, as in the root tape);  a's
 *            producer entry | b's << 16 (0xffff where that operand is no
 *            clause, or the tile chose the other);  the clause's place in
 *            the root tile's tape (MPR__GP_NONE if it is not there) Live bits are numbered by wave, each wave padded to 32,
 * so no 32-bit word holds bits of two waves (a thread reads its own bit
 * while others set bits of earlier waves with atomics).
 */
#ifndef MPR_GP_FORMAT_H
#define MPR_GP_FORMAT_H

#define MPR__GP_REF_CONST 0x80000000u
/* Flags (bits 8..15 of a clause's or forward entry's first word) beside
 * MPR__ARG_A_CONST (1) and MPR__ARG_B_CONST (2): a min/max whose value
 * the result needs only through "< 0" (LT) or "> 0" (GT), from
 * mpr__tape_demand_zero at upload. Frames with P->demand set choose by
 * it where the intervals do not (mpr__iv_signch); every other reader of
 * the flags tests the two operand bits alone. */
#define MPR__GP_FL_LT 4u
#define MPR__GP_FL_GT 8u
#define MPR__GP_NONE 0xffffffffu

/* Header y: result (bits 0..15), slots used (16..30), constant (31). */
#define MPR__GP_HOUT(y) ((y) & 0xffffu)
#define MPR__GP_HNS(y) (((y) >> 16) & 0x7fffu)
#define MPR__GP_HCONST(y) ((y) >> 31)
#define MPR__GP_OUT_CONST 0x80000000u

/* Overflow flags (counters.overflow): the host grows the buffer and
 * renders the frame again. */
#define MPR__GP_OVF_POOL 1u
#define MPR__GP_OVF_LIST 2u
#define MPR__GP_OVF_SLOTS 4u     /* a tape uses more slots than this frame's bound */

/* Tile levels (level 0 is the root) and lists: list l (1 ..) holds the
 * ambiguous tiles of level l - 1, which level l evaluates; the last list
 * feeds the per-sample level. */
#define MPR__GP_MAXLEV 4
#define MPR__GP_NLISTS (MPR__GP_MAXLEV + 1)
/* The list the group-per-child level 1 reads (root tiles with a wave tape;
 * mpr__gp_tile.pad is the wave tape's cell). */
#define MPR__GP_LIST_COOP MPR__GP_NLISTS
/* Cells of a wave tape's header and offsets (even, so entries are 16-byte
 * aligned behind an even first cell). */
#define MPR__GP_WT_HEAD(W) ((1u + ((W) + 2u) / 2u + 1u) & ~1u)

#define MPR__GP_WT2_HEAD(W) ((2u + ((W) + 2u) / 2u + 1u) & ~1u)
/* Group memory of the compact coop kernel (bytes): 64 bytes of flags,
 * then per child a block of MPR__GP_COOP2_BLOCK bytes: its box (3 x r2
 * bytes, 48 at most), 4 words (tape, slots, state, clauses), used and
 * prefix words of the root's slots (nsw each), bits and prefix words of
 * the parent tape's places (nkw each, nkw = (k + 31) / 32), a state word
 * an entry (choice | live << 2), then nv values of r2 bytes (k, or the
 * root's wave slots). */
#define MPR__GP_COOP2_OFF_USED 64u
#define MPR__GP_COOP2_OFF_ST(nsw, nkw) (MPR__GP_COOP2_OFF_USED + 8u * (nsw) + 8u * (nkw))
#define MPR__GP_COOP2_OFF_VAL(nsw, nkw, k) ((MPR__GP_COOP2_OFF_ST(nsw, nkw) + 4u * (k) + 15u) & ~15u)
#define MPR__GP_COOP2_BLOCK(nsw, k, nv, r2) (MPR__GP_COOP2_OFF_VAL(nsw, ((k) + 31u) / 32u, k) + (nv) * (r2))

/* One tile of a list: its tape, and its position in units of its edge. */
typedef struct mpr__gp_tile {
    uint32_t tape;
    uint32_t xy;        /* x | y << 16 */
    uint32_t z;
    uint32_t pad;       /* coop list: the tile's wave tape; other lists: its value tape (demand 2) */
} mpr__gp_tile;

/* Device counters, zeroed before every frame; copied back after it. */
typedef struct mpr__gp_counters {
    uint64_t tiles[MPR__GP_MAXLEV], filled[MPR__GP_MAXLEV], empty[MPR__GP_MAXLEV];
    uint64_t amb[MPR__GP_MAXLEV], culled[MPR__GP_MAXLEV], tape_sum[MPR__GP_MAXLEV];
    uint64_t points, point_clauses, interval_clauses;
    uint32_t pool_top;          /* cells allocated behind root_cells */
    uint32_t overflow;          /* MPR__GP_OVF_* */
    uint32_t max_slots;         /* most slots a root-level tape uses */
    uint32_t n[MPR__GP_NLISTS + 1];  /* list lengths (index = list) */
    uint32_t wt_kmax;           /* most entries of a compact wave tape the root counted */
    uint32_t pad[2];
} mpr__gp_counters;

/* What the compiled leaf kernel of a frame reads (inside the parameter
 * block; the kernel is text, mpr__cuda_leaf_text in cuda/cuda-backend.cu,
 * which declares the same struct and checks its size and offsets): per
 * root tile of a 2D frame its choice words (tile-major, `words` a tile)
 * and whether it is ambiguous (a uint32 each), and the mask bits it
 * writes. */
typedef struct mpr__gp_leaf {
    uint64_t off_jw, off_jcls, off_bits;    /* arena offsets, bytes */
    uint32_t w, h, edge, ntx, words, pitch;
    /* the compiled root (tuning jroot) counts its tiles when `stats`:
     * the counters at off_ctr, their arrays MPR__GP_MAXLEV (`maxlev`) long */
    uint64_t off_ctr;
    uint32_t stats, maxlev;
} mpr__gp_leaf;

/* What the compiled 3D kernels of a frame read (tuning jit3d; the kernels
 * are text, mpr__cuda_leaf_text in cuda/cuda-backend.cu, which declares
 * the same struct and checks its size): per root tile its choice words
 * (index (z * nty + y) * ntx + x, `words` a tile, written by the root for
 * every filled or ambiguous tile), the last level's list and its length
 * (a uint32 at off_n), the heightmaps of levels 0 .. nlev (the per-pixel
 * one last) and the images the merge writes (offset 0: not drawn). */
typedef struct mpr__gp_leaf3 {
    uint64_t off_jw, off_list, off_plist, off_n, off_points;   /* off_plist: list nlev - 1 */
    uint64_t off_hm[MPR__GP_MAXLEV + 1];
    uint64_t off_depth, off_norm, off_shade;
    /* mode 2 (tuning jit3d=2): the last interval level is compiled too
     * (mpr__tiles_k3d, a block a parent of list nlev - 1, a thread a
     * child, guided by the root tile's words): each ambiguous child's
     * refined words at off_w + 4 * words * (its list entry's `tape`),
     * which the points then take; the counters at off_ctr */
    uint64_t off_ctr, off_w;
    uint32_t w, h, d, nlev;
    uint32_t edge[MPR__GP_MAXLEV];
    uint32_t hmw[MPR__GP_MAXLEV + 1], mode;
    uint32_t ntx, nty, words, cap;
    uint32_t stats, want_normals, shade_rgb, pcap;   /* pcap: list nlev - 1's capacity */
    float light[3], pad2;
} mpr__gp_leaf3;

/* The parameters of one frame (in device memory; read by every kernel). */
typedef struct mpr__gp_params {
    mpr__xform xf;
#if defined(MPR__GP_TEST_SKEW)
    uint64_t mpr__skew;         /* test only (tests/test-cuda.c): a device build whose
                                   layout differs from the host's, for the layout check */
#endif
    /* arena offsets, bytes */
    uint64_t off_pool, off_consts, off_consts_d, off_ctr, off_chw, off_scratch, off_bits;
    uint64_t off_list[MPR__GP_NLISTS + 1];
    uint64_t off_hm[MPR__GP_MAXLEV + 1];
    uint64_t off_depth, off_norm, off_shade, off_gray;
    uint64_t scratch_stride;    /* slot arrays in scratch: columns (threads) */
    /* the view */
    uint32_t w, h, d, is3d;
    uint32_t stats, want_normals, shade_rgb, pitch;   /* pitch: bytes per bit row */
    uint32_t brute;             /* every sample runs the root tape */
    uint32_t gray_stride;       /* 2D into a device image: its row stride */
    float light[3];
    uint32_t ntiles[3];         /* root tiles per axis */
    /* the hierarchy: nlev tile levels, edge of each; hmw: heightmap row
     * widths (cells) per level, the per-pixel one last */
    uint32_t nlev;
    uint32_t edge[MPR__GP_MAXLEV];
    uint32_t hmw[MPR__GP_MAXLEV + 1];
    uint32_t cap[MPR__GP_NLISTS + 1];
    /* tapes */
    uint32_t pool_cap;          /* cells */
    uint32_t root_cells;        /* cells of the root tape and its schedules */
    uint32_t root_n, root_ns, root_out;   /* clauses, slots, header y */
    uint32_t nslots, nlive, nchw;         /* per-thread slot bound, its live words, choice words */
    /* the root's wave schedule for this frame's group size */
    uint32_t sched, sched_steps, sched_threads, sched_wslots, sched_res, sched_bits, sched_resbit;
    uint32_t min_keep;          /* keep the parent's tape unless shortening drops 1/min_keep */
    /* the group-per-child level 1: root tiles whose shortened tape has at
     * least coop_min clauses go to it (MPR__GP_NONE: none do), unless
     * they have more than coop_max children in all (then the per-thread
     * level 1 takes them); the root counts the schedule's sched_waves
     * waves at byte root_off_wc of its group memory, the coop kernel keeps
     * its bit masks of root clauses there */
    uint32_t sched_waves, coop_min, root_off_wc, coop_max;
    uint32_t coop_cpp;          /* (host only: level 1's children a root tile) */
    /* the wave tape's format: 0 the root schedule's wave slots, one child
     * a group; 1 compact (below), coop_c children a group, wave tapes of
     * at most coop_k entries (a root tile with more goes to the
     * per-thread level 1) */
    uint32_t coop_fmt, coop_c, coop_k;
    uint32_t coop_pf;           /* compact: load each wave's first entry a wave ahead */
    uint32_t coop_vw;           /* compact: values by the root's wave slots */
    /* compiled leaves (CUDA, tuning jit; leaf.words 0: off): the root
     * writes each ambiguous 2D tile's choice words, clause jit_map[k] of
     * the pool (cells) giving the k-th min/max, and skips the lower
     * levels; a compiled kernel evaluates those tiles' pixels */
    uint32_t jit_map;
    /* min/max choose by the sign demand as well (MPR__GP_FL_LT / _GT):
     * 0 never; 1 at every level (float frames that draw no values:
     * masks, depth); 2 below the root only (float frames with normals
     * under tuning demand=2: the root tiles' tapes stay value tapes, and
     * the tiles below carry theirs in mpr__gp_tile.pad for the
     * heightmaps, whose tapes give the normals) */
    uint32_t demand;
    mpr__gp_leaf leaf;
    /* compiled 3D points and merge (CUDA, tuning jit3d; leaf3.words 0:
     * off): the root also writes the choice words of each filled or
     * ambiguous 3D root tile, through jit_map as in 2D, and the levels
     * below run as usual */
    mpr__gp_leaf3 leaf3;
} mpr__gp_params;

/*
 * THE MESHER'S POINTS (mpr__gp_k_mesh, gp-pipeline.h; host side
 * gp-mesh.c). A batch is one buffer of its own, not the frame's arena:
 *
 *   consts    the root tape's float constants
 *   tapes     the batch's shortened tapes (pool cells, the device tape
 *             format above, slots renumbered densely: x, y, z stay 0..2)
 *   tape_of   per point, the cell of its tape's header
 *   xyz       x of every point, then y, then z
 *             (intervals: the lower bounds of every box)
 *   aux       (crossings) per point the edge's ends p0, p1 along its
 *             axis, the first guess t, the end values f0, f1 (five float
 *             arrays), then a word axis | steps << 8 (libmpr/mesh/mesh-refine.h);
 *             (intervals) the upper bounds, then per box where its choices go
 *   out       per point f (values); f, df/dx, df/dy, df/dz (derivs);
 *             those and the refined point x, y, z and a pad (crossings);
 *             the interval lo, hi (intervals)
 *   ch        (intervals) choice bytes: clause i of a box at its place + 64 i
 *   scratch   slot columns, `stride` threads apart
 * A launch reads [0, off_out) and writes [off_out, off_scratch), which
 * goes back to the host.
 *
 * consts and tapes come first, so that the calls of one batch of blocks
 * (its corners, then its crossings) send them once: a later call uploads
 * from off_tape_of on. The parameters travel by value as the kernel's
 * second argument.
 */
#define MPR__GP_MESH_VALUES 0u
#define MPR__GP_MESH_DERIVS 1u
#define MPR__GP_MESH_CROSSINGS 2u
#define MPR__GP_MESH_INTERVALS 3u
/* Bytes of a point's output and of one slot of its scratch column. */
#define MPR__GP_MESH_OUT_UNIT(mode) \
    ((mode) == MPR__GP_MESH_VALUES ? 4u : (mode) == MPR__GP_MESH_DERIVS ? 16u : (mode) == MPR__GP_MESH_CROSSINGS ? 32u : 8u)
#define MPR__GP_MESH_SLOT_UNIT(mode) \
    ((mode) == MPR__GP_MESH_VALUES ? 4u : (mode) == MPR__GP_MESH_INTERVALS ? 8u : 16u)
typedef struct mpr__gp_mesh_params {
    uint64_t off_consts, off_tapes, off_tape_of, off_xyz, off_aux, off_out, off_ch, off_scratch;
    uint32_t n_points;
    uint32_t mode;              /* MPR__GP_MESH_* */
    uint32_t stride;            /* threads of the launch */
    uint32_t nslots;            /* the most slots a tape of the batch uses */
} mpr__gp_mesh_params;

/* Group memory of the root kernel (bytes): box and flags, scan scratch,
 * live bits, used-slot bits and their prefix counts, then (group memory
 * variant) choice bytes and wave-slot values. `nbits` is the schedule's
 * live bits (a multiple of 32), `ns` the root's slots, `n` its clauses. */
#define MPR__GP_ROOT_OFF_LIVE 4352u
#define MPR__GP_ROOT_OFF_USED(nbits) (MPR__GP_ROOT_OFF_LIVE + 4u * ((nbits) / 32u))
#define MPR__GP_ROOT_OFF_PRE(nbits, ns) (MPR__GP_ROOT_OFF_USED(nbits) + 4u * (((ns) + 31u) / 32u))
#define MPR__GP_ROOT_OFF_ST(nbits, ns) ((MPR__GP_ROOT_OFF_PRE(nbits, ns) + 4u * (((ns) + 31u) / 32u) + 15u) & ~15u)
#define MPR__GP_ROOT_OFF_VAL(nbits, ns, n) ((MPR__GP_ROOT_OFF_ST(nbits, ns) + (n) + 15u) & ~15u)
/* Device-memory variant: choices and values per group in scratch. */
#define MPR__GP_ROOT_SCRATCH(n, nw, r2) ((((n) + 15u) & ~15u) + (size_t)(nw) * (r2))

/* THE LAYOUT CHECK. Every field the host and the kernels share, as
 * X(type, field); S(type) for each struct's size. The OpenCL backend runs
 * mpr__gp_k_layout (gp-pipeline.h) once when it is created: the kernel
 * writes the device compiler's offsets and sizes in this order (8 bytes
 * each, at MPR__GP_LAYOUT_OUT in the buffer it is given) and the backend
 * compares them with its own, so a driver that lays a struct out
 * differently is an error at creation, not a fault or a wrong image. */
#define MPR__GP_LAYOUT(X, S)                                                                 \
    X(mpr__gp_tile, tape) X(mpr__gp_tile, xy) X(mpr__gp_tile, z) X(mpr__gp_tile, pad)          \
    S(mpr__gp_tile)                                                                           \
    X(mpr__gp_counters, tiles) X(mpr__gp_counters, filled) X(mpr__gp_counters, empty)          \
    X(mpr__gp_counters, amb) X(mpr__gp_counters, culled) X(mpr__gp_counters, tape_sum)         \
    X(mpr__gp_counters, points) X(mpr__gp_counters, point_clauses)                             \
    X(mpr__gp_counters, interval_clauses) X(mpr__gp_counters, pool_top)                        \
    X(mpr__gp_counters, overflow) X(mpr__gp_counters, max_slots) X(mpr__gp_counters, n)        \
    X(mpr__gp_counters, wt_kmax) X(mpr__gp_counters, pad) S(mpr__gp_counters)                                              \
    X(mpr__xform, m) X(mpr__xform, lo) X(mpr__xform, step) X(mpr__xform, z2d)                  \
    X(mpr__xform, identity) X(mpr__xform, pad) S(mpr__xform)                                  \
    X(mpr__gp_params, xf) X(mpr__gp_params, off_pool) X(mpr__gp_params, off_consts)            \
    X(mpr__gp_params, off_consts_d) X(mpr__gp_params, off_ctr) X(mpr__gp_params, off_chw)      \
    X(mpr__gp_params, off_scratch) X(mpr__gp_params, off_bits) X(mpr__gp_params, off_list)     \
    X(mpr__gp_params, off_hm) X(mpr__gp_params, off_depth) X(mpr__gp_params, off_norm)         \
    X(mpr__gp_params, off_shade) X(mpr__gp_params, off_gray) X(mpr__gp_params, scratch_stride) \
    X(mpr__gp_params, w) X(mpr__gp_params, h) X(mpr__gp_params, d) X(mpr__gp_params, is3d)     \
    X(mpr__gp_params, stats) X(mpr__gp_params, want_normals) X(mpr__gp_params, shade_rgb)      \
    X(mpr__gp_params, pitch) X(mpr__gp_params, brute) X(mpr__gp_params, gray_stride)           \
    X(mpr__gp_params, light) X(mpr__gp_params, ntiles) X(mpr__gp_params, nlev)                 \
    X(mpr__gp_params, edge) X(mpr__gp_params, hmw) X(mpr__gp_params, cap)                      \
    X(mpr__gp_params, pool_cap) X(mpr__gp_params, root_cells) X(mpr__gp_params, root_n)        \
    X(mpr__gp_params, root_ns) X(mpr__gp_params, root_out) X(mpr__gp_params, nslots)           \
    X(mpr__gp_params, nlive) X(mpr__gp_params, nchw) X(mpr__gp_params, sched)                  \
    X(mpr__gp_params, sched_steps) X(mpr__gp_params, sched_threads)                            \
    X(mpr__gp_params, sched_wslots) X(mpr__gp_params, sched_res) X(mpr__gp_params, sched_bits) \
    X(mpr__gp_params, sched_resbit) X(mpr__gp_params, min_keep) X(mpr__gp_params, sched_waves)  \
    X(mpr__gp_params, coop_min) X(mpr__gp_params, root_off_wc) X(mpr__gp_params, coop_max)    \
    X(mpr__gp_params, coop_cpp) X(mpr__gp_params, coop_fmt)    \
    X(mpr__gp_params, coop_c) X(mpr__gp_params, coop_k) X(mpr__gp_params, coop_pf)             \
    X(mpr__gp_params, coop_vw) X(mpr__gp_params, jit_map) X(mpr__gp_params, demand)          \
    X(mpr__gp_params, leaf) X(mpr__gp_leaf, off_jw) X(mpr__gp_leaf, off_jcls)                  \
    X(mpr__gp_leaf, off_bits) X(mpr__gp_leaf, w) X(mpr__gp_leaf, h) X(mpr__gp_leaf, edge)      \
    X(mpr__gp_leaf, ntx) X(mpr__gp_leaf, words) X(mpr__gp_leaf, pitch) X(mpr__gp_leaf, off_ctr)  \
    X(mpr__gp_leaf, stats) X(mpr__gp_leaf, maxlev) S(mpr__gp_leaf)                             \
    X(mpr__gp_params, leaf3) X(mpr__gp_leaf3, off_jw) X(mpr__gp_leaf3, words)                  \
    X(mpr__gp_leaf3, mode) S(mpr__gp_leaf3) S(mpr__gp_params)
/* Where mpr__gp_k_layout writes (bytes into its buffer): the values (at
 * most MPR__GP_LAYOUT_MAX), then the copy of its parameter block. */
#define MPR__GP_LAYOUT_OUT 2048u
#define MPR__GP_LAYOUT_MAX 128u
#define MPR__GP_LAYOUT_COPY (MPR__GP_LAYOUT_OUT + 8u * MPR__GP_LAYOUT_MAX)
#define MPR__GP_LAYOUT_BYTES (MPR__GP_LAYOUT_COPY + 1024u)

#endif /* MPR_GP_FORMAT_H */
