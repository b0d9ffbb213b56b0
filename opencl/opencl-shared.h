/*
 * opencl-shared.h - definitions shared by the OpenCL host code (opencl.c)
 * and the kernels (kernels.cl). The build embeds this text into the
 * program source ahead of the kernels, so both sides see one layout.
 * Plain C with fixed-width types only (the kernel prelude maps uint32_t to
 * OpenCL's uint).
 */
#ifndef MPR_OPENCL_SHARED_H
#define MPR_OPENCL_SHARED_H

/*
 * One entry of a tile list. A tile is named by the sample index of its
 * corner nearest the origin (x0, y0, z0) and carries the tape that is valid
 * inside it: clauses [off, off + len) of the clause pool, whose first
 * root_len clauses are the root tape.
 *
 *   word: 0    1    2    3     4     5 .. 7
 *       +----+----+----+-----+-----+--------+
 *       | x0 | y0 | z0 | off | len | (zero) |
 *       +----+----+----+-----+-----+--------+
 */
typedef struct mpr__cl_tile {
    uint32_t x0, y0, z0;
    uint32_t off, len;
    uint32_t pad[3];
} mpr__cl_tile;

/*
 * The counter block (uint32 words) that kernels update with atomics and the
 * host reads back after every level. 64-bit statistics are word pairs
 * (low, high) kept by add-with-carry.
 */
#define MPR__CL_CTR_POOL       0u   /* next free clause of the pool */
#define MPR__CL_CTR_POOL_OVF   1u   /* a tile could not get pool space */
#define MPR__CL_CTR_AMB        2u   /* + level: ambiguous tiles listed */
#define MPR__CL_CTR_FILLED     6u   /* + level: filled tiles listed */
#define MPR__CL_CTR_LIST_OVF  10u   /* a list entry fell beyond its capacity */
#define MPR__CL_CTR_STATS     16u   /* + 12 * level + 2 * field */
#define MPR__CL_STAT_TILES     0u
#define MPR__CL_STAT_FILLED    1u
#define MPR__CL_STAT_EMPTY     2u
#define MPR__CL_STAT_AMBIG     3u
#define MPR__CL_STAT_CULLED    4u
#define MPR__CL_STAT_TAPE      5u
#define MPR__CL_CTR_POINTS    64u   /* 64-bit: per-point evaluations */
#define MPR__CL_CTR_PCLAUSES  66u   /* 64-bit: clauses walked by them */
#define MPR__CL_CTR_COUNT     72u

#endif /* MPR_OPENCL_SHARED_H */
