/*
 * cuda-jit.c - compiled tapes on CUDA: NVRTC compiles (by the helper
 * mpr-nvrtc, or in the worker thread), caches (see cuda-jit.h).
 */
#define _GNU_SOURCE 1   /* dladdr, pipe2 */
#include "config.h"
#include "cuda/cuda-jit.h"
#include "cuda/nvrtc-rt.h"
#include "core/errors.h"
#include "core/jit.h"

#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

extern char **environ;

#ifndef MPR_LIBEXECDIR
#define MPR_LIBEXECDIR "/usr/local/libexec"
#endif

static void *jit_alloc(size_t n) { return mpr__malloc(n ? n : 1); }
static const mpr__nv_alloc jit_a = {jit_alloc, mpr__free};

/* ---- the jit ---------------------------------------------------------------- */

/* What a module holds: machine code, and its library once loaded. */
typedef struct jit_cubin {
    void *bin;
    size_t len;
    cudaLibrary_t lib;
    int loaded;
    int by_helper;              /* compiled by mpr-nvrtc, which wrote the cache file */
} jit_cubin;

struct mpr__cuda_jit {
    mpr__jit *q;
    mpr__nvrtc nvrtc;
    int arch;
    char *cache_dir;
    uint64_t cache_max;         /* the disk cache's bound in bytes */
    char **opts;
    unsigned n_opts;
    char *key;                  /* everything but the source that decides the code */
    size_t key_len;
    unsigned file_serial;       /* temporary file names (worker only) */
    char *helper;               /* mpr-nvrtc's path, or NULL: compile in the worker */
    int cancel[2];              /* a byte here ends the worker's wait for the helper */
};

/* The XDG rule: $XDG_CACHE_HOME/mpr if that is an absolute path, else
 * $HOME/.cache/mpr; NULL if neither. */
static char *jit_default_cache_dir(void) {
    const char *x = getenv("XDG_CACHE_HOME");
    if (x && x[0] == '/') return mpr__nv_printf(&jit_a, "%s/mpr", x);
    const char *h = getenv("HOME");
    if (h && h[0] == '/') return mpr__nv_printf(&jit_a, "%s/.cache/mpr", h);
    return NULL;
}

static void jit_cubin_destroy(void *user, void *product) {
    (void)user;
    jit_cubin *c = product;
    if (c->loaded) cudaLibraryUnload(c->lib);
    mpr__free(c->bin);
    mpr__free(c);
}

/* ---- disk cache (cuda/nvrtc-rt.h's file) --------------------------------- */

/* Writes a module's entry (worker thread); failures leave no file
 * behind and are not errors. The helper wrote its own modules' entries. */
static void jit_disk_store(void *user, const char *src, size_t len, uint64_t hash, const void *product) {
    mpr__cuda_jit *j = user;
    const jit_cubin *c = product;
    if (c->by_helper || !j->cache_dir || !j->cache_dir[0]) return;
    char uniq[64];
    snprintf(uniq, sizeof uniq, "%ld.%p.%u", (long)getpid(), (void *)j, ++j->file_serial);
    mpr__nv_store(&jit_a, j->cache_dir, j->cache_max, hash, j->key, j->key_len, src, len, c->bin, c->len, uniq);
}

/* Loads machine code from the disk cache (caller's thread); 0 on a hit. */
static int jit_disk_load(void *user, const char *src, size_t len, uint64_t hash, void **product) {
    mpr__cuda_jit *j = user;
    void *bin = NULL;
    size_t bl = 0;
    if (mpr__nv_load(&jit_a, j->cache_dir, hash, j->key, j->key_len, src, len, &bin, &bl) != 0) return -1;
    jit_cubin *c = mpr__calloc(1, sizeof *c);
    if (!c) { mpr__free(bin); return -1; }
    c->bin = bin;
    c->len = bl;
    *product = c;
    return 0;
}

/* ---- compiling (worker thread: no CUDA calls here) ------------------------- */

/* Starts mpr-nvrtc with fd as its standard input and output (stderr to
 * /dev/null, signals as by default): 0, or posix_spawn's error. */
static int jit_spawn(const char *path, int fd, pid_t *pid) {
    posix_spawn_file_actions_t fa;
    posix_spawnattr_t at;
    int e = posix_spawn_file_actions_init(&fa);
    if (e != 0) return e;
    if ((e = posix_spawnattr_init(&at)) != 0) {
        posix_spawn_file_actions_destroy(&fa);
        return e;
    }
    sigset_t none, dflt;
    sigemptyset(&none);
    sigemptyset(&dflt);
    sigaddset(&dflt, SIGPIPE);
    posix_spawn_file_actions_adddup2(&fa, fd, 0);
    posix_spawn_file_actions_adddup2(&fa, fd, 1);
    posix_spawn_file_actions_addopen(&fa, 2, "/dev/null", O_WRONLY, 0);
    posix_spawnattr_setsigmask(&at, &none);
    posix_spawnattr_setsigdefault(&at, &dflt);
    posix_spawnattr_setflags(&at, POSIX_SPAWN_SETSIGMASK | POSIX_SPAWN_SETSIGDEF);
    char name[] = "mpr-nvrtc";
    char *argv[] = {name, NULL};
    e = posix_spawn(pid, path, &fa, &at, argv, environ);
    posix_spawnattr_destroy(&at);
    posix_spawn_file_actions_destroy(&fa);
    return e;
}

/* The request of cuda/nvrtc-rt.h for src: 0 when all of it was sent. */
static int jit_send_request(const mpr__cuda_jit *j, int fd, const char *src, size_t len) {
    const size_t dl = j->cache_dir ? strlen(j->cache_dir) : 0;
    int bad = mpr__nv_send(fd, MPR__NV_MAGIC, 8) || mpr__nv_send_u64(fd, (uint64_t)j->nvrtc.version) ||
              mpr__nv_send_u64(fd, j->n_opts);
    for (unsigned i = 0; i < j->n_opts && !bad; i++) bad = mpr__nv_send_blob(fd, j->opts[i], strlen(j->opts[i]));
    return bad || mpr__nv_send_u64(fd, mpr__cg_hash(src, len, mpr__jit_key_hash(j->q))) ||
           mpr__nv_send_blob(fd, j->key, j->key_len) || mpr__nv_send_blob(fd, dl ? j->cache_dir : "", dl) ||
           mpr__nv_send_u64(fd, j->cache_max) || mpr__nv_send_blob(fd, src, len);
}

/* Out of process: one request to mpr-nvrtc (cuda/nvrtc-rt.h), then its
 * answer or the jit's abandon, whichever comes first. *fallback: the helper
 * could not be used (not started, no NVRTC there, another NVRTC version),
 * so the caller compiles in this thread instead. */
static mpr_status jit_compile_helper(mpr__cuda_jit *j, const char *src, size_t len, void **product, char **logp,
                                     int *fallback) {
    *fallback = 1;
    int sv[2];
    if (socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, sv) != 0) return MPR_ERR_INTERNAL;
    pid_t pid;
    int e = jit_spawn(j->helper, sv[1], &pid);
    close(sv[1]);
    if (e == 0) {
        e = jit_send_request(j, sv[0], src, len) ? -1 : 0;
        shutdown(sv[0], SHUT_WR);
        /* the first process exits once it has read the request */
        while (waitpid(pid, NULL, 0) < 0 && errno == EINTR) {}
    }
    if (e != 0) { close(sv[0]); return MPR_ERR_INTERNAL; }

    *fallback = 0;
    struct pollfd pf[2] = {{sv[0], POLLIN, 0}, {j->cancel[0], POLLIN, 0}};
    while (poll(pf, 2, -1) < 0 && errno == EINTR) {}
    if (!(pf[0].revents & (POLLIN | POLLHUP | POLLERR))) {
        close(sv[0]);
        *logp = mpr__nv_printf(&jit_a, "cuda-jit: the jit was freed before mpr-nvrtc answered (it still writes the disk cache)");
        return MPR_ERR_LIMIT;
    }
    char magic[8];
    uint64_t st = MPR_ERR_INTERNAL;
    char *log = NULL, *bin = NULL;
    size_t ll = 0, bl = 0;
    const int got = mpr__nv_recv(sv[0], magic, 8) == 0 && !memcmp(magic, MPR__NV_MAGIC, 8) &&
                    mpr__nv_recv_u64(sv[0], &st) == 0 && mpr__nv_recv_blob(sv[0], &jit_a, (uint64_t)1 << 30, &log, &ll) == 0 &&
                    mpr__nv_recv_blob(sv[0], &jit_a, (uint64_t)1 << 32, &bin, &bl) == 0;
    close(sv[0]);
    if (!got) {
        mpr__free(log);
        mpr__free(bin);
        *logp = mpr__nv_printf(&jit_a, "cuda-jit: mpr-nvrtc ended without an answer");
        return MPR_ERR_INTERNAL;
    }
    if (st == MPR_ERR_UNSUPPORTED) {
        *fallback = 1;
        mpr__free(log);
        mpr__free(bin);
        return MPR_ERR_UNSUPPORTED;
    }
    *logp = ll ? log : NULL;
    if (!ll) mpr__free(log);
    jit_cubin *c = st == MPR_OK && bl ? mpr__calloc(1, sizeof *c) : NULL;
    if (!c) {
        mpr__free(bin);
        return st == MPR_OK ? (bl ? MPR_ERR_NOMEM : MPR_ERR_INTERNAL) : (mpr_status)st;
    }
    c->bin = bin;
    c->len = bl;
    c->by_helper = 1;
    *product = c;
    return MPR_OK;
}

static mpr_status jit_compile(void *user, const char *src, size_t len, void **product, char **logp) {
    mpr__cuda_jit *j = user;
    if (j->helper) {
        int fallback = 0;
        mpr_status st = jit_compile_helper(j, src, len, product, logp, &fallback);
        if (!fallback) return st;
    }
    void *bin = NULL;
    size_t bl = 0;
    mpr_status st = (mpr_status)mpr__nv_compile(&j->nvrtc, &jit_a, src, j->n_opts, (const char *const *)j->opts,
                                                &bin, &bl, logp);
    if (st != MPR_OK) return st;
    jit_cubin *c = mpr__calloc(1, sizeof *c);
    if (!c) {
        mpr__free(bin);
        return MPR_ERR_NOMEM;
    }
    c->bin = bin;
    c->len = bl;
    *product = c;
    return MPR_OK;
}

/* The jit is being freed: a wait for the helper ends now. */
static void jit_abandon(void *user) {
    mpr__cuda_jit *j = user;
    if (j->cancel[1] >= 0 && write(j->cancel[1], "x", 1) < 0) { /* (the pipe is full: already told) */ }
}

/* mpr-nvrtc: beside the library (or the program it is linked into), in
 * the build tree's cuda/, in ../libexec/mpr, then in LIBEXECDIR/mpr. */
static char *jit_find_helper(void) {
    char where[2][4096];
    int nw = 0;
    Dl_info di;
    void *self;
    mpr_status (*fn)(const mpr__cuda_jit_config *, mpr__cuda_jit **) = mpr__cuda_jit_new;
    memcpy(&self, &fn, sizeof self);
    if (dladdr(self, &di) && di.dli_fname && strchr(di.dli_fname, '/'))
        snprintf(where[nw++], sizeof where[0], "%s", di.dli_fname);
    ssize_t k = readlink("/proc/self/exe", where[nw], sizeof where[0] - 1);
    if (k > 0) { where[nw][k] = '\0'; nw++; }
    for (int w = 0; w < nw; w++) {
        char *slash = strrchr(where[w], '/');
        if (!slash) continue;
        *slash = '\0';
        static const char *const rel[] = {"%s/mpr-nvrtc", "%s/../cuda/mpr-nvrtc", "%s/../libexec/mpr/mpr-nvrtc"};
        for (size_t r = 0; r < sizeof rel / sizeof *rel; r++) {
            char *p = mpr__nv_printf(&jit_a, rel[r], where[w]);
            if (p && access(p, X_OK) == 0) return p;
            mpr__free(p);
        }
    }
    char *p = mpr__nv_printf(&jit_a, "%s/mpr/mpr-nvrtc", MPR_LIBEXECDIR);
    if (p && access(p, X_OK) == 0) return p;
    mpr__free(p);
    return NULL;
}

/* ---- public (internal) API ---------------------------------------------------- */

static void jit_free_parts(mpr__cuda_jit *j) {
    if (j->opts) for (unsigned i = 0; i < j->n_opts; i++) mpr__free(j->opts[i]);
    mpr__free(j->opts);
    mpr__free(j->cache_dir);
    mpr__free(j->key);
    mpr__free(j->helper);
    for (int i = 0; i < 2; i++)
        if (j->cancel[i] >= 0) close(j->cancel[i]);
    mpr__nv_close(&j->nvrtc);
    mpr__free(j);
}

mpr_status mpr__cuda_jit_new(const mpr__cuda_jit_config *cfg, mpr__cuda_jit **out) {
    if (!out) return mpr__fail(MPR_ERR_INVALID, "cuda-jit: no output");
    *out = NULL;
    mpr__cuda_jit_config dflt;
    if (!cfg) { memset(&dflt, 0, sizeof dflt); cfg = &dflt; }
    int arch = cfg->arch;
    if (arch <= 0) {
        int dev = 0, maj = 0, min = 0;
        cudaError_t e = cudaGetDevice(&dev);
        if (e == cudaSuccess) e = cudaDeviceGetAttribute(&maj, cudaDevAttrComputeCapabilityMajor, dev);
        if (e == cudaSuccess) e = cudaDeviceGetAttribute(&min, cudaDevAttrComputeCapabilityMinor, dev);
        if (e != cudaSuccess) {
            cudaGetLastError();
            return mpr__fail(MPR_ERR_DEVICE, "cuda-jit: no architecture given and no device: %s",
                             cudaGetErrorString(e));
        }
        arch = 10 * maj + min;
    }
    mpr__cuda_jit *j = mpr__calloc(1, sizeof *j);
    if (!j) return mpr__fail(MPR_ERR_NOMEM, "cuda-jit: out of memory");
    j->arch = arch;
    j->cancel[0] = j->cancel[1] = -1;
    j->cache_max = cfg->cache_max ? cfg->cache_max : (uint64_t)256 << 20;
    mpr__nv_open(&j->nvrtc);
    int bad = 0;
    if (j->nvrtc.lib && (!cfg->helper || cfg->helper[0])) {
        j->helper = cfg->helper ? (access(cfg->helper, X_OK) == 0 ? mpr__nv_printf(&jit_a, "%s", cfg->helper) : NULL) : jit_find_helper();
        if (j->helper && pipe2(j->cancel, O_CLOEXEC | O_NONBLOCK) != 0) {
            mpr__free(j->helper);
            j->helper = NULL;
            j->cancel[0] = j->cancel[1] = -1;
        }
    }
    if (cfg->cache_dir) {
        j->cache_dir = mpr__nv_printf(&jit_a, "%s", cfg->cache_dir);
        bad |= !j->cache_dir;
    } else {
        j->cache_dir = jit_default_cache_dir();         /* NULL: no cache */
    }
    /* NVRTC options: the architecture, no fused multiply-add (a * b + c
     * rounds as on the CPU, as the CUDA backend is built), the caller's. */
    j->n_opts = 2 + cfg->n_options;
    j->opts = mpr__calloc(j->n_opts, sizeof *j->opts);
    bad |= !j->opts;
    if (j->opts) {
        j->opts[0] = mpr__nv_printf(&jit_a, "-arch=sm_%d", arch);
        j->opts[1] = mpr__nv_printf(&jit_a, "--fmad=false");
        for (unsigned i = 0; i < cfg->n_options; i++) j->opts[2 + i] = mpr__nv_printf(&jit_a, "%s", cfg->options[i]);
        for (unsigned i = 0; i < j->n_opts; i++) bad |= !j->opts[i];
    }
    if (!bad) {
        mpr__cg_text k = {0};
        mpr__cg_printf(&k, "libmpr %s; nvrtc %d; sm_%d; options:", PACKAGE_VERSION, j->nvrtc.version, arch);
        for (unsigned i = 0; i < j->n_opts; i++) mpr__cg_printf(&k, " %s", j->opts[i]);
        if (k.failed) { mpr__cg_text_free(&k); bad = 1; }
        else { j->key = k.s; j->key_len = k.len; }
    }
    if (bad) { jit_free_parts(j); return mpr__fail(MPR_ERR_NOMEM, "cuda-jit: out of memory"); }
    mpr__jit_hooks h = {j, jit_compile, jit_disk_load, jit_disk_store, jit_cubin_destroy, jit_abandon};
    mpr_status st = mpr__jit_new(&h, j->key, cfg->max_modules, cfg->max_source, &j->q);
    if (st != MPR_OK) { jit_free_parts(j); return st; }
    *out = j;
    return MPR_OK;
}

void mpr__cuda_jit_free(mpr__cuda_jit *j) {
    if (!j) return;
    mpr__jit_free(j->q);
    jit_free_parts(j);
}

int mpr__cuda_jit_available(const mpr__cuda_jit *j, int *version) {
    if (version) *version = j && j->nvrtc.lib ? j->nvrtc.version : 0;
    return j && j->nvrtc.lib != NULL;
}

int mpr__cuda_jit_arch(const mpr__cuda_jit *j) { return j ? j->arch : 0; }

const char *mpr__cuda_jit_helper(const mpr__cuda_jit *j) { return j && j->helper ? j->helper : NULL; }

const char *mpr__cuda_jit_cache_dir(const mpr__cuda_jit *j) {
    return j && j->cache_dir ? j->cache_dir : "";
}

mpr_status mpr__cuda_jit_submit(mpr__cuda_jit *j, const char *src, size_t len, mpr__cuda_jit_mod **out) {
    if (out) *out = NULL;
    if (!j) return mpr__fail(MPR_ERR_INVALID, "cuda-jit: no jit");
    if (!j->nvrtc.lib)
        return mpr__fail(MPR_ERR_UNSUPPORTED, "cuda-jit: NVRTC (libnvrtc.so) was not found");
    return mpr__jit_submit(j->q, src, len, out);
}

mpr_status mpr__cuda_jit_submit_tape(mpr__cuda_jit *j, const mpr__tape *t, const mpr__cg_options *opts,
                                     mpr__cuda_jit_mod **out) {
    if (out) *out = NULL;
    if (!opts || opts->dialect != MPR__CG_CUDA)
        return mpr__fail(MPR_ERR_INVALID, "cuda-jit: the options must ask for the CUDA dialect");
    mpr__cg_text txt;
    mpr_status st = mpr__cg_generate(t, opts, &txt);
    if (st == MPR_OK) st = mpr__cuda_jit_submit(j, txt.s, txt.len, out);
    mpr__cg_text_free(&txt);
    return st;
}

mpr__jit_state mpr__cuda_jit_poll(mpr__cuda_jit_mod *m) { return mpr__jit_poll(m); }
mpr_status mpr__cuda_jit_wait(mpr__cuda_jit_mod *m, double timeout_ms) { return mpr__jit_wait(m, timeout_ms); }
const char *mpr__cuda_jit_log(mpr__cuda_jit_mod *m) { return mpr__jit_log(m); }
void mpr__cuda_jit_release(mpr__cuda_jit_mod *m) { mpr__jit_release(m); }

void mpr__cuda_jit_get_info(mpr__cuda_jit_mod *m, mpr__cuda_jit_info *info) {
    mpr__jit_info gi;
    mpr__jit_get_info(m, &gi);
    memset(info, 0, sizeof *info);
    info->state = gi.state;
    info->from_disk = gi.from_cache;
    info->compile_ms = gi.compile_ms;
    info->queued_ms = gi.queued_ms;
    info->source_bytes = gi.source_bytes;
    info->hash = gi.hash;
    const jit_cubin *c = mpr__jit_product(m);
    info->binary_bytes = c ? c->len : 0;
    info->by_helper = c ? c->by_helper : 0;
}

typedef struct jit_lookup { const char *name; cudaKernel_t k; cudaError_t e; } jit_lookup;

/* Under the jit's lock: load once, then look the kernel up. */
static mpr_status jit_kernel_locked(void *user, void *product) {
    jit_lookup *l = user;
    jit_cubin *c = product;
    l->e = cudaSuccess;
    if (!c->loaded) {
        l->e = cudaLibraryLoadData(&c->lib, c->bin, NULL, NULL, 0, NULL, NULL, 0);
        if (l->e == cudaSuccess) c->loaded = 1;
    }
    if (l->e == cudaSuccess) l->e = cudaLibraryGetKernel(&l->k, c->lib, l->name);
    return l->e == cudaSuccess ? MPR_OK : MPR_ERR_DEVICE;
}

mpr_status mpr__cuda_jit_kernel(mpr__cuda_jit_mod *m, const char *name, cudaKernel_t *k) {
    if (k) *k = NULL;
    if (!m || !name || !k) return mpr__fail(MPR_ERR_INVALID, "cuda-jit: no module, name or output");
    jit_lookup l = {name, NULL, cudaSuccess};
    mpr_status st = mpr__jit_with_product(m, jit_kernel_locked, &l);
    if (st == MPR_ERR_DEVICE) {
        cudaGetLastError();             /* not sticky: clear it */
        return mpr__fail(MPR_ERR_DEVICE, "cuda-jit: kernel %s: %s (%s)", name, cudaGetErrorString(l.e),
                         cudaGetErrorName(l.e));
    }
    if (st != MPR_OK) return st;
    *k = l.k;
    return MPR_OK;
}

const void *mpr__cuda_jit_binary(mpr__cuda_jit_mod *m, size_t *size) {
    const jit_cubin *c = mpr__jit_product(m);
    if (size) *size = c ? c->len : 0;
    return c ? c->bin : NULL;
}
