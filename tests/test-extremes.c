/*
 * test-extremes - numerical stability of renders at the extremes, in every
 * precision mode (sound, fast, f64) of the CPU backend, and the offset
 * and domain-edge cases (1, 1b, 3) on every GPU backend present in every
 * mode it offers (SKIP where none):
 *
 *  1. a unit circle / sphere moved to offsets 0, 1e3, 1e4, 1e5, 1e7 with the
 *     bounds moved with it, against the exact analytic answer: f32 modes
 *     must equal the analytic answer at the float-rounded sample points
 *     (mpr.h: coordinates are computed in double and rounded to float
 *     once), f64 the analytic answer itself; the wrong-pixel counts of f32
 *     against the exact answer are printed (where f32 breaks);
 * 1b. the same circle at offsets 1e3 + 0.1 ... 1e7 + 0.1, which no float
 *     holds, built in C with double constants and read from S-expression
 *     and SSA text: f64 renders equal the exact answer for the exact
 *     centre (the constants stay double end to end), f32 renders the
 *     answer for the float-rounded centre and samples;
 *  2. features of size 1e-6 inside unit bounds and in views zoomed onto
 *     them (at 0, where floats are dense, and at 0.5, where they are not);
 *  3. the NaN conventions at domain edges, by hand (every domain edge,
 *     hierarchical against brute force in every mode and on every backend,
 *     is the "domain edges" group of tests/test-backends.c);
 *  4. image sizes 1x1 (2D, 3D), 16384^2 (2D, empty / full / a circle) and
 *     2048^3 (3D, empty / full) where memory allows;
 *  5. a tree of ~1e5 clauses (a grid of 14400 circles), a chain 1e5 deep,
 *     and a tape with more than 65536 live slots, rendered;
 *  6. normals at a cone tip, a cusp and exp/log smooth blends (k up to
 *     1000, clipped by the view so deep-inside voxels are shaded): never
 *     NaN or infinite in the image; mpr_tape_eval_deriv is finite on the
 *     smooth surfaces and undefined exactly where the math is.
 *
 * On a GPU backend every image must also equal the CPU's in the same mode,
 * by the cross-backend rule of tests/render-check.h (differing samples only
 * where |f| is within rounding of zero; counted and printed).
 */
#include "mpr.h"
#include "render-check.h"
#include "tap.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static mpr_backend *cpu;   /* the reference */
static mpr_backend *be;    /* the backend under test (cpu, or a GPU backend) */
static char pfx[48] = "";  /* "" on the CPU, "NAME: " on another backend */

/* One skipped test, with a printf-style reason. */
static void skipf(const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 1, 2)))
#endif
    ;
static void skipf(const char *fmt, ...) {
    char why[256];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(why, sizeof why, fmt, ap);
    va_end(ap);
    tap_skip(1, why);
}

/* Does the backend under test render in mode p? */
static int has_mode(mpr_precision p) {
    mpr_backend_caps caps;
    return mpr_backend_capabilities(be, &caps) == MPR_OK && (caps.precisions & (1u << p));
}

static const struct { const char *name; mpr_precision p; } modes[] = {
    {"sound", MPR_PRECISION_SOUND}, {"fast", MPR_PRECISION_FAST}, {"f64", MPR_PRECISION_F64}};
#define NMODES 3

static mpr_tape *compile(mpr_tree *t) {
    mpr_tape *tape = NULL;
    if (!t || mpr_tape_compile(t, &tape) != MPR_OK) tape = NULL;
    mpr_tree_unref(t);
    return tape;
}

static mpr_tree *k(float v) { return mpr_tree_const(v); }
static mpr_tree *X(void) { return mpr_tree_x(); }
static mpr_tree *Y(void) { return mpr_tree_y(); }
static mpr_tree *Z(void) { return mpr_tree_z(); }

static mpr_tree *dist2(float cx, float cy) {
    return mpr_tree_add(mpr_tree_square(mpr_tree_sub(X(), k(cx))), mpr_tree_square(mpr_tree_sub(Y(), k(cy))));
}
static mpr_tree *circle(float cx, float cy, float r) { return mpr_tree_sub(mpr_tree_sqrt(dist2(cx, cy)), k(r)); }
static mpr_tree *sphere(float cx, float cy, float cz, float r) {
    return mpr_tree_sub(mpr_tree_sqrt(mpr_tree_add(dist2(cx, cy), mpr_tree_square(mpr_tree_sub(Z(), k(cz))))), k(r));
}

/* Coordinate a of the sample with index idx on axis a, in double
 * (mpr_view_sample_d). The views here have no matrix, so an axis's
 * coordinate depends on its own index only; n (the view's size on that
 * axis) is documentation. */
static double world(const mpr_view *v, int a, uint32_t idx, uint32_t n) {
    uint32_t ijk[3] = {0, 0, 0};
    double p[3] = {NAN, NAN, NAN};
    (void)n;
    ijk[a] = idx;
    mpr_view_sample_d(v, v->depth ? 3 : 2, ijk[0], ijk[1], ijk[2], p);
    return p[a];
}

static mpr_status render2d(const mpr_tape *t, const mpr_view *v, mpr_precision p, int brute, mpr_image *m) {
    mpr_render_params rp;
    mpr_render_params_init(&rp);
    rp.precision = p;
    rp.brute = brute;
    if (mpr_image_alloc(m, v->width, v->height, MPR_PIXEL_GRAY8) != MPR_OK) return MPR_ERR_NOMEM;
    memset(m->data, 0x5a, m->stride * m->height);
    return mpr_render_2d(be, t, v, &rp, m);
}

typedef struct { mpr_image d, n, s; } img3;

static void release3(img3 *im) { mpr_image_release(&im->d); mpr_image_release(&im->n); mpr_image_release(&im->s); }

static mpr_status render3d(const mpr_tape *t, const mpr_view *v, mpr_precision p, int brute, img3 *im) {
    mpr_render_params rp;
    mpr_render_params_init(&rp);
    rp.precision = p;
    rp.brute = brute;
    memset(im, 0, sizeof *im);
    if (mpr_image_alloc(&im->d, v->width, v->height, MPR_PIXEL_GRAY16) != MPR_OK ||
        mpr_image_alloc(&im->n, v->width, v->height, MPR_PIXEL_RGB8) != MPR_OK ||
        mpr_image_alloc(&im->s, v->width, v->height, MPR_PIXEL_GRAY8) != MPR_OK)
        return MPR_ERR_NOMEM;
    memset(im->d.data, 0x5a, im->d.stride * im->d.height);
    memset(im->n.data, 0x5a, im->n.stride * im->n.height);
    memset(im->s.data, 0x5a, im->s.stride * im->s.height);
    return mpr_render_3d(be, t, v, &rp, &im->d, &im->n, &im->s);
}

static uint8_t px8(const mpr_image *m, uint32_t i, uint32_t r) { return ((const uint8_t *)m->data)[r * m->stride + i]; }
static uint16_t px16(const mpr_image *m, uint32_t i, uint32_t r) {
    return ((const uint16_t *)((const uint8_t *)m->data + r * m->stride))[i];
}

/* Images hold defined values: depth in [0, D]; normals unit (within the
 * 8-bit quantization) where filled, 0 0 0 where empty; shaded >= the
 * ambient 0.25 where filled, 0 where empty. Returns the bad pixel count. */
static long check_3d_defined(const mpr_view *v, const img3 *im, long *filled) {
    long bad = 0;
    *filled = 0;
    for (uint32_t r = 0; r < v->height; r++)
        for (uint32_t i = 0; i < v->width; i++) {
            uint16_t d = px16(&im->d, i, r);
            const uint8_t *n = (const uint8_t *)im->n.data + r * im->n.stride + 3 * i;
            uint8_t s = px8(&im->s, i, r);
            int good;
            if (d == 0) {
                good = n[0] == 0 && n[1] == 0 && n[2] == 0 && s == 0;
            } else {
                double l2 = 0;
                for (int c = 0; c < 3; c++) { double q = n[c] / 255.0 * 2.0 - 1.0; l2 += q * q; }
                good = d <= v->depth && fabs(sqrt(l2) - 1.0) < 0.02 && s >= 63;
                (*filled)++;
            }
            bad += !good;
        }
    return bad;
}

/* ---- against the CPU: the rule of tests/render-check.h ------------------ */

/* Differences between an image of the backend under test and the CPU's
 * render of the same scene in the same mode: *near where render-check's
 * rule accepts them (|f| within rounding of zero), *far elsewhere
 * (malformed pixels included). 0 if the CPU render failed. `scale` is not
 * needed: the rule's bound grows with the sound interval at the sample. */
static int vs_cpu(const mpr_tape *t, const mpr_view *v, int dims, mpr_precision p, const rc_images *got,
                  long *near, long *far) {
    rc_scene sc = {"vs cpu", t, *v, dims, MPR_PIXEL_GRAY8};
    mpr_render_params prm;
    mpr_render_params_init(&prm);
    prm.precision = p;
    rc_images ref;
    mpr_status st = rc_render(cpu, &sc, &prm, &ref);
    rc_result r;
    memset(&r, 0, sizeof r);
    if (st == MPR_OK) rc_compare(&r, &sc, &ref, got);
    rc_release(&ref);
    *near = (long)(r.differ - r.beyond);
    *far = (long)(r.beyond + r.malformed);
    return st == MPR_OK;
}

static int vs_cpu_2d(const mpr_tape *t, const mpr_view *v, mpr_precision p, const mpr_image *img,
                     double scale, long *near, long *far) {
    rc_images got;
    (void)scale;
    memset(&got, 0, sizeof got);
    got.mask = *img;
    return vs_cpu(t, v, 2, p, &got, near, far);
}

static int vs_cpu_3d(const mpr_tape *t, const mpr_view *v, mpr_precision p, const img3 *im,
                     double scale, long *near, long *far) {
    rc_images got;
    (void)scale;
    memset(&got, 0, sizeof got);
    got.depth = im->d;
    got.normals = im->n;
    got.shaded = im->s;
    return vs_cpu(t, v, 3, p, &got, near, far);
}

/* ---- 1. offsets ------------------------------------------------------ */

/* Checks a 2D render of the unit circle centred at (c, c) against the
 * exact answer (f64: centre c, double samples) or the float one (f32:
 * centre cf, float samples): *doc_bad pixels break that rule, *wrong
 * differ from the exact answer. */
static void check_circle(const mpr_view *v, const mpr_image *img, mpr_precision p, double c, double cf,
                         long *wrong, long *doc_bad) {
    uint32_t N = v->width;
    *wrong = *doc_bad = 0;
    for (uint32_t r = 0; r < N; r++)
        for (uint32_t i = 0; i < N; i++) {
            double sx = world(v, 0, i, N), sy = world(v, 1, N - 1 - r, N);
            double de = sqrt((sx - c) * (sx - c) + (sy - c) * (sy - c));
            double fx = (float)sx, fy = (float)sy;
            double dfl = sqrt((fx - cf) * (fx - cf) + (fy - cf) * (fy - cf));
            int got = px8(img, i, r) == 255;
            /* samples on the circle in exact arithmetic (Pythagorean
             * points such as (0.6, 0.8)) are ties: not counted */
            if (got != (de < 1.0) && fabs(de - 1.0) > 1e-12) (*wrong)++;
            if (p == MPR_PRECISION_F64) {
                if (got != (de < 1.0) && fabs(de - 1.0) > 1e-12) (*doc_bad)++;
            } else if (got != (dfl < 1.0) && fabs(dfl - 1.0) > 1e-5) {
                (*doc_bad)++;
            }
        }
}

static void offsets(void) {
    static const double offs[] = {0, 1e3, 1e4, 1e5, 1e7};
    const uint32_t N2 = 255, N3 = 63;
    char table[2048] = "";
    long near_total = 0;
    for (size_t oi = 0; oi < sizeof offs / sizeof *offs; oi++) {
        double c = offs[oi];
        float cf = (float)c;
        /* 2D: unit circle at (c, c), bounds [c - 1.5, c + 1.5]^2 */
        mpr_tape *t = compile(circle(cf, cf, 1.0f));
        mpr_view v;
        mpr_view_init(&v, N2, N2, 0);
        for (int a = 0; a < 2; a++) { v.lower[a] = c - 1.5; v.upper[a] = c + 1.5; }
        long wrong[NMODES], doc_bad[NMODES];
        for (int m = 0; m < NMODES; m++) {
            wrong[m] = doc_bad[m] = -1;
            if (!has_mode(modes[m].p)) { skipf("%sno %s mode", pfx, modes[m].name); continue; }
            mpr_image img;
            mpr_status st = render2d(t, &v, modes[m].p, 0, &img);
            if (st != MPR_OK) {
                ok(0, "%scircle at %g, %s: %s", pfx, c, modes[m].name, mpr_status_name(st));
                mpr_image_release(&img);
                continue;
            }
            check_circle(&v, &img, modes[m].p, c, c, &wrong[m], &doc_bad[m]);
            long near = 0, far = 0;
            int same = be == cpu || vs_cpu_2d(t, &v, modes[m].p, &img, c, &near, &far);
            near_total += near;
            if (modes[m].p == MPR_PRECISION_F64)
                ok(doc_bad[m] == 0 && same && far == 0, "%scircle at offset %g, f64: equals the exact answer "
                   "(%ld wrong)%s", pfx, c, wrong[m], be == cpu ? "" : " and the CPU's image");
            else
                ok(doc_bad[m] == 0 && same && far == 0, "%scircle at offset %g, %s: equals the exact answer at "
                   "float-rounded samples (%ld pixels differ from it; %ld wrong against the exact answer)%s",
                   pfx, c, modes[m].name, doc_bad[m], wrong[m], be == cpu ? "" : " and the CPU's image");
            if (far) diag("%s%ld pixels differ from the CPU's away from the surface", pfx, far);
            mpr_image_release(&img);
        }
        mpr_tape_free(t);

        /* 3D: unit sphere at (c, c, c), bounds [c - 1.5, c + 1.5]^3 */
        t = compile(sphere(cf, cf, cf, 1.0f));
        mpr_view_init(&v, N3, N3, N3);
        for (int a = 0; a < 3; a++) { v.lower[a] = c - 1.5; v.upper[a] = c + 1.5; }
        long wrong3[NMODES];
        for (int m = 0; m < NMODES; m++) {
            wrong3[m] = -1;
            if (!has_mode(modes[m].p)) { skipf("%sno %s mode", pfx, modes[m].name); continue; }
            img3 im;
            mpr_status st = render3d(t, &v, modes[m].p, 0, &im);
            long bad = 0, filled = 0;
            wrong3[m] = 0;
            if (st != MPR_OK) {
                ok(0, "%ssphere at %g, %s: %s", pfx, c, modes[m].name, mpr_status_name(st));
                release3(&im);
                continue;
            }
            int is64 = modes[m].p == MPR_PRECISION_F64;
            for (uint32_t r = 0; r < N3; r++)
                for (uint32_t i = 0; i < N3; i++) {
                    double sx = world(&v, 0, i, N3), sy = world(&v, 1, N3 - 1 - r, N3);
                    uint16_t got = px16(&im.d, i, r), de = 0, want = 0;
                    int amb = 0;
                    for (int kk = (int)N3 - 1; kk >= 0; kk--) {
                        double sz = world(&v, 2, (uint32_t)kk, N3);
                        double e = sqrt((sx - c) * (sx - c) + (sy - c) * (sy - c) + (sz - c) * (sz - c));
                        double fx = (float)sx, fy = (float)sy, fz = (float)sz;
                        double g = is64 ? e : sqrt((fx - c) * (fx - c) + (fy - c) * (fy - c) + (fz - c) * (fz - c));
                        if (!de && e < 1.0) de = (uint16_t)(kk + 1);
                        if (!want && g < 1.0) want = (uint16_t)(kk + 1);
                        /* a voxel between the two depths within rounding of the surface */
                        if (fabs(g - 1.0) < (is64 ? 1e-12 : 1e-5) && kk + 1 >= (got < want ? got : want) &&
                            kk + 1 <= (got > want ? got : want))
                            amb = 1;
                    }
                    if (!want) {   /* the loop's bound used want = 0: recheck amb over [got, 0] */
                        for (int kk = (int)got - 1; kk >= 0 && !amb; kk--) {
                            double sz = world(&v, 2, (uint32_t)kk, N3);
                            double fx = is64 ? sx : (float)sx, fy = is64 ? sy : (float)sy, fz = is64 ? sz : (float)sz;
                            double g = sqrt((fx - c) * (fx - c) + (fy - c) * (fy - c) + (fz - c) * (fz - c));
                            amb = fabs(g - 1.0) < (is64 ? 1e-12 : 1e-5);
                        }
                    }
                    if (got != de && !(is64 && amb)) {
                        /* ties of the exact answer are not counted */
                        int tie = 0;
                        for (int kk = (int)N3 - 1; kk >= 0 && !tie; kk--) {
                            double sz = world(&v, 2, (uint32_t)kk, N3);
                            double e = sqrt((sx - c) * (sx - c) + (sy - c) * (sy - c) + (sz - c) * (sz - c));
                            tie = fabs(e - 1.0) < 1e-12;
                        }
                        if (!tie) wrong3[m]++;
                    }
                    if (got != want && !amb) bad++;
                }
            long undefined = check_3d_defined(&v, &im, &filled);
            long near = 0, far = 0;
            int same = be == cpu || vs_cpu_3d(t, &v, modes[m].p, &im, c, &near, &far);
            near_total += near;
            ok(bad == 0 && undefined == 0 && same && far == 0, "%ssphere at offset %g, %s: depth equals the %s "
               "answer (%ld wrong against the exact one), normals and shading defined (%ld bad pixels)%s", pfx, c,
               modes[m].name, modes[m].p == MPR_PRECISION_F64 ? "exact" : "float-sample", wrong3[m], undefined,
               be == cpu ? "" : ", = the CPU's depth");
            release3(&im);
        }
        mpr_tape_free(t);
        snprintf(table + strlen(table), sizeof table - strlen(table),
                 "#   %-8g  2D %3ld / %3ld / %3ld of %u px   3D %4ld / %4ld / %4ld of %u px\n", c, wrong[0], wrong[1],
                 wrong[2], N2 * N2, wrong3[0], wrong3[1], wrong3[2], N3 * N3);
    }
    diag("%swrong pixels against the exact analytic answer (sound / fast / f64, -1: no such mode; samples "
         "exactly on the surface not counted):", pfx);
    printf("%s", table);
    if (be != cpu) diag("%s%ld pixels differ from the CPU's within rounding of the surface", pfx, near_total);
}

/* ---- 1b. offsets written with double constants ------------------------- */

/* (x - c)^2 + (y - c)^2 - 1 ... as a C tree with double constants. */
static mpr_tree *circle_d(double c) {
    mpr_tree *dx = mpr_tree_sub(X(), mpr_tree_const_d(c)), *dy = mpr_tree_sub(Y(), mpr_tree_const_d(c));
    return mpr_tree_sub(mpr_tree_sqrt(mpr_tree_add(mpr_tree_square(dx), mpr_tree_square(dy))),
                        mpr_tree_const_d(1));
}

static void offsets_double(void) {
    static const double offs[] = {1e3 + 0.1, 1e4 + 0.1, 1e5 + 0.1, 1e7 + 0.1};
    const uint32_t N = 255;
    for (size_t oi = 0; oi < sizeof offs / sizeof *offs; oi++) {
        double c = offs[oi];
        char sx[256], vm[256];
        snprintf(sx, sizeof sx, "(- (sqrt (+ (square (- x %.17g)) (square (- y %.17g)))) 1)", c, c);
        snprintf(vm, sizeof vm, "_0 var-x\n_1 const %.17g\n_2 sub _0 _1\n_3 square _2\n_4 var-y\n"
                 "_5 sub _4 _1\n_6 square _5\n_7 add _3 _6\n_8 sqrt _7\n_9 const 1\n_a sub _8 _9\n", c);
        mpr_tree *tc = circle_d(c), *ts = NULL, *tv = NULL;
        mpr_tree_parse(sx, strlen(sx), MPR_FORMAT_SEXP, 0, &ts);
        mpr_tree_parse(vm, strlen(vm), MPR_FORMAT_VM, 0, &tv);
        ok(tc && ts == tc && tv == tc, "%scircle at %.1f: C, S-expression and SSA give one tree", pfx, c);
        mpr_tree_unref(ts);
        mpr_tree_unref(tv);
        mpr_tape *t = compile(tc);
        mpr_view v;
        mpr_view_init(&v, N, N, 0);
        for (int a = 0; a < 2; a++) { v.lower[a] = c - 1.5; v.upper[a] = c + 1.5; }
        for (int m = 0; m < NMODES; m++) {
            if (!has_mode(modes[m].p)) { skipf("%sno %s mode", pfx, modes[m].name); continue; }
            mpr_image img;
            mpr_status st = render2d(t, &v, modes[m].p, 0, &img);
            long wrong = -1, doc_bad = -1, near = 0, far = 0;
            int same = 1;
            if (st == MPR_OK) {
                check_circle(&v, &img, modes[m].p, c, (float)c, &wrong, &doc_bad);
                same = be == cpu || vs_cpu_2d(t, &v, modes[m].p, &img, c, &near, &far);
            }
            ok(st == MPR_OK && doc_bad == 0 && same && far == 0, "%scircle at %.1f, %s: equals the %s (%ld wrong "
               "against the exact answer)", pfx, c, modes[m].name, modes[m].p == MPR_PRECISION_F64
               ? "exact answer" : "answer for the float centre at float samples", wrong);
            mpr_image_release(&img);
        }
        mpr_tape_free(t);
    }
}

/* ---- 2. tiny features ------------------------------------------------ */

static void tiny_features(void) {
    /* A circle of radius 1e-6 on the centre sample of a 255^2 view of
     * [-1, 1]^2: exactly one pixel; moved off the sample: none. */
    mpr_tape *on = compile(circle(0, 0, 1e-6f)), *off = compile(circle(0.3f, 0.3f, 1e-6f));
    mpr_view v;
    mpr_view_init(&v, 255, 255, 0);
    for (int m = 0; m < NMODES; m++) {
        mpr_image a, b;
        render2d(on, &v, modes[m].p, 0, &a);
        render2d(off, &v, modes[m].p, 0, &b);
        long na = 0, nb = 0;
        for (uint32_t r = 0; r < 255; r++)
            for (uint32_t i = 0; i < 255; i++) { na += px8(&a, i, r) == 255; nb += px8(&b, i, r) == 255; }
        ok(na == 1 && px8(&a, 127, 127) == 255 && nb == 0,
           "%s: a 1e-6 circle on the centre sample fills exactly that pixel (%ld), off the samples none (%ld)",
           modes[m].name, na, nb);
        mpr_image_release(&a);
        mpr_image_release(&b);
    }
    mpr_tape_free(on);
    mpr_tape_free(off);
    /* Views zoomed onto a 1e-6 circle: [x0 - 2e-6, x0 + 2e-6]^2 at 127^2.
     * At 0 floats are dense; at 0.5 the float spacing (6e-8) is twice
     * the sample spacing (3.1e-8), so f32 samples pair up. */
    static const float centres[] = {0.0f, 0.5f};
    for (int ci = 0; ci < 2; ci++) {
        float x0 = centres[ci];
        mpr_tape *t = compile(circle(x0, x0, 1e-6f));
        mpr_view_init(&v, 127, 127, 0);
        for (int a = 0; a < 2; a++) { v.lower[a] = x0 - 2e-6; v.upper[a] = x0 + 2e-6; }
        long wrong[NMODES], doc_bad[NMODES];
        for (int m = 0; m < NMODES; m++) {
            mpr_image img;
            mpr_status st = render2d(t, &v, modes[m].p, 0, &img);
            wrong[m] = doc_bad[m] = 0;
            for (uint32_t r = 0; r < 127 && st == MPR_OK; r++)
                for (uint32_t i = 0; i < 127; i++) {
                    double sx = world(&v, 0, i, 127), sy = world(&v, 1, 126 - r, 127);
                    double e = sqrt((sx - x0) * (sx - x0) + (sy - x0) * (sy - x0));
                    double fx = (float)sx, fy = (float)sy;
                    double g = sqrt((fx - x0) * (fx - x0) + (fy - x0) * (fy - x0));
                    int got = px8(&img, i, r) == 255;
                    wrong[m] += got != (e < 1e-6);
                    if (modes[m].p == MPR_PRECISION_F64) doc_bad[m] += got != (e < 1e-6) && fabs(e - 1e-6) > 1e-15;
                    else doc_bad[m] += got != (g < 1e-6) && fabs(g - 1e-6) > 1e-11;
                }
            ok(st == MPR_OK && doc_bad[m] == 0, "1e-6 circle at (%g, %g) zoomed, %s: matches the %s answer (%ld wrong "
               "against the exact one, of %d)", x0, x0, modes[m].name,
               modes[m].p == MPR_PRECISION_F64 ? "exact" : "float-sample", wrong[m], 127 * 127);
            mpr_image_release(&img);
        }
        if (ci == 0) ok(wrong[0] == 0 && wrong[2] == 0, "near 0 every mode is exact");
        mpr_tape_free(t);
    }
}

/* ---- 3. domain edges ------------------------------------------------- */

/* The NaN conventions, checked by hand. (Every domain edge, hierarchical
 * against brute force in every mode and on every backend, is the "domain
 * edges" group of tests/test-backends.c.) */
static mpr_tree *s_mod0(void) { return mpr_tree_mod(X(), k(0)); }
static mpr_tree *s_min_nan(void) { return mpr_tree_min(k(NAN), mpr_tree_add(X(), mpr_tree_mul(k(0.3f), Z()))); }

/* Each case in every mode the backend under test offers; on a GPU
 * backend each image must also equal the CPU's in the same mode (the
 * render-check rule: differing samples only within rounding of zero). */
static void domain_edges(void) {
    mpr_tape *t[3];
    t[0] = compile(s_min_nan());
    t[1] = compile(s_mod0());
    /* nanfill(sqrt x - 1/2, y - 0.4): x < 0 gives y - 0.4 (inside below
     * y = 0.4), x > 1/4 outside, 0 <= x < 1/4 inside. */
    t[2] = compile(mpr_tree_nanfill(mpr_tree_sub(mpr_tree_sqrt(X()), k(0.5f)), mpr_tree_sub(Y(), k(0.4f))));
    mpr_view v;
    mpr_view_init(&v, 64, 64, 0);
    for (int m = 0; m < NMODES; m++) {
        const char *mn = modes[m].name;
        if (!has_mode(modes[m].p)) { tap_skip(3, "no such mode on this backend"); continue; }
        for (int c = 0; c < 3; c++) {
            mpr_image img;
            mpr_status st = render2d(t[c], &v, modes[m].p, 0, &img);
            long near = 0, far = 0;
            int same = st == MPR_OK && (be == cpu || vs_cpu_2d(t[c], &v, modes[m].p, &img, 1, &near, &far));
            const char *vs = be == cpu ? "" : (far ? " (differs from the CPU's image)" : ", and equals the CPU's image");
            if (st != MPR_OK) {
                ok(0, "%sdomain edge case %d, %s: %s", pfx, c, mn, mpr_status_name(st));
            } else if (c == 0) {
                ok(px8(&img, 10, 30) == 255 && px8(&img, 50, 30) == 0 && same && far == 0,
                   "%smin(NaN, x) is x, %s: the left half is filled%s", pfx, mn, vs);
            } else if (c == 1) {
                long n = 0;
                for (uint32_t r = 0; r < 64; r++) for (uint32_t i = 0; i < 64; i++) n += px8(&img, i, r) != 0;
                ok(n == 0 && same && far == 0, "%smod(x, 0) is NaN everywhere, %s: nothing filled (%ld)%s", pfx, mn, n, vs);
            } else {
                ok(px8(&img, 10, 50) == 255 && px8(&img, 10, 10) == 0 && px8(&img, 35, 10) == 255 &&
                       px8(&img, 60, 10) == 0 && same && far == 0,
                   "%snanfill fills sqrt's NaN with the other operand, %s%s", pfx, mn, vs);
            }
            if (near) diag("%s%ld samples differ from the CPU's within rounding of zero", pfx, near);
            mpr_image_release(&img);
        }
    }
    for (int c = 0; c < 3; c++) mpr_tape_free(t[c]);
}

/* ---- 4. image sizes ---------------------------------------------------- */

static int memory_for(double bytes) {
    long pages = sysconf(_SC_AVPHYS_PAGES), psz = sysconf(_SC_PAGESIZE);
    return pages > 0 && psz > 0 && (double)pages * (double)psz > 3.0 * bytes;
}

static long count_mask(const mpr_image *m) {
    long n = 0;
    for (uint32_t r = 0; r < m->height; r++) {
        const uint8_t *row = (const uint8_t *)m->data + r * m->stride;
        for (uint32_t i = 0; i < m->width; i++) n += row[i] == 255;
    }
    return n;
}

static void sizes(void) {
    mpr_tape *s = compile(sphere(0, 0, 0, 0.5f)), *none = compile(circle(5, 5, 0.5f)), *all = compile(circle(0, 0, 10));
    mpr_tape *none3 = compile(sphere(5, 5, 5, 0.5f)), *all3 = compile(sphere(0, 0, 0, 10));
    mpr_tape *c = compile(circle(0, 0, 0.5f));
    for (int m = 0; m < NMODES; m++) {
        mpr_view v;
        mpr_view_init(&v, 1, 1, 0);
        mpr_image img;
        mpr_status st = render2d(c, &v, modes[m].p, 0, &img);
        ok(st == MPR_OK && px8(&img, 0, 0) == 255, "1x1, %s: the centre sample is inside", modes[m].name);
        mpr_image_release(&img);
        mpr_view_init(&v, 1, 1, 1);
        img3 im;
        st = render3d(s, &v, modes[m].p, 0, &im);
        long f;
        ok(st == MPR_OK && px16(&im.d, 0, 0) == 1 && check_3d_defined(&v, &im, &f) == 0,
           "1x1x1, %s: depth 1, normal and shading defined", modes[m].name);
        release3(&im);
    }
    /* 16384^2 masks (256 MiB each) */
    const uint32_t B = 16384;
    if (!memory_for((double)B * B)) {
        tap_skip(4, "not enough free memory for a 16384^2 mask (256 MiB)");
    } else {
        mpr_view v;
        mpr_view_init(&v, B, B, 0);
        mpr_image img;
        mpr_status st = render2d(none, &v, MPR_PRECISION_SOUND, 0, &img);
        ok(st == MPR_OK && count_mask(&img) == 0, "16384^2, an empty scene: nothing filled");
        mpr_image_release(&img);
        st = render2d(all, &v, MPR_PRECISION_SOUND, 0, &img);
        ok(st == MPR_OK && count_mask(&img) == (long)B * B, "16384^2, a full scene: everything filled");
        mpr_image_release(&img);
        for (int m = 0; m < NMODES; m += 2) {   /* sound and f64 */
            st = render2d(c, &v, modes[m].p, 0, &img);
            /* analytic count: per row, samples with x^2 < 0.25 - y^2 */
            long want = 0, amb = 0;
            for (uint32_t j = 0; j < B; j++) {
                double y = world(&v, 1, j, B), r2 = 0.25 - y * y;
                if (r2 <= 0) continue;
                for (uint32_t i = B / 2; i < B; i++) {          /* symmetric in x */
                    double x = world(&v, 0, i, B), d = x * x - r2;
                    if (fabs(d) < 1e-6) amb += 2;
                    if (d < 0) want += 2; else break;
                }
            }
            long got = st == MPR_OK ? count_mask(&img) : -1;
            ok(st == MPR_OK && labs(got - want) <= amb, "16384^2 circle, %s: %ld pixels filled, analytic %ld (+-%ld "
               "within rounding of the edge)", modes[m].name, got, want, amb);
            mpr_image_release(&img);
        }
    }
    /* 2048^3: depth 8 MiB, normals 12 MiB, shaded 4 MiB */
    const uint32_t D = 2048;
    if (!memory_for(40.0 * D * D)) {
        tap_skip(2, "not enough free memory for 2048^3 images");
    } else {
        mpr_view v;
        mpr_view_init(&v, D, D, D);
        img3 im;
        long f;
        mpr_status st = render3d(none3, &v, MPR_PRECISION_SOUND, 0, &im);
        long bad = st == MPR_OK ? check_3d_defined(&v, &im, &f) : -1;
        ok(st == MPR_OK && bad == 0 && f == 0, "2048^3, an empty scene: nothing filled (%ld bad pixels)", bad);
        release3(&im);
        st = render3d(all3, &v, MPR_PRECISION_SOUND, 0, &im);
        bad = st == MPR_OK ? check_3d_defined(&v, &im, &f) : -1;
        int front = st == MPR_OK && px16(&im.d, 0, 0) == D && px16(&im.d, D - 1, D - 1) == D;
        ok(st == MPR_OK && bad == 0 && f == (long)D * D && front,
           "2048^3, a full scene: every pixel at depth 2048, normals and shading defined (%ld bad)", bad);
        release3(&im);
    }
    mpr_tape_free(s); mpr_tape_free(none); mpr_tape_free(all); mpr_tape_free(none3); mpr_tape_free(all3);
    mpr_tape_free(c);
}

/* ---- 5. big trees ------------------------------------------------------ */

static void big_trees(void) {
    /* 160 x 160 circles of radius 0.004 on a grid in [-0.96, 0.96]^2,
     * combined by a balanced min tree: about 1e5 clauses (the (x - cx)^2
     * terms of a column are shared: 4 clauses a circle) */
    enum { G = 160 };
    const double pitch = 1.92 / (G - 1), rad = 0.004;
    mpr_tree **lv = malloc(G * G * sizeof *lv);
    for (int a = 0; a < G; a++)
        for (int b = 0; b < G; b++)
            lv[a * G + b] = circle((float)(-0.96 + a * pitch), (float)(-0.96 + b * pitch), (float)rad);
    int n = G * G;
    while (n > 1) {
        int m = 0;
        for (int i = 0; i + 1 < n; i += 2) lv[m++] = mpr_tree_min(lv[i], lv[i + 1]);
        if (n % 2) lv[m++] = lv[n - 1];
        n = m;
    }
    mpr_tape *t = compile(lv[0]);
    free(lv);
    size_t clauses = t ? mpr_tape_clause_count(t) : 0;
    ok(t && clauses >= 100000, "a grid of %d circles compiles to %zu clauses", G * G, clauses);
    mpr_view v;
    mpr_view_init(&v, 512, 512, 0);
    for (int m = 0; m < NMODES && t; m++) {
        mpr_image img;
        mpr_status st = render2d(t, &v, modes[m].p, 0, &img);
        long wrong = 0, filled = 0;
        for (uint32_t r = 0; r < 512 && st == MPR_OK; r++)
            for (uint32_t i = 0; i < 512; i++) {
                double x = world(&v, 0, i, 512), y = world(&v, 1, 511 - r, 512);
                double ga = floor((x + 0.96) / pitch + 0.5), gb = floor((y + 0.96) / pitch + 0.5);
                int in = 0;
                if (ga >= 0 && ga < G && gb >= 0 && gb < G) {
                    double cx = (float)(-0.96 + ga * pitch), cy = (float)(-0.96 + gb * pitch);
                    double d = sqrt((x - cx) * (x - cx) + (y - cy) * (y - cy));
                    if (fabs(d - rad) < 1e-6) continue;          /* within rounding of the edge */
                    in = d < rad;
                }
                int got = px8(&img, i, r) == 255;
                filled += got;
                wrong += got != in;
            }
        ok(st == MPR_OK && wrong == 0 && filled > 1000, "%s: the 1e5-clause grid renders exactly (%ld filled, %ld wrong)",
           modes[m].name, filled, wrong);
        mpr_image_release(&img);
    }
    mpr_tape_free(t);

    /* A chain 1e5 deep: t = min(max(t, -5), 5) repeated, f = t - y. */
    mpr_tree *c = X();
    for (int i = 0; i < 50000; i++) c = mpr_tree_min(mpr_tree_max(c, k(-5.0f - (float)(i % 7))), k(5.0f + (float)(i % 5)));
    t = compile(mpr_tree_sub(c, Y()));
    ok(t && mpr_tape_clause_count(t) >= 100000, "a chain of %zu clauses compiles", t ? mpr_tape_clause_count(t) : 0);
    mpr_view_init(&v, 129, 129, 0);
    for (int m = 0; m < NMODES && t; m++) {
        mpr_image img;
        mpr_status st = render2d(t, &v, modes[m].p, 0, &img);
        long wrong = 0;
        for (uint32_t r = 0; r < 129 && st == MPR_OK; r++)
            for (uint32_t i = 0; i < 129; i++) {
                float x = (float)world(&v, 0, i, 129), y = (float)world(&v, 1, 128 - r, 129);
                wrong += (px8(&img, i, r) == 255) != (x < y);
            }
        ok(st == MPR_OK && wrong == 0, "%s: the deep chain renders the half plane x < y exactly (%ld wrong)",
           modes[m].name, wrong);
        mpr_image_release(&img);
    }
    mpr_view_init(&v, 32, 32, 32);
    if (t) {
        img3 H, Bi;
        mpr_status s1 = render3d(t, &v, MPR_PRECISION_SOUND, 0, &H), s2 = render3d(t, &v, MPR_PRECISION_SOUND, 1, &Bi);
        long f;
        ok(s1 == MPR_OK && s2 == MPR_OK && memcmp(H.d.data, Bi.d.data, H.d.stride * H.d.height) == 0 &&
           check_3d_defined(&v, &H, &f) == 0, "the deep chain in 3D: hierarchical = brute force");
        release3(&H);
        release3(&Bi);
    }
    mpr_tape_free(t);

    /* More live values than 65536 slots (test-tree's wide tape): f = sum -
     * max of x (1 + i 1e-6): negative exactly where x < 0. */
    const int nw = 70000;
    mpr_tree **w = malloc(nw * sizeof *w);
    for (int i = 0; i < nw; i++) w[i] = mpr_tree_mul(X(), k(1.0f + i * 1e-6f));
    mpr_tree *s = mpr_tree_ref(w[0]), *p = mpr_tree_ref(w[0]);
    for (int i = 1; i < nw; i++) s = mpr_tree_add(s, mpr_tree_ref(w[i]));
    for (int i = 1; i < nw; i++) p = mpr_tree_max(p, mpr_tree_ref(w[i]));
    for (int i = 0; i < nw; i++) mpr_tree_unref(w[i]);
    free(w);
    t = compile(mpr_tree_sub(s, p));
    ok(t && mpr_tape_slot_count(t) > 65536, "the wide tape needs %zu slots", t ? mpr_tape_slot_count(t) : 0);
    mpr_view_init(&v, 17, 9, 0);
    for (int m = 0; m < NMODES && t; m++) {
        mpr_image h, b;
        mpr_status s1 = render2d(t, &v, modes[m].p, 0, &h), s2 = render2d(t, &v, modes[m].p, 1, &b);
        long wrong = 0;
        for (uint32_t r = 0; r < 9 && s1 == MPR_OK; r++)
            for (uint32_t i = 0; i < 17; i++) wrong += (px8(&h, i, r) == 255) != (i < 8) || px8(&h, i, r) != px8(&b, i, r);
        ok(s1 == MPR_OK && s2 == MPR_OK && wrong == 0, "%s: the wide tape renders (x < 0 filled; = brute force; %ld wrong)",
           modes[m].name, wrong);
        mpr_image_release(&h);
        mpr_image_release(&b);
    }
    mpr_view_init(&v, 9, 9, 9);
    if (t) {
        img3 H;
        long f;
        mpr_status st = render3d(t, &v, MPR_PRECISION_SOUND, 0, &H);
        ok(st == MPR_OK && px16(&H.d, 2, 4) == 9 && px16(&H.d, 6, 4) == 0 && check_3d_defined(&v, &H, &f) == 0,
           "the wide tape in 3D: filled columns where x < 0, normals defined");
        release3(&H);
    }
    mpr_tape_free(t);
}

/* ---- 6. normals -------------------------------------------------------- */

/* -log(exp(-k a) + exp(-k b)) / k: the smooth union of two spheres */
static mpr_tree *blend(float kk, float r) {
    mpr_tree *a = sphere(-0.3f, 0, 0, r), *b = sphere(0.35f, 0.1f, 0.1f, r * 0.8f);
    return mpr_tree_div(mpr_tree_neg(mpr_tree_log(mpr_tree_add(mpr_tree_exp(mpr_tree_mul(k(-kk), a)),
                                                              mpr_tree_exp(mpr_tree_mul(k(-kk), b))))),
                        k(kk));
}

static void normals(void) {
    /* cone with its tip at (0, 0, 0.5) on a sample column */
    mpr_tree *cone = mpr_tree_sub(mpr_tree_sqrt(dist2(0, 0)), mpr_tree_sub(k(0.5f), Z()));
    mpr_tree *cusp = mpr_tree_sub(mpr_tree_add(mpr_tree_abs(X()), mpr_tree_sqrt(mpr_tree_abs(Y()))), mpr_tree_sub(k(0.6f), Z()));
    struct { const char *name; mpr_tree *t; } cases[] = {
        {"cone tip", cone}, {"cusp |x| + sqrt|y|", cusp},
        {"blend k=10", blend(10, 0.4f)}, {"blend k=100", blend(100, 0.4f)}, {"blend k=1000", blend(1000, 0.4f)},
        {"blend k=100 clipped by the view", blend(100, 1.3f)}, {"blend k=1000 clipped", blend(1000, 1.3f)}};
    for (size_t ci = 0; ci < sizeof cases / sizeof *cases; ci++) {
        mpr_tape *t = compile(cases[ci].t);
        long bad = 0, filled = 0, nan_grad = 0, fin = 0, pts = 0;
        for (int m = 0; m < NMODES; m++)
            for (int persp = 0; persp < 2; persp++) {
                mpr_view v;
                mpr_view_init(&v, 65, 65, 65);
                if (persp) mpr_view_perspective(&v, 0.3);
                img3 im;
                long f;
                if (render3d(t, &v, modes[m].p, 0, &im) != MPR_OK) bad++;
                bad += check_3d_defined(&v, &im, &f);
                filled += f;
                /* raw gradients at the visible voxels (identity view) */
                if (!persp && m == 0)
                    for (uint32_t r = 0; r < 65; r++)
                        for (uint32_t i = 0; i < 65; i++) {
                            uint16_t d = px16(&im.d, i, r);
                            if (!d) continue;
                            float g[4];
                            mpr_tape_eval_deriv(t, (float)world(&v, 0, i, 65), (float)world(&v, 1, 64 - r, 65),
                                                (float)world(&v, 2, d - 1u, 65), g);
                            pts++;
                            if (!isfinite(g[1]) || !isfinite(g[2]) || !isfinite(g[3])) nan_grad++;
                            else fin++;
                        }
                release3(&im);
            }
        ok(bad == 0 && filled > 0, "%s: normals and shading defined at all %ld filled pixels (6 renders); raw "
           "gradient non-finite at %ld of %ld visible voxels", cases[ci].name, filled, nan_grad, pts);
        if (ci >= 2 && ci <= 4)   /* the unclipped blends are smooth where visible */
            ok(nan_grad == 0, "%s: mpr_tape_eval_deriv is finite on the visible surface", cases[ci].name);
        mpr_tape_free(t);
    }
    /* At the tip itself the gradient is undefined (0/0 in d sqrt); the
     * renderer's fallback normal (0 0 1) covers it. */
    mpr_tape *t = compile(mpr_tree_sub(mpr_tree_sqrt(dist2(0, 0)), mpr_tree_sub(k(0.5f), Z())));
    float g[4];
    mpr_tape_eval_deriv(t, 0, 0, 0.25f, g);
    ok(g[0] == -0.25f && !isfinite(g[1] + g[2]), "cone axis: f = %g, gradient (%g, %g, %g): undefined as the math",
       g[0], g[1], g[2], g[3]);
    mpr_tape_free(t);
}

int main(void) {
    cpu = rc_open("cpu");
    tap_plan(0);
    be = cpu;
    offsets();
    offsets_double();
    tiny_features();
    domain_edges();
    sizes();
    big_trees();
    normals();
    /* The offsets and the domain edges on every other backend present
     * (every domain edge, hierarchical against brute force, is also in
     * tests/test-backends.c). */
    int others = 0;
    for (const char *const *n = mpr_backend_list(); *n; n++) {
        if (strcmp(*n, "cpu") == 0) continue;
        others++;
        if (mpr_backend_new(*n, -1, &be) != MPR_OK) {
            skipf("%s: no device (%s)", *n, mpr_errmsg());
            continue;
        }
        snprintf(pfx, sizeof pfx, "%s: ", *n);
        diag("%s%s", pfx, mpr_backend_device(be));
        offsets();
        offsets_double();
        domain_edges();
        mpr_backend_free(be);
    }
    if (!others) tap_skip(1, "no GPU backend compiled in");
    be = cpu;
    pfx[0] = '\0';
    mpr_backend_free(cpu);
    return tap_done();
}
