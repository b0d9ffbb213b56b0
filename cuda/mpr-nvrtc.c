/*
 * mpr-nvrtc - the compile helper of the CUDA backend's compiled tapes
 * (installed in LIBEXECDIR/mpr; not meant to be run by hand).
 *
 * libmpr's compile thread (cuda/cuda-jit.c) starts it with a socket as
 * its standard input and output and sends one request (cuda/nvrtc-rt.h);
 * the helper reads it, leaves its parent (it forks: the first process
 * exits at once, so the library reaps it and the compiling one belongs to
 * init), compiles the source with NVRTC at low priority, writes the module
 * to the disk cache, and sends the answer. A caller that has gone (the
 * jit freed, the process ended) costs nothing but the answer: the module
 * still reaches the disk cache, so the next process starts compiled, and
 * nobody waits for NVRTC at exit. NVRTC running here, not in the caller,
 * also keeps its memory and any crash of its own out of the caller.
 *
 * Exit status: 0 when the request was read (the answer says how the
 * compile went), 2 when it was not.
 */
#include "config.h"
#include "mpr.h"
#include "cuda/nvrtc-rt.h"

#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/types.h>
#include <unistd.h>

static void *xalloc(size_t n) { return malloc(n ? n : 1); }
static void xfree(void *p) { free(p); }
static const mpr__nv_alloc A = {xalloc, xfree};

#define MAX_TEXT ((uint64_t)1 << 30)

/* (A send fails when the caller has gone: the cache has the module.) */
static void answer(int st, const char *log, const void *bin, size_t blen) {
    (void)(mpr__nv_send(1, MPR__NV_MAGIC, 8) || mpr__nv_send_u64(1, (uint64_t)st) ||
           mpr__nv_send_blob(1, log ? log : "", log ? strlen(log) : 0) || mpr__nv_send_blob(1, bin, blen));
}

int main(int argc, char **argv) {
    (void)argv;
    if (argc != 1) {
        fputs("mpr-nvrtc: libmpr's compile helper; it reads a request on its standard input\n", stderr);
        return 2;
    }
    signal(SIGPIPE, SIG_IGN);
    /* No descriptor of the caller's but the socket outlives it here (a
     * pipe held open would keep its reader waiting). */
    struct rlimit rl;
    int maxfd = getrlimit(RLIMIT_NOFILE, &rl) == 0 && rl.rlim_cur != RLIM_INFINITY && rl.rlim_cur < 65536
                    ? (int)rl.rlim_cur : 65536;
    for (int fd = 3; fd < maxfd; fd++) close(fd);
    char magic[8];
    uint64_t version, nopts, hash, max;
    if (mpr__nv_recv(0, magic, 8) || memcmp(magic, MPR__NV_MAGIC, 8) || mpr__nv_recv_u64(0, &version) ||
        mpr__nv_recv_u64(0, &nopts) || nopts > 256)
        return 2;
    char **opts = calloc(nopts ? nopts : 1, sizeof *opts);
    if (!opts) return 2;
    size_t n;
    for (uint64_t i = 0; i < nopts; i++)
        if (mpr__nv_recv_blob(0, &A, 4096, &opts[i], &n)) return 2;
    char *key = NULL, *dir = NULL, *src = NULL;
    size_t key_len, dir_len, src_len;
    if (mpr__nv_recv_u64(0, &hash) || mpr__nv_recv_blob(0, &A, MAX_TEXT, &key, &key_len) ||
        mpr__nv_recv_blob(0, &A, 4096, &dir, &dir_len) || mpr__nv_recv_u64(0, &max) ||
        mpr__nv_recv_blob(0, &A, MAX_TEXT, &src, &src_len))
        return 2;

    /* Leave the caller: it reaps the first process at once; the second
     * compiles in a session of its own (no terminal's signals). */
    pid_t pid = fork();
    if (pid < 0) return 2;
    if (pid > 0) _exit(0);
    setsid();
    setpriority(PRIO_PROCESS, 0, 10);

    mpr__nvrtc nv;
    if (!mpr__nv_open(&nv)) {
        answer(MPR_ERR_UNSUPPORTED, "mpr-nvrtc: NVRTC (libnvrtc.so) was not found", NULL, 0);
        return 0;
    }
    if ((uint64_t)nv.version != version) {
        char msg[128];
        snprintf(msg, sizeof msg, "mpr-nvrtc: NVRTC %d here, the caller's is %llu", nv.version,
                 (unsigned long long)version);
        answer(MPR_ERR_UNSUPPORTED, msg, NULL, 0);
        return 0;
    }
    void *bin = NULL;
    size_t blen = 0;
    char *log = NULL;
    int st = mpr__nv_compile(&nv, &A, src, (unsigned)nopts, (const char *const *)opts, &bin, &blen, &log);
    if (st == MPR_OK && dir_len) {
        char uniq[64];
        snprintf(uniq, sizeof uniq, "%ld", (long)getpid());
        mpr__nv_store(&A, dir, max, hash, key, key_len, src, src_len, bin, blen, uniq);
    }
    answer(st, log, bin, blen);
    free(bin);
    free(log);
    mpr__nv_close(&nv);
    for (uint64_t i = 0; i < nopts; i++) free(opts[i]);
    free(opts);
    free(key);
    free(dir);
    free(src);
    return 0;
}
