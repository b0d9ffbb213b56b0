/*
 * test-mesh-oom - the mesher under a failing allocator (mpr_set_allocator):
 * for every N, the library's Nth allocation fails; the call then returns
 * MPR_ERR_NOMEM (or succeeds, once N is past the last allocation), and
 * every block the library allocated is freed again. One thread, so the
 * allocations come in the same order each time. Covers meshing with and
 * without merging, appending and writing, and meshing with each GPU
 * pipeline backend present (its evaluator's host allocations; the backend
 * made, and warmed by one mesh, before the sweep).
 */
#include "mpr.h"
#include "tap.h"

#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static atomic_long alloc_fail_at = -1, alloc_seen, alloc_live;

static int alloc__fail(void) {
    long at = atomic_load(&alloc_fail_at);
    return at >= 0 && atomic_fetch_add(&alloc_seen, 1) == at;
}
static void *t_malloc(size_t n, void *u) {
    (void)u;
    if (alloc__fail()) return NULL;
    void *p = malloc(n);
    if (p) atomic_fetch_add(&alloc_live, 1);
    return p;
}
static void *t_realloc(void *p, size_t n, void *u) {
    (void)u;
    if (alloc__fail()) return NULL;
    return realloc(p, n);
}
static void t_free(void *p, void *u) {
    (void)u;
    if (p) atomic_fetch_sub(&alloc_live, 1);
    free(p);
}
static mpr_tree *sphere(float r) {
    return mpr_tree_sub(mpr_tree_sqrt(mpr_tree_add(mpr_tree_add(mpr_tree_square(mpr_tree_x()),
                                                                mpr_tree_square(mpr_tree_y())),
                                                   mpr_tree_square(mpr_tree_z()))),
                        mpr_tree_const(r));
}

typedef mpr_status (*op_fn)(const mpr_tape *tape, void *arg);

typedef struct build_arg {
    double adapt;
    uint32_t res;
    mpr_backend *be;
} build_arg;

static mpr_status op_build(const mpr_tape *tape, void *varg) {
    build_arg *a = varg;
    mpr_mesh_region g = {{-1, -1, -1}, {1, 1, 1}, a->res};
    mpr_mesh_options o;
    mpr_mesh_options_init(&o);
    o.threads = 1;
    o.adapt_error = a->adapt;
    o.backend = a->be;
    mpr_mesh *m = NULL;
    mpr_status st = mpr_mesh_build(tape, &g, &o, &m);
    if (st != MPR_OK && m) return MPR_ERR_INTERNAL;
    mpr_mesh_free(m);
    return st;
}

static mpr_status op_write(const mpr_tape *tape, void *varg) {
    const char *path = varg;
    mpr_mesh_region g = {{-1, -1, -1}, {1, 1, 1}, 8};
    mpr_mesh_options o;
    mpr_mesh_options_init(&o);
    o.threads = 1;
    mpr_mesh *m = NULL, *n = NULL;
    mpr_status st = mpr_mesh_build(tape, &g, &o, &m);
    if (st == MPR_OK) st = mpr_mesh_build(tape, &g, &o, &n);
    if (st == MPR_OK) st = mpr_mesh_append(m, n);
    if (st == MPR_OK) st = mpr_mesh_write(m, path, MPR_MESH_AUTO);
    mpr_mesh_free(m);
    mpr_mesh_free(n);
    return st;
}

/* Fails allocation 0, 1, 2, ... until the operation succeeds. */
static void sweep(const char *what, const mpr_tape *tape, op_fn fn, void *arg) {
    long n = 0, bad = 0, leaks = 0;
    for (;; n++) {
        long live0 = atomic_load(&alloc_live);
        atomic_store(&alloc_seen, 0);
        atomic_store(&alloc_fail_at, n);
        mpr_status st = fn(tape, arg);
        atomic_store(&alloc_fail_at, -1);
        long live = atomic_load(&alloc_live);
        if (live != live0) {
            if (leaks++ < 3) diag("  %s: allocation %ld failing leaks %ld blocks", what, n, live - live0);
        }
        if (st == MPR_OK) break;
        if (st != MPR_ERR_NOMEM && st != MPR_ERR_IO) {
            if (bad++ < 3) diag("  %s: allocation %ld failing gives %s", what, n, mpr_status_name(st));
        }
        if (n > 200000) break;
    }
    ok(!bad && !leaks && n > 0, "%s: each of the %ld allocations may fail: clean error, nothing leaked", what, n);
}

int main(void) {
    tap_plan(0);
    mpr_allocator a = {t_malloc, t_realloc, t_free, NULL};
    if (mpr_set_allocator(&a) != MPR_OK) tap_skip_all("mpr_set_allocator failed");
    mpr_tree *t = sphere(0.6f);
    mpr_tape *tape = NULL;
    mpr_tape_compile(t, &tape);
    mpr_tree_unref(t);
    build_arg uni = {0.0, 12, NULL}, ad = {0.3, 12, NULL};
    sweep("uniform mesh", tape, op_build, &uni);
    sweep("adaptive mesh", tape, op_build, &ad);
    static const char *const gpus[] = {"cuda", "opencl-gp"};
    for (size_t k = 0; k < sizeof gpus / sizeof *gpus; k++) {
        build_arg gb = {0.0, 12, NULL};
        if (mpr_backend_new(gpus[k], -1, &gb.be) != MPR_OK) {
            char why[600];
            snprintf(why, sizeof why, "%s: %s", gpus[k], mpr_errmsg());
            tap_skip(1, why);
            continue;
        }
        char what[64];
        snprintf(what, sizeof what, "uniform mesh on %s", gpus[k]);
        if (ok(op_build(tape, &gb) == MPR_OK, "%s: a first mesh", what)) sweep(what, tape, op_build, &gb);
        mpr_backend_free(gb.be);
    }
    char path[64];
    snprintf(path, sizeof path, "/tmp/test-mesh-oom-%ld.stl", (long)getpid());
    sweep("two meshes appended and written", tape, op_write, path);
    unlink(path);
    mpr_tape_free(tape);
    mpr_set_allocator(NULL);
    return tap_done();
}
