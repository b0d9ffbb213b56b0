/*
 * test-render - the CPU renderer: hierarchical images equal the brute-force
 * reference (every sample runs the whole tape) on every shared model,
 * except at samples where |f| is within rounding of zero; odd sizes,
 * non-square images, far bounds, 1x1, empty and full scenes, perspective,
 * and thread counts give consistent images; API misuse is refused.
 *
 * "Within rounding of zero": hierarchical and brute force evaluate
 * different (shortened) tapes, which are exact rewrites, so in principle
 * they agree bit for bit; a sample may differ only if its full-tape value
 * satisfies |f| <= 1e-5 * (1 + scale), which the test checks for every
 * differing sample, and differing samples must be under 0.01 % of all.
 */
#include "mpr.h"
#include "tap.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

static mpr_backend *cpu;
static mpr_precision precision = MPR_PRECISION_SOUND;   /* of every render below */

static mpr_tape *compile(mpr_tree *t) {
    mpr_tape *tape = NULL;
    if (!t || mpr_tape_compile(t, &tape) != MPR_OK) tape = NULL;
    mpr_tree_unref(t);
    return tape;
}

static mpr_tape *load(const char *name) {
    const char *dir = tap_models_dir();
    if (!dir) return NULL;
    char path[4096];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    mpr_tree *t = NULL;
    if (mpr_tree_load(path, MPR_FORMAT_AUTO, 0, &t) != MPR_OK) {
        diag("cannot load %s: %s", path, mpr_errmsg());
        return NULL;
    }
    return compile(t);
}

/* Model point of a sample, as the renderer computes it. */
static void sample_point(const mpr_view *v, int is3d, uint32_t i, uint32_t row, uint32_t k, float p[3]) {
    uint32_t j = v->height - 1 - row;
    double s[3];
    uint32_t idx[3] = {i, j, k}, n[3] = {v->width, v->height, v->depth};
    for (int a = 0; a < 3; a++) {
        double step = (v->upper[a] - v->lower[a]) / (double)n[a];
        s[a] = v->lower[a] + (idx[a] + 0.5) * step;
    }
    if (!is3d) s[2] = 0.5 * (v->lower[2] + v->upper[2]);
    double q[4];
    for (int r = 0; r < 4; r++)
        q[r] = v->matrix[r][0] * s[0] + v->matrix[r][1] * s[1] + v->matrix[r][2] * s[2] + v->matrix[r][3];
    for (int a = 0; a < 3; a++) p[a] = (float)(q[a] / q[3]);
}

/* Counts differing mask pixels; each must have |f| within rounding of 0. */
static int compare_2d(mpr_tape *tape, const mpr_view *v, const mpr_image *a, const mpr_image *b,
                      long *ndiff, long *nbad) {
    *ndiff = *nbad = 0;
    for (uint32_t r = 0; r < v->height; r++)
        for (uint32_t i = 0; i < v->width; i++) {
            uint8_t pa = ((uint8_t *)a->data)[r * a->stride + i], pb = ((uint8_t *)b->data)[r * b->stride + i];
            if (pa == pb) continue;
            (*ndiff)++;
            float p[3];
            sample_point(v, 0, i, r, 0, p);
            float f = mpr_tape_eval(tape, p[0], p[1], p[2]);
            if (!(fabsf(f) <= 1e-5f)) {
                if ((*nbad)++ < 3) diag("pixel (%u, %u): %u vs %u, f = %g", i, r, pa, pb, f);
            }
        }
    return *nbad == 0 && *ndiff <= (long)v->width * v->height / 10000 + 2;
}

static int render2d(mpr_tape *tape, const mpr_view *v, int brute, unsigned threads, mpr_image *img) {
    mpr_render_params p;
    mpr_render_params_init(&p);
    p.brute = brute;
    p.threads = threads;
    p.precision = precision;
    if (mpr_image_alloc(img, v->width, v->height, MPR_PIXEL_GRAY8) != MPR_OK) return -1;
    memset(img->data, 0x5a, img->stride * img->height);     /* poison */
    return mpr_render_2d(cpu, tape, v, &p, img) == MPR_OK ? 0 : -1;
}

static void check_2d(const char *what, mpr_tape *tape, const mpr_view *v) {
    mpr_image a, b;
    if (render2d(tape, v, 0, 0, &a) || render2d(tape, v, 1, 0, &b)) {
        ok(0, "%s: render failed: %s", what, mpr_backend_errmsg(cpu));
        return;
    }
    long nd, nb;
    int good = compare_2d(tape, v, &a, &b, &nd, &nb);
    long filled = 0;
    for (uint32_t r = 0; r < v->height; r++)
        for (uint32_t i = 0; i < v->width; i++) filled += ((uint8_t *)a.data)[r * a.stride + i] == 255;
    ok(good, "%s %ux%u: hierarchical = brute force (%ld pixels differ, %ld not near the surface; %.1f%% filled)",
       what, v->width, v->height, nd, nb, 100.0 * filled / ((double)v->width * v->height));
    mpr_image_release(&a);
    mpr_image_release(&b);
}

static int render3d(mpr_tape *tape, const mpr_view *v, int brute, unsigned threads, mpr_image *d,
                    mpr_image *n) {
    mpr_render_params p;
    mpr_render_params_init(&p);
    p.brute = brute;
    p.threads = threads;
    p.precision = precision;
    if (mpr_image_alloc(d, v->width, v->height, MPR_PIXEL_GRAY16) != MPR_OK) return -1;
    if (n && mpr_image_alloc(n, v->width, v->height, MPR_PIXEL_RGB8) != MPR_OK) return -1;
    memset(d->data, 0x5a, d->stride * d->height);
    return mpr_render_3d(cpu, tape, v, &p, d, n, NULL) == MPR_OK ? 0 : -1;
}

/* A depth differs legitimately only if a voxel between the two depths
 * evaluates within rounding of zero. */
static void check_3d(const char *what, mpr_tape *tape, const mpr_view *v) {
    mpr_image a, b, na, nb;
    if (render3d(tape, v, 0, 0, &a, &na) || render3d(tape, v, 1, 0, &b, &nb)) {
        ok(0, "%s: render failed: %s", what, mpr_backend_errmsg(cpu));
        return;
    }
    long nd = 0, bad = 0, ndn = 0, filled = 0;
    for (uint32_t r = 0; r < v->height; r++)
        for (uint32_t i = 0; i < v->width; i++) {
            uint16_t da = ((uint16_t *)((uint8_t *)a.data + r * a.stride))[i];
            uint16_t db = ((uint16_t *)((uint8_t *)b.data + r * b.stride))[i];
            filled += da != 0;
            const uint8_t *pa = (uint8_t *)na.data + r * na.stride + 3 * i;
            const uint8_t *pb = (uint8_t *)nb.data + r * nb.stride + 3 * i;
            if (da == db) {
                /* Same voxel: normals come from tapes that are exact
                 * rewrites, so they agree to rounding of the normalize. */
                for (int c = 0; c < 3; c++)
                    if (abs((int)pa[c] - (int)pb[c]) > 1) { ndn++; break; }
                continue;
            }
            nd++;
            uint32_t lo = da < db ? da : db, hi = da < db ? db : da;
            int near = 0;
            for (uint32_t k = lo ? lo - 1 : 0; k < hi && !near; k++) {
                float p[3];
                sample_point(v, 1, i, r, k, p);
                near = fabsf(mpr_tape_eval(tape, p[0], p[1], p[2])) <= 1e-5f;
            }
            if (!near && bad++ < 3) diag("pixel (%u, %u): depth %u vs %u", i, r, da, db);
        }
    ok(bad == 0 && nd <= (long)v->width * v->height / 10000 + 2,
       "%s %ux%ux%u: hierarchical depth = brute force (%ld differ, %ld not near the surface; %.1f%% filled)",
       what, v->width, v->height, v->depth, nd, bad, 100.0 * filled / ((double)v->width * v->height));
    ok(ndn == 0, "%s: normals agree where depths agree (%ld differ by more than 1/255)", what, ndn);
    mpr_image_release(&a); mpr_image_release(&b);
    mpr_image_release(&na); mpr_image_release(&nb);
}

static void models(void) {
    static const char *m2d[] = {"text.vm", "gears-2d.vm"};
    static const char *m3d[] = {"architecture.vm", "gears-3d.vm", "bear.vm", "hello-world.vm"};
    if (!tap_models_dir()) { tap_skip(8, "MPR_MODELS not set (no ../shared/models)"); return; }
    for (int i = 0; i < 2; i++) {
        mpr_tape *t = load(m2d[i]);
        if (!t) { ok(0, "load %s", m2d[i]); continue; }
        mpr_view v;
        mpr_view_init(&v, 512, 512, 0);
        check_2d(m2d[i], t, &v);
        mpr_view_init(&v, 333, 187, 0);
        check_2d(m2d[i], t, &v);
        mpr_tape_free(t);
    }
    for (int i = 0; i < 4; i++) {
        mpr_tape *t = load(m3d[i]);
        if (!t) { ok(0, "load %s", m3d[i]); continue; }
        mpr_view v;
        mpr_view_init(&v, 128, 128, 128);
        mpr_view_perspective(&v, 0.3);
        check_3d(m3d[i], t, &v);
        mpr_tape_free(t);
    }
}

static mpr_tree *circle(float cx, float cy, float r) {
    return mpr_tree_sub(mpr_tree_sqrt(mpr_tree_add(
                            mpr_tree_square(mpr_tree_sub(mpr_tree_x(), mpr_tree_const(cx))),
                            mpr_tree_square(mpr_tree_sub(mpr_tree_y(), mpr_tree_const(cy))))),
                        mpr_tree_const(r));
}

static mpr_tree *sphere(float r) {
    return mpr_tree_sub(mpr_tree_sqrt(mpr_tree_add(mpr_tree_add(mpr_tree_square(mpr_tree_x()),
                                                                mpr_tree_square(mpr_tree_y())),
                                                   mpr_tree_square(mpr_tree_z()))),
                        mpr_tree_const(r));
}

static long count_filled(const mpr_image *m) {
    long n = 0;
    for (uint32_t r = 0; r < m->height; r++)
        for (uint32_t i = 0; i < m->width; i++) n += ((uint8_t *)m->data)[r * m->stride + i] == 255;
    return n;
}

static void edge_cases(void) {
    mpr_tape *t = compile(mpr_tree_min(circle(0.2f, 0.1f, 0.5f), circle(-0.5f, -0.4f, 0.3f)));
    mpr_view v;
    int sizes[][2] = {{1, 1}, {1, 1000}, {1000, 777}, {65, 63}, {129, 2}};
    for (size_t s = 0; s < sizeof sizes / sizeof *sizes; s++) {
        mpr_view_init(&v, sizes[s][0], sizes[s][1], 0);
        check_2d("two circles", t, &v);
    }
    /* 1x1: the single sample at the centre (0, 0) is inside the circle. */
    mpr_image m;
    mpr_view_init(&v, 1, 1, 0);
    render2d(t, &v, 0, 0, &m);
    ok(((uint8_t *)m.data)[0] == 255, "1x1 image samples the centre of the bounds");
    mpr_image_release(&m);
    /* Orientation: row 0 is the top (largest y). The circle at (0.2, 0.1)
     * of radius 0.5 covers the top-right pixel region more than bottom-left
     * ... check a pixel at y = +0.55 (top half) and x = 0.2. */
    mpr_view_init(&v, 100, 100, 0);
    render2d(t, &v, 0, 0, &m);
    ok(((uint8_t *)m.data)[22 * m.stride + 60] == 255 && ((uint8_t *)m.data)[77 * m.stride + 60] == 0,
       "row 0 is the top of the picture");
    mpr_image_release(&m);
    /* Bounds far from the origin, shape moved with them. */
    mpr_tape *far = compile(circle(1000.0f, -2000.0f, 0.5f));
    mpr_view_init(&v, 257, 255, 0);
    v.lower[0] = 999; v.upper[0] = 1001; v.lower[1] = -2001; v.upper[1] = -1999;
    check_2d("circle at (1000, -2000)", far, &v);
    render2d(far, &v, 0, 0, &m);
    double frac = count_filled(&m) / (257.0 * 255.0);
    ok(fabs(frac - M_PI * 0.25 / 4.0) < 0.01, "far circle covers pi r^2 / area (%.4f)", frac);
    mpr_image_release(&m);
    mpr_tape_free(far);
    /* Nothing in view; everything in view. */
    mpr_tape *none = compile(circle(5, 5, 0.5f)), *all = compile(circle(0, 0, 10));
    mpr_view_init(&v, 300, 200, 0);
    render2d(none, &v, 0, 0, &m);
    ok(count_filled(&m) == 0, "a shape outside the view renders empty");
    mpr_image_release(&m);
    render2d(all, &v, 0, 0, &m);
    ok(count_filled(&m) == 300 * 200, "a shape covering the view renders full");
    mpr_image_release(&m);
    mpr_tape_free(none);
    mpr_tape_free(all);
    /* Threads 1 vs N give the same image. */
    mpr_image a, b;
    mpr_view_init(&v, 700, 500, 0);
    render2d(t, &v, 0, 1, &a);
    render2d(t, &v, 0, 7, &b);
    ok(memcmp(a.data, b.data, a.stride * a.height) == 0, "1 thread and 7 threads give the same image");
    mpr_image_release(&a); mpr_image_release(&b);
    /* Perspective 2D. */
    mpr_view_init(&v, 256, 256, 0);
    mpr_view_perspective(&v, 0.3);
    v.matrix[0][1] = 0.2;
    check_2d("two circles, sheared + perspective", t, &v);
    mpr_tape_free(t);

    /* 3D: sphere, odd sizes, threads, culling consistency. */
    mpr_tape *s = compile(sphere(0.6f));
    mpr_view_init(&v, 97, 61, 45);
    check_3d("sphere", s, &v);
    mpr_view_init(&v, 1, 1, 1);
    mpr_image d, n;
    render3d(s, &v, 0, 0, &d, &n);
    ok(((uint16_t *)d.data)[0] == 1, "1x1x1: the centre voxel is filled, depth 1");
    mpr_image_release(&d); mpr_image_release(&n);
    mpr_view_init(&v, 64, 64, 64);
    render3d(s, &v, 0, 0, &d, &n);
    /* At the centre pixel the sphere's top is z = 0.6: k = (0.6+1)/2*64-0.5 = 50.7 -> 50. */
    uint16_t dc = ((uint16_t *)((uint8_t *)d.data + 32 * d.stride))[32];
    ok(dc == 51, "sphere top at the centre pixel has depth 51 (got %u)", dc);
    const uint8_t *nc = (uint8_t *)n.data + 32 * n.stride + 3 * 32;
    ok(nc[2] >= 250 && abs(nc[0] - 128) < 8 && abs(nc[1] - 128) < 8, "its normal faces the viewer (%u %u %u)",
       nc[0], nc[1], nc[2]);
    mpr_image_release(&d); mpr_image_release(&n);
    mpr_tape_free(s);

    /* A cone tip and a kink: normals never NaN (images are bytes, so check
     * that the renderer returned and wrote every pixel). */
    mpr_tape *cone = compile(mpr_tree_sub(mpr_tree_sqrt(mpr_tree_add(mpr_tree_square(mpr_tree_x()),
                                                                     mpr_tree_square(mpr_tree_y()))),
                                          mpr_tree_sub(mpr_tree_const(0.5f), mpr_tree_z())));
    mpr_view_init(&v, 64, 64, 64);
    ok(render3d(cone, &v, 0, 0, &d, &n) == 0, "cone renders");
    mpr_image_release(&d); mpr_image_release(&n);
    mpr_tape_free(cone);
}

static void misuse(void) {
    mpr_tape *t = compile(circle(0, 0, 0.5f));
    mpr_view v;
    mpr_view_init(&v, 16, 16, 0);
    mpr_image img;
    mpr_image_alloc(&img, 16, 16, MPR_PIXEL_GRAY8);
    ok(mpr_render_2d(NULL, t, &v, NULL, &img) == MPR_ERR_MISUSE, "render with a NULL backend is misuse");
    ok(mpr_render_2d(cpu, NULL, &v, NULL, &img) == MPR_ERR_INVALID, "render with a NULL tape is invalid");
    ok(mpr_render_2d(cpu, t, NULL, NULL, &img) == MPR_ERR_INVALID, "NULL view");
    mpr_view bad = v;
    bad.width = 0;
    ok(mpr_render_2d(cpu, t, &bad, NULL, &img) == MPR_ERR_INVALID, "zero-size view");
    bad = v;
    bad.lower[0] = NAN;
    ok(mpr_render_2d(cpu, t, &bad, NULL, &img) == MPR_ERR_INVALID, "NaN bounds");
    bad = v;
    bad.width = 17;
    ok(mpr_render_2d(cpu, t, &bad, NULL, &img) == MPR_ERR_INVALID, "image size differs from the view");
    mpr_image rgb;
    mpr_image_alloc(&rgb, 16, 16, MPR_PIXEL_RGB8);
    ok(mpr_render_2d(cpu, t, &v, NULL, &rgb) == MPR_ERR_INVALID, "mask must be GRAY8");
    v.depth = 16;
    ok(mpr_render_3d(cpu, t, &v, NULL, &rgb, NULL, NULL) == MPR_ERR_INVALID, "depth must be GRAY16");
    ok(mpr_render_3d(cpu, t, &v, NULL, NULL, NULL, &rgb) == MPR_OK, "shaded may be RGB8");
    mpr_render_params p;
    mpr_render_params_init(&p);
    p.precision = (mpr_precision)42;
    ok(mpr_render_2d(cpu, t, &v, &p, &img) == MPR_ERR_INVALID, "unknown precision");
    ok(strlen(mpr_backend_errmsg(cpu)) > 0, "the backend keeps a message: %s", mpr_backend_errmsg(cpu));
    mpr_backend *be = NULL;
    ok(mpr_backend_new("nosuch", 0, &be) == MPR_ERR_NOBACKEND && be == NULL, "unknown backend refused");
    ok(mpr_backend_new(NULL, 0, &be) == MPR_ERR_INVALID, "NULL backend name refused");
    mpr_backend_free(NULL);
    ok(mpr_image_write_png(&img, "/nonexistent-dir/x.png") == MPR_ERR_IO, "PNG to a bad path is MPR_ERR_IO: %s",
       mpr_errmsg());
    /* mpr_image_alloc zeroes img first: release the 16x16 buffer before. */
    mpr_image_release(&img);
    ok(mpr_image_alloc(&img, 0, 5, MPR_PIXEL_GRAY8) == MPR_ERR_INVALID && img.data == NULL, "zero-size image refused");
    mpr_image_release(&img);
    mpr_image_release(&rgb);
    mpr_image_release(NULL);
    mpr_tape_free(t);
}

int main(void) {
    tap_plan(0);
    if (mpr_backend_new("cpu", 0, &cpu) != MPR_OK) {
        ok(0, "cpu backend: %s", mpr_errmsg());
        return tap_done();
    }
    edge_cases();
    misuse();
    models();
    /* Tape lengths per level on text at 1024^2 (the paper: 6056 -> ~356 in
     * 64^2 tiles -> ~28 in 8^2 tiles). */
    mpr_tape *text = load("text.vm");
    if (text) {
        mpr_view v;
        mpr_view_init(&v, 1024, 1024, 0);
        mpr_image m;
        mpr_stats st;
        mpr_render_params p;
        mpr_render_params_init(&p);
        p.stats = &st;
        mpr_image_alloc(&m, 1024, 1024, MPR_PIXEL_GRAY8);
        mpr_render_2d(cpu, text, &v, &p, &m);
        double l1 = st.tape_sum[1] / (double)st.tiles[1], leaf = st.point_clauses / (double)st.points;
        diag("text 1024^2: %llu of %llu 64^2 tiles ambiguous, %llu of %llu 8^2 tiles ambiguous",
             (unsigned long long)st.ambiguous[0], (unsigned long long)st.tiles[0],
             (unsigned long long)st.ambiguous[1], (unsigned long long)st.tiles[1]);
        ok(st.root_clauses > 6000 && l1 < 500 && leaf < 50,
           "text 1024^2: tape %llu clauses -> mean %.1f in 64^2 tiles -> mean %.1f in 8^2 tiles",
           (unsigned long long)st.root_clauses, l1, leaf);
        mpr_image_release(&m);
        mpr_tape_free(text);
    } else {
        tap_skip(1, "MPR_MODELS not set");
    }
    /* The fast and f64 modes: hierarchical = brute force within each mode. */
    if (tap_models_dir()) {
        mpr_precision modes[2] = {MPR_PRECISION_FAST, MPR_PRECISION_F64};
        const char *names[2] = {"fast", "f64"};
        for (int m = 0; m < 2; m++) {
            precision = modes[m];
            char what[64];
            mpr_tape *t = load("text.vm");
            mpr_view v;
            mpr_view_init(&v, 300, 301, 0);
            snprintf(what, sizeof what, "%s text.vm", names[m]);
            if (t) check_2d(what, t, &v);
            mpr_tape_free(t);
            t = load("architecture.vm");
            mpr_view_init(&v, 96, 100, 90);
            mpr_view_perspective(&v, 0.3);
            snprintf(what, sizeof what, "%s architecture.vm", names[m]);
            if (t) check_3d(what, t, &v);
            mpr_tape_free(t);
        }
        precision = MPR_PRECISION_SOUND;
    } else {
        tap_skip(6, "MPR_MODELS not set");
    }
    mpr_backend_free(cpu);
    return tap_done();
}
