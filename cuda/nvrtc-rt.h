/*
 * nvrtc-rt.h - NVRTC opened at run time, the disk cache's file of a
 * compiled module, and the request and answer of the compile helper
 * (internal). Shared by the library's cuda/cuda-jit.c and the helper
 * program cuda/mpr-nvrtc.c, so it needs the C library alone: memory comes
 * from the caller's allocator, nothing prints, nothing exits.
 *
 * CACHE FILE ("DIR/HASH.cubin", HASH the module's 64-bit hash in hex):
 *   "MPRJIT01", u64 hash, u64 key length, key, u64 source length, source,
 *   u64 machine-code length, machine code, u64 FNV-1a of the machine code;
 * integers in the machine's byte order. A reader compares the hash, key and
 * source byte for byte, so a collision or a stale, truncated or foreign
 * file is a miss. Written to a temporary name in DIR and renamed.
 *
 * HELPER PROTOCOL (cuda/mpr-nvrtc.c; one request, one answer, over its
 * standard input and output, a socket pair):
 *   request: MPR__NV_MAGIC, u64 NVRTC version the key was made with,
 *            u64 option count, each option as u64 length + bytes, u64 hash,
 *            u64 key length + key, u64 cache folder length + folder (0: no
 *            disk cache), u64 the folder's bound in bytes (mpr__nv_store),
 *            u64 source length + source;
 *   answer:  MPR__NV_MAGIC, u64 status (an mpr_status value; 0 = compiled),
 *            u64 log length + log, u64 machine-code length + machine code.
 * The helper writes the cache file before it answers, so a compile whose
 * caller has gone still reaches the disk cache.
 */
#ifndef MPR_NVRTC_RT_H
#define MPR_NVRTC_RT_H

#include <stddef.h>
#include <stdint.h>

typedef int mpr__nvrtc_result;              /* NVRTC_SUCCESS == 0 */
typedef struct _nvrtcProgram *mpr__nvrtc_prog;

typedef struct mpr__nvrtc {
    void *lib;
    int version;                            /* 1000 * major + 10 * minor */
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

/* Where buffers come from (the library's mpr__malloc, or malloc). */
typedef struct mpr__nv_alloc {
    void *(*alloc)(size_t);
    void (*release)(void *);
} mpr__nv_alloc;

#define MPR__NV_MAGIC "MPRNV01\n"

/* printf into a buffer of a's (NULL when out of memory). */
char *mpr__nv_printf(const mpr__nv_alloc *a, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

/* dlopen of libnvrtc.so.13, .12 or libnvrtc.so: 1 when found. */
int mpr__nv_open(mpr__nvrtc *n);
void mpr__nv_close(mpr__nvrtc *n);

/* Compiles a NUL-terminated source: MPR_OK with the machine code in
 * *bin / *blen and NVRTC's warnings in *log (or NULL); else the failure's
 * mpr_status with the reason (and NVRTC's log) in *log. */
int mpr__nv_compile(const mpr__nvrtc *n, const mpr__nv_alloc *a, const char *src, unsigned nopts,
                    const char *const *opts, void **bin, size_t *blen, char **log);

/* The cache file of module `hash` in dir: store (0 when written; "uniq"
 * makes the temporary name unique among writers; then, when the folder's
 * modules hold more than max bytes (0: no bound), the least recently used
 * are removed down to 3/4 of it), load (0 on a hit, the machine code in a
 * buffer of a's; a hit renews the file's time). */
int mpr__nv_store(const mpr__nv_alloc *a, const char *dir, uint64_t max, uint64_t hash, const char *key,
                  size_t key_len, const char *src, size_t len, const void *bin, size_t blen, const char *uniq);
int mpr__nv_load(const mpr__nv_alloc *a, const char *dir, uint64_t hash, const char *key, size_t key_len,
                 const char *src, size_t len, void **bin, size_t *blen);

/* Whole transfers over a descriptor (retrying short and interrupted ones;
 * sends never raise SIGPIPE): 0, or -1 on an error or an early end. */
int mpr__nv_send(int fd, const void *p, size_t n);
int mpr__nv_send_u64(int fd, uint64_t v);
/* A u64 length, then that many bytes. */
int mpr__nv_send_blob(int fd, const void *p, size_t n);
int mpr__nv_recv(int fd, void *p, size_t n);
int mpr__nv_recv_u64(int fd, uint64_t *v);
/* Receives a u64 length (at most max) and that many bytes, NUL-terminated,
 * into a buffer of a's. */
int mpr__nv_recv_blob(int fd, const mpr__nv_alloc *a, uint64_t max, char **p, size_t *n);

#endif /* MPR_NVRTC_RT_H */
