/*
 * jit.h - the compile queue of compiled tapes, for any GPU API (internal).
 *
 * A jit owns a worker thread that compiles one module at a time, oldest
 * first, and an in-memory cache of modules keyed by their source text
 * (and a 64-bit hash of it). What "compiling" makes is the API's business,
 * given as hooks: cuda/cuda-jit.c compiles with NVRTC and keeps a disk
 * cache; opencl/opencl-jit.c builds an OpenCL program.
 *
 *   submit   returns at once with a module: READY when the same text is in
 *            memory or the hooks' load finds it (a disk cache), else QUEUED;
 *   poll     QUEUED, COMPILING, READY or FAILED, without waiting;
 *   wait     up to a bound (0: not at all, < 0: for ever);
 *   release  drops a reference; a QUEUED module nobody holds is dropped
 *            without being compiled; READY ones stay cached (the most
 *            recent max_modules nobody holds are kept).
 * The worker calls only hooks->compile and hooks->store; every other hook
 * runs in the caller's thread. Thread safety: one mutex; any thread may
 * use a jit and its modules.
 */
#ifndef MPR_JIT_H
#define MPR_JIT_H

#include "mpr.h"

#include <stddef.h>
#include <stdint.h>

typedef enum mpr__jit_state {
    MPR__JIT_QUEUED = 0,
    MPR__JIT_COMPILING = 1,
    MPR__JIT_READY = 2,
    MPR__JIT_FAILED = 3
} mpr__jit_state;

typedef struct mpr__jit mpr__jit;
typedef struct mpr__jit_mod mpr__jit_mod;

typedef struct mpr__jit_hooks {
    void *user;
    /* Worker thread: compiles; *product is what the module holds, *log (an
     * mpr__malloc'd text, or NULL) what the compiler said. */
    mpr_status (*compile)(void *user, const char *src, size_t len, void **product, char **log);
    /* (optional) Caller's thread, at submit: 0 and *product on a hit. */
    int (*load)(void *user, const char *src, size_t len, uint64_t hash, void **product);
    /* (optional) Worker thread, after a successful compile. */
    void (*store)(void *user, const char *src, size_t len, uint64_t hash, const void *product);
    /* Frees a product (never while the worker compiles that module). */
    void (*destroy)(void *user, void *product);
    /* (optional) mpr__jit_free's thread, before it joins the worker: a
     * compile in progress may end now (its module is dropped anyway). */
    void (*abandon)(void *user);
} mpr__jit_hooks;

typedef struct mpr__jit_info {
    mpr__jit_state state;
    int from_cache;             /* READY from hooks->load */
    double compile_ms;          /* time in hooks->compile */
    double queued_ms;           /* submit to READY / FAILED (or now) */
    size_t source_bytes;
    uint64_t hash;
} mpr__jit_info;

/* hooks is copied; key (may be NULL) is text that decides the code besides
 * the source (compiler, options, target): it seeds the hash and is compared
 * with the source. max_modules 0: 16; max_source 0: 16 MiB. */
mpr_status mpr__jit_new(const mpr__jit_hooks *hooks, const char *key, unsigned max_modules,
                        size_t max_source, mpr__jit **out);
/* Tells hooks->abandon, waits for the compile in progress, then frees
 * every module (held ones too: release them first). NULL is a no-op. */
void mpr__jit_free(mpr__jit *j);
/* The hash seed of the key (what submit hashes the source with). */
uint64_t mpr__jit_key_hash(const mpr__jit *j);

mpr_status mpr__jit_submit(mpr__jit *j, const char *src, size_t len, mpr__jit_mod **out);
mpr__jit_state mpr__jit_poll(mpr__jit_mod *m);
/* MPR_OK when READY; the compile's status (message: its log) when FAILED;
 * MPR_ERR_LIMIT when the time ran out first. */
mpr_status mpr__jit_wait(mpr__jit_mod *m, double timeout_ms);
void mpr__jit_get_info(mpr__jit_mod *m, mpr__jit_info *info);
/* The compiler's log ("" if none), valid until release. */
const char *mpr__jit_log(mpr__jit_mod *m);
/* The product of a READY module (NULL otherwise), valid until release. */
void *mpr__jit_product(mpr__jit_mod *m);
/* Runs f(user, product) under the jit's lock (lazy loading into a device
 * context, say); returns f's status, MPR_ERR_INVALID if not READY. */
mpr_status mpr__jit_with_product(mpr__jit_mod *m, mpr_status (*f)(void *user, void *product), void *user);
void mpr__jit_release(mpr__jit_mod *m);

#endif /* MPR_JIT_H */
