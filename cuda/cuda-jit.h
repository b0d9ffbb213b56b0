/*
 * cuda-jit.h - compiled tapes on CUDA devices (internal, C; used by the
 * CUDA backend and bench/gpu-brute).
 *
 * A module is the source text of libmpr/core/codegen.h (a tape's functions
 * plus the kernels that call them) compiled by NVRTC into machine code for
 * one GPU architecture, and loaded with cudaLibraryLoadData. NVRTC is
 * opened at run time (dlopen of libnvrtc.so.13, .12, or libnvrtc.so), so
 * the library needs no NVRTC to link or to run: without it every submit
 * fails with MPR_ERR_UNSUPPORTED and callers keep interpreting.
 *
 * Lifecycle of a module (mpr__cuda_jit_mod):
 *   submit  returns at once. The module is READY at once when the same
 *           text was compiled before, in memory (this jit) or on disk
 *           (the cache folder), else QUEUED for the jit's worker thread,
 *           which compiles one module at a time, oldest first;
 *   poll    says QUEUED, COMPILING, READY or FAILED without waiting
 *           (a renderer interprets until READY: the first frame never
 *           waits for a compile);
 *   wait    waits up to a bound (0: not at all, < 0: for ever);
 *   kernel  loads the module into the current device's context on first
 *           use (in the calling thread: the worker never calls CUDA) and
 *           returns a kernel by name, for cudaLaunchKernel;
 *   release drops the caller's reference (a queued module nobody holds is
 *           never compiled; the in-memory cache keeps the most recent
 *           `max_modules` modules).
 *
 * DISK CACHE. Folder cfg->cache_dir, or when that is NULL
 * $XDG_CACHE_HOME/mpr, else $HOME/.cache/mpr (the XDG base-directory rule;
 * the only environment the library reads, and only here); "" turns it off.
 * One file per module, named by a 64-bit hash of everything that decides
 * the machine code (the source, the NVRTC options, the architecture, the
 * library and NVRTC versions); the file repeats all of that and is used
 * only when it matches byte for byte, so a hash collision or a stale,
 * truncated or foreign file is a miss, never wrong code. Files are written
 * to a temporary name and renamed; past cfg->cache_max bytes of modules
 * the least recently used (written or loaded) are removed down to 3/4 of
 * it. Cache failures are never errors.
 *
 * THE HELPER. NVRTC runs in a process of its own, the helper mpr-nvrtc
 * (cuda/mpr-nvrtc.c; the protocol is cuda/nvrtc-rt.h's): the worker
 * sends it the source and waits for its answer, and the helper writes the
 * disk cache itself. So mpr__cuda_jit_free never waits for a compile (a
 * minute for a 6000-clause tape): the helper finishes on its own and the
 * next process finds the module on disk. It is looked for beside the
 * library (or the program it is linked into), in the build tree's cuda/,
 * in ../libexec/mpr from there, then in LIBEXECDIR/mpr; cfg->helper names
 * it instead ("" for none). Without it (or when it cannot start, or finds
 * another NVRTC version) the worker compiles in the library's process,
 * and mpr__cuda_jit_free then waits for the compile in progress.
 *
 * BOUNDS. A source longer than cfg->max_source bytes (default 16 MiB) is
 * refused (MPR_ERR_LIMIT) before any work. NVRTC itself cannot be
 * interrupted, so a compile runs to its end; nothing waits for it unless
 * asked to (wait with a bound).
 *
 * ERRORS come back as mpr_status with a message (mpr__fail, and
 * mpr__cuda_jit_log for a module: NVRTC's log is included); nothing here
 * prints or exits. Thread safety: a jit and its modules may be used from
 * several threads (one mutex); the worker is internal. The queue, worker
 * and in-memory cache are libmpr/core/jit.h's; this file adds NVRTC, the
 * disk cache and loading.
 */
#ifndef MPR_CUDA_JIT_H
#define MPR_CUDA_JIT_H

#include "mpr.h"
#include "core/codegen.h"
#include "core/jit.h"

#include <stddef.h>
#include <stdint.h>

#include <cuda_runtime_api.h>

typedef struct mpr__cuda_jit mpr__cuda_jit;
typedef mpr__jit_mod mpr__cuda_jit_mod;         /* a module of the compile queue */

typedef struct mpr__cuda_jit_config {
    int arch;                   /* compute capability as 10 * major + minor
                                   (90 for sm_90); 0: the current device's */
    const char *cache_dir;      /* NULL: the XDG default; "": no disk cache */
    uint64_t cache_max;         /* bytes the disk cache's modules may hold (the
                                   least recently used go first); 0: 256 MiB */
    unsigned max_modules;       /* modules kept in memory; 0: 16 */
    size_t max_source;          /* bytes; 0: 16 MiB */
    const char *const *options; /* extra NVRTC options (copied), or NULL */
    unsigned n_options;
    const char *helper;         /* mpr-nvrtc's path; NULL: looked for (THE
                                   HELPER above); "": compile in the worker */
} mpr__cuda_jit_config;

typedef struct mpr__cuda_jit_info {
    mpr__jit_state state;
    int from_disk;              /* READY from the disk cache */
    double compile_ms;          /* NVRTC time (0 from a cache) */
    double queued_ms;           /* submit to the end of compile or load */
    size_t source_bytes, binary_bytes;
    uint64_t hash;
    int by_helper;              /* READY from mpr-nvrtc */
} mpr__cuda_jit_info;

/* Creates a jit (no thread yet; NVRTC is opened here: without it the jit
 * still exists and mpr__cuda_jit_available says 0). MPR_ERR_NOMEM,
 * MPR_ERR_DEVICE (arch 0 and no device). */
mpr_status mpr__cuda_jit_new(const mpr__cuda_jit_config *cfg, mpr__cuda_jit **out);
/* Stops the worker (at once with the helper, else after the compile in
 * progress), drops every module
 * (unloading loaded ones: call it while their device is still usable).
 * Modules still held by callers are freed too: release them first. NULL
 * is a no-op. */
void mpr__cuda_jit_free(mpr__cuda_jit *j);
/* 1 if NVRTC was found; *version (may be NULL) = 1000 * major + 10 * minor. */
int mpr__cuda_jit_available(const mpr__cuda_jit *j, int *version);
/* The architecture compiled for (90 for sm_90) and the disk cache folder
 * ("" if none). */
int mpr__cuda_jit_arch(const mpr__cuda_jit *j);
const char *mpr__cuda_jit_cache_dir(const mpr__cuda_jit *j);
/* The helper's path, or NULL when compiles run in the worker thread. */
const char *mpr__cuda_jit_helper(const mpr__cuda_jit *j);

/* Submits `len` bytes of CUDA source (copied). *out gets a new reference
 * (release it). MPR_ERR_UNSUPPORTED without NVRTC, MPR_ERR_LIMIT for a
 * source over the bound, MPR_ERR_NOMEM. */
mpr_status mpr__cuda_jit_submit(mpr__cuda_jit *j, const char *src, size_t len, mpr__cuda_jit_mod **out);
/* Generates the module of a tape (codegen.h; opts->dialect must be CUDA)
 * and submits it. */
mpr_status mpr__cuda_jit_submit_tape(mpr__cuda_jit *j, const mpr__tape *t, const mpr__cg_options *opts,
                                     mpr__cuda_jit_mod **out);

mpr__jit_state mpr__cuda_jit_poll(mpr__cuda_jit_mod *m);
/* Waits until the module is READY or FAILED, at most timeout_ms (< 0: no
 * bound). MPR_OK when READY; the compile's status when FAILED (with the
 * message); MPR_ERR_LIMIT when the time ran out. */
mpr_status mpr__cuda_jit_wait(mpr__cuda_jit_mod *m, double timeout_ms);
void mpr__cuda_jit_get_info(mpr__cuda_jit_mod *m, mpr__cuda_jit_info *info);
/* The compile's log (NVRTC's, or why it failed); "" if none. Valid until
 * the module is released. */
const char *mpr__cuda_jit_log(mpr__cuda_jit_mod *m);
/* A kernel of a READY module (loaded into the current device's context on
 * the first call). MPR_ERR_INVALID if not READY or no such kernel,
 * MPR_ERR_DEVICE if loading fails (message with CUDA's error). */
mpr_status mpr__cuda_jit_kernel(mpr__cuda_jit_mod *m, const char *name, cudaKernel_t *k);
/* The machine code (valid until release), e.g. for cuobjdump. */
const void *mpr__cuda_jit_binary(mpr__cuda_jit_mod *m, size_t *size);
void mpr__cuda_jit_release(mpr__cuda_jit_mod *m);

/* The CUDA backend's compiled-leaf kernel (cuda-backend.cu), the text a
 * tape's module ends with (gpu/gp-host.h mpr__gp_leaf_source). */
extern const char mpr__cuda_leaf_text[];

#endif /* MPR_CUDA_JIT_H */
