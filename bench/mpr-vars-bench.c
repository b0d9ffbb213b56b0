/*
 * mpr-vars-bench - re-rendering a model as one value changes: with a free
 * variable (compile once, then mpr_tape_bind and render per frame) against
 * the model rebuilt with a constant and compiled again per frame.
 *
 *   mpr-vars-bench [-3] [-s N] [-f FRAMES] [-t THREADS] [-B BACKEND] MODEL
 *
 * The shape is model - v for v = 0, 0.01, 0.02, ... (the level set moves),
 * rendered 2D at N^2 (default 1024) or 3D depth at N^3 (-3, default 256).
 * Per frame it times the preparation (bind, or build + compile) and the
 * render, and checks that both ways give the same image. Prints medians.
 */
#include "mpr.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static double now_ms(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

static int cmp_d(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static double median(double *v, int n) {
    qsort(v, (size_t)n, sizeof *v, cmp_d);
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

static mpr_status render(mpr_backend *be, const mpr_tape *t, const mpr_view *v, int is3d,
                         const mpr_render_params *rp, mpr_image *img) {
    return is3d ? mpr_render_3d(be, t, v, rp, img, NULL, NULL) : mpr_render_2d(be, t, v, rp, img);
}

int main(int argc, char **argv) {
    int is3d = 0, frames = 20;
    unsigned threads = 0;
    uint32_t n = 0;
    const char *path = NULL, *backend = "cpu";
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "-3")) is3d = 1;
        else if (!strcmp(argv[i], "-s") && i + 1 < argc) n = (uint32_t)atoi(argv[++i]);
        else if (!strcmp(argv[i], "-f") && i + 1 < argc) frames = atoi(argv[++i]);
        else if (!strcmp(argv[i], "-t") && i + 1 < argc) threads = (unsigned)atoi(argv[++i]);
        else if (!strcmp(argv[i], "-B") && i + 1 < argc) backend = argv[++i];
        else if (argv[i][0] != '-') path = argv[i];
        else { fprintf(stderr, "mpr-vars-bench: unknown option %s\n", argv[i]); return 2; }
    }
    if (!path || frames < 1) {
        fprintf(stderr, "usage: mpr-vars-bench [-3] [-s N] [-f FRAMES] [-t THREADS] [-B BACKEND] MODEL\n");
        return 2;
    }
    if (!n) n = is3d ? 256 : 1024;
    mpr_tree *model = NULL;
    if (mpr_tree_load(path, MPR_FORMAT_AUTO, 0, &model) != MPR_OK) {
        fprintf(stderr, "mpr-vars-bench: %s\n", mpr_errmsg());
        return 1;
    }
    mpr_backend *be = NULL;
    if (mpr_backend_new(backend, -1, &be) != MPR_OK) {
        fprintf(stderr, "mpr-vars-bench: %s\n", mpr_errmsg());
        return 1;
    }
    mpr_view view;
    mpr_view_init(&view, n, n, is3d ? n : 0);
    mpr_render_params rp;
    mpr_render_params_init(&rp);
    rp.threads = threads;
    mpr_image a, b;
    mpr_pixel_format pf = is3d ? MPR_PIXEL_GRAY16 : MPR_PIXEL_GRAY8;
    if (mpr_image_alloc(&a, n, n, pf) != MPR_OK || mpr_image_alloc(&b, n, n, pf) != MPR_OK) return 1;

    /* With a variable: compiled once. */
    mpr_tree *v = mpr_tree_var_named("v", 0.0);
    mpr_tree *shape = mpr_tree_sub(mpr_tree_ref(model), mpr_tree_ref(v));
    double t0 = now_ms();
    mpr_tape *tape = NULL;
    if (!shape || mpr_tape_compile(shape, &tape) != MPR_OK) { fprintf(stderr, "%s\n", mpr_errmsg()); return 1; }
    double compile_once = now_ms() - t0;

    double *bind_ms = calloc((size_t)frames, sizeof *bind_ms), *rb_ms = calloc((size_t)frames, sizeof *rb_ms);
    double *comp_ms = calloc((size_t)frames, sizeof *comp_ms), *rc_ms = calloc((size_t)frames, sizeof *rc_ms);
    long differ = 0;
    int failed = 0;
    for (int f = 0; f < frames && !failed; f++) {
        double val = 0.01 * f;
        /* bind + render */
        t0 = now_ms();
        mpr_tape *bound = NULL;
        if (mpr_tape_bind(tape, &val, 1, &bound) != MPR_OK) { failed = 1; break; }
        double t1 = now_ms();
        if (render(be, bound, &view, is3d, &rp, &a) != MPR_OK) failed = 1;
        double t2 = now_ms();
        bind_ms[f] = t1 - t0;
        rb_ms[f] = t2 - t1;
        mpr_tape_free(bound);
        /* build + compile + render */
        t0 = now_ms();
        mpr_tree *c = mpr_tree_sub(mpr_tree_ref(model), mpr_tree_const_d(val));
        mpr_tape *ct = NULL;
        if (!c || mpr_tape_compile(c, &ct) != MPR_OK) failed = 1;
        t1 = now_ms();
        if (!failed && render(be, ct, &view, is3d, &rp, &b) != MPR_OK) failed = 1;
        t2 = now_ms();
        comp_ms[f] = t1 - t0;
        rc_ms[f] = t2 - t1;
        mpr_tape_free(ct);
        mpr_tree_unref(c);
        if (!failed && memcmp(a.data, b.data, a.stride * a.height) != 0) differ++;
    }
    if (failed) {
        fprintf(stderr, "mpr-vars-bench: %s %s\n", mpr_errmsg(), mpr_backend_errmsg(be));
        return 1;
    }
    printf("model %s (%zu clauses), %s %u%s, backend %s (%s), %d frames\n", path,
           mpr_tape_clause_count(tape), is3d ? "3D" : "2D", n, is3d ? "^3" : "^2", backend,
           mpr_backend_device(be), frames);
    printf("compile once (tree with a variable): %.3f ms\n", compile_once);
    double mb = median(bind_ms, frames), mrb = median(rb_ms, frames);
    double mc = median(comp_ms, frames), mrc = median(rc_ms, frames);
    printf("per frame, median: bind %.4f ms + render %.3f ms = %.3f ms\n", mb, mrb, mb + mrb);
    printf("per frame, median: build + compile %.3f ms + render %.3f ms = %.3f ms\n", mc, mrc, mc + mrc);
    printf("preparation: bind is %.0fx faster than compiling; frames %.2fx faster; images differ in %ld of %d frames\n",
           mc / (mb > 0 ? mb : 1e-6), (mc + mrc) / (mb + mrb), differ, frames);
    free(bind_ms); free(rb_ms); free(comp_ms); free(rc_ms);
    mpr_tape_free(tape);
    mpr_tree_unref(shape); mpr_tree_unref(v); mpr_tree_unref(model);
    mpr_image_release(&a); mpr_image_release(&b);
    mpr_backend_free(be);
    return differ ? 1 : 0;
}
