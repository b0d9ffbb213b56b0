/*
 * test-cuda-jit.c - compiled tapes on CUDA (cuda/cuda-jit.h): states, the
 * in-memory and disk caches (hits, a corrupt file is a miss), NVRTC errors
 * with their log, the source bound, releasing queued work, freeing a jit
 * with work in flight; with a GPU, a compiled kernel against the
 * interpreter. NVRTC compiles for sm_90 without a GPU; with no NVRTC the
 * test is skipped.
 */
#include "config.h"
#include "mpr.h"
#include "core/codegen.h"
#include "core/tape.h"
#include "cuda/cuda-jit.h"
#include "tap.h"

#include <cuda_runtime_api.h>
#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

static char dir[] = "/tmp/mpr-jit-test-XXXXXX";

static int count_files(void) {
    DIR *d = opendir(dir);
    int n = 0;
    struct dirent *e;
    while (d && (e = readdir(d)))
        if (strstr(e->d_name, ".cubin") && e->d_name[0] != '.') n++;
    if (d) closedir(d);
    return n;
}

static char *first_file(void) {
    DIR *d = opendir(dir);
    struct dirent *e;
    static char path[1024];
    path[0] = '\0';
    while (d && (e = readdir(d)))
        if (strstr(e->d_name, ".cubin") && e->d_name[0] != '.') { snprintf(path, sizeof path, "%s/%s", dir, e->d_name); break; }
    if (d) closedir(d);
    return path;
}

static void rm_all(void) {
    DIR *d = opendir(dir);
    struct dirent *e;
    char path[1024];
    while (d && (e = readdir(d))) {
        if (e->d_name[0] == '.' && (e->d_name[1] == '\0' || (e->d_name[1] == '.' && e->d_name[2] == '\0'))) continue;
        snprintf(path, sizeof path, "%s/%s", dir, e->d_name);
        remove(path);
    }
    if (d) closedir(d);
    rmdir(dir);
}

/* A small tape: a circle of radius r, plus a min so there is a choice. */
static mpr_tape *circle(float r) {
    mpr_tree *t = mpr_tree_min(mpr_tree_sub(mpr_tree_sqrt(mpr_tree_add(mpr_tree_square(mpr_tree_x()),
                                                                       mpr_tree_square(mpr_tree_y()))),
                                            mpr_tree_const(r)),
                               mpr_tree_sub(mpr_tree_y(), mpr_tree_const(0.75f)));
    mpr_tape *tape = NULL;
    if (!t || mpr_tape_compile(t, &tape) != MPR_OK) tape = NULL;
    mpr_tree_unref(t);
    return tape;
}

static char *module(const mpr_tape *tape, size_t *len) {
    mpr__cg_options o;
    memset(&o, 0, sizeof o);
    o.dialect = MPR__CG_CUDA;
    o.what = MPR__CG_PT | MPR__CG_KERNELS;
    o.sound = 1;
    mpr__cg_text t;
    if (mpr__cg_generate(mpr__tape_get(tape), &o, &t) != MPR_OK) { mpr__cg_text_free(&t); return NULL; }
    *len = t.len;
    return t.s;
}

/* A tape whose module takes NVRTC a while: a union of n circles. */
static mpr_tape *circles(int n) {
    mpr_tree *u = NULL;
    for (int i = 0; i < n; i++) {
        float cx = (float)(i % 17) / 17.0f - 0.5f, cy = (float)(i / 17) / 17.0f - 0.5f;
        mpr_tree *c = mpr_tree_sub(mpr_tree_sqrt(mpr_tree_add(mpr_tree_square(mpr_tree_sub(mpr_tree_x(), mpr_tree_const(cx))),
                                                              mpr_tree_square(mpr_tree_sub(mpr_tree_y(), mpr_tree_const(cy))))),
                                   mpr_tree_const(0.01f + 0.001f * (float)i));
        u = u ? mpr_tree_min(u, c) : c;
    }
    mpr_tape *tape = NULL;
    if (!u || mpr_tape_compile(u, &tape) != MPR_OK) tape = NULL;
    mpr_tree_unref(u);
    return tape;
}

static int file_exists(const char *p) { return access(p, F_OK) == 0; }

/* The helper: in the worker thread when asked (helper ""), or when the
 * one named is missing; a helper that dies without answering fails the
 * module (not the caller); a jit freed while the helper compiles returns
 * without waiting, and the helper still writes the disk cache. */
static void test_helper(const mpr__cuda_jit_config *base, const char *s1, size_t l1) {
    mpr__cuda_jit_config c = *base;
    char sub[1200];
    snprintf(sub, sizeof sub, "%s/inproc", dir);
    c.cache_dir = sub;
    const char *const helpers[] = {"", "/nonexistent/mpr-nvrtc"};
    for (int h = 0; h < 2; h++) {
        c.helper = helpers[h];
        mpr__cuda_jit *j = NULL;
        mpr__cuda_jit_mod *m = NULL;
        mpr__cuda_jit_info in;
        memset(&in, 0, sizeof in);
        int made = mpr__cuda_jit_new(&c, &j) == MPR_OK;
        if (made && mpr__cuda_jit_submit(j, s1, l1, &m) == MPR_OK && mpr__cuda_jit_wait(m, -1) == MPR_OK)
            mpr__cuda_jit_get_info(m, &in);
        ok(made && !mpr__cuda_jit_helper(j) && in.state == MPR__JIT_READY && !in.by_helper && !in.from_disk,
           "helper \"%s\": compiled in the worker thread", helpers[h]);
        mpr__cuda_jit_release(m);
        mpr__cuda_jit_free(j);
        char cmd[1400];
        snprintf(cmd, sizeof cmd, "rm -rf '%s'", sub);
        if (system(cmd) != 0) diag("rm failed");
    }

    /* a bounded disk cache keeps the most recent modules */
    c = *base;
    snprintf(sub, sizeof sub, "%s/small", dir);
    c.cache_dir = sub;
    c.cache_max = 1;
    {
        mpr__cuda_jit *jb = NULL;
        mpr_tape *ta = circles(3), *tb = circles(4);
        size_t la = 0, lb = 0;
        char *sa = ta ? module(ta, &la) : NULL, *sb = tb ? module(tb, &lb) : NULL;
        mpr__cuda_jit_mod *ma = NULL, *mb = NULL;
        mpr__cuda_jit_info ia, ib;
        memset(&ia, 0, sizeof ia);
        memset(&ib, 0, sizeof ib);
        if (sa && sb && mpr__cuda_jit_new(&c, &jb) == MPR_OK && mpr__cuda_jit_submit(jb, sa, la, &ma) == MPR_OK &&
            mpr__cuda_jit_wait(ma, -1) == MPR_OK && mpr__cuda_jit_submit(jb, sb, lb, &mb) == MPR_OK &&
            mpr__cuda_jit_wait(mb, -1) == MPR_OK) {
            mpr__cuda_jit_get_info(ma, &ia);
            mpr__cuda_jit_get_info(mb, &ib);
        }
        char pa[1300], pb[1300];
        snprintf(pa, sizeof pa, "%s/%016llx.cubin", sub, (unsigned long long)ia.hash);
        snprintf(pb, sizeof pb, "%s/%016llx.cubin", sub, (unsigned long long)ib.hash);
        ok(ib.state == MPR__JIT_READY && !file_exists(pa) && file_exists(pb),
           "a disk cache over its bound drops the older module, keeps the newer");
        mpr__cuda_jit_release(ma);
        mpr__cuda_jit_release(mb);
        mpr__cuda_jit_free(jb);
        free(sa);
        free(sb);
        mpr_tape_free(ta);
        mpr_tape_free(tb);
        char cmd[1400];
        snprintf(cmd, sizeof cmd, "rm -rf '%s'", sub);
        if (system(cmd) != 0) diag("rm failed");
    }

    /* a helper that reads the request and answers nothing */
    char mute[1200];
    snprintf(mute, sizeof mute, "%s/mute-helper", dir);
    FILE *f = fopen(mute, "w");
    if (f) { fputs("#!/bin/sh\ncat > /dev/null\n", f); fclose(f); }
    if (chmod(mute, 0700) != 0) diag("chmod failed");
    c = *base;
    c.cache_dir = "";
    c.helper = mute;
    mpr__cuda_jit *j = NULL;
    mpr__cuda_jit_mod *m = NULL;
    mpr_status st = MPR_ERR_INVALID;
    if (mpr__cuda_jit_new(&c, &j) == MPR_OK && mpr__cuda_jit_submit(j, s1, l1, &m) == MPR_OK) st = mpr__cuda_jit_wait(m, -1);
    ok(st == MPR_ERR_INTERNAL && mpr__cuda_jit_poll(m) == MPR__JIT_FAILED && strstr(mpr__cuda_jit_log(m), "without an answer"),
       "a helper that dies without an answer: the module fails (%s: %s)", mpr_status_name(st), mpr__cuda_jit_log(m));
    mpr__cuda_jit_release(m);
    mpr__cuda_jit_free(j);
    remove(mute);

    /* freed while the helper compiles */
    mpr_tape *big = circles(400);
    size_t lb = 0;
    char *sb = big ? module(big, &lb) : NULL;
    c = *base;
    j = NULL;
    m = NULL;
    int compiling = 0;
    if (sb && mpr__cuda_jit_new(&c, &j) == MPR_OK && mpr__cuda_jit_submit(j, sb, lb, &m) == MPR_OK) {
        for (int i = 0; i < 2000 && mpr__cuda_jit_poll(m) == MPR__JIT_QUEUED; i++) usleep(1000);
        compiling = mpr__cuda_jit_poll(m) == MPR__JIT_COMPILING;
    }
    mpr__cuda_jit_info in;
    mpr__cuda_jit_get_info(m, &in);
    char path[1200];
    snprintf(path, sizeof path, "%s/%016llx.cubin", dir, (unsigned long long)in.hash);
    mpr__cuda_jit_release(m);
    mpr__cuda_jit_free(j);
    const int there_at_free = file_exists(path);
    int waited = 0;
    while (!file_exists(path) && waited < 300000) { usleep(10000); waited += 10; }
    if (!ok(compiling && file_exists(path), "freed while compiling (a %zu-byte module): the helper still writes the disk cache (%.1f s later)",
            lb, waited / 1000.0))
        diag("  compiling %d, file %s", compiling, path);
    if (there_at_free) tap_skip(1, "the compile ended before the free");
    else ok(1, "mpr__cuda_jit_free did not wait for the compile");
    /* and a new jit starts from it */
    j = NULL;
    m = NULL;
    memset(&in, 0, sizeof in);
    if (mpr__cuda_jit_new(&c, &j) == MPR_OK && mpr__cuda_jit_submit(j, sb, lb, &m) == MPR_OK) mpr__cuda_jit_get_info(m, &in);
    ok(in.state == MPR__JIT_READY && in.from_disk, "the next jit finds the module on disk");
    mpr__cuda_jit_release(m);
    mpr__cuda_jit_free(j);
    free(sb);
    mpr_tape_free(big);
}

int main(void) {
    tap_plan(0);
    int ndev = 0;
    if (cudaGetDeviceCount(&ndev) != cudaSuccess) { ndev = 0; cudaGetLastError(); }
    if (!mkdtemp(dir)) { ok(0, "mkdtemp"); return tap_done(); }
    mpr__cuda_jit_config cfg;
    memset(&cfg, 0, sizeof cfg);
    cfg.arch = ndev > 0 ? 0 : 90;
    cfg.cache_dir = dir;
    mpr__cuda_jit *j = NULL;
    if (!ok(mpr__cuda_jit_new(&cfg, &j) == MPR_OK, "jit created")) { rm_all(); return tap_done(); }
    int ver = 0;
    if (!mpr__cuda_jit_available(j, &ver)) {
        mpr__cuda_jit_free(j);
        rm_all();
        tap_skip_all("no NVRTC (libnvrtc.so) on this machine");
        return tap_done();
    }
    diag("NVRTC %d.%d, sm_%d, %s", ver / 1000, (ver % 1000) / 10, mpr__cuda_jit_arch(j),
         ndev > 0 ? "a GPU" : "no GPU (compile only)");
    ok(!strcmp(mpr__cuda_jit_cache_dir(j), dir), "the cache folder is the one given");
    ok(mpr__cuda_jit_helper(j) != NULL, "the compile helper is found in the build tree: %s",
       mpr__cuda_jit_helper(j) ? mpr__cuda_jit_helper(j) : "no");

    mpr_tape *t1 = circle(0.5f), *t2 = circle(0.25f), *t3 = circle(0.125f);
    size_t l1 = 0, l2 = 0, l3 = 0;
    char *s1 = t1 ? module(t1, &l1) : NULL, *s2 = t2 ? module(t2, &l2) : NULL, *s3 = t3 ? module(t3, &l3) : NULL;
    if (!ok(s1 && s2 && s3, "modules generated")) goto out;

    /* A compile in the background: never READY at submit, READY after. */
    mpr__cuda_jit_mod *m1 = NULL;
    ok(mpr__cuda_jit_submit(j, s1, l1, &m1) == MPR_OK, "submit");
    mpr__jit_state st0 = mpr__cuda_jit_poll(m1);
    ok(st0 == MPR__JIT_QUEUED || st0 == MPR__JIT_COMPILING, "at once: queued or compiling (%d)", (int)st0);
    mpr_status w0 = mpr__cuda_jit_wait(m1, 0);
    ok(w0 == MPR_ERR_LIMIT || w0 == MPR_OK, "wait(0) does not wait (%s)", mpr_status_name(w0));
    ok(mpr__cuda_jit_wait(m1, -1) == MPR_OK, "wait: ready");
    mpr__cuda_jit_info in;
    mpr__cuda_jit_get_info(m1, &in);
    ok(in.state == MPR__JIT_READY && !in.from_disk && in.compile_ms > 0 && in.binary_bytes > 0,
       "compiled by NVRTC in %.0f ms, %zu bytes of machine code", in.compile_ms, in.binary_bytes);
    ok(in.by_helper, "by the helper, in a process of its own");
    ok(count_files() == 1, "one file in the disk cache (the helper's)");

    mpr__cuda_jit_mod *again = NULL;
    ok(mpr__cuda_jit_submit(j, s1, l1, &again) == MPR_OK && again == m1 && mpr__cuda_jit_poll(again) == MPR__JIT_READY,
       "the same text again: the same module, ready");
    mpr__cuda_jit_release(again);

    /* A second jit finds it on disk. */
    mpr__cuda_jit *j2 = NULL;
    mpr__cuda_jit_mod *d1 = NULL;
    ok(mpr__cuda_jit_new(&cfg, &j2) == MPR_OK && mpr__cuda_jit_submit(j2, s1, l1, &d1) == MPR_OK, "a second jit");
    mpr__cuda_jit_info din;
    mpr__cuda_jit_get_info(d1, &din);
    size_t b1 = 0, b2 = 0;
    const void *p1 = mpr__cuda_jit_binary(m1, &b1), *p2 = mpr__cuda_jit_binary(d1, &b2);
    ok(din.state == MPR__JIT_READY && din.from_disk && b1 == b2 && p1 && p2 && !memcmp(p1, p2, b1),
       "ready at submit from the disk cache, the same machine code");
    mpr__cuda_jit_release(d1);
    mpr__cuda_jit_free(j2);

    /* A truncated file is a miss, not a failure. */
    const char *f = first_file();
    FILE *fp = fopen(f, "r+b");
    if (fp) { fclose(fp); if (truncate(f, 100) != 0) diag("truncate failed"); }
    j2 = NULL;
    d1 = NULL;
    ok(mpr__cuda_jit_new(&cfg, &j2) == MPR_OK && mpr__cuda_jit_submit(j2, s1, l1, &d1) == MPR_OK &&
       mpr__cuda_jit_poll(d1) != MPR__JIT_READY && mpr__cuda_jit_wait(d1, -1) == MPR_OK,
       "a truncated cache file: compiled again");
    mpr__cuda_jit_get_info(d1, &din);
    ok(!din.from_disk, "not from the disk");
    mpr__cuda_jit_release(d1);
    mpr__cuda_jit_free(j2);

    /* Errors: NVRTC's log reaches the message. */
    const char bad[] = "extern \"C\" __global__ void k(float *o) { o[0] = undefined_name; }\n";
    mpr__cuda_jit_mod *mb = NULL;
    ok(mpr__cuda_jit_submit(j, bad, sizeof bad - 1, &mb) == MPR_OK, "a bad source is accepted for compiling");
    mpr_status bs = mpr__cuda_jit_wait(mb, -1);
    ok(bs == MPR_ERR_INVALID && strstr(mpr_errmsg(), "NVRTC") && strstr(mpr_errmsg(), "undefined_name"),
       "and fails with NVRTC's log (%s)", mpr_status_name(bs));
    ok(mpr__cuda_jit_poll(mb) == MPR__JIT_FAILED && strstr(mpr__cuda_jit_log(mb), "undefined_name"), "FAILED, log kept");
    cudaKernel_t k = NULL;
    ok(mpr__cuda_jit_kernel(mb, "k", &k) == MPR_ERR_INVALID && !k, "no kernel from a failed module");
    mpr__cuda_jit_release(mb);

    mpr__cuda_jit_config small = cfg;
    small.max_source = 64;
    mpr__cuda_jit *js = NULL;
    mpr__cuda_jit_mod *ms = NULL;
    ok(mpr__cuda_jit_new(&small, &js) == MPR_OK && mpr__cuda_jit_submit(js, s1, l1, &ms) == MPR_ERR_LIMIT && !ms,
       "a source over the bound: MPR_ERR_LIMIT");
    mpr__cuda_jit_free(js);

    /* Queued work that nobody wants is dropped; a jit freed with work in
     * flight waits only for the compile in progress. */
    int files = count_files();
    mpr__cuda_jit_mod *q2 = NULL, *q3 = NULL;
    ok(mpr__cuda_jit_submit(j, s2, l2, &q2) == MPR_OK && mpr__cuda_jit_submit(j, s3, l3, &q3) == MPR_OK,
       "two more submitted");
    int q3_queued = mpr__cuda_jit_poll(q3) == MPR__JIT_QUEUED;
    mpr__cuda_jit_release(q3);
    ok(mpr__cuda_jit_wait(q2, -1) == MPR_OK, "the first is compiled");
    if (q3_queued) ok(count_files() == files + 1, "the released one was never compiled");
    mpr__cuda_jit_release(q2);

    if (ndev > 0) {
        /* The kernel against the interpreter. */
        mpr__cuda_jit_kernel(m1, "mpr__cg_k_pt", &k);
        ok(k != NULL, "kernel mpr__cg_k_pt: %s", k ? "found" : mpr_errmsg());
        enum { N = 4096 };
        float *h = malloc(4 * N * 4), *d = NULL;
        uint32_t n = N;
        int bad_run = !h || cudaMalloc((void **)&d, 4 * N * 4) != cudaSuccess || !k;
        for (int i = 0; i < N && !bad_run; i++) {
            h[i] = (float)(i % 64) / 32.0f - 1.0f;
            h[N + i] = (float)(i / 64) / 32.0f - 1.0f;
            h[2 * N + i] = 0.0f;
        }
        if (!bad_run) bad_run = cudaMemcpy(d, h, 3 * N * 4, cudaMemcpyHostToDevice) != cudaSuccess;
        float *dx = d, *dy = d + N, *dz = d + 2 * N, *dout = d + 3 * N;
        void *args[] = {&n, &dx, &dy, &dz, &dout};
        dim3 grid = {N / 128, 1, 1}, block = {128, 1, 1};
        if (!bad_run) bad_run = cudaLaunchKernel((const void *)k, grid, block, args, 0, 0) != cudaSuccess ||
                                cudaMemcpy(h + 3 * N, dout, N * 4, cudaMemcpyDeviceToHost) != cudaSuccess;
        int diff = 0;
        for (int i = 0; i < N && !bad_run; i++) {
            float e = mpr_tape_eval(t1, h[i], h[N + i], h[2 * N + i]);
            diff += memcmp(&e, &h[3 * N + i], 4) != 0;
        }
        ok(!bad_run && diff == 0, "GPU values = the interpreter's (%d of %d differ)", diff, N);
        cudaFree(d);
        free(h);
    } else {
        ok(mpr__cuda_jit_kernel(m1, "mpr__cg_k_pt", &k) == MPR_ERR_DEVICE && !k,
           "no GPU: loading fails with MPR_ERR_DEVICE (%s)", mpr_errmsg());
    }
    mpr__cuda_jit_release(m1);

    test_helper(&cfg, s1, l1);

    /* Freed with a compile queued. */
    mpr__cuda_jit_mod *q4 = NULL;
    mpr__cuda_jit_submit(j, s2, l2, &q4);     /* memory hit: ready */
    mpr__cuda_jit_release(q4);
    j2 = NULL;
    mpr__cuda_jit_config nocache = cfg;
    nocache.cache_dir = "";
    ok(mpr__cuda_jit_new(&nocache, &j2) == MPR_OK && mpr__cuda_jit_submit(j2, s3, l3, &q4) == MPR_OK,
       "a jit without a disk cache");
    mpr__cuda_jit_release(q4);
    mpr__cuda_jit_free(j2);
    ok(1, "freed with work queued");
out:
    free(s1); free(s2); free(s3);
    mpr_tape_free(t1); mpr_tape_free(t2); mpr_tape_free(t3);
    mpr__cuda_jit_free(j);
    rm_all();
    return tap_done();
}
