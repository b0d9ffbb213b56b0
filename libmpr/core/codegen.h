/*
 * codegen.h - a tape as source text (internal): straight-line code in C,
 * CUDA C (NVRTC) or OpenCL C that calls the shared op rules of
 * libmpr/math/mpr-math-real.inc by name (mpr__pt_<op>, mpr__iv_<op>,
 * mpr__dv_<op>; the names come from the opcode table, mpr-ops.def).
 *
 * A generated module is one self-contained translation unit:
 *
 *   1. the dialect's preamble (types and macros NVRTC and OpenCL lack);
 *   2. the shared math headers as text (mpr-ops.def, mpr-math.h, the rules,
 *      mpr-sample.h, mpr-shade.h; embedded in the library by
 *      libmpr/core/codegen-embed.sh, so nothing is read at run time);
 *   3. opts->head (the caller's text, e.g. an address-space override);
 *   4. the tape's functions, named PREFIX_<what> (PREFIX: opts->prefix,
 *      default "mpr__cg"), and the macros PREFIX_CLAUSES, PREFIX_CHOICES
 *      and PREFIX_CHOICE_WORDS;
 *   5. optionally the test / brute-force kernels (codegen-kernels.h);
 *   6. opts->extra (the caller's kernels: they call the functions of 4).
 *
 * FUNCTIONS of the tape (MPR__CG_FN is `static inline` in C and OpenCL C,
 * `static __device__ __forceinline__` in CUDA; CSP is MPR__CG_CSPACE, the
 * address space of choice words: `__global` in OpenCL C unless the head
 * defines it, empty elsewhere):
 *
 *   float   PREFIX_pt(float x, float y, float z)
 *   mpr__iv PREFIX_iv(mpr__iv x, mpr__iv y, mpr__iv z,
 *                     CSP mpr__u32 *cout, mpr__u32 stride)
 *   mpr__dv PREFIX_dv(mpr__dv x, mpr__dv y, mpr__dv z)
 *
 * and, with MPR__CG_GUIDED, their variants guided by choice words:
 *
 *   float   PREFIX_pt_g(float x, float y, float z,
 *                       const CSP mpr__u32 *cin, mpr__u32 stride)
 *   mpr__iv PREFIX_iv_g(mpr__iv x, mpr__iv y, mpr__iv z, const CSP mpr__u32 *cin,
 *                       mpr__u32 stride, CSP mpr__u32 *cout, mpr__u32 ostride)
 *   mpr__dv PREFIX_dv_g(mpr__dv x, mpr__dv y, mpr__dv z,
 *                       const CSP mpr__u32 *cin, mpr__u32 stride)
 *
 * CHOICE WORDS. The k-th min/max clause of the tape (k counts clauses of
 * kind CHOICE in tape order; mpr__cg_choice_map gives k per clause) owns
 * bits 2(k mod 16) .. 2(k mod 16) + 1 of word k / 16, holding MPR__CHOICE_*
 * (0 both, 1 a, 2 b); word w of a tile lives at c[w * stride] (stride 1:
 * a tile's words are contiguous; stride = number of tiles: interleaved, so
 * that threads of a warp handling consecutive tiles coalesce).
 * PREFIX_iv writes every word of cout (NULL: records nothing). The values
 * are bit for bit those of the interpreter (mpr__eval_interval), which
 * records per clause: choice k = choices[clause of k].
 *
 * GUIDED evaluation takes the choice words of an enclosing box (an
 * interval pass over a tile that contains every point or box evaluated
 * now) and skips what they decide: a decided min/max returns its chosen
 * operand, and the clauses that only that min/max's other operand needs
 * (its operand's region in the dominator tree of the DAG) are not run at
 * all (`if` around them; on a GPU the branch is uniform over the threads
 * of one tile). Results are bit for bit those of the tape shortened with
 * the same choices (mpr__tape_shorten). PREFIX_iv_g also records: cout
 * gets cin's words with the choices of the min/max it evaluated added
 * (decided ones keep their choice; skipped ones keep cin's bits), so it
 * feeds the next level; cout may be cin (updated in place, same stride).
 *
 * KERNELS (MPR__CG_KERNELS, and MPR__CG_BRUTE for the last two; CUDA
 * `extern "C" __global__`, OpenCL `__kernel`, in C plain loops), one
 * thread per item, n items:
 *   PREFIX_k_pt(n, xs, ys, zs, out)               out[i] = f
 *   PREFIX_k_iv(n, box, out, cout)                box: 6 floats per item
 *       (x.lo x.hi y.lo y.hi z.lo z.hi), out: 2 floats, cout: words with
 *       stride n (word w of item i at cout[w * n + i])
 *   PREFIX_k_dv(n, xs, ys, zs, out)               out: 4 floats (f, df/dx..)
 *   PREFIX_k_pt_g / _iv_g / _dv_g (..., cin)      the same, guided by cin
 *       (stride n), _iv_g writing cout
 *   PREFIX_k_brute2d(xf, w, h, mask)              mask[r * w + i] = 255 iff
 *       f < 0 at pixel (i, row r from the top), sampled by mpr-sample.h
 *   PREFIX_k_brute3d(xf, w, h, d, depth)          depth[r * w + i] = k + 1 of
 *       the nearest filled voxel of the column (marching from k = d - 1
 *       down, stopping at the first), 0 if none
 * where xf is an mpr__xform by value. n, w, h, d are mpr__u32.
 * MPR__CG_TILED adds a one-level hierarchy of compiled code (T: tile edge):
 *   PREFIX_k_tiles2d(xf, w, h, T, iv, ch) / PREFIX_k_tiles3d(xf, w, h, d, T,
 *       iv, ch): per tile its interval (iv: 2 floats) and choice words (ch,
 *       stride = number of tiles);
 *   PREFIX_k_subtiles2d(xf, w, h, P, T, piv, pch, iv, ch) / _k_subtiles3d(xf,
 *       w, h, d, P, T, piv, pch, iv, ch): a second level, T-tiles inside the
 *       P-tiles of piv / pch, guided by their parent's words (PREFIX_iv_g);
 *   PREFIX_k_guided2d(xf, w, h, T, iv, ch, mask) / PREFIX_k_guided3d(xf, w,
 *       h, d, T, iv, ch, depth): the image, each sample decided by its
 *       tile's interval or evaluated by PREFIX_pt_g with the tile's choices
 *       (bit for bit the brute force's image).
 *
 * Errors: MPR_ERR_INVALID (bad tape or options), MPR_ERR_NOMEM; the
 * message goes through mpr__fail. Nothing is printed.
 */
#ifndef MPR_CODEGEN_H
#define MPR_CODEGEN_H

#include "core/errors.h"
#include "core/tape.h"

#include <stddef.h>
#include <stdint.h>

typedef enum mpr__cg_dialect {
    MPR__CG_C = 0,          /* C11, compiled by the host compiler */
    MPR__CG_CUDA = 1,       /* CUDA C++ for NVRTC (or nvcc) */
    MPR__CG_OPENCL = 2      /* OpenCL C 1.2 (cl_khr_fp64 for sampling) */
} mpr__cg_dialect;

/* What to generate (mpr__cg_options.what). */
#define MPR__CG_PT      1u      /* PREFIX_pt */
#define MPR__CG_IV      2u      /* PREFIX_iv */
#define MPR__CG_DV      4u      /* PREFIX_dv */
#define MPR__CG_GUIDED  8u      /* the _g variants of those asked for */
#define MPR__CG_KERNELS 16u     /* the array kernels of those asked for */
#define MPR__CG_BRUTE2D 32u     /* the 2D brute-force kernel (needs MPR__CG_PT) */
#define MPR__CG_BRUTE3D 64u     /* the 3D one */
#define MPR__CG_BRUTE   (MPR__CG_BRUTE2D | MPR__CG_BRUTE3D)
#define MPR__CG_TILED2D 128u    /* the one-level compiled hierarchy in 2D
                                   (needs MPR__CG_PT | IV | GUIDED) */
#define MPR__CG_TILED3D 256u    /* ... in 3D */
#define MPR__CG_TILED   (MPR__CG_TILED2D | MPR__CG_TILED3D)

typedef struct mpr__cg_options {
    mpr__cg_dialect dialect;
    unsigned what;              /* MPR__CG_* */
    int sound;                  /* interval rules: 1 sound, 0 fast */
    const char *prefix;         /* names; NULL: "mpr__cg" */
    unsigned outline;           /* MPR__CG_PT / IV / DV: call that family's
                                   rules through non-inlined wrappers
                                   (PREFIX_w_iv_add, ...): much quicker to
                                   compile, somewhat slower to run */
    int no_prelude;             /* 1: omit parts 1 and 2 (the caller's text
                                   already has them) */
    const char *head;           /* part 3, or NULL */
    const char *extra;          /* part 6, or NULL */
} mpr__cg_options;

/* A growable text; s is NUL-terminated (len excludes the NUL). */
typedef struct mpr__cg_text {
    char *s;
    size_t len, cap;
    int failed;                 /* an allocation failed: the text is cut */
} mpr__cg_text;

/* Generates the module of tape t into *out (which it initializes; free
 * it with mpr__cg_text_free, also after a failure). */
mpr_status mpr__cg_generate(const mpr__tape *t, const mpr__cg_options *opts, mpr__cg_text *out);
void mpr__cg_text_free(mpr__cg_text *txt);

/* Appends text (printf-style); a failed allocation sets txt->failed. */
void mpr__cg_printf(mpr__cg_text *txt, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
void mpr__cg_append(mpr__cg_text *txt, const char *s, size_t n);

/* Number of min/max clauses of t (the choice count of its modules). */
uint32_t mpr__cg_choice_count(const mpr__tape *t);
/* map[i] = k for the k-th min/max clause i of t, UINT32_MAX for others
 * (map holds t->n_clauses entries). Returns the choice count. */
uint32_t mpr__cg_choice_map(const mpr__tape *t, uint32_t *map);
/* Packs per-clause choices (one byte per clause, as mpr__eval_interval
 * writes them) into words (stride 1), and back. words: (count + 15) / 16. */
void mpr__cg_choices_pack(const mpr__tape *t, const uint8_t *per_clause, uint32_t *words);
void mpr__cg_choices_unpack(const mpr__tape *t, const uint32_t *words, uint8_t *per_clause);

/* 64-bit FNV-1a of n bytes (cache keys; caches also compare the text). */
uint64_t mpr__cg_hash(const void *p, size_t n, uint64_t seed);
#define MPR__CG_HASH_SEED 0xcbf29ce484222325ull

/* The embedded texts (codegen-src.c, made by codegen-embed.sh): the math
 * headers and the kernels, each an array of lines. */
extern const char *const mpr__cg_math_src[];
extern const size_t mpr__cg_math_src_count;
extern const char *const mpr__cg_kernels_src[];
extern const size_t mpr__cg_kernels_src_count;

#endif /* MPR_CODEGEN_H */
