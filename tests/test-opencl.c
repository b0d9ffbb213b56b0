/*
 * test-opencl.c - what is particular to the OpenCL backend: its tape pool
 * (a pool too small for the shortened tapes falls back to parent tapes,
 * grows for later renders, and never changes a byte; a fixed one fails
 * with MPR_ERR_LIMIT), device selection, kernels that build with -Werror,
 * the compiler log of a build failure, and the device time in the
 * statistics. Its images against the CPU, on every op, size, view, model
 * and precision, are the opencl rows of tests/test-backends.c.
 *
 * Without the OpenCL backend, or with no OpenCL device, the whole test is
 * skipped.
 */
#include "mpr.h"
#include "render-check.h"
#include "tap.h"

#include <stdio.h>
#include <string.h>

static mpr_backend *cpu, *ocl;

static const char *union_sexp = "(min (max (- (abs x) 0.6) (- (abs y) 0.6)) (- (sqrt (+ (square (- x 0.5)) "
                                "(+ (square (- y 0.5)) (square z)))) 0.3))";

static mpr_tape *compile_sexp(const char *text) {
    mpr_tree *tr = NULL;
    if (mpr_tree_parse(text, strlen(text), MPR_FORMAT_SEXP, 0, &tr) != MPR_OK) return NULL;
    return rc_compile(tr);
}

/* The images of two renders are the same bytes. */
static int same_images(const rc_scene *sc, const rc_images *a, const rc_images *b) {
    const mpr_image *pa[4] = {&a->mask, &a->depth, &a->normals, &a->shaded};
    const mpr_image *pb[4] = {&b->mask, &b->depth, &b->normals, &b->shaded};
    for (int m = 0; m < 4; m++) {
        if (!pa[m]->data) continue;
        size_t row = sc->view.width * mpr_pixel_size(pa[m]->format);
        for (uint32_t r = 0; r < sc->view.height; r++)
            if (memcmp((const uint8_t *)pa[m]->data + r * pa[m]->stride,
                       (const uint8_t *)pb[m]->data + r * pb[m]->stride, row))
                return 0;
    }
    return 1;
}

/* Tiles that cannot get pool space keep their parent's tape. */
static void pool(void) {
    mpr_tape *t = compile_sexp(union_sexp);
    rc_scene sc = {"pool", t, {0}, 2, MPR_PIXEL_GRAY8};
    mpr_view_init(&sc.view, 128, 128, 0);
    mpr_stats s_big, s_small, s_again;
    mpr_render_params p;
    mpr_render_params_init(&p);
    rc_images a, b, c;
    memset(&a, 0, sizeof a);      /* released below even when a render never ran */
    memset(&b, 0, sizeof b);
    memset(&c, 0, sizeof c);
    p.stats = &s_big;
    mpr_status r1 = rc_render(ocl, &sc, &p, &a);
    mpr_backend_options one;
    mpr_backend_options_init(&one);
    one.pool_bytes = 16;            /* one clause */
    mpr_backend *tiny = NULL;
    mpr_status st = mpr_backend_new_with("opencl", &one, &tiny);
    p.stats = &s_small;
    mpr_status r2 = st == MPR_OK ? rc_render(tiny, &sc, &p, &b) : st;
    ok(r1 == MPR_OK && r2 == MPR_OK && same_images(&sc, &a, &b), "a one-clause pool: the same mask");
    ok(r2 == MPR_OK && s_small.tape_sum[1] > s_big.tape_sum[1],
       "a one-clause pool: subtiles fell back to longer tapes (%.0f > %.0f clauses)", s_small.tape_sum[1],
       s_big.tape_sum[1]);
    /* The pool has grown for later renders: a second render shortens. */
    p.stats = &s_again;
    mpr_status r3 = r2 == MPR_OK ? rc_render(tiny, &sc, &p, &c) : r2;
    ok(r3 == MPR_OK && same_images(&sc, &a, &c) && s_again.tape_sum[1] < s_small.tape_sum[1],
       "the pool grew: the next render shortens again (%.0f clauses)", s_again.tape_sum[1]);
    rc_release(&a);
    rc_release(&b);
    rc_release(&c);
    mpr_backend_free(tiny);
    /* 3D, where filled tiles of every level also carry tapes for the
     * normals: a fresh one-clause pool must not change a byte. */
    tiny = NULL;
    st = mpr_backend_new_with("opencl", &one, &tiny);
    sc.dims = 3;
    sc.shade = MPR_PIXEL_RGB8;
    mpr_view_init(&sc.view, 70, 60, 66);
    mpr_view_perspective(&sc.view, 0.3);
    int same = st == MPR_OK && rc_render(ocl, &sc, NULL, &a) == MPR_OK &&
               rc_render(tiny, &sc, NULL, &b) == MPR_OK && same_images(&sc, &a, &b);
    ok(same, "a one-clause pool in 3D: the same depth, normals and shading");
    rc_release(&a);
    rc_release(&b);
    mpr_backend_free(tiny);
    /* A fixed pool never grows: a render that overflows it fails with
     * MPR_ERR_LIMIT and says so (mpr.h, options.pool_fixed). */
    one.pool_fixed = 1;
    tiny = NULL;
    st = mpr_backend_new_with("opencl", &one, &tiny);
    if (st == MPR_OK) st = rc_render(tiny, &sc, NULL, &b);
    ok(st == MPR_ERR_LIMIT && strstr(mpr_backend_errmsg(tiny), "pool"), "a fixed one-clause pool, 3D: %s (%s)",
       mpr_status_name(st), tiny ? mpr_backend_errmsg(tiny) : "");
    rc_release(&b);
    mpr_backend_free(tiny);
    mpr_tape_free(t);
}

/* The device time of a render is in its statistics. */
static void device_time(void) {
    mpr_tape *t = compile_sexp(union_sexp);
    mpr_view v;
    mpr_view_init(&v, 130, 70, 0);
    mpr_stats s;
    mpr_render_params p;
    mpr_render_params_init(&p);
    p.stats = &s;
    mpr_image img;
    mpr_image_alloc(&img, 130, 70, MPR_PIXEL_GRAY8);
    mpr_status st = mpr_render_2d(ocl, t, &v, &p, &img);
    ok(st == MPR_OK && s.device_ms > 0.0 && s.device_ms < 1e6, "device time is reported (%.3f ms)", s.device_ms);
    mpr_image_release(&img);
    mpr_tape_free(t);
}

static void devices(void) {
    mpr_backend *be = NULL;
    is_int(mpr_backend_new("opencl", 9999, &be), MPR_ERR_NOBACKEND, "device 9999 does not exist");
    ok(be == NULL && strstr(mpr_errmsg(), "does not exist") != NULL, "  and says so: %s", mpr_errmsg());
    mpr_backend_options o;
    mpr_backend_options_init(&o);
    o.device = -7;
    is_int(mpr_backend_new_with("opencl", &o, &be), MPR_ERR_INVALID, "a device index below -1 is refused");
    o.device = 0;
    mpr_status st = mpr_backend_new_with("opencl", &o, &be);
    is_int(st, MPR_OK, "options.device = 0 selects device 0");
    mpr_backend *be0 = NULL;
    if (st == MPR_OK && mpr_backend_new("opencl", 0, &be0) == MPR_OK)
        ok(strcmp(mpr_backend_device(be), mpr_backend_device(be0)) == 0, "  the same device as index 0");
    else
        ok(0, "  the same device as index 0");
    mpr_backend_free(be);
    mpr_backend_free(be0);
    /* The kernels compile without a warning: -Werror (an OpenCL build
     * option every compiler takes) turns any into a build failure. */
    be = NULL;
    mpr_backend_options_init(&o);
    o.compiler_options = "-Werror";
    st = mpr_backend_new_with("opencl", &o, &be);
    ok(st == MPR_OK, "the kernels build with -Werror on this device: %s", st == MPR_OK ? "yes" : mpr_errmsg());
    mpr_backend_free(be);
    /* A program that does not compile: the driver's log is in the message. */
    be = NULL;
    mpr_backend_options_init(&o);
    o.compiler_options = "-Dget_local_id=no_such_function";
    st = mpr_backend_new_with("opencl", &o, &be);
    is_int(st, MPR_ERR_DEVICE, "a build failure is a device error");
    ok(be == NULL && strstr(mpr_errmsg(), "CL_BUILD_PROGRAM_FAILURE") && strstr(mpr_errmsg(), "no_such_function"),
       "  with the compiler log in the message");
    diag("  %.200s", mpr_errmsg());
}

int main(void) {
    ocl = rc_open("opencl");
    cpu = rc_open("cpu");
    tap_plan(0);
    diag("device: %s", mpr_backend_device(ocl));
    pool();
    device_time();
    devices();
    mpr_backend_free(ocl);
    mpr_backend_free(cpu);
    return tap_done();
}
