/*
 * nvrtc-rt.c - NVRTC at run time, the cache file and the helper's
 * transfers (see nvrtc-rt.h).
 */
#include "config.h"
#include "mpr.h"
#include "cuda/nvrtc-rt.h"
#include "core/fnv.h"

#include <dirent.h>
#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

/* ---- NVRTC ----------------------------------------------------------------- */

int mpr__nv_open(mpr__nvrtc *n) {
    static const char *const names[] = {"libnvrtc.so.13", "libnvrtc.so.12", "libnvrtc.so"};
    memset(n, 0, sizeof *n);
    for (size_t i = 0; i < sizeof names / sizeof names[0] && !n->lib; i++)
        n->lib = dlopen(names[i], RTLD_NOW | RTLD_LOCAL);
    if (!n->lib) return 0;
    int ok = 1;
    void *p;
    /* Object pointers to function pointers through memcpy (ISO C). */
#define NV_LOAD(field, name) (p = dlsym(n->lib, name), ok &= p != NULL, memcpy(&n->field, &p, sizeof p))
    NV_LOAD(error_string, "nvrtcGetErrorString");
    NV_LOAD(version_fn, "nvrtcVersion");
    NV_LOAD(create, "nvrtcCreateProgram");
    NV_LOAD(destroy, "nvrtcDestroyProgram");
    NV_LOAD(compile, "nvrtcCompileProgram");
    NV_LOAD(log_size, "nvrtcGetProgramLogSize");
    NV_LOAD(log, "nvrtcGetProgramLog");
    NV_LOAD(cubin_size, "nvrtcGetCUBINSize");
    NV_LOAD(cubin, "nvrtcGetCUBIN");
#undef NV_LOAD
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

void mpr__nv_close(mpr__nvrtc *n) {
    if (n->lib) dlclose(n->lib);
    memset(n, 0, sizeof *n);
}

char *mpr__nv_printf(const mpr__nv_alloc *a, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(NULL, 0, fmt, ap);
    va_end(ap);
    if (n < 0) return NULL;
    char *s = a->alloc((size_t)n + 1);
    if (!s) return NULL;
    va_start(ap, fmt);
    vsnprintf(s, (size_t)n + 1, fmt, ap);
    va_end(ap);
    return s;
}

int mpr__nv_compile(const mpr__nvrtc *n, const mpr__nv_alloc *a, const char *src, unsigned nopts,
                    const char *const *opts, void **bin, size_t *blen, char **logp) {
    *bin = NULL;
    *blen = 0;
    *logp = NULL;
    mpr__nvrtc_prog p = NULL;
    mpr__nvrtc_result r = n->create(&p, src, "mpr-tape.cu", 0, NULL, NULL);
    if (r != 0) {
        *logp = mpr__nv_printf(a, "nvrtcCreateProgram: %s", n->error_string(r));
        return MPR_ERR_NOMEM;
    }
    r = n->compile(p, (int)nopts, opts);
    size_t ls = 0;
    char *log = NULL;
    if (n->log_size(p, &ls) == 0 && ls > 1 && (log = a->alloc(ls)) != NULL && n->log(p, log) != 0) {
        a->release(log);
        log = NULL;
    }
    if (r != 0) {
        *logp = mpr__nv_printf(a, "NVRTC: %s%s%s", n->error_string(r), log ? "\n" : "", log ? log : "");
        a->release(log);
        n->destroy(&p);
        return MPR_ERR_INVALID;
    }
    size_t bs = 0;
    void *b = NULL;
    if (n->cubin_size(p, &bs) != 0 || bs == 0 || !(b = a->alloc(bs)) || n->cubin(p, b) != 0) {
        int st = bs && !b ? MPR_ERR_NOMEM : MPR_ERR_INTERNAL;
        *logp = mpr__nv_printf(a, "NVRTC: no machine code (%zu bytes)", bs);
        a->release(b);
        a->release(log);
        n->destroy(&p);
        return st;
    }
    n->destroy(&p);
    *bin = b;
    *blen = bs;
    *logp = log;                /* warnings, if any */
    return MPR_OK;
}

/* ---- the cache file ----------------------------------------------------------- */

#define NV_FILE_MAGIC "MPRJIT01"


static int nv_mkdirs(const mpr__nv_alloc *a, const char *dir) {
    size_t n = strlen(dir);
    char *p = a->alloc(n + 1);
    if (!p) return -1;
    memcpy(p, dir, n + 1);
    for (char *s = p + 1; *s; s++) {
        if (*s != '/') continue;
        *s = '\0';
        if (mkdir(p, 0700) != 0 && errno != EEXIST) { a->release(p); return -1; }
        *s = '/';
    }
    int r = (mkdir(p, 0700) == 0 || errno == EEXIST) ? 0 : -1;
    a->release(p);
    return r;
}

static int nv_write(FILE *f, const void *p, size_t n) { return fwrite(p, 1, n, f) == n ? 0 : -1; }
static int nv_write_u64(FILE *f, uint64_t v) { return nv_write(f, &v, sizeof v); }

/* Keeps the folder's modules within max bytes: when they hold more, the
 * least recently used (by modification time, which a load renews) go
 * until they hold 3/4 of it; never `keep` (the one just written), nor the
 * temporary files of other writers. */
static void nv_prune(const mpr__nv_alloc *a, const char *dir, uint64_t max, const char *keep) {
    DIR *d = opendir(dir);
    if (!d) return;
    typedef struct { char name[32]; struct timespec t; uint64_t size; } nv_ent;
    nv_ent *e = NULL;
    size_t n = 0, cap = 0;
    uint64_t total = 0;
    struct dirent *de;
    char path[4096];
    while ((de = readdir(d))) {
        const size_t nl = strlen(de->d_name);
        if (nl != 22 || de->d_name[0] == '.' || strcmp(de->d_name + 16, ".cubin") || !strcmp(de->d_name, keep)) continue;
        struct stat st;
        snprintf(path, sizeof path, "%s/%s", dir, de->d_name);
        if (stat(path, &st) != 0 || !S_ISREG(st.st_mode)) continue;
        if (n == cap) {
            size_t nc = cap ? 2 * cap : 64;
            nv_ent *ne = a->alloc(nc * sizeof *ne);
            if (!ne) break;
            if (n) memcpy(ne, e, n * sizeof *ne);
            a->release(e);
            e = ne;
            cap = nc;
        }
        memcpy(e[n].name, de->d_name, nl + 1);
        e[n].t = st.st_mtim;
        e[n].size = (uint64_t)st.st_size;
        total += e[n].size;
        n++;
    }
    closedir(d);
    /* (total: every module but keep) */
    if (total > max) {
        const uint64_t goal = max / 4 * 3;
        while (total > goal && n) {
            size_t o = 0;
            for (size_t i = 1; i < n; i++)
                if (e[i].t.tv_sec < e[o].t.tv_sec || (e[i].t.tv_sec == e[o].t.tv_sec && e[i].t.tv_nsec < e[o].t.tv_nsec)) o = i;
            snprintf(path, sizeof path, "%s/%s", dir, e[o].name);
            remove(path);
            total -= e[o].size;
            e[o] = e[--n];
        }
    }
    a->release(e);
}

int mpr__nv_store(const mpr__nv_alloc *a, const char *dir, uint64_t max, uint64_t hash, const char *key,
                  size_t key_len, const char *src, size_t len, const void *bin, size_t blen, const char *uniq) {
    if (!dir || !dir[0] || nv_mkdirs(a, dir) != 0) return -1;
    char *path = mpr__nv_printf(a, "%s/%016llx.cubin", dir, (unsigned long long)hash);
    char *tmp = mpr__nv_printf(a, "%s/.%016llx.%s.tmp", dir, (unsigned long long)hash, uniq);
    int bad = !path || !tmp;
    FILE *f = bad ? NULL : fopen(tmp, "wb");
    if (!bad) {
        bad = !f;
        if (f) {
            bad = nv_write(f, NV_FILE_MAGIC, 8) || nv_write_u64(f, hash) || nv_write_u64(f, key_len) ||
                  nv_write(f, key, key_len) || nv_write_u64(f, len) || nv_write(f, src, len) ||
                  nv_write_u64(f, blen) || nv_write(f, bin, blen) || nv_write_u64(f, mpr__fnv1a(bin, blen, MPR__FNV_SEED));
            if (fclose(f) != 0) bad = 1;
        }
        if (bad || rename(tmp, path) != 0) { remove(tmp); bad = 1; }
    }
    if (!bad && max) {
        char name[32];
        snprintf(name, sizeof name, "%016llx.cubin", (unsigned long long)hash);
        nv_prune(a, dir, max, name);
    }
    a->release(path);
    a->release(tmp);
    return bad ? -1 : 0;
}

static int nv_read_u64(FILE *f, uint64_t *v) { return fread(v, sizeof *v, 1, f) == 1 ? 0 : -1; }

/* Compares the next n bytes of f with p. */
static int nv_read_same(FILE *f, const void *p, size_t n) {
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

int mpr__nv_load(const mpr__nv_alloc *a, const char *dir, uint64_t hash, const char *key, size_t key_len,
                 const char *src, size_t len, void **bin, size_t *blen) {
    *bin = NULL;
    *blen = 0;
    if (!dir || !dir[0]) return -1;
    char *path = mpr__nv_printf(a, "%s/%016llx.cubin", dir, (unsigned long long)hash);
    if (!path) return -1;
    FILE *f = fopen(path, "rb");
    if (!f) { a->release(path); return -1; }
    uint64_t h, kl, sl, bl, check;
    void *b = NULL;
    int ok = nv_read_same(f, NV_FILE_MAGIC, 8) == 0 && nv_read_u64(f, &h) == 0 && h == hash &&
             nv_read_u64(f, &kl) == 0 && kl == key_len && nv_read_same(f, key, key_len) == 0 &&
             nv_read_u64(f, &sl) == 0 && sl == len && nv_read_same(f, src, len) == 0 &&
             nv_read_u64(f, &bl) == 0 && bl > 0 && bl < ((uint64_t)1 << 32);
    if (ok) ok = (b = a->alloc((size_t)bl)) != NULL;
    if (ok) ok = fread(b, 1, (size_t)bl, f) == (size_t)bl && nv_read_u64(f, &check) == 0 &&
                 check == mpr__fnv1a(b, (size_t)bl, MPR__FNV_SEED);
    fclose(f);
    if (!ok) { a->release(b); a->release(path); return -1; }
    utimensat(AT_FDCWD, path, NULL, 0);    /* recently used: kept by nv_prune */
    a->release(path);
    *bin = b;
    *blen = (size_t)bl;
    return 0;
}

/* ---- transfers ---------------------------------------------------------------- */

int mpr__nv_send(int fd, const void *p, size_t n) {
    const char *s = p;
    int sock = 1;
    while (n) {
        ssize_t k = sock ? send(fd, s, n, MSG_NOSIGNAL) : write(fd, s, n);
        if (k < 0 && sock && errno == ENOTSOCK) { sock = 0; continue; }
        if (k < 0 && errno == EINTR) continue;
        if (k <= 0) return -1;
        s += k;
        n -= (size_t)k;
    }
    return 0;
}

int mpr__nv_send_u64(int fd, uint64_t v) { return mpr__nv_send(fd, &v, sizeof v); }
int mpr__nv_send_blob(int fd, const void *p, size_t n) { return mpr__nv_send_u64(fd, n) || mpr__nv_send(fd, p, n); }

int mpr__nv_recv(int fd, void *p, size_t n) {
    char *s = p;
    while (n) {
        ssize_t k = read(fd, s, n);
        if (k < 0 && errno == EINTR) continue;
        if (k <= 0) return -1;
        s += k;
        n -= (size_t)k;
    }
    return 0;
}

int mpr__nv_recv_u64(int fd, uint64_t *v) { return mpr__nv_recv(fd, v, sizeof *v); }

int mpr__nv_recv_blob(int fd, const mpr__nv_alloc *a, uint64_t max, char **p, size_t *n) {
    uint64_t len;
    *p = NULL;
    *n = 0;
    if (mpr__nv_recv_u64(fd, &len) != 0 || len > max) return -1;
    char *b = a->alloc((size_t)len + 1);
    if (!b) return -1;
    if (mpr__nv_recv(fd, b, (size_t)len) != 0) { a->release(b); return -1; }
    b[len] = '\0';
    *p = b;
    *n = (size_t)len;
    return 0;
}
