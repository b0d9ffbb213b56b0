/*
 * kernels.cl - the kernels of the OpenCL backend (OpenCL C 1.2).
 *
 * The library compiles this text at run time from a string embedded at
 * build time (opencl/embed.sh), placed after:
 *   - a prelude: cl_khr_fp64, FP_CONTRACT OFF, uint8_t/uint16_t/uint32_t;
 *   - tape.h's clause struct and flags;
 *   - libmpr/mpr-math.h and mpr-math-rules.h (every op rule);
 *   - libmpr/mpr-sample.h (sample coordinates, tile boxes, Jacobian);
 *   - opencl/opencl-shared.h (tile entries, the counter block).
 * No op rule is written here: these kernels only schedule.
 *
 * SCHEDULING. A level is one launch of mpr_tiles over a list of parent
 * tiles; work item w takes child (w mod fan) of parent (w / fan), evaluates
 * it with intervals over the parent's tape and either marks it filled in a
 * per-level map, drops it as empty, or shortens the tape and appends the
 * child to the next list. The last level runs per point (mpr_points2d,
 * mpr_voxels). Work items loop over their work with a stride of the launch
 * size, so scratch is sized for the launch, not for the work.
 *
 * SCRATCH. Each work item owns column `gid` of three strided arrays:
 * slots[s * stride + gid] (intervals, floats or derivatives), choices
 * [i * stride + gid] (one byte per clause of the tape: the min/max choice,
 * then bit 7 = keep) and live[s * stride + gid] (slot liveness while
 * shortening). Neighbouring work items touch neighbouring addresses.
 *
 * SHORTENED TAPES keep the root tape's slot numbering (the scratch is
 * sized for the root tape anyway), so shortening is a liveness pass: a
 * clause is kept if it writes a live slot; a decided min/max becomes a COPY
 * of the winning operand (or disappears if that operand already is the
 * slot written). The kept clauses go to the clause pool at an offset taken
 * with atomic_add; when the pool is full the tile keeps its parent's tape,
 * which is valid there too (slower, never wrong) and the host grows the
 * pool before the next level.
 */

#define MPR__CL_KEEP 0x80u

/* ---- counters ------------------------------------------------------ */

/* A 64-bit counter made of two 32-bit words: a carry out of the low word
 * is added to the high word by the work item that caused it. */
static void mpr__cl_add64(volatile __global uint *c, ulong v) {
    uint lo = (uint)v, hi = (uint)(v >> 32);
    if (lo) {
        uint old = atomic_add(c, lo);
        if (old + lo < old) hi++;
    }
    if (hi) atomic_add(c + 1, hi);
}

static void mpr__cl_stat(volatile __global uint *ctr, uint level, uint field, ulong v) {
    mpr__cl_add64(ctr + MPR__CL_CTR_STATS + 12u * level + 2u * field, v);
}

static uint mpr__cl_pick(uint4 v, uint i) {
    return i == 0u ? v.x : i == 1u ? v.y : i == 2u ? v.z : v.w;
}

/* Index of the cell of level `l` holding sample column (x, y). */
static size_t mpr__cl_cell(uint4 off, uint4 tsz, uint l, uint W, uint x, uint y) {
    uint t = mpr__cl_pick(tsz, l), nx = (W + t - 1u) / t;
    return (size_t)mpr__cl_pick(off, l) + (size_t)(y / t) * nx + x / t;
}

/* 3D depth culling: is column block (x, y) of a level-`upto` tile already
 * covered at or above layer ztop by a filled tile of this level or of a
 * coarser one (whose cell contains the whole block)? */
static int mpr__cl_covered(__global const uint *maps, uint4 off, uint4 tsz, uint upto, uint W,
                           uint x, uint y, uint ztop) {
    for (uint l = 0; l <= upto; l++)
        if (maps[mpr__cl_cell(off, tsz, l, W, x, y)] > ztop) return 1;
    return 0;
}

/* ---- tape evaluation ----------------------------------------------- */

#define MPR__CL_AT(buf, s) (buf)[(size_t)(s) * stride + gid]

static mpr__iv mpr__cl_iarg(__global const float *consts, __global const mpr__iv *slots,
                           size_t stride, size_t gid, uint v, uint is_const) {
    if (is_const) {
        float c = consts[v];
        return mpr__iv_norm(mpr__iv_make(c, c));
    }
    return MPR__CL_AT(slots, v);
}

/* Interval value of a tape over a box; one choice byte per clause. */
static mpr__iv mpr__cl_eval_iv(__global const mpr__clause *tape, uint n, uint out, uint out_is_const,
                              __global const float *consts, __global mpr__iv *slots,
                              __global uchar *choices, size_t stride, size_t gid,
                              MPR__PRIVATE const mpr__iv *box, int sound) {
    if (out_is_const) {
        float c = consts[out];
        return mpr__iv_norm(mpr__iv_make(c, c));
    }
    MPR__CL_AT(slots, 0) = mpr__iv_norm(box[0]);
    MPR__CL_AT(slots, 1) = mpr__iv_norm(box[1]);
    MPR__CL_AT(slots, 2) = mpr__iv_norm(box[2]);
    for (uint i = 0; i < n; i++) {
        mpr__clause c = tape[i];
        mpr__iv a = mpr__cl_iarg(consts, slots, stride, gid, c.a, c.flags & MPR__ARG_A_CONST);
        mpr__iv b = mpr__cl_iarg(consts, slots, stride, gid, c.b, c.flags & MPR__ARG_B_CONST);
        int ch = 0;
        mpr__iv r = mpr__iv_op(c.op, a, b, sound, &ch);
        MPR__CL_AT(slots, c.out) = r;
        MPR__CL_AT(choices, i) = (uchar)ch;
    }
    return MPR__CL_AT(slots, out);
}

static float mpr__cl_eval_pt(__global const mpr__clause *tape, uint n, uint out, uint out_is_const,
                             __global const float *consts, __global float *slots, size_t stride,
                             size_t gid, float x, float y, float z) {
    if (out_is_const) return consts[out];
    MPR__CL_AT(slots, 0) = x;
    MPR__CL_AT(slots, 1) = y;
    MPR__CL_AT(slots, 2) = z;
    for (uint i = 0; i < n; i++) {
        mpr__clause c = tape[i];
        float a = (c.flags & MPR__ARG_A_CONST) ? consts[c.a] : MPR__CL_AT(slots, c.a);
        float b = (c.flags & MPR__ARG_B_CONST) ? consts[c.b] : MPR__CL_AT(slots, c.b);
        MPR__CL_AT(slots, c.out) = mpr__pt_op(c.op, a, b);
    }
    return MPR__CL_AT(slots, out);
}

static mpr__dv mpr__cl_eval_dv(__global const mpr__clause *tape, uint n, uint out, uint out_is_const,
                              __global const float *consts, __global mpr__dv *slots, size_t stride,
                              size_t gid, mpr__dv x, mpr__dv y, mpr__dv z) {
    if (out_is_const) return mpr__dv_make(consts[out], 0.0f, 0.0f, 0.0f);
    MPR__CL_AT(slots, 0) = x;
    MPR__CL_AT(slots, 1) = y;
    MPR__CL_AT(slots, 2) = z;
    for (uint i = 0; i < n; i++) {
        mpr__clause c = tape[i];
        mpr__dv a = (c.flags & MPR__ARG_A_CONST) ? mpr__dv_make(consts[c.a], 0.0f, 0.0f, 0.0f)
                                               : MPR__CL_AT(slots, c.a);
        mpr__dv b = (c.flags & MPR__ARG_B_CONST) ? mpr__dv_make(consts[c.b], 0.0f, 0.0f, 0.0f)
                                               : MPR__CL_AT(slots, c.b);
        MPR__CL_AT(slots, c.out) = mpr__dv_op(c.op, a, b);
    }
    return MPR__CL_AT(slots, out);
}

/* ---- tape shortening ----------------------------------------------- */

/* Shortens clauses [*off, *off + *len) of the pool with the choices left by
 * mpr__cl_eval_iv; on success *off and *len name the new tape, otherwise
 * (nothing to remove, or no pool space) they are left as they are. */
static void mpr__cl_shorten(__global mpr__clause *pool, MPR__PRIVATE uint *off,
                            MPR__PRIVATE uint *len, uint out, uint out_is_const,
                            __global uchar *choices, __global uchar *live, size_t stride,
                            size_t gid, uint n_slots, volatile __global uint *ctr,
                            uint pool_cap) {
    uint n = *len;
    if (out_is_const || n == 0u) return;
    __global const mpr__clause *tape = pool + *off;
    for (uint s = 0; s < n_slots; s++) MPR__CL_AT(live, s) = 0;
    MPR__CL_AT(live, out) = 1;
    uint kept = 0;
    int changed = 0;
    /* Backward: a clause matters iff the slot it writes is read later. */
    for (uint i = n; i-- > 0u;) {
        mpr__clause c = tape[i];
        uint ch = MPR__CL_AT(choices, i);
        if (!MPR__CL_AT(live, c.out)) { changed = 1; continue; }
        MPR__CL_AT(live, c.out) = 0;              /* written here: dead above */
        int mm = mpr__op_is_choice(c.op);
        if (!mm) ch = MPR__CHOICE_BOTH;
        int use_a = ch != MPR__CHOICE_B;
        int use_b = (mpr__op_arity(c.op) == 2) && ch != MPR__CHOICE_A;
        if (use_a && !(c.flags & MPR__ARG_A_CONST)) MPR__CL_AT(live, c.a) = 1;
        if (use_b && !(c.flags & MPR__ARG_B_CONST)) MPR__CL_AT(live, c.b) = 1;
        if (ch != MPR__CHOICE_BOTH) {
            changed = 1;
            int in_place = ch == MPR__CHOICE_A ? (!(c.flags & MPR__ARG_A_CONST) && c.a == c.out)
                                              : (!(c.flags & MPR__ARG_B_CONST) && c.b == c.out);
            if (in_place) { MPR__CL_AT(choices, i) = (uchar)ch; continue; }
        }
        MPR__CL_AT(choices, i) = (uchar)(ch | MPR__CL_KEEP);
        kept++;
    }
    if (!changed) return;
    uint base = atomic_add(&ctr[MPR__CL_CTR_POOL], kept);
    if (kept > pool_cap || base > pool_cap - kept) {
        ctr[MPR__CL_CTR_POOL_OVF] = 1u;
        return;
    }
    /* Forward: copy the kept clauses, decided min/max as copies. */
    __global mpr__clause *dst = pool + base;
    for (uint i = 0; i < n; i++) {
        uint ch = MPR__CL_AT(choices, i);
        if (!(ch & MPR__CL_KEEP)) continue;
        ch &= 3u;
        mpr__clause c = tape[i];
        if (ch != MPR__CHOICE_BOTH) {
            uint from_b = ch == MPR__CHOICE_B;
            uint is_const = c.flags & (from_b ? MPR__ARG_B_CONST : MPR__ARG_A_CONST);
            c.a = from_b ? c.b : c.a;
            c.b = 0u;
            c.op = (uchar)MPR_OP_COPY;
            c.flags = (uchar)(is_const ? MPR__ARG_A_CONST : 0u);
        }
        *dst++ = c;
    }
    *off = base;
    *len = kept;
}

static void mpr__cl_push(volatile __global uint *ctr, uint which, __global mpr__cl_tile *list,
                         uint cap, uint x0, uint y0, uint z0, uint off, uint len) {
    uint k = atomic_inc(&ctr[which]);
    if (k >= cap) { ctr[MPR__CL_CTR_LIST_OVF] = 1u; return; }
    mpr__cl_tile t;
    t.x0 = x0; t.y0 = y0; t.z0 = z0; t.off = off; t.len = len;
    t.pad[0] = 0u; t.pad[1] = 0u; t.pad[2] = 0u;
    list[k] = t;
}

/* ---- kernels ------------------------------------------------------- */

/*
 * One level of tiles (2D and 3D). Child c of a parent sits at
 *   (c mod fan_x, (c / fan_x) mod fan_y, fan_z - 1 - c / (fan_x fan_y))
 * in units of tsize from the parent's corner: nearest layer first.
 * maps: per-level cells (2D: 1 = filled; 3D: top filled layer + 1).
 */
__kernel void mpr_tiles(__global const mpr__xform *xfg, __global const float *consts,
                        __global mpr__clause *pool, volatile __global uint *ctr,
                        __global const mpr__cl_tile *in, ulong work_base, uint n_work,
                        uint fan_x, uint fan_y, uint fan_z, uint tsize, uint level, uint is2d,
                        uint W, uint H, uint D, __global uint *maps, uint4 map_off,
                        uint4 map_tsz, __global mpr__cl_tile *amb, __global mpr__cl_tile *filled,
                        uint list_cap, uint want_filled, __global mpr__iv *slots,
                        __global uchar *choices, __global uchar *live, uint stride_u,
                        uint n_slots, uint out, uint out_is_const, int sound, uint pool_cap,
                        uint want_stats) {
    mpr__xform xf = *xfg;
    size_t gid = get_global_id(0), gsz = get_global_size(0), stride = stride_u;
    ulong fan = (ulong)fan_x * fan_y * fan_z;
    for (size_t w0 = gid; w0 < n_work; w0 += gsz) {
        ulong w = work_base + w0;
        mpr__cl_tile p = in[w / fan];
        uint c = (uint)(w % fan);
        uint cz = fan_z - 1u - c / (fan_x * fan_y);
        uint x0 = p.x0 + (c % fan_x) * tsize, y0 = p.y0 + ((c / fan_x) % fan_y) * tsize;
        uint z0 = p.z0 + cz * tsize;
        if (x0 >= W || y0 >= H || z0 >= D) continue;
        uint x1 = min(x0 + tsize, W) - 1u, y1 = min(y0 + tsize, H) - 1u;
        uint z1 = min(z0 + tsize, D) - 1u;
        if (!is2d && mpr__cl_covered(maps, map_off, map_tsz, level, W, x0, y0, z1)) {
            if (want_stats) mpr__cl_stat(ctr, level, MPR__CL_STAT_CULLED, 1);
            continue;
        }
        mpr__iv box[3];
        mpr__box(&xf, (int)is2d, x0, x1, y0, y1, z0, z1, box);
        mpr__iv r = mpr__cl_eval_iv(pool + p.off, p.len, out, out_is_const, consts, slots, choices,
                                   stride, gid, box, sound);
        uint cls = r.hi < 0.0f ? MPR__CL_STAT_FILLED
                 : r.lo >= 0.0f ? MPR__CL_STAT_EMPTY : MPR__CL_STAT_AMBIG;
        if (want_stats) {
            mpr__cl_stat(ctr, level, MPR__CL_STAT_TILES, 1);
            mpr__cl_stat(ctr, level, MPR__CL_STAT_TAPE, p.len);
            mpr__cl_stat(ctr, level, cls, 1);
        }
        if (cls == MPR__CL_STAT_FILLED) {
            uint cell = mpr__cl_cell(map_off, map_tsz, level, W, x0, y0);
            if (is2d) maps[cell] = 1u;
            else atomic_max(&maps[cell], z1 + 1u);
            if (want_filled)
                mpr__cl_push(ctr, MPR__CL_CTR_FILLED + level, filled, list_cap, x0, y0, z0,
                             p.off, p.len);
        } else if (cls == MPR__CL_STAT_AMBIG) {
            uint off = p.off, len = p.len;
            mpr__cl_shorten(pool, &off, &len, out, out_is_const, choices, live, stride, gid,
                            n_slots, ctr, pool_cap);
            mpr__cl_push(ctr, MPR__CL_CTR_AMB + level, amb, list_cap, x0, y0, z0, off, len);
        }
    }
}

/* 2D pixels: fan_x * fan_y pixels per entry, straight into the mask (row 0
 * at the top, 255 = inside). */
__kernel void mpr_points2d(__global const mpr__xform *xfg, __global const float *consts,
                           __global const mpr__clause *pool, volatile __global uint *ctr,
                           __global const mpr__cl_tile *in, ulong work_base, uint n_work,
                           uint fan_x, uint fan_y, uint W, uint H, __global uchar *mask,
                           __global float *slots, uint stride_u, uint out, uint out_is_const,
                           uint want_stats) {
    mpr__xform xf = *xfg;
    size_t gid = get_global_id(0), gsz = get_global_size(0), stride = stride_u;
    ulong fan = (ulong)fan_x * fan_y;
    for (size_t w0 = gid; w0 < n_work; w0 += gsz) {
        ulong w = work_base + w0;
        mpr__cl_tile p = in[w / fan];
        uint c = (uint)(w % fan), px = p.x0 + c % fan_x, py = p.y0 + c / fan_x;
        if (px >= W || py >= H) continue;
        float q[3];
        mpr__point(&xf, mpr__world(&xf, 0, px), mpr__world(&xf, 1, py), xf.z2d, q);
        float f = mpr__cl_eval_pt(pool + p.off, p.len, out, out_is_const, consts, slots, stride,
                                  gid, q[0], q[1], q[2]);
        mask[(size_t)(H - 1u - py) * W + px] = f < 0.0f ? (uchar)255 : (uchar)0;
        if (want_stats) {
            mpr__cl_add64(ctr + MPR__CL_CTR_POINTS, 1);
            mpr__cl_add64(ctr + MPR__CL_CTR_PCLAUSES, p.len);
        }
    }
}

/* 3D voxels: one work item per pixel column of an entry, fan_z layers
 * deep, from the nearest layer down to the first filled voxel. */
__kernel void mpr_voxels(__global const mpr__xform *xfg, __global const float *consts,
                         __global const mpr__clause *pool, volatile __global uint *ctr,
                         __global const mpr__cl_tile *in, ulong work_base, uint n_work,
                         uint fan_x, uint fan_y, uint fan_z, uint W, uint H, uint D,
                         __global uint *maps, uint4 map_off, uint4 map_tsz,
                         __global float *slots, uint stride_u, uint out, uint out_is_const,
                         uint want_stats) {
    mpr__xform xf = *xfg;
    size_t gid = get_global_id(0), gsz = get_global_size(0), stride = stride_u;
    ulong fan = (ulong)fan_x * fan_y;
    for (size_t w0 = gid; w0 < n_work; w0 += gsz) {
        ulong w = work_base + w0;
        mpr__cl_tile p = in[w / fan];
        uint c = (uint)(w % fan), px = p.x0 + c % fan_x, py = p.y0 + c / fan_x;
        if (px >= W || py >= H || p.z0 >= D) continue;
        double sx = mpr__world(&xf, 0, px), sy = mpr__world(&xf, 1, py);
        uint ztop = min(p.z0 + fan_z, D) - 1u, pts = 0;
        for (uint z = ztop + 1u; z-- > p.z0;) {
            if (mpr__cl_covered(maps, map_off, map_tsz, 3u, W, px, py, z)) break;
            float q[3];
            mpr__point(&xf, sx, sy, mpr__world(&xf, 2, z), q);
            float f = mpr__cl_eval_pt(pool + p.off, p.len, out, out_is_const, consts, slots,
                                      stride, gid, q[0], q[1], q[2]);
            pts++;
            if (f < 0.0f) {
                atomic_max(&maps[mpr__cl_cell(map_off, map_tsz, 3u, W, px, py)], z + 1u);
                break;
            }
        }
        if (want_stats && pts) {
            mpr__cl_add64(ctr + MPR__CL_CTR_POINTS, pts);
            mpr__cl_add64(ctr + MPR__CL_CTR_PCLAUSES, (ulong)pts * p.len);
        }
    }
}

/* 2D: pixels of tiles found filled (levels 0 and 1) into the mask; the
 * pixels of ambiguous subtiles were written by mpr_points2d, the rest stay
 * 0. */
__kernel void mpr_compose2d(__global const uint *maps, uint4 map_off, uint4 map_tsz, uint W,
                            uint H, __global uchar *mask) {
    size_t g = get_global_id(0);
    if (g >= (size_t)W * H) return;
    uint px = (uint)(g % W), py = (uint)(g / W);
    if (maps[mpr__cl_cell(map_off, map_tsz, 0u, W, px, py)] |
        maps[mpr__cl_cell(map_off, map_tsz, 1u, W, px, py)])
        mask[(size_t)(H - 1u - py) * W + px] = (uchar)255;
}

/* 3D: the final depth of each pixel into the level-3 map. */
__kernel void mpr_compose3d(__global uint *maps, uint4 map_off, uint4 map_tsz, uint W, uint H) {
    size_t g = get_global_id(0);
    if (g >= (size_t)W * H) return;
    uint px = (uint)(g % W), py = (uint)(g / W);
    uint d = 0;
    for (uint l = 0; l < 4u; l++) d = max(d, maps[mpr__cl_cell(map_off, map_tsz, l, W, px, py)]);
    maps[mpr__cl_cell(map_off, map_tsz, 3u, W, px, py)] = d;
}

/*
 * Normals: for each pixel column of an entry (fan_x * fan_y, fan_z layers)
 * whose final depth lies inside the entry, the gradient at that voxel with
 * the entry's tape, seeded with the Jacobian as the CPU backend does, and
 * normalized by mpr__normal. Every visible voxel lies in exactly one entry
 * of the lists passed in (filled tiles of every level and the last level's
 * ambiguous tiles), so each pixel is written once.
 */
__kernel void mpr_normals(__global const mpr__xform *xfg, __global const float *consts,
                          __global const mpr__clause *pool, volatile __global uint *ctr,
                          __global const mpr__cl_tile *in, ulong work_base, uint n_work,
                          uint fan_x, uint fan_y, uint fan_z, uint W, uint H,
                          __global const uint *maps, uint depth_off, __global float *nrm,
                          __global mpr__dv *slots, uint stride_u, uint out, uint out_is_const) {
    (void)ctr;
    __global const uint *depth = maps + depth_off;
    mpr__xform xf = *xfg;
    size_t gid = get_global_id(0), gsz = get_global_size(0), stride = stride_u;
    ulong fan = (ulong)fan_x * fan_y;
    for (size_t w0 = gid; w0 < n_work; w0 += gsz) {
        ulong w = work_base + w0;
        mpr__cl_tile p = in[w / fan];
        uint c = (uint)(w % fan), px = p.x0 + c % fan_x, py = p.y0 + c / fan_x;
        if (px >= W || py >= H) continue;
        size_t pix = (size_t)py * W + px;
        uint d = depth[pix];
        if (d == 0u || d - 1u < p.z0 || d - 1u >= p.z0 + fan_z) continue;
        uint z = d - 1u;
        double sx = mpr__world(&xf, 0, px), sy = mpr__world(&xf, 1, py);
        double sz = mpr__world(&xf, 2, z);
        float q[3], J[9], n[3];
        mpr__point(&xf, sx, sy, sz, q);
        mpr__jacobian(&xf, sx, sy, sz, J);
        mpr__dv g = mpr__cl_eval_dv(pool + p.off, p.len, out, out_is_const, consts, slots, stride,
                                   gid, mpr__dv_make(q[0], J[0], J[1], J[2]),
                                   mpr__dv_make(q[1], J[3], J[4], J[5]),
                                   mpr__dv_make(q[2], J[6], J[7], J[8]));
        mpr__normal(g.dx, g.dy, g.dz, n);
        nrm[3 * pix] = n[0];
        nrm[3 * pix + 1] = n[1];
        nrm[3 * pix + 2] = n[2];
    }
}
