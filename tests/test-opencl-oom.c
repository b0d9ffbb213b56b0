/*
 * test-opencl-oom.c - out of memory in the OpenCL backend's host side,
 * through the allocator hook (tests/alloc-hook.h): every allocation the
 * library makes fails in turn (the OpenCL driver's own allocations do not
 * go through the hook, since what is tested is this library's unwinding,
 * not the driver's). For every N until a call no longer reaches the Nth
 * allocation, mpr_backend_new, mpr_render_2d and mpr_render_3d (and a
 * render of a new tape, which uploads it) return
 * MPR_OK or MPR_ERR_NOMEM, hand out nothing on failure, leave no block of
 * theirs allocated, and leave the backend usable: a render after a failed
 * one gives the same images as before.
 *
 * Without the OpenCL backend, or with no OpenCL device, the whole test is
 * skipped.
 */
#include "mpr.h"
#include "alloc-hook.h"
#include "render-check.h"
#include "tap.h"

#include <stdio.h>
#include <string.h>

static mpr_backend *ocl;
static mpr_tape *tape;

static mpr_status do_backend_new(void *ctx) {
    (void)ctx;
    mpr_backend *be = (mpr_backend *)1;
    mpr_status st = mpr_backend_new("opencl", -1, &be);
    if (st == MPR_OK) mpr_backend_free(be);
    else if (be != NULL) return MPR_ERR_INTERNAL;
    return st;
}

/* The renders of the sweeps and their images before the sweeps. */
typedef struct renders {
    mpr_view v2, v3;
    mpr_render_params p;
    mpr_stats stats;
    mpr_image m0, m, d0, d, n0, n, s0, s;
} renders;

static mpr_status do_2d(void *ctx) {
    renders *r = ctx;
    return mpr_render_2d(ocl, tape, &r->v2, &r->p, &r->m);
}

static mpr_status do_3d(void *ctx) {
    renders *r = ctx;
    return mpr_render_3d(ocl, tape, &r->v3, &r->p, &r->d, &r->n, &r->s);
}

static int same(const mpr_image *a, const mpr_image *b) {
    return memcmp(a->data, b->data, a->stride * a->height) == 0;
}

/* A render of a tape the backend has not seen: its upload too. */
static const mpr_tree *tree;
static mpr_status do_upload(void *ctx) {
    renders *r = ctx;
    mpr_tape *fresh = NULL;
    mpr_status st = mpr_tape_compile(tree, &fresh);
    if (st == MPR_OK) st = mpr_render_2d(ocl, fresh, &r->v2, &r->p, &r->m);
    mpr_tape_free(fresh);
    return st;
}

/* After a failure the next render is whole again. */
static int again_2d(void *ctx) {
    renders *r = ctx;
    return do_2d(r) == MPR_OK && same(&r->m, &r->m0) ? 0 : -1;
}

static int again_3d(void *ctx) {
    renders *r = ctx;
    return do_3d(r) == MPR_OK && same(&r->d, &r->d0) && same(&r->n, &r->n0) && same(&r->s, &r->s0) ? 0 : -1;
}

int main(void) {
    alloc_hook_install();
    ocl = rc_open("opencl");
    tap_plan(0);
    const char *text = "(min (- (sqrt (+ (square x) (+ (square y) (square z)))) 0.6) "
                       "(max (- (abs x) 0.9) (- (abs y) 0.2)))";
    mpr_tree *t = NULL;
    if (mpr_tree_parse(text, strlen(text), MPR_FORMAT_SEXP, 0, &t) == MPR_OK) mpr_tape_compile(t, &tape);
    tree = t;
    ok(tape != NULL, "tape compiled");
    long n = alloc_sweep("mpr_backend_new", do_backend_new, NULL, NULL);
    ok(n > 0, "mpr_backend_new: each of its %ld allocations fails cleanly", n);
    renders r;
    memset(&r, 0, sizeof r);
    mpr_view_init(&r.v2, 70, 50, 0);
    mpr_view_init(&r.v3, 40, 30, 35);
    mpr_view_perspective(&r.v3, 0.3);
    mpr_render_params_init(&r.p);
    r.p.stats = &r.stats;
    int setup = tape && mpr_image_alloc(&r.m0, 70, 50, MPR_PIXEL_GRAY8) == MPR_OK &&
                mpr_image_alloc(&r.m, 70, 50, MPR_PIXEL_GRAY8) == MPR_OK &&
                mpr_image_alloc(&r.d0, 40, 30, MPR_PIXEL_GRAY16) == MPR_OK &&
                mpr_image_alloc(&r.d, 40, 30, MPR_PIXEL_GRAY16) == MPR_OK &&
                mpr_image_alloc(&r.n0, 40, 30, MPR_PIXEL_RGB8) == MPR_OK &&
                mpr_image_alloc(&r.n, 40, 30, MPR_PIXEL_RGB8) == MPR_OK &&
                mpr_image_alloc(&r.s0, 40, 30, MPR_PIXEL_RGB8) == MPR_OK &&
                mpr_image_alloc(&r.s, 40, 30, MPR_PIXEL_RGB8) == MPR_OK &&
                mpr_render_2d(ocl, tape, &r.v2, &r.p, &r.m0) == MPR_OK &&
                mpr_render_3d(ocl, tape, &r.v3, &r.p, &r.d0, &r.n0, &r.s0) == MPR_OK;
    if (ok(setup, "reference renders")) {
        n = alloc_sweep("mpr_render_2d", do_2d, again_2d, &r);
        ok(n >= 0, "mpr_render_2d: each of its %ld allocations fails cleanly, the next render is whole", n);
        n = alloc_sweep("mpr_render_3d", do_3d, again_3d, &r);
        ok(n >= 0, "mpr_render_3d: each of its %ld allocations fails cleanly, the next render is whole", n);
        /* (a failed upload releases the tape that was resident) */
        n = alloc_sweep_release("compile, upload, render", do_upload, again_2d, &r);
        ok(n > 0, "a new tape's compile, upload and render: each of %ld allocations fails cleanly", n);
    }
    mpr_image_release(&r.m0); mpr_image_release(&r.m);
    mpr_image_release(&r.d0); mpr_image_release(&r.d);
    mpr_image_release(&r.n0); mpr_image_release(&r.n);
    mpr_image_release(&r.s0); mpr_image_release(&r.s);
    mpr_backend_free(ocl);
    mpr_tape_free(tape);
    mpr_tree_unref(t);
    return tap_done();
}
