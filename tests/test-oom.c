/*
 * test-oom - out of memory in the core and the CPU backend, through the
 * allocator hook (tests/alloc-hook.h): for every N until a call no longer
 * reaches its Nth allocation, the call with allocation N failing returns
 * MPR_OK or MPR_ERR_NOMEM (never another status, never a crash), hands out
 * nothing on failure, and leaves as many blocks allocated as before. Calls:
 * compile, shorten, batch evaluation, backend creation, 2D and 3D renders
 * with 1 and 2 threads (the renderer works after each failure), PNG output.
 */
#include "mpr.h"
#include "alloc-hook.h"
#include "tap.h"

#include <math.h>
#include <string.h>
#include <unistd.h>

static mpr_tree *shape(void) {
    mpr_tree *c = mpr_tree_sub(mpr_tree_sqrt(mpr_tree_add(mpr_tree_square(mpr_tree_x()),
                                                          mpr_tree_add(mpr_tree_square(mpr_tree_y()),
                                                                       mpr_tree_square(mpr_tree_z())))),
                               mpr_tree_const(0.6f));
    mpr_tree *b = mpr_tree_max(mpr_tree_sub(mpr_tree_abs(mpr_tree_x()), mpr_tree_const(0.9f)),
                               mpr_tree_sub(mpr_tree_abs(mpr_tree_y()), mpr_tree_const(0.2f)));
    return mpr_tree_min(c, b);
}

static const mpr_tree *the_tree;
static mpr_tape *the_tape;
static mpr_backend *the_be;
static mpr_backend *split_be;   /* 128^2 root tiles: 2 for 150x100, split over 3 threads */
static unsigned threads;

static mpr_status do_compile(void *ctx) {
    (void)ctx;
    mpr_tape *t = (mpr_tape *)1;
    mpr_status st = mpr_tape_compile(the_tree, &t);
    if (st == MPR_OK) mpr_tape_free(t);
    else if (t != NULL) return MPR_ERR_INTERNAL;
    return st;
}

static mpr_status do_shorten(void *ctx) {
    (void)ctx;
    mpr_interval x = {0.5f, 1}, y = {-0.1f, 0.1f}, z = {0, 0};
    mpr_tape *t = (mpr_tape *)1;
    mpr_status st = mpr_tape_shorten(the_tape, x, y, z, NULL, &t);
    if (st == MPR_OK) mpr_tape_free(t);
    else if (t != NULL) return MPR_ERR_INTERNAL;
    return st;
}

static mpr_status do_batch(void *ctx) {
    (void)ctx;
    float x[100], y[100], z[100], out[100];
    for (int i = 0; i < 100; i++) { x[i] = i * 0.01f; y[i] = 0; z[i] = 0; }
    return mpr_tape_eval_batch(the_tape, 100, x, y, z, out);
}

static mpr_status do_backend(void *ctx) {
    (void)ctx;
    mpr_backend *be = (mpr_backend *)1;
    mpr_status st = mpr_backend_new("cpu", 0, &be);
    if (st == MPR_OK) mpr_backend_free(be);
    else if (be != NULL) return MPR_ERR_INTERNAL;
    return st;
}

static mpr_status render2d_as(mpr_backend *be, mpr_pixel_format f) {
    mpr_view v;
    mpr_view_init(&v, 150, 100, 0);
    mpr_image img;
    mpr_status st = mpr_image_alloc(&img, 150, 100, f);
    if (st != MPR_OK) return img.data ? MPR_ERR_INTERNAL : st;
    mpr_render_params p;
    mpr_render_params_init(&p);
    p.threads = threads;
    st = mpr_render_2d(be, the_tape, &v, &p, &img);
    mpr_image_release(&img);
    return st;
}
static mpr_status render2d_on(mpr_backend *be) { return render2d_as(be, MPR_PIXEL_GRAY8); }

static mpr_status do_render2d(void *ctx) {
    (void)ctx;
    return render2d_on(the_be);
}
/* The same into a 1-bit mask: the CPU renders into a GRAY8 scratch image
 * and packs it (one allocation more). */
static mpr_status do_render2b(void *ctx) {
    (void)ctx;
    return render2d_as(the_be, MPR_PIXEL_BIT1);
}
static mpr_status do_render2s(void *ctx) {
    (void)ctx;
    return render2d_on(split_be);
}

static mpr_status render3d_on(mpr_backend *be) {
    mpr_view v;
    mpr_view_init(&v, 40, 30, 40);
    mpr_view_perspective(&v, 0.3);
    mpr_image d, s;
    mpr_status st = mpr_image_alloc(&d, 40, 30, MPR_PIXEL_GRAY16);
    if (st != MPR_OK) return st;
    st = mpr_image_alloc(&s, 40, 30, MPR_PIXEL_RGB8);
    if (st != MPR_OK) { mpr_image_release(&d); return st; }
    mpr_render_params p;
    mpr_render_params_init(&p);
    p.threads = threads;
    st = mpr_render_3d(be, the_tape, &v, &p, &d, NULL, &s);
    mpr_image_release(&d);
    mpr_image_release(&s);
    return st;
}

static mpr_status do_render3d(void *ctx) {
    (void)ctx;
    return render3d_on(the_be);
}

/* A render on a backend of its own, created and freed in the call: the
 * workers' scratch that a backend keeps between renders is allocated
 * (and failed) here. ctx: a tuning string. */
static mpr_status do_fresh(void *ctx) {
    mpr_backend_options o;
    mpr_backend_options_init(&o);
    o.tuning = ctx;
    mpr_backend *be = NULL;
    mpr_status st = mpr_backend_new_with("cpu", &o, &be);
    if (st != MPR_OK) return st;
    st = render2d_on(be);
    if (st == MPR_OK) st = render3d_on(be);
    mpr_backend_free(be);
    return st;
}

static char png_path[256];
static mpr_status do_png(void *ctx) {
    mpr_image *img = ctx;
    mpr_status st = mpr_image_write_png(img, png_path);
    return st;
}

/* After a failed render the next one is whole: the same image as before
 * the sweep. */
static mpr_image ref2d, ref3d;
static int same_as_before_on(mpr_backend *be, const mpr_image *ref, int is3d) {
    mpr_image a;
    mpr_view v;
    mpr_render_params p;
    mpr_render_params_init(&p);
    p.threads = threads;
    mpr_status st;
    if (is3d) {
        mpr_view_init(&v, 40, 30, 40);
        mpr_view_perspective(&v, 0.3);
        st = mpr_image_alloc(&a, 40, 30, MPR_PIXEL_GRAY16);
        if (st == MPR_OK) st = mpr_render_3d(be, the_tape, &v, &p, &a, NULL, NULL);
    } else {
        mpr_view_init(&v, 150, 100, 0);
        st = mpr_image_alloc(&a, 150, 100, MPR_PIXEL_GRAY8);
        if (st == MPR_OK) st = mpr_render_2d(be, the_tape, &v, &p, &a);
    }
    int same = st == MPR_OK && memcmp(a.data, ref->data, ref->stride * ref->height) == 0;
    mpr_image_release(&a);
    return same ? 0 : -1;
}
static int same_as_before(const mpr_image *ref, int is3d) { return same_as_before_on(the_be, ref, is3d); }
static int check2d(void *ctx) { (void)ctx; return same_as_before(&ref2d, 0); }
static int check3d(void *ctx) { (void)ctx; return same_as_before(&ref3d, 1); }
static int check2s(void *ctx) { (void)ctx; return same_as_before_on(split_be, &ref2d, 0); }

int main(void) {
    alloc_hook_install();
    tap_plan(0);
    mpr_tree *t = shape();
    the_tree = t;
    /* Warm up: grow the tree table and thread-local state outside sweeps. */
    mpr_tape_compile(t, &the_tape);
    mpr_backend_new("cpu", 0, &the_be);
    {
        mpr_backend_options o;
        mpr_backend_options_init(&o);
        o.tuning = "tiles2d=128/32/8";
        mpr_backend_new_with("cpu", &o, &split_be);
    }
    /* glibc allocates some state for good the first time a thread starts. */
    threads = 2;
    ok(the_tape && the_be && do_render2d(NULL) == MPR_OK && do_render3d(NULL) == MPR_OK, "setup");
    mpr_image_alloc(&ref2d, 150, 100, MPR_PIXEL_GRAY8);
    mpr_image_alloc(&ref3d, 40, 30, MPR_PIXEL_GRAY16);
    {
        mpr_view v;
        mpr_view_init(&v, 150, 100, 0);
        mpr_render_2d(the_be, the_tape, &v, NULL, &ref2d);
        mpr_view_init(&v, 40, 30, 40);
        mpr_view_perspective(&v, 0.3);
        mpr_render_3d(the_be, the_tape, &v, NULL, &ref3d, NULL, NULL);
    }
    long n;
    n = alloc_sweep("compile", do_compile, NULL, NULL);
    ok(n > 3, "mpr_tape_compile: %ld failure points, each NOMEM without leaks", n);
    n = alloc_sweep("shorten", do_shorten, NULL, NULL);
    ok(n > 3, "mpr_tape_shorten: %ld failure points", n);
    n = alloc_sweep("batch", do_batch, NULL, NULL);
    ok(n >= 1, "mpr_tape_eval_batch: %ld failure points", n);
    n = alloc_sweep("backend", do_backend, NULL, NULL);
    ok(n >= 2, "mpr_backend_new: %ld failure points", n);
    threads = 1;
    /* (a failed render frees the scratch the backend keeps: _release; a
     * warm backend keeps the tape's sign demand too, so a 2D render of
     * the same tape allocates less than a first one: "fresh backend") */
    n = alloc_sweep_release("render 2d", do_render2d, check2d, NULL);
    ok(n >= 4, "mpr_render_2d, 1 thread: %ld failure points", n);
    n = alloc_sweep_release("render 3d", do_render3d, check3d, NULL);
    ok(n > 5, "mpr_render_3d, 1 thread: %ld failure points", n);
    threads = 2;
    n = alloc_sweep_release("render 2d", do_render2d, check2d, NULL);
    ok(n >= 4, "mpr_render_2d, 2 threads: %ld failure points", n);
    const long nb = alloc_sweep_release("render 2d bits", do_render2b, check2d, NULL);
    ok(nb > n, "mpr_render_2d into a 1-bit mask, 2 threads: %ld failure points (%ld for GRAY8: the scratch image too)",
       nb, n);
    n = alloc_sweep_release("render 3d", do_render3d, check3d, NULL);
    ok(n > 5, "mpr_render_3d, 2 threads: %ld failure points", n);
    n = alloc_sweep("fresh backend", do_fresh, check2d, (void *)"");
    ok(n > 8, "a new backend's first 2D and 3D renders, 2 threads: %ld failure points", n);
    /* The level-1 tiles as the tasks (2 root tiles for 3 threads): the
     * kept root tapes are freed on every failure. */
    threads = 3;
    n = split_be ? alloc_sweep_release("render 2d split", do_render2s, check2s, NULL) : 0;
    ok(n > 8, "mpr_render_2d, 3 threads, 2 root tiles: %ld failure points", n);
    n = alloc_sweep("fresh backend, split", do_fresh, check2s, (void *)"tiles2d=128/32/8");
    ok(n > 8, "  the same on a new backend: %ld failure points", n);
    threads = 2;
    mpr_image img;
    mpr_image_alloc(&img, 64, 48, MPR_PIXEL_GRAY16);
    snprintf(png_path, sizeof png_path, "test-oom-%ld.png", (long)getpid());
    n = alloc_sweep("png", do_png, NULL, &img);
    ok(n > 2, "mpr_image_write_png: %ld failure points", n);
    mpr_image_release(&img);
    mpr_image_alloc(&img, 61, 48, MPR_PIXEL_BIT1);
    n = alloc_sweep("png bits", do_png, NULL, &img);
    ok(n > 2, "mpr_image_write_png, a 1-bit image: %ld failure points", n);
    unlink(png_path);
    mpr_image_release(&img);
    mpr_backend_free(the_be);
    mpr_backend_free(split_be);
    mpr_tape_free(the_tape);
    mpr_tree_unref(t);
    mpr_image_release(&ref2d);
    mpr_image_release(&ref3d);
    return tap_done();
}
