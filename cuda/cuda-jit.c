/*
 * cuda-jit.c - NVRTC compiles, caches and a worker thread for compiled
 * tapes (see cuda-jit.h).
 */
#include "config.h"
#include "cuda/cuda-jit.h"
#include "core/errors.h"
#include "core/jit.h"

#include <dlfcn.h>
#include <errno.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

/* ---- NVRTC, opened at run time ------------------------------------------ */

/* The few declarations of nvrtc.h used here (a stable C API). */
typedef int mpr__nvrtc_result;              /* NVRTC_SUCCESS == 0 */
typedef struct _nvrtcProgram *mpr__nvrtc_prog;

typedef struct mpr__nvrtc {
    void *lib;
    int version;
    const char *(*error_string)(mpr__nvrtc_result);
    mpr__nvrtc_result (*version_fn)(int *, int *);
    mpr__nvrtc_result (*create)(mpr__nvrtc_prog *, const char *, const char *, int, const char *const *,
                                const char *const *);
    mpr__nvrtc_result (*destroy)(mpr__nvrtc_prog *);
    mpr__nvrtc_result (*compile)(mpr__nvrtc_prog, int, const char *const *);
    mpr__nvrtc_result (*log_size)(mpr__nvrtc_prog, size_t *);
    mpr__nvrtc_result (*log)(mpr__nvrtc_prog, char *);
    mpr__nvrtc_result (*cubin_size)(mpr__nvrtc_prog, size_t *);
    mpr__nvrtc_result (*cubin)(mpr__nvrtc_prog, char *);
} mpr__nvrtc;

static void *jit_sym(void *lib, const char *name, int *ok) {
    void *p = dlsym(lib, name);
    if (!p) *ok = 0;
    return p;
}

static int jit_nvrtc_open(mpr__nvrtc *n) {
    static const char *const names[] = {"libnvrtc.so.13", "libnvrtc.so.12", "libnvrtc.so"};
    memset(n, 0, sizeof *n);
    for (size_t i = 0; i < sizeof names / sizeof names[0] && !n->lib; i++)
        n->lib = dlopen(names[i], RTLD_NOW | RTLD_LOCAL);
    if (!n->lib) return 0;
    int ok = 1;
    void *p;
    /* Object pointers to function pointers through memcpy (ISO C). */
#define JIT_LOAD(field, name) (p = jit_sym(n->lib, name, &ok), memcpy(&n->field, &p, sizeof p))
    JIT_LOAD(error_string, "nvrtcGetErrorString");
    JIT_LOAD(version_fn, "nvrtcVersion");
    JIT_LOAD(create, "nvrtcCreateProgram");
    JIT_LOAD(destroy, "nvrtcDestroyProgram");
    JIT_LOAD(compile, "nvrtcCompileProgram");
    JIT_LOAD(log_size, "nvrtcGetProgramLogSize");
    JIT_LOAD(log, "nvrtcGetProgramLog");
    JIT_LOAD(cubin_size, "nvrtcGetCUBINSize");
    JIT_LOAD(cubin, "nvrtcGetCUBIN");
#undef JIT_LOAD
    int maj = 0, min = 0;
    if (ok && n->version_fn(&maj, &min) != 0) ok = 0;
    if (!ok) {
        dlclose(n->lib);
        memset(n, 0, sizeof *n);
        return 0;
    }
    n->version = 1000 * maj + 10 * min;
    return 1;
}

/* ---- the jit ---------------------------------------------------------------- */

/* What a module holds: machine code, and its library once loaded. */
typedef struct jit_cubin {
    void *bin;
    size_t len;
    cudaLibrary_t lib;
    int loaded;
} jit_cubin;

struct mpr__cuda_jit {
    mpr__jit *q;
    mpr__nvrtc nvrtc;
    int arch;
    char *cache_dir;
    char **opts;
    unsigned n_opts;
    char *key;                  /* everything but the source that decides the code */
    size_t key_len;
    unsigned file_serial;       /* temporary file names (worker only) */
};

static char *jit_strdup(const char *s) {
    size_t n = strlen(s) + 1;
    char *d = mpr__malloc(n);
    if (d) memcpy(d, s, n);
    return d;
}

static char *jit_printf(const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 1, 2)))
#endif
    ;
static char *jit_printf(const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(NULL, 0, fmt, ap);
    va_end(ap);
    if (n < 0) return NULL;
    char *s = mpr__malloc((size_t)n + 1);
    if (!s) return NULL;
    va_start(ap, fmt);
    vsnprintf(s, (size_t)n + 1, fmt, ap);
    va_end(ap);
    return s;
}

/* The XDG rule: $XDG_CACHE_HOME/mpr if that is an absolute path, else
 * $HOME/.cache/mpr; NULL if neither. */
static char *jit_default_cache_dir(void) {
    const char *x = getenv("XDG_CACHE_HOME");
    if (x && x[0] == '/') return jit_printf("%s/mpr", x);
    const char *h = getenv("HOME");
    if (h && h[0] == '/') return jit_printf("%s/.cache/mpr", h);
    return NULL;
}

static void jit_cubin_destroy(void *user, void *product) {
    (void)user;
    jit_cubin *c = product;
    if (c->loaded) cudaLibraryUnload(c->lib);
    mpr__free(c->bin);
    mpr__free(c);
}

/* ---- disk cache ---------------------------------------------------------------- */

#define JIT_MAGIC "MPRJIT01"

static int jit_mkdirs(const char *dir) {
    char *p = jit_strdup(dir);
    if (!p) return -1;
    for (char *s = p + 1; *s; s++) {
        if (*s != '/') continue;
        *s = '\0';
        if (mkdir(p, 0700) != 0 && errno != EEXIST) { mpr__free(p); return -1; }
        *s = '/';
    }
    int r = (mkdir(p, 0700) == 0 || errno == EEXIST) ? 0 : -1;
    mpr__free(p);
    return r;
}

static char *jit_cache_path(const mpr__cuda_jit *j, uint64_t hash, const char *suffix) {
    return jit_printf("%s/%016llx%s", j->cache_dir, (unsigned long long)hash, suffix);
}

static int jit_write_all(FILE *f, const void *p, size_t n) { return fwrite(p, 1, n, f) == n ? 0 : -1; }
static int jit_write_u64(FILE *f, uint64_t v) { return jit_write_all(f, &v, sizeof v); }

/* Writes a module's entry (worker thread); failures leave no file
 * behind and are not errors. */
static void jit_disk_store(void *user, const char *src, size_t len, uint64_t hash, const void *product) {
    mpr__cuda_jit *j = user;
    const jit_cubin *c = product;
    if (!j->cache_dir || !j->cache_dir[0] || jit_mkdirs(j->cache_dir) != 0) return;
    char *path = jit_cache_path(j, hash, ".cubin");
    char *tmp = jit_printf("%s/.%016llx.%ld.%p.%u.tmp", j->cache_dir, (unsigned long long)hash, (long)getpid(),
                           (void *)j, ++j->file_serial);
    if (!path || !tmp) { mpr__free(path); mpr__free(tmp); return; }
    FILE *f = fopen(tmp, "wb");
    int bad = !f;
    if (f) {
        uint64_t check = mpr__cg_hash(c->bin, c->len, MPR__CG_HASH_SEED);
        bad = jit_write_all(f, JIT_MAGIC, 8) || jit_write_u64(f, hash) ||
              jit_write_u64(f, j->key_len) || jit_write_all(f, j->key, j->key_len) ||
              jit_write_u64(f, len) || jit_write_all(f, src, len) ||
              jit_write_u64(f, c->len) || jit_write_all(f, c->bin, c->len) ||
              jit_write_u64(f, check);
        if (fclose(f) != 0) bad = 1;
    }
    if (bad || rename(tmp, path) != 0) remove(tmp);
    mpr__free(path);
    mpr__free(tmp);
}

static int jit_read_u64(FILE *f, uint64_t *v) { return fread(v, sizeof *v, 1, f) == 1 ? 0 : -1; }

/* Compares the next n bytes of f with p. */
static int jit_read_same(FILE *f, const void *p, size_t n) {
    char buf[4096];
    const char *q = p;
    while (n) {
        size_t k = n < sizeof buf ? n : sizeof buf;
        if (fread(buf, 1, k, f) != k || memcmp(buf, q, k) != 0) return -1;
        q += k;
        n -= k;
    }
    return 0;
}

/* Loads machine code from the disk cache (caller's thread); 0 on a hit. */
static int jit_disk_load(void *user, const char *src, size_t len, uint64_t hash, void **product) {
    mpr__cuda_jit *j = user;
    if (!j->cache_dir || !j->cache_dir[0]) return -1;
    char *path = jit_cache_path(j, hash, ".cubin");
    if (!path) return -1;
    FILE *f = fopen(path, "rb");
    mpr__free(path);
    if (!f) return -1;
    uint64_t h, kl, sl, bl, check;
    void *bin = NULL;
    int ok = jit_read_same(f, JIT_MAGIC, 8) == 0 && jit_read_u64(f, &h) == 0 && h == hash &&
             jit_read_u64(f, &kl) == 0 && kl == j->key_len && jit_read_same(f, j->key, j->key_len) == 0 &&
             jit_read_u64(f, &sl) == 0 && sl == len && jit_read_same(f, src, len) == 0 &&
             jit_read_u64(f, &bl) == 0 && bl > 0 && bl < ((uint64_t)1 << 32);
    if (ok) ok = (bin = mpr__malloc((size_t)bl)) != NULL;
    if (ok) ok = fread(bin, 1, (size_t)bl, f) == (size_t)bl && jit_read_u64(f, &check) == 0 &&
                 check == mpr__cg_hash(bin, (size_t)bl, MPR__CG_HASH_SEED);
    fclose(f);
    jit_cubin *c = ok ? mpr__calloc(1, sizeof *c) : NULL;
    if (!c) { mpr__free(bin); return -1; }
    c->bin = bin;
    c->len = (size_t)bl;
    *product = c;
    return 0;
}

/* ---- compiling (worker thread: no CUDA calls here) ------------------------- */

static mpr_status jit_compile(void *user, const char *src, size_t len, void **product, char **logp) {
    mpr__cuda_jit *j = user;
    mpr__nvrtc *n = &j->nvrtc;
    mpr__nvrtc_prog p = NULL;
    (void)len;                  /* the text is NUL-terminated */
    mpr__nvrtc_result r = n->create(&p, src, "mpr-tape.cu", 0, NULL, NULL);
    if (r != 0) {
        *logp = jit_printf("nvrtcCreateProgram: %s", n->error_string(r));
        return MPR_ERR_NOMEM;
    }
    r = n->compile(p, (int)j->n_opts, (const char *const *)j->opts);
    size_t ls = 0;
    char *log = NULL;
    if (n->log_size(p, &ls) == 0 && ls > 1 && (log = mpr__malloc(ls)) != NULL && n->log(p, log) != 0) {
        mpr__free(log);
        log = NULL;
    }
    if (r != 0) {
        *logp = jit_printf("NVRTC: %s%s%s", n->error_string(r), log ? "\n" : "", log ? log : "");
        mpr__free(log);
        n->destroy(&p);
        return MPR_ERR_INVALID;
    }
    size_t bs = 0;
    jit_cubin *c = mpr__calloc(1, sizeof *c);
    if (!c || n->cubin_size(p, &bs) != 0 || bs == 0 || !(c->bin = mpr__malloc(bs)) || n->cubin(p, c->bin) != 0) {
        mpr_status st = !c || (bs && !c->bin) ? MPR_ERR_NOMEM : MPR_ERR_INTERNAL;
        *logp = jit_printf("NVRTC: no machine code (%zu bytes)", bs);
        if (c) mpr__free(c->bin);
        mpr__free(c);
        mpr__free(log);
        n->destroy(&p);
        return st;
    }
    n->destroy(&p);
    c->len = bs;
    *product = c;
    *logp = log;                /* warnings, if any */
    return MPR_OK;
}

/* ---- public (internal) API ---------------------------------------------------- */

static void jit_free_parts(mpr__cuda_jit *j) {
    if (j->opts) for (unsigned i = 0; i < j->n_opts; i++) mpr__free(j->opts[i]);
    mpr__free(j->opts);
    mpr__free(j->cache_dir);
    mpr__free(j->key);
    if (j->nvrtc.lib) dlclose(j->nvrtc.lib);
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
    jit_nvrtc_open(&j->nvrtc);
    int bad = 0;
    if (cfg->cache_dir) {
        j->cache_dir = jit_strdup(cfg->cache_dir);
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
        j->opts[0] = jit_printf("-arch=sm_%d", arch);
        j->opts[1] = jit_strdup("--fmad=false");
        for (unsigned i = 0; i < cfg->n_options; i++) j->opts[2 + i] = jit_strdup(cfg->options[i]);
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
    mpr__jit_hooks h = {j, jit_compile, jit_disk_load, jit_disk_store, jit_cubin_destroy};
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
