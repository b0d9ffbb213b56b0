/*
 * test-cuda-faults - the GPU pipeline's backends (cuda, opencl-gp: each one present)
 * under device faults, many host threads, and renders too large for the
 * device.
 *
 *  - Fault injection: the backend's test hook (tuning "fault=N") fails its
 *    Nth device operation (allocation, copy, fill, launch, wait, program
 *    build). For every N from 1 until a backend creation and a 2D and a 3D
 *    render get through without reaching it: the failing call returns an
 *    error (never MPR_OK with a wrong image), nothing of the library's host
 *    memory stays allocated once the backend is freed, and the backend that
 *    failed a render renders the right images right after.
 *  - Threads: 8 threads, a backend each, render one shared tape in 2D and
 *    3D at once; every image equals the single-threaded one.
 *  - Memory: a render whose device memory exceeds the limit (tuning
 *    "maxmem"; the same check refuses views larger than the device's
 *    largest buffer) fails with MPR_ERR_NOMEM and the backend renders on.
 *
 * Linked against the shared library; no device: SKIP.
 */
#include "mpr.h"
#include "tap.h"

#include <pthread.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- counting the library's host blocks --------------------------------- */

static atomic_long live_blocks;
static void *cnt_malloc(size_t n, void *u) {
    (void)u;
    void *p = malloc(n);
    if (p) atomic_fetch_add(&live_blocks, 1);
    return p;
}
static void *cnt_realloc(void *p, size_t n, void *u) {
    (void)u;
    void *q = realloc(p, n);
    return q;
}
static void cnt_free(void *p, void *u) {
    (void)u;
    if (p) atomic_fetch_sub(&live_blocks, 1);
    free(p);
}

/* ---- scenes --------------------------------------------------------------- */

static mpr_tape *scene(void) {
    /* A union of two spheres and a box: min/max choices to prune. */
    const char *s = "(min (min (- (sqrt (+ (square (- x 0.3)) (+ (square y) (square z)))) 0.4) "
                    "(- (sqrt (+ (square (+ x 0.4)) (+ (square (- y 0.2)) (square z)))) 0.35)) "
                    "(max (- (abs x) 0.2) (max (- (abs (+ y 0.5)) 0.15) (- (abs z) 0.3))))";
    mpr_tree *t = NULL;
    mpr_tape *tp = NULL;
    if (mpr_tree_parse(s, strlen(s), MPR_FORMAT_SEXP, 0, &t) == MPR_OK) mpr_tape_compile(t, &tp);
    mpr_tree_unref(t);
    return tp;
}

typedef struct {
    mpr_image mask, depth, normals;
} images;

static void images_alloc(images *im, uint32_t n2, uint32_t n3) {
    mpr_image_alloc(&im->mask, n2, n2, MPR_PIXEL_GRAY8);
    mpr_image_alloc(&im->depth, n3, n3, MPR_PIXEL_GRAY16);
    mpr_image_alloc(&im->normals, n3, n3, MPR_PIXEL_RGB8);
}
static void images_release(images *im) {
    mpr_image_release(&im->mask);
    mpr_image_release(&im->depth);
    mpr_image_release(&im->normals);
}
static int images_equal(const images *a, const images *b) {
    return !memcmp(a->mask.data, b->mask.data, a->mask.stride * a->mask.height) &&
           !memcmp(a->depth.data, b->depth.data, a->depth.stride * a->depth.height) &&
           !memcmp(a->normals.data, b->normals.data, a->normals.stride * a->normals.height);
}

/* 2D then 3D; the first failing status, or MPR_OK. */
static mpr_status render_both(mpr_backend *be, const mpr_tape *t, images *im) {
    mpr_view v2, v3;
    mpr_view_init(&v2, im->mask.width, im->mask.height, 0);
    mpr_view_init(&v3, im->depth.width, im->depth.height, im->depth.width);
    mpr_view_perspective(&v3, 0.3);
    mpr_status st = mpr_render_2d(be, t, &v2, NULL, &im->mask);
    if (st) return st;
    return mpr_render_3d(be, t, &v3, NULL, &im->depth, &im->normals, NULL);
}

/* ---- fault injection ------------------------------------------------------- */

/* Free device memory (0 where the backend cannot say). */
static uint64_t device_free(const char *name) {
    mpr_backend *be = NULL;
    mpr_backend_caps caps;
    memset(&caps, 0, sizeof caps);
    if (mpr_backend_new(name, -1, &be) == MPR_OK) mpr_backend_capabilities(be, &caps);
    mpr_backend_free(be);
    return caps.memory_free_bytes;
}

static void faults(const char *name, const mpr_tape *t, const images *ref) {
    long n, created_fail = 0, render_fail = 0, wrong = 0, leaks = 0, bad_status = 0, unusable = 0;
    const uint64_t free0 = device_free(name);
    int done = 0;
    for (n = 1; n < 2000 && !done; n++) {
        char tune[32];
        snprintf(tune, sizeof tune, "fault=%ld", n);
        mpr_backend_options o;
        mpr_backend_options_init(&o);
        o.tuning = tune;
        const long before = atomic_load(&live_blocks);
        mpr_backend *be = NULL;
        mpr_status st = mpr_backend_new_with(name, &o, &be);
        if (st != MPR_OK) {
            created_fail++;
            if (be) bad_status++;
            if (st != MPR_ERR_DEVICE && st != MPR_ERR_NOMEM) bad_status++;
        } else {
            images im;
            images_alloc(&im, ref->mask.width, ref->depth.width);
            st = render_both(be, t, &im);
            if (st == MPR_OK) {
                /* The fault came later than everything: the sweep is over. */
                if (!images_equal(&im, ref)) wrong++;
                done = 1;
            } else {
                render_fail++;
                if (st != MPR_ERR_DEVICE && st != MPR_ERR_NOMEM) bad_status++;
                /* The same backend, past its fault, renders right. */
                images again;
                images_alloc(&again, ref->mask.width, ref->depth.width);
                if (render_both(be, t, &again) != MPR_OK || !images_equal(&again, ref)) unusable++;
                images_release(&again);
            }
            images_release(&im);
            mpr_backend_free(be);
        }
        if (atomic_load(&live_blocks) != before) leaks++;
    }
    ok(done && wrong == 0, "%s: faults 1 .. %ld swept; the first render past them is right", name, n - 1);
    ok(bad_status == 0, "%s: %ld failed creations and %ld failed renders, all MPR_ERR_DEVICE or "
       "MPR_ERR_NOMEM (%ld other)", name, created_fail, render_fail, bad_status);
    ok(leaks == 0, "%s: no host block left after any fault (%ld sweeps leaked)", name, leaks);
    ok(unusable == 0, "%s: after every failed render the backend renders the right images (%ld not)",
       name, unusable);
    /* The device's free memory is the whole card's: this check needs the
     * card to itself (bench/gpu-device.sh runs this test alone). */
    const uint64_t free1 = device_free(name);
    if (free0 && free1)
        ok(free1 + (64u << 20) >= free0, "%s: device memory back after the sweep (%.1f MiB free before, "
           "%.1f after)", name, free0 / 1048576.0, free1 / 1048576.0);
}

/* ---- threads --------------------------------------------------------------- */

typedef struct {
    const char *name;
    const mpr_tape *t;
    const images *ref;
    int good;
} job;

static void *thread_main(void *arg) {
    job *j = arg;
    mpr_backend *be = NULL;
    j->good = 0;
    if (mpr_backend_new(j->name, -1, &be) != MPR_OK) return NULL;
    images im;
    images_alloc(&im, j->ref->mask.width, j->ref->depth.width);
    int good = 1;
    for (int rep = 0; rep < 3 && good; rep++)
        good = render_both(be, j->t, &im) == MPR_OK && images_equal(&im, j->ref);
    j->good = good;
    images_release(&im);
    mpr_backend_free(be);
    return NULL;
}

static void threads(const char *name, const mpr_tape *t, const images *ref) {
    enum { N = 8 };
    pthread_t th[N];
    job jobs[N];
    int started = 0, good = 0;
    for (int k = 0; k < N; k++) {
        jobs[k].name = name; jobs[k].t = t; jobs[k].ref = ref; jobs[k].good = 0;
        if (pthread_create(&th[k], NULL, thread_main, &jobs[k]) == 0) started++;
        else jobs[k].good = -1;
    }
    for (int k = 0; k < N; k++)
        if (jobs[k].good != -1) pthread_join(th[k], NULL);
    for (int k = 0; k < N; k++) good += jobs[k].good == 1;
    ok(started == N && good == N, "%s: 8 threads, a backend each, one shared tape: %d of %d "
       "render the single-threaded images (3 frames each)", name, good, started);
}

/* ---- too large ---------------------------------------------------------------- */

static void too_large(const char *name, const mpr_tape *t, const images *ref) {
    mpr_backend_options o;
    mpr_backend_options_init(&o);
    o.tuning = "maxmem=4000000";
    o.pool_bytes = 65536;
    mpr_backend *be = NULL;
    if (!ok(mpr_backend_new_with(name, &o, &be) == MPR_OK, "%s: a backend limited to 4 MB", name)) return;
    mpr_view v;
    mpr_view_init(&v, 8192, 8192, 0);
    mpr_image m;
    mpr_image_alloc(&m, 8192, 8192, MPR_PIXEL_GRAY8);
    mpr_status st = mpr_render_2d(be, t, &v, NULL, &m);
    ok(st == MPR_ERR_NOMEM || st == MPR_ERR_LIMIT, "%s: an 8192^2 render beyond the limit fails: %s (%s)",
       name, mpr_status_name(st), mpr_backend_errmsg(be));
    mpr_image_release(&m);
    images im;
    images_alloc(&im, ref->mask.width, ref->depth.width);
    st = render_both(be, t, &im);
    ok(st == MPR_OK && images_equal(&im, ref), "%s: renders that fit still work after it", name);
    images_release(&im);
    mpr_backend_free(be);

}

int main(void) {
    static const char *const names[] = {"cuda", "opencl-gp"};
    mpr_allocator a = {cnt_malloc, cnt_realloc, cnt_free, NULL};
    mpr_set_allocator(&a);
    tap_plan(0);
    int any = 0;
    for (size_t k = 0; k < sizeof names / sizeof *names; k++) {
        mpr_backend *be = NULL;
        if (!mpr_backend_available(names[k]) || mpr_backend_new(names[k], -1, &be) != MPR_OK) {
            char why[96];
            snprintf(why, sizeof why, "no %s device", names[k]);
            tap_skip(1, why);
            continue;
        }
        any = 1;
        diag("%s: %s", names[k], mpr_backend_device(be));
        mpr_tape *t = scene();
        images ref;
        images_alloc(&ref, 96, 48);
        int okref = ok(t && render_both(be, t, &ref) == MPR_OK, "%s: reference images", names[k]);
        mpr_backend_free(be);
        if (okref) {
            faults(names[k], t, &ref);
            threads(names[k], t, &ref);
            too_large(names[k], t, &ref);
        }
        images_release(&ref);
        mpr_tape_free(t);
    }
    (void)any;
    mpr_set_allocator(NULL);
    return tap_done();
}
