/*
 * cuda-jit.c - NVRTC compiles, caches and a worker thread for compiled
 * tapes (see cuda-jit.h).
 */
#include "config.h"
#include "cuda/cuda-jit.h"
#include "core/errors.h"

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

/* ---- the jit and its modules ---------------------------------------------- */

struct mpr__cuda_jit_mod {
    mpr__cuda_jit *j;
    unsigned users;             /* callers' references + the worker's hold */
    int cached;                 /* on j's in-memory list */
    mpr__jit_state state;
    mpr_status status;
    char *src;
    size_t len;
    uint64_t hash;
    void *bin;
    size_t bin_len;
    char *log;
    int from_disk;
    double t_submit, compile_ms, done_ms;
    cudaLibrary_t lib;
    int loaded;
    mpr__cuda_jit_mod *next, *prev;     /* in-memory list, newest first */
    mpr__cuda_jit_mod *qnext;           /* queue */
    int queued;
};

struct mpr__cuda_jit {
    pthread_mutex_t mu;
    pthread_cond_t cv;
    pthread_t worker;
    int have_worker, stop;
    mpr__nvrtc nvrtc;
    int arch;
    char *cache_dir;
    unsigned max_modules, n_cached;
    size_t max_source;
    char **opts;
    unsigned n_opts;
    char *key;                  /* everything but the source that decides the code */
    size_t key_len;
    mpr__cuda_jit_mod *head, *tail;     /* in-memory list */
    mpr__cuda_jit_mod *qhead, *qtail;   /* compile queue */
    unsigned file_serial;
};

static double jit_now_ms(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec * 1e-6;
}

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

static void jit_mod_destroy(mpr__cuda_jit_mod *m) {
    if (m->loaded) cudaLibraryUnload(m->lib);
    mpr__free(m->src);
    mpr__free(m->bin);
    mpr__free(m->log);
    mpr__free(m);
}

/* Unlinks m from the in-memory list (mutex held). */
static void jit_uncache(mpr__cuda_jit *j, mpr__cuda_jit_mod *m) {
    if (!m->cached) return;
    if (m->prev) m->prev->next = m->next; else j->head = m->next;
    if (m->next) m->next->prev = m->prev; else j->tail = m->prev;
    m->next = m->prev = NULL;
    m->cached = 0;
    j->n_cached--;
}

static void jit_dequeue(mpr__cuda_jit *j, mpr__cuda_jit_mod *m) {
    if (!m->queued) return;
    mpr__cuda_jit_mod **pp = &j->qhead, *prev = NULL;
    while (*pp && *pp != m) { prev = *pp; pp = &(*pp)->qnext; }
    if (*pp) {
        *pp = m->qnext;
        if (j->qtail == m) j->qtail = prev;
    }
    m->qnext = NULL;
    m->queued = 0;
}

/* Keeps at most max_modules modules nobody holds (mutex held). */
static void jit_evict(mpr__cuda_jit *j) {
    mpr__cuda_jit_mod *m = j->tail;
    while (m && j->n_cached > j->max_modules) {
        mpr__cuda_jit_mod *p = m->prev;
        if (m->users == 0 && m->state != MPR__JIT_QUEUED && m->state != MPR__JIT_COMPILING) {
            jit_uncache(j, m);
            jit_mod_destroy(m);
        }
        m = p;
    }
}

static void jit_cache_front(mpr__cuda_jit *j, mpr__cuda_jit_mod *m) {
    jit_uncache(j, m);
    m->next = j->head;
    m->prev = NULL;
    if (j->head) j->head->prev = m; else j->tail = m;
    j->head = m;
    m->cached = 1;
    j->n_cached++;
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

/* Writes m's entry; failures leave no file behind and are not errors. */
static void jit_disk_store(mpr__cuda_jit *j, const mpr__cuda_jit_mod *m, unsigned serial) {
    if (!j->cache_dir || !j->cache_dir[0] || jit_mkdirs(j->cache_dir) != 0) return;
    char *path = jit_cache_path(j, m->hash, ".cubin");
    char *tmp = jit_printf("%s/.%016llx.%ld.%u.tmp", j->cache_dir, (unsigned long long)m->hash,
                           (long)getpid(), serial);
    if (!path || !tmp) { mpr__free(path); mpr__free(tmp); return; }
    FILE *f = fopen(tmp, "wb");
    int bad = !f;
    if (f) {
        uint64_t check = mpr__cg_hash(m->bin, m->bin_len, MPR__CG_HASH_SEED);
        bad = jit_write_all(f, JIT_MAGIC, 8) || jit_write_u64(f, m->hash) ||
              jit_write_u64(f, j->key_len) || jit_write_all(f, j->key, j->key_len) ||
              jit_write_u64(f, m->len) || jit_write_all(f, m->src, m->len) ||
              jit_write_u64(f, m->bin_len) || jit_write_all(f, m->bin, m->bin_len) ||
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

/* Loads m's machine code from the disk cache; 0 on a hit. */
static int jit_disk_load(mpr__cuda_jit *j, mpr__cuda_jit_mod *m) {
    if (!j->cache_dir || !j->cache_dir[0]) return -1;
    char *path = jit_cache_path(j, m->hash, ".cubin");
    if (!path) return -1;
    FILE *f = fopen(path, "rb");
    mpr__free(path);
    if (!f) return -1;
    uint64_t h, kl, sl, bl, check;
    void *bin = NULL;
    int ok = jit_read_same(f, JIT_MAGIC, 8) == 0 && jit_read_u64(f, &h) == 0 && h == m->hash &&
             jit_read_u64(f, &kl) == 0 && kl == j->key_len && jit_read_same(f, j->key, j->key_len) == 0 &&
             jit_read_u64(f, &sl) == 0 && sl == m->len && jit_read_same(f, m->src, m->len) == 0 &&
             jit_read_u64(f, &bl) == 0 && bl > 0 && bl < ((uint64_t)1 << 32);
    if (ok) ok = (bin = mpr__malloc((size_t)bl)) != NULL;
    if (ok) ok = fread(bin, 1, (size_t)bl, f) == (size_t)bl && jit_read_u64(f, &check) == 0 &&
                 check == mpr__cg_hash(bin, (size_t)bl, MPR__CG_HASH_SEED);
    fclose(f);
    if (!ok) { mpr__free(bin); return -1; }
    m->bin = bin;
    m->bin_len = (size_t)bl;
    return 0;
}

/* ---- compiling (worker thread: no CUDA calls here) ------------------------- */

static void jit_compile(mpr__cuda_jit *j, mpr__cuda_jit_mod *m) {
    mpr__nvrtc *n = &j->nvrtc;
    mpr__nvrtc_prog p = NULL;
    double t0 = jit_now_ms();
    mpr__nvrtc_result r = n->create(&p, m->src, "mpr-tape.cu", 0, NULL, NULL);
    if (r != 0) {
        m->status = MPR_ERR_NOMEM;
        m->log = jit_printf("nvrtcCreateProgram: %s", n->error_string(r));
        return;
    }
    r = n->compile(p, (int)j->n_opts, (const char *const *)j->opts);
    m->compile_ms = jit_now_ms() - t0;
    size_t ls = 0;
    char *log = NULL;
    if (n->log_size(p, &ls) == 0 && ls > 1 && (log = mpr__malloc(ls)) != NULL && n->log(p, log) != 0) {
        mpr__free(log);
        log = NULL;
    }
    if (r != 0) {
        m->status = MPR_ERR_INVALID;
        m->log = jit_printf("NVRTC: %s%s%s", n->error_string(r), log ? "\n" : "", log ? log : "");
        mpr__free(log);
        n->destroy(&p);
        return;
    }
    size_t bs = 0;
    void *bin = NULL;
    if (n->cubin_size(p, &bs) != 0 || bs == 0 || !(bin = mpr__malloc(bs)) || n->cubin(p, bin) != 0) {
        m->status = bin || bs == 0 ? MPR_ERR_INTERNAL : MPR_ERR_NOMEM;
        m->log = jit_printf("NVRTC: no machine code (%zu bytes)", bs);
        mpr__free(bin);
        mpr__free(log);
        n->destroy(&p);
        return;
    }
    n->destroy(&p);
    m->bin = bin;
    m->bin_len = bs;
    m->log = log;               /* warnings, if any */
    m->status = MPR_OK;
}

static void *jit_worker(void *arg) {
    mpr__cuda_jit *j = arg;
    pthread_mutex_lock(&j->mu);
    for (;;) {
        while (!j->stop && !j->qhead) pthread_cond_wait(&j->cv, &j->mu);
        if (j->stop) break;
        mpr__cuda_jit_mod *m = j->qhead;
        jit_dequeue(j, m);
        m->users++;
        m->state = MPR__JIT_COMPILING;
        unsigned serial = ++j->file_serial;
        pthread_mutex_unlock(&j->mu);
        jit_compile(j, m);
        if (m->status == MPR_OK) jit_disk_store(j, m, serial);
        pthread_mutex_lock(&j->mu);
        m->state = m->status == MPR_OK ? MPR__JIT_READY : MPR__JIT_FAILED;
        m->done_ms = jit_now_ms();
        m->users--;
        if (m->users == 0 && !m->cached) jit_mod_destroy(m);
        pthread_cond_broadcast(&j->cv);
    }
    pthread_mutex_unlock(&j->mu);
    return NULL;
}

/* ---- public (internal) API ---------------------------------------------------- */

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
        if (e != cudaSuccess)
            return mpr__fail(MPR_ERR_DEVICE, "cuda-jit: no architecture given and no device: %s",
                             cudaGetErrorString(e));
        arch = 10 * maj + min;
    }
    mpr__cuda_jit *j = mpr__calloc(1, sizeof *j);
    if (!j) return mpr__fail(MPR_ERR_NOMEM, "cuda-jit: out of memory");
    j->arch = arch;
    j->max_modules = cfg->max_modules ? cfg->max_modules : 16;
    j->max_source = cfg->max_source ? cfg->max_source : (size_t)16 << 20;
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
    int have_mu = 0;
    if (!bad) {
        have_mu = pthread_mutex_init(&j->mu, NULL) == 0;
        bad = !have_mu || pthread_cond_init(&j->cv, NULL) != 0;
    }
    if (bad) {
        if (have_mu) pthread_mutex_destroy(&j->mu);
        if (j->opts) for (unsigned i = 0; i < j->n_opts; i++) mpr__free(j->opts[i]);
        mpr__free(j->opts);
        mpr__free(j->cache_dir);
        mpr__free(j->key);
        if (j->nvrtc.lib) dlclose(j->nvrtc.lib);
        mpr__free(j);
        return mpr__fail(MPR_ERR_NOMEM, "cuda-jit: out of memory");
    }
    *out = j;
    return MPR_OK;
}

void mpr__cuda_jit_free(mpr__cuda_jit *j) {
    if (!j) return;
    pthread_mutex_lock(&j->mu);
    j->stop = 1;
    pthread_cond_broadcast(&j->cv);
    pthread_mutex_unlock(&j->mu);
    if (j->have_worker) pthread_join(j->worker, NULL);
    while (j->qhead) jit_dequeue(j, j->qhead);
    while (j->head) {
        mpr__cuda_jit_mod *m = j->head;
        jit_uncache(j, m);
        jit_mod_destroy(m);
    }
    for (unsigned i = 0; i < j->n_opts; i++) mpr__free(j->opts[i]);
    mpr__free(j->opts);
    mpr__free(j->cache_dir);
    mpr__free(j->key);
    if (j->nvrtc.lib) dlclose(j->nvrtc.lib);
    pthread_cond_destroy(&j->cv);
    pthread_mutex_destroy(&j->mu);
    mpr__free(j);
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
    if (!out) return mpr__fail(MPR_ERR_INVALID, "cuda-jit: no output");
    *out = NULL;
    if (!j || !src) return mpr__fail(MPR_ERR_INVALID, "cuda-jit: no jit or no source");
    if (!j->nvrtc.lib)
        return mpr__fail(MPR_ERR_UNSUPPORTED, "cuda-jit: NVRTC (libnvrtc.so) was not found");
    if (len > j->max_source)
        return mpr__fail(MPR_ERR_LIMIT, "cuda-jit: the source has %zu bytes, more than the bound of %zu",
                         len, j->max_source);
    uint64_t hash = mpr__cg_hash(src, len, mpr__cg_hash(j->key, j->key_len, MPR__CG_HASH_SEED));
    double t0 = jit_now_ms();
    pthread_mutex_lock(&j->mu);
    for (mpr__cuda_jit_mod *m = j->head; m; m = m->next) {
        if (m->hash == hash && m->len == len && memcmp(m->src, src, len) == 0) {
            m->users++;
            jit_cache_front(j, m);
            pthread_mutex_unlock(&j->mu);
            *out = m;
            return MPR_OK;
        }
    }
    pthread_mutex_unlock(&j->mu);
    mpr__cuda_jit_mod *m = mpr__calloc(1, sizeof *m);
    char *copy = mpr__malloc(len + 1);
    if (!m || !copy) {
        mpr__free(m);
        mpr__free(copy);
        return mpr__fail(MPR_ERR_NOMEM, "cuda-jit: out of memory");
    }
    memcpy(copy, src, len);
    copy[len] = '\0';
    m->j = j;
    m->src = copy;
    m->len = len;
    m->hash = hash;
    m->users = 1;
    m->t_submit = t0;
    if (jit_disk_load(j, m) == 0) {
        m->state = MPR__JIT_READY;
        m->status = MPR_OK;
        m->from_disk = 1;
        m->done_ms = jit_now_ms();
    } else {
        m->state = MPR__JIT_QUEUED;
    }
    pthread_mutex_lock(&j->mu);
    if (m->state == MPR__JIT_QUEUED) {
        if (!j->have_worker) {
            if (pthread_create(&j->worker, NULL, jit_worker, j) != 0) {
                pthread_mutex_unlock(&j->mu);
                jit_mod_destroy(m);
                return mpr__fail(MPR_ERR_NOMEM, "cuda-jit: cannot start the compile thread");
            }
            j->have_worker = 1;
        }
        m->queued = 1;
        if (j->qtail) j->qtail->qnext = m; else j->qhead = m;
        j->qtail = m;
        pthread_cond_broadcast(&j->cv);
    }
    jit_cache_front(j, m);
    jit_evict(j);
    pthread_mutex_unlock(&j->mu);
    *out = m;
    return MPR_OK;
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

mpr__jit_state mpr__cuda_jit_poll(mpr__cuda_jit_mod *m) {
    if (!m) return MPR__JIT_FAILED;
    pthread_mutex_lock(&m->j->mu);
    mpr__jit_state s = m->state;
    pthread_mutex_unlock(&m->j->mu);
    return s;
}

mpr_status mpr__cuda_jit_wait(mpr__cuda_jit_mod *m, double timeout_ms) {
    if (!m) return mpr__fail(MPR_ERR_INVALID, "cuda-jit: no module");
    mpr__cuda_jit *j = m->j;
    struct timespec until;
    if (timeout_ms > 0) {
        clock_gettime(CLOCK_REALTIME, &until);
        double ns = (double)until.tv_nsec + timeout_ms * 1e6;
        until.tv_sec += (time_t)(ns / 1e9);
        until.tv_nsec = (long)(ns - (double)(time_t)(ns / 1e9) * 1e9);
    }
    pthread_mutex_lock(&j->mu);
    while (m->state == MPR__JIT_QUEUED || m->state == MPR__JIT_COMPILING) {
        if (timeout_ms == 0) break;
        if (timeout_ms < 0) pthread_cond_wait(&j->cv, &j->mu);
        else if (pthread_cond_timedwait(&j->cv, &j->mu, &until) == ETIMEDOUT) break;
    }
    mpr__jit_state s = m->state;
    mpr_status st = m->status;
    pthread_mutex_unlock(&j->mu);
    if (s == MPR__JIT_READY) return MPR_OK;
    if (s == MPR__JIT_FAILED) return mpr__fail(st, "%s", m->log ? m->log : "cuda-jit: the compile failed");
    return mpr__fail(MPR_ERR_LIMIT, "cuda-jit: still %s after %.0f ms",
                     s == MPR__JIT_QUEUED ? "queued" : "compiling", timeout_ms);
}

void mpr__cuda_jit_get_info(mpr__cuda_jit_mod *m, mpr__cuda_jit_info *info) {
    memset(info, 0, sizeof *info);
    if (!m) { info->state = MPR__JIT_FAILED; return; }
    pthread_mutex_lock(&m->j->mu);
    info->state = m->state;
    info->from_disk = m->from_disk;
    info->compile_ms = m->compile_ms;
    info->queued_ms = m->done_ms > 0 ? m->done_ms - m->t_submit : jit_now_ms() - m->t_submit;
    info->source_bytes = m->len;
    info->binary_bytes = m->bin_len;
    info->hash = m->hash;
    pthread_mutex_unlock(&m->j->mu);
}

const char *mpr__cuda_jit_log(mpr__cuda_jit_mod *m) {
    if (!m) return "";
    pthread_mutex_lock(&m->j->mu);
    const char *s = (m->state == MPR__JIT_READY || m->state == MPR__JIT_FAILED) && m->log ? m->log : "";
    pthread_mutex_unlock(&m->j->mu);
    return s;
}

mpr_status mpr__cuda_jit_kernel(mpr__cuda_jit_mod *m, const char *name, cudaKernel_t *k) {
    if (k) *k = NULL;
    if (!m || !name || !k) return mpr__fail(MPR_ERR_INVALID, "cuda-jit: no module, name or output");
    mpr__cuda_jit *j = m->j;
    pthread_mutex_lock(&j->mu);
    if (m->state != MPR__JIT_READY) {
        pthread_mutex_unlock(&j->mu);
        return mpr__fail(MPR_ERR_INVALID, "cuda-jit: the module is not ready");
    }
    cudaError_t e = cudaSuccess;
    if (!m->loaded) {
        e = cudaLibraryLoadData(&m->lib, m->bin, NULL, NULL, 0, NULL, NULL, 0);
        if (e == cudaSuccess) m->loaded = 1;
    }
    if (e == cudaSuccess) e = cudaLibraryGetKernel(k, m->lib, name);
    pthread_mutex_unlock(&j->mu);
    if (e != cudaSuccess) {
        cudaGetLastError();             /* not sticky: clear it */
        *k = NULL;
        return mpr__fail(MPR_ERR_DEVICE, "cuda-jit: kernel %s: %s (%s)", name, cudaGetErrorString(e),
                         cudaGetErrorName(e));
    }
    return MPR_OK;
}

const void *mpr__cuda_jit_binary(mpr__cuda_jit_mod *m, size_t *size) {
    if (size) *size = 0;
    if (!m) return NULL;
    pthread_mutex_lock(&m->j->mu);
    const void *b = m->state == MPR__JIT_READY ? m->bin : NULL;
    if (b && size) *size = m->bin_len;
    pthread_mutex_unlock(&m->j->mu);
    return b;
}

void mpr__cuda_jit_release(mpr__cuda_jit_mod *m) {
    if (!m) return;
    mpr__cuda_jit *j = m->j;
    pthread_mutex_lock(&j->mu);
    if (m->users > 0) m->users--;
    if (m->users == 0 && m->state == MPR__JIT_QUEUED) {
        /* Nobody wants it: never compile it. */
        jit_dequeue(j, m);
        jit_uncache(j, m);
        jit_mod_destroy(m);
    } else {
        jit_evict(j);
    }
    pthread_mutex_unlock(&j->mu);
}
