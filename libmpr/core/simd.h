/*
 * simd.h - run-time dispatch for the CPU's vectorised loops (internal).
 *
 * MPR__CLONES before a function definition builds it for AVX-512F, AVX2
 * and the baseline, and lets the dynamic loader pick one for the running
 * CPU (GCC's target_clones, an ifunc), on x86-64 with GCC; elsewhere it is
 * empty and the function is built once. Only the AVX2 and baseline clones
 * run on the development machine (it has no AVX-512). Functions a clone
 * calls must be inlined into it (MPR__AI) to be built for its target.
 */
#ifndef MPR_SIMD_H
#define MPR_SIMD_H

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && defined(__has_attribute)
#  if __has_attribute(target_clones)
#    define MPR__CLONES __attribute__((target_clones("avx512f", "avx2", "default")))
#  endif
#endif
#ifndef MPR__CLONES
#  define MPR__CLONES
#endif

#if defined(__GNUC__)
#  define MPR__AI __attribute__((always_inline))
#else
#  define MPR__AI
#endif

#endif /* MPR_SIMD_H */
