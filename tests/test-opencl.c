/*
 * test-opencl.c - the OpenCL backend against the CPU backend.
 *
 * Every op (small expressions that use it, in 2D and 3D) and every shared
 * model (2D ones in 2D, 3D ones in 3D) is rendered by both backends at
 * small, odd sizes, with and without a perspective or rotated view. The
 * images must be identical, except at samples where f is within rounding
 * of 0: each differing sample is re-evaluated on the CPU with the full
 * tape (mpr_tape_eval) and must satisfy |f| <= MPR_TEST_F_TOL. OpenCL's
 * library functions (sin, exp, ...) may differ from glibc's by a few ulps,
 * and + - * / sqrt are correctly rounded on both, so only the sign of
 * values that tiny can disagree.
 *
 * Normals and shading: where both depths agree, each RGB or gray byte may
 * differ by 1 (a few ulps in the gradient moving a value across a rounding
 * boundary); larger differences are counted and must be rare (creases,
 * where two branches of a min/max are within ulps of each other and the
 * backends' point values pick different ones).
 *
 * Also: OpenCL brute force = OpenCL hierarchy exactly (same device
 * functions, so pruning must not change a single byte), a pool too small
 * to hold the shortened tapes (fallback to parent tapes, then growth),
 * switching tapes, constant tapes, statistics, device selection, and the
 * build-failure path (the compiler log must reach the error message).
 *
 * With no OpenCL platform or device the whole test is skipped.
 */
#include "config.h"
#include "mpr.h"
#include "math/mpr-math.h"
#include "math/mpr-sample.h"
#include "randexpr.h"
#include "tap.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* The bound on |f| at a sample where the two backends disagree. */
#define MPR_TEST_F_TOL 1e-4f

static mpr_backend *cpu, *ocl;

/* The sampling transform, as backend.c builds it (internal there). */
static void xform_of(const mpr_view *v, mpr__xform *x) {
    memset(x, 0, sizeof *x);
    int id = 1;
    for (int r = 0; r < 4; r++)
        for (int c = 0; c < 4; c++) {
            x->m[4 * r + c] = v->matrix[r][c];
            if (v->matrix[r][c] != (r == c ? 1.0 : 0.0)) id = 0;
        }
    x->identity = id;
    uint32_t n[3] = {v->width, v->height, v->depth ? v->depth : 1};
    for (int a = 0; a < 3; a++) {
        x->lo[a] = v->lower[a];
        x->step[a] = (v->upper[a] - v->lower[a]) / (double)n[a];
    }
    x->z2d = 0.5 * (v->lower[2] + v->upper[2]);
}

/* f at sample (i, j, k) (j counted from the bottom; k < 0: 2D). */
static float f_at(const mpr_tape *t, const mpr__xform *xf, uint32_t i, uint32_t j, long k) {
    float p[3];
    double sz = k < 0 ? xf->z2d : mpr__world(xf, 2, (double)k);
    mpr__point(xf, mpr__world(xf, 0, i), mpr__world(xf, 1, j), sz, p);
    return mpr_tape_eval(t, p[0], p[1], p[2]);
}

/* Is the sign of f at sample (i, j, k) undecidable in sound arithmetic:
 * does the CPU's outward-rounded interval at that very point contain 0,
 * or is it unknown? Used only for random expressions, whose huge and
 * infinite constants make an absolute bound on |f| meaningless. */
static int sign_undecided(const mpr_tape *t, const mpr__xform *xf, uint32_t i, uint32_t j, long k) {
    float p[3];
    double sz = k < 0 ? xf->z2d : mpr__world(xf, 2, (double)k);
    mpr__point(xf, mpr__world(xf, 0, i), mpr__world(xf, 1, j), sz, p);
    mpr_interval x = {p[0], p[0]}, y = {p[1], p[1]}, z = {p[2], p[2]};
    mpr_interval r = mpr_tape_eval_interval(t, x, y, z);
    return !(r.upper < 0.0f) && !(r.lower >= 0.0f);
}

/* When set, differing samples are also accepted if sign_undecided(). */
static int lenient;

static mpr_tape *compile_sexp(const char *text) {
    mpr_tree *tr = NULL;
    if (mpr_tree_parse(text, strlen(text), MPR_FORMAT_SEXP, 0, &tr) != MPR_OK) {
        diag("cannot parse %s: %s", text, mpr_errmsg());
        return NULL;
    }
    mpr_tape *tp = NULL;
    mpr_tape_compile(tr, &tp);
    mpr_tree_unref(tr);
    return tp;
}

static mpr_tape *compile_tree(mpr_tree *tr) {
    mpr_tape *tp = NULL;
    if (tr) mpr_tape_compile(tr, &tp);
    mpr_tree_unref(tr);
    return tp;
}

/* ---- 2D -------------------------------------------------------------- */

typedef struct cmp_result {
    size_t samples, differ, bad;   /* bad: differing with |f| > tol (or NaN) */
    float max_f;
} cmp_result;

static int render2(mpr_backend *be, const mpr_tape *t, const mpr_view *v, int brute,
                   mpr_stats *st, mpr_image *img) {
    mpr_render_params p;
    mpr_render_params_init(&p);
    p.brute = brute;
    p.stats = st;
    if (mpr_image_alloc(img, v->width, v->height, MPR_PIXEL_GRAY8) != MPR_OK) return -1;
    mpr_status s = mpr_render_2d(be, t, v, &p, img);
    if (s != MPR_OK) {
        diag("%s render_2d: %s: %s", mpr_backend_name(be), mpr_status_name(s),
             mpr_backend_errmsg(be));
        return -1;
    }
    return 0;
}

static cmp_result compare_2d(const mpr_tape *t, const mpr_view *v, const mpr_image *a,
                             const mpr_image *b) {
    cmp_result r = {0, 0, 0, 0.0f};
    mpr__xform xf;
    xform_of(v, &xf);
    for (uint32_t row = 0; row < v->height; row++)
        for (uint32_t i = 0; i < v->width; i++) {
            uint8_t pa = ((const uint8_t *)a->data)[row * a->stride + i];
            uint8_t pb = ((const uint8_t *)b->data)[row * b->stride + i];
            r.samples++;
            if ((pb != 0 && pb != 255) || pa == pb) {
                if (pb != 0 && pb != 255) r.bad++;
                continue;
            }
            r.differ++;
            float f = fabsf(f_at(t, &xf, i, v->height - 1 - row, -1));
            if (!(f <= MPR_TEST_F_TOL) &&
                !(lenient && sign_undecided(t, &xf, i, v->height - 1 - row, -1)))
                r.bad++;
            if (f > r.max_f || f != f) r.max_f = f;
        }
    return r;
}

/* OpenCL against the CPU in 2D; `name` for the report. */
static void check_2d(const char *name, const mpr_tape *t, const mpr_view *v) {
    mpr_image a = {0}, b = {0};
    if (!t || render2(cpu, t, v, 0, NULL, &a) || render2(ocl, t, v, 0, NULL, &b)) {
        ok(0, "2D %s %ux%u: renders", name, v->width, v->height);
    } else {
        cmp_result r = compare_2d(t, v, &a, &b);
        if (!ok(r.bad == 0 && r.differ * 1000 <= r.samples + 1000,
                "2D %s %ux%u: OpenCL = CPU but at |f| <= %g", name, v->width, v->height,
                (double)MPR_TEST_F_TOL) ||
            r.differ)
            diag("  %zu of %zu pixels differ (max |f| there %g), %zu beyond the bound", r.differ,
                 r.samples, (double)r.max_f, r.bad);
    }
    mpr_image_release(&a);
    mpr_image_release(&b);
}

/* ---- 3D -------------------------------------------------------------- */

typedef struct img3 {
    mpr_image depth, normals, shaded;
} img3;

static void img3_release(img3 *m) {
    mpr_image_release(&m->depth);
    mpr_image_release(&m->normals);
    mpr_image_release(&m->shaded);
}

static int render3(mpr_backend *be, const mpr_tape *t, const mpr_view *v, int brute,
                   mpr_pixel_format shade_fmt, mpr_stats *st, img3 *m) {
    mpr_render_params p;
    mpr_render_params_init(&p);
    p.brute = brute;
    p.stats = st;
    memset(m, 0, sizeof *m);
    if (mpr_image_alloc(&m->depth, v->width, v->height, MPR_PIXEL_GRAY16) != MPR_OK ||
        mpr_image_alloc(&m->normals, v->width, v->height, MPR_PIXEL_RGB8) != MPR_OK ||
        mpr_image_alloc(&m->shaded, v->width, v->height, shade_fmt) != MPR_OK)
        return -1;
    mpr_status s = mpr_render_3d(be, t, v, &p, &m->depth, &m->normals, &m->shaded);
    if (s != MPR_OK) {
        diag("%s render_3d: %s: %s", mpr_backend_name(be), mpr_status_name(s),
             mpr_backend_errmsg(be));
        return -1;
    }
    return 0;
}

typedef struct cmp3 {
    cmp_result d;                 /* depth: samples = pixels */
    size_t n_off1, n_big;         /* normal/shade bytes off by 1, pixels off by more */
    size_t filled;
} cmp3;

static cmp3 compare_3d(const mpr_tape *t, const mpr_view *v, const img3 *a, const img3 *b) {
    cmp3 r;
    memset(&r, 0, sizeof r);
    mpr__xform xf;
    xform_of(v, &xf);
    size_t sp = mpr_pixel_size(a->shaded.format);
    for (uint32_t row = 0; row < v->height; row++)
        for (uint32_t i = 0; i < v->width; i++) {
            uint16_t da = ((const uint16_t *)((const uint8_t *)a->depth.data +
                                              row * a->depth.stride))[i];
            uint16_t db = ((const uint16_t *)((const uint8_t *)b->depth.data +
                                              row * b->depth.stride))[i];
            r.d.samples++;
            if (da) r.filled++;
            if (da != db) {
                /* The nearer of the two: one backend calls it filled, the
                 * other does not. */
                uint16_t top = da > db ? da : db;
                r.d.differ++;
                float f = fabsf(f_at(t, &xf, i, v->height - 1 - row, (long)top - 1));
                if (!(f <= MPR_TEST_F_TOL) &&
                    !(lenient && sign_undecided(t, &xf, i, v->height - 1 - row, (long)top - 1)))
                    r.d.bad++;
                if (f > r.d.max_f || f != f) r.d.max_f = f;
                continue;
            }
            const uint8_t *na = (const uint8_t *)a->normals.data + row * a->normals.stride + 3 * i;
            const uint8_t *nb = (const uint8_t *)b->normals.data + row * b->normals.stride + 3 * i;
            const uint8_t *sa = (const uint8_t *)a->shaded.data + row * a->shaded.stride + sp * i;
            const uint8_t *sb = (const uint8_t *)b->shaded.data + row * b->shaded.stride + sp * i;
            int worst = 0;
            for (int c = 0; c < 3; c++) {
                int dn = abs((int)na[c] - (int)nb[c]);
                worst = dn > worst ? dn : worst;
            }
            for (size_t c = 0; c < sp; c++) {
                int ds = abs((int)sa[c] - (int)sb[c]);
                worst = ds > worst ? ds : worst;
            }
            if (worst == 1) r.n_off1++;
            if (worst > 1) r.n_big++;
        }
    return r;
}

static void check_3d(const char *name, const mpr_tape *t, const mpr_view *v,
                     mpr_pixel_format shade_fmt) {
    img3 a, b;
    memset(&a, 0, sizeof a);
    memset(&b, 0, sizeof b);
    if (!t || render3(cpu, t, v, 0, shade_fmt, NULL, &a) ||
        render3(ocl, t, v, 0, shade_fmt, NULL, &b)) {
        ok(0, "3D %s %ux%ux%u: renders", name, v->width, v->height, v->depth);
    } else {
        cmp3 r = compare_3d(t, v, &a, &b);
        int good = r.d.bad == 0 && r.d.differ * 1000 <= r.d.samples + 1000 &&
                   r.n_big * 200 <= r.filled + 200;
        if (!ok(good, "3D %s %ux%ux%u%s: depth = CPU but at |f| <= %g; normals/shading within 1",
                name, v->width, v->height, v->depth, v->matrix[3][2] != 0 ? " persp" : "",
                (double)MPR_TEST_F_TOL) ||
            r.d.differ || r.n_off1 || r.n_big)
            diag("  depth: %zu of %zu pixels differ (max |f| %g, %zu beyond); normals/shade: "
                 "%zu pixels off by 1, %zu by more (of %zu filled)", r.d.differ, r.d.samples,
                 (double)r.d.max_f, r.d.bad, r.n_off1, r.n_big, r.filled);
    }
    img3_release(&a);
    img3_release(&b);
}

/* ---- the cases ------------------------------------------------------- */

static const struct {
    const char *name, *sexp;
} op_cases[] = {
    {"neg", "(neg (- (+ (square x) (square y)) 0.4))"},
    {"abs", "(- (+ (abs x) (abs (* 1.3 y))) (- 0.8 (* 0.3 z)))"},
    {"square", "(- (+ (square (* 1.1 x)) (+ (square y) (square z))) 0.5)"},
    {"sqrt", "(- (sqrt (+ (square x) (+ (square y) (square z)))) 0.7)"},
    {"sqrt-nan", "(- (sqrt (- (* x y) 0.05)) (+ 0.2 (* 0.1 z)))"},
    {"sin", "(- (* (sin (* 6 x)) (sin (* 5 y))) (* 0.5 z))"},
    {"cos", "(+ (cos (* 7 x)) (- y (* 0.3 z)))"},
    {"tan", "(- (tan (* 2 x)) (+ (* 3 y) z))"},
    {"asin", "(- (asin (* 1.3 x)) (+ y (* 0.2 z)))"},
    {"acos", "(- (acos (* 1.2 y)) (+ 1.5 (+ x z)))"},
    {"atan", "(- (atan (* 3 x)) (* 2 (+ y z)))"},
    {"exp", "(- (exp (* 2 x)) (+ 1.5 (+ y z)))"},
    {"log", "(- (log (+ x 0.6)) (* 2 (- y z)))"},
    {"add-sub", "(- (+ x (* 0.5 y)) (- 0.2 z))"},
    {"mul", "(- (* (* x y) 4) (+ 0.1 z))"},
    {"div", "(- (/ x (- y 0.1)) (+ 0.5 z))"},
    {"min-max", "(min (max (- (abs x) 0.6) (- (abs y) 0.6)) (- (sqrt (+ (square (- x 0.5)) "
                "(+ (square (- y 0.5)) (square z)))) 0.3))"},
    {"atan2", "(- (atan2 y x) (+ 1 z))"},
    {"pow", "(- (pow (+ (square x) 0.1) (+ y 1.5)) (+ 0.3 (* 0.2 z)))"},
    {"pow-int", "(- (pow x 3) (- y (* 0.2 z)))"},
    {"mod", "(- (mod (* 3 x) 0.7) (+ 0.3 (* 0.2 (+ y z))))"},
    {"mod-neg", "(- (mod x -0.45) (* 0.3 (- y z)))"},
    {"x-only", "x"},
};

static void ops(void) {
    mpr_view v2, v2r, v3;
    mpr_view_init(&v2, 97, 61, 0);
    /* A rotated, scaled 2D view: the non-identity sampling path. */
    mpr_view_init(&v2r, 70, 83, 0);
    v2r.matrix[0][0] = 0.8; v2r.matrix[0][1] = -0.6;
    v2r.matrix[1][0] = 0.6; v2r.matrix[1][1] = 0.8;
    v2r.matrix[0][3] = 0.05;
    mpr_view_init(&v3, 45, 38, 29);
    mpr_view_perspective(&v3, 0.3);
    for (size_t i = 0; i < sizeof op_cases / sizeof op_cases[0]; i++) {
        mpr_tape *t = compile_sexp(op_cases[i].sexp);
        check_2d(op_cases[i].name, t, &v2);
        if (i % 3 == 0) check_2d(op_cases[i].name, t, &v2r);
        check_3d(op_cases[i].name, t, &v3, (i & 1) ? MPR_PIXEL_RGB8 : MPR_PIXEL_GRAY8);
        mpr_tape_free(t);
    }
    /* Constant results: every sample the same (NaN is outside). */
    const float consts[3] = {-1.0f, 1.0f, NAN};
    const char *cname[3] = {"const -1", "const 1", "const NaN"};
    for (int i = 0; i < 3; i++) {
        mpr_tape *t = compile_tree(mpr_tree_const(consts[i]));
        check_2d(cname[i], t, &v2);
        check_3d(cname[i], t, &v3, MPR_PIXEL_GRAY8);
        mpr_tape_free(t);
    }
}

/* Random expressions over every op with wild constants (0, +-tiny,
 * +-huge, +-Inf, NaN): the NaN and infinity rules on the device. */
static void random_exprs(void) {
    rx_rng rng = {0x9e3779b97f4a7c15ull};
    mpr_view v2, v3;
    mpr_view_init(&v2, 33, 29, 0);
    mpr_view_init(&v3, 21, 17, 19);
    mpr_view_perspective(&v3, 0.3);
    v3.lower[0] = -2; v3.upper[0] = 2;
    size_t n = 0, differ = 0, bad2 = 0, bad3 = 0, nbig = 0, filled = 0;
    lenient = 1;
    for (int i = 0; i < 40; i++) {
        mpr_tape *t = compile_tree(rx_tree(&rng, 5, 1));
        if (!t) continue;
        n++;
        mpr_image a = {0}, b = {0};
        if (render2(cpu, t, &v2, 0, NULL, &a) || render2(ocl, t, &v2, 0, NULL, &b)) {
            bad2++;
        } else {
            cmp_result r = compare_2d(t, &v2, &a, &b);
            differ += r.differ;
            bad2 += r.bad;
        }
        mpr_image_release(&a);
        mpr_image_release(&b);
        img3 c, d;
        memset(&c, 0, sizeof c);
        memset(&d, 0, sizeof d);
        if (render3(cpu, t, &v3, 0, MPR_PIXEL_GRAY8, NULL, &c) ||
            render3(ocl, t, &v3, 0, MPR_PIXEL_GRAY8, NULL, &d)) {
            bad3++;
        } else {
            cmp3 r = compare_3d(t, &v3, &c, &d);
            differ += r.d.differ;
            bad3 += r.d.bad;
            nbig += r.n_big;
            filled += r.filled;
        }
        img3_release(&c);
        img3_release(&d);
        mpr_tape_free(t);
    }
    lenient = 0;
    ok(n >= 30 && bad2 == 0 && bad3 == 0,
       "%zu random expressions: OpenCL = CPU but where the sign is within rounding", n);
    diag("  %zu samples differ; %zu of %zu filled pixels have normals/shading off by more "
         "than 1", differ, nbig, filled);
}

static mpr_tape *load_model(const char *name) {
    const char *dir = tap_models_dir();
    char path[4096];
    snprintf(path, sizeof path, "%s/%s.vm", dir, name);
    mpr_tree *tr = NULL;
    if (mpr_tree_load(path, MPR_FORMAT_AUTO, 0, &tr) != MPR_OK) {
        diag("cannot load %s: %s", path, mpr_errmsg());
        return NULL;
    }
    return compile_tree(tr);
}

static void models(void) {
    if (!tap_models_dir()) { tap_skip(8, "MPR_MODELS not set (no ../shared/models)"); return; }
    static const struct { const char *name; uint32_t w, h, d; double persp; } m2[] = {
        {"text", 128, 128, 0, 0}, {"gears-2d", 131, 97, 0, 0},
    }, m3[] = {
        {"architecture", 96, 96, 96, 0.3}, {"gears-3d", 80, 67, 72, 0.3},
        {"bear", 64, 64, 64, 0.3}, {"hello-world", 96, 80, 64, 0},
    };
    for (size_t i = 0; i < sizeof m2 / sizeof m2[0]; i++) {
        mpr_tape *t = load_model(m2[i].name);
        mpr_view v;
        mpr_view_init(&v, m2[i].w, m2[i].h, 0);
        check_2d(m2[i].name, t, &v);
        mpr_tape_free(t);
    }
    for (size_t i = 0; i < sizeof m3 / sizeof m3[0]; i++) {
        mpr_tape *t = load_model(m3[i].name);
        mpr_view v;
        mpr_view_init(&v, m3[i].w, m3[i].h, m3[i].d);
        mpr_view_perspective(&v, m3[i].persp);
        check_3d(m3[i].name, t, &v, (i & 1) ? MPR_PIXEL_RGB8 : MPR_PIXEL_GRAY8);
        mpr_tape_free(t);
    }
    /* Brute force on the same device must give the very same bytes. */
    {
        mpr_tape *t = load_model("gears-2d");
        mpr_view v;
        mpr_view_init(&v, 100, 100, 0);
        mpr_image a = {0}, b = {0};
        int same = t && !render2(ocl, t, &v, 0, NULL, &a) && !render2(ocl, t, &v, 1, NULL, &b) &&
                   memcmp(a.data, b.data, (size_t)a.stride * a.height) == 0;
        ok(same, "2D gears-2d: OpenCL hierarchy = OpenCL brute force, byte for byte");
        mpr_image_release(&a);
        mpr_image_release(&b);
        mpr_tape_free(t);
    }
    {
        mpr_tape *t = load_model("architecture");
        mpr_view v;
        mpr_view_init(&v, 64, 48, 56);
        mpr_view_perspective(&v, 0.3);
        img3 a, b;
        memset(&a, 0, sizeof a);
        memset(&b, 0, sizeof b);
        int same = t && !render3(ocl, t, &v, 0, MPR_PIXEL_RGB8, NULL, &a) &&
                   !render3(ocl, t, &v, 1, MPR_PIXEL_RGB8, NULL, &b) &&
                   !memcmp(a.depth.data, b.depth.data, a.depth.stride * a.depth.height) &&
                   !memcmp(a.normals.data, b.normals.data, a.normals.stride * a.normals.height) &&
                   !memcmp(a.shaded.data, b.shaded.data, a.shaded.stride * a.shaded.height);
        ok(same, "3D architecture: OpenCL hierarchy = OpenCL brute force, byte for byte");
        img3_release(&a);
        img3_release(&b);
        mpr_tape_free(t);
    }
}

/* Odd and degenerate sizes, on an expression with every kind of tile. */
static void sizes(void) {
    mpr_tape *t = compile_sexp(op_cases[16].sexp);   /* min-max */
    static const uint32_t s2[][2] = {{1, 1}, {3, 200}, {65, 63}, {129, 1}};
    static const uint32_t s3[][3] = {{1, 1, 1}, {65, 3, 67}, {17, 70, 5}};
    for (size_t i = 0; i < sizeof s2 / sizeof s2[0]; i++) {
        mpr_view v;
        mpr_view_init(&v, s2[i][0], s2[i][1], 0);
        check_2d("min-max", t, &v);
    }
    for (size_t i = 0; i < sizeof s3 / sizeof s3[0]; i++) {
        mpr_view v;
        mpr_view_init(&v, s3[i][0], s3[i][1], s3[i][2]);
        check_3d("min-max", t, &v, MPR_PIXEL_RGB8);
    }
    /* Bounds other than [-1, 1], and outputs requested one at a time. */
    mpr_view v;
    mpr_view_init(&v, 50, 40, 30);
    v.lower[0] = -0.3; v.upper[0] = 1.7; v.lower[2] = -2; v.upper[2] = 0.5;
    check_3d("min-max shifted", t, &v, MPR_PIXEL_GRAY8);
    img3 full;
    memset(&full, 0, sizeof full);
    int good = !render3(ocl, t, &v, 0, MPR_PIXEL_GRAY8, NULL, &full);
    mpr_image d = {0}, n = {0}, s = {0};
    good = good && mpr_image_alloc(&d, 50, 40, MPR_PIXEL_GRAY16) == MPR_OK &&
           mpr_image_alloc(&n, 50, 40, MPR_PIXEL_RGB8) == MPR_OK &&
           mpr_image_alloc(&s, 50, 40, MPR_PIXEL_GRAY8) == MPR_OK &&
           mpr_render_3d(ocl, t, &v, NULL, &d, NULL, NULL) == MPR_OK &&
           mpr_render_3d(ocl, t, &v, NULL, NULL, &n, NULL) == MPR_OK &&
           mpr_render_3d(ocl, t, &v, NULL, NULL, NULL, &s) == MPR_OK &&
           !memcmp(d.data, full.depth.data, d.stride * d.height) &&
           !memcmp(n.data, full.normals.data, n.stride * n.height) &&
           !memcmp(s.data, full.shaded.data, s.stride * s.height);
    ok(good, "3D outputs one at a time = all at once");
    mpr_image_release(&d);
    mpr_image_release(&n);
    mpr_image_release(&s);
    img3_release(&full);
    mpr_tape_free(t);
}

/* Tiles that cannot get pool space keep their parent's tape. */
static void pool(void) {
    mpr_tape *t = compile_sexp(op_cases[16].sexp);
    mpr_view v;
    mpr_view_init(&v, 128, 128, 0);
    mpr_stats s_big, s_small;
    memset(&s_big, 0, sizeof s_big);
    memset(&s_small, 0, sizeof s_small);
    mpr_image a = {0}, b = {0};
    int r1 = render2(ocl, t, &v, 0, &s_big, &a);
    mpr_backend_options one;
    mpr_backend_options_init(&one);
    one.pool_bytes = 16;            /* one clause */
    mpr_backend *tiny = NULL;
    mpr_status st = mpr_backend_new_with("opencl", &one, &tiny);
    int r2 = st == MPR_OK ? render2(tiny, t, &v, 0, &s_small, &b) : -1;
    ok(r1 == 0 && r2 == 0 && !memcmp(a.data, b.data, a.stride * a.height),
       "a one-clause pool: the same mask");
    ok(r2 == 0 && s_small.tape_sum[1] > s_big.tape_sum[1],
       "a one-clause pool: subtiles fell back to longer tapes (%.0f > %.0f clauses)",
       s_small.tape_sum[1], s_big.tape_sum[1]);
    /* The pool has grown for later renders: a second render shortens. */
    mpr_stats s_again;
    memset(&s_again, 0, sizeof s_again);
    mpr_image c = {0};
    int r3 = r2 == 0 ? render2(tiny, t, &v, 0, &s_again, &c) : -1;
    ok(r3 == 0 && !memcmp(a.data, c.data, a.stride * a.height) &&
       s_again.tape_sum[1] < s_small.tape_sum[1],
       "the pool grew: the next render shortens again (%.0f clauses)", s_again.tape_sum[1]);
    mpr_image_release(&a);
    mpr_image_release(&b);
    mpr_image_release(&c);
    mpr_backend_free(tiny);
    /* 3D, where filled tiles of every level also carry tapes for the
     * normals: a fresh one-clause pool must not change a byte. */
    tiny = NULL;
    st = mpr_backend_new_with("opencl", &one, &tiny);
    mpr_view v3;
    mpr_view_init(&v3, 70, 60, 66);
    mpr_view_perspective(&v3, 0.3);
    img3 m1, m2;
    memset(&m1, 0, sizeof m1);
    memset(&m2, 0, sizeof m2);
    int same = st == MPR_OK && !render3(ocl, t, &v3, 0, MPR_PIXEL_RGB8, NULL, &m1) &&
               !render3(tiny, t, &v3, 0, MPR_PIXEL_RGB8, NULL, &m2) &&
               !memcmp(m1.depth.data, m2.depth.data, m1.depth.stride * m1.depth.height) &&
               !memcmp(m1.normals.data, m2.normals.data, m1.normals.stride * m1.normals.height) &&
               !memcmp(m1.shaded.data, m2.shaded.data, m1.shaded.stride * m1.shaded.height);
    ok(same, "a one-clause pool in 3D: the same depth, normals and shading");
    img3_release(&m1);
    img3_release(&m2);
    mpr_backend_free(tiny);
    mpr_tape_free(t);
}

/* Two tapes in turn on one backend (each render re-uploads). */
static void switching(void) {
    mpr_tape *t1 = compile_sexp(op_cases[3].sexp), *t2 = compile_sexp(op_cases[5].sexp);
    mpr_view v;
    mpr_view_init(&v, 64, 64, 0);
    mpr_image a1 = {0}, a2 = {0}, b1 = {0}, b2 = {0};
    int good = !render2(cpu, t1, &v, 0, NULL, &a1) && !render2(cpu, t2, &v, 0, NULL, &a2) &&
               !render2(ocl, t1, &v, 0, NULL, &b1) && !render2(ocl, t2, &v, 0, NULL, &b2);
    cmp_result r1 = compare_2d(t1, &v, &a1, &b1), r2 = compare_2d(t2, &v, &a2, &b2);
    mpr_image_release(&b1);
    good = good && !render2(ocl, t1, &v, 0, NULL, &b1);
    cmp_result r3 = compare_2d(t1, &v, &a1, &b1);
    ok(good && !r1.bad && !r2.bad && !r3.bad && memcmp(a1.data, a2.data, 64 * 64),
       "switching tapes on one backend");
    mpr_image_release(&a1); mpr_image_release(&a2);
    mpr_image_release(&b1); mpr_image_release(&b2);
    mpr_tape_free(t1);
    mpr_tape_free(t2);
}

static void stats(void) {
    mpr_tape *t = compile_sexp(op_cases[16].sexp);
    mpr_view v;
    mpr_view_init(&v, 130, 70, 0);
    mpr_stats s;
    memset(&s, 0xff, sizeof s);
    mpr_image img = {0};
    int r = render2(ocl, t, &v, 0, &s, &img);
    ok(r == 0 && s.levels == 2 && s.tile_size[0] == 64 && s.tile_size[1] == 8 &&
       s.tiles[0] == 3 * 2 && s.tiles[0] == s.filled[0] + s.empty[0] + s.ambiguous[0] &&
       s.tiles[1] == s.filled[1] + s.empty[1] + s.ambiguous[1] &&
       s.tiles[1] <= 64 * s.ambiguous[0] && s.tiles[1] > 0 && s.points <= 64 * s.ambiguous[1] &&
       s.points > 0 && s.root_clauses == mpr_tape_clause_count(t) && s.samples == 130 * 70 &&
       s.tape_sum[0] == (double)s.tiles[0] * s.root_clauses &&
       s.interval_clauses == s.tape_sum[0] + s.tape_sum[1] && s.culled[0] == 0 &&
       s.point_clauses <= (double)s.points * s.root_clauses,
       "2D statistics are consistent");
    ok(r == 0 && s.device_ms > 0.0 && s.device_ms < 1e6, "device time is reported (%.3f ms)",
       s.device_ms);
    mpr_image_release(&img);
    mpr_view v3;
    mpr_view_init(&v3, 70, 70, 70);
    img3 m;
    r = render3(ocl, t, &v3, 0, MPR_PIXEL_GRAY8, &s, &m);
    ok(r == 0 && s.levels == 3 && s.tile_size[2] == 4 && s.tiles[0] + s.culled[0] == 8 &&
       s.tiles[0] == s.filled[0] + s.empty[0] + s.ambiguous[0] &&
       s.tiles[1] + s.culled[1] <= 64 * s.ambiguous[0] &&
       s.tiles[2] + s.culled[2] <= 64 * s.ambiguous[1] && s.tiles[2] > 0 &&
       s.points <= 64 * s.ambiguous[2] && s.points > 0 && s.samples == 70 * 70 * 70,
       "3D statistics are consistent");
    img3_release(&m);
    mpr_render_params p;
    mpr_render_params_init(&p);
    p.brute = 1;
    p.stats = &s;
    mpr_image_alloc(&img, 130, 70, MPR_PIXEL_GRAY8);
    r = mpr_render_2d(ocl, t, &v, &p, &img) == MPR_OK;
    ok(r && s.points == 130 * 70 && s.tiles[0] == 0 &&
       s.point_clauses == (double)s.points * s.root_clauses,
       "brute force: every pixel runs the whole tape");
    p.brute = 0;
    p.precision = MPR_PRECISION_F64;
    {
        /* f64 renders like the CPU's f64 (+ - * / sqrt are correctly
         * rounded in double on both; library functions may differ by an
         * ulp of double, far below any sample's |f| here). */
        mpr_image ref;
        mpr_image_alloc(&ref, 130, 70, MPR_PIXEL_GRAY8);
        p.stats = NULL;
        int r1 = mpr_render_2d(ocl, t, &v, &p, &img) == MPR_OK;
        int r2 = mpr_render_2d(cpu, t, &v, &p, &ref) == MPR_OK;
        size_t nd = 0;
        for (size_t q = 0; q < (size_t)130 * 70; q++) nd += ((uint8_t *)img.data)[q] != ((uint8_t *)ref.data)[q];
        ok(r1 && r2 && nd == 0, "f64 renders as the CPU's f64 (%zu pixels differ)", nd);
        mpr_image_release(&ref);
    }
    p.precision = MPR_PRECISION_FAST;
    mpr_image img2 = {0};
    mpr_image_alloc(&img2, 130, 70, MPR_PIXEL_GRAY8);
    r = mpr_render_2d(ocl, t, &v, &p, &img2) == MPR_OK && mpr_render_2d(cpu, t, &v, &p, &img) == MPR_OK;
    cmp_result c = compare_2d(t, &v, &img, &img2);
    ok(r && c.bad == 0, "fast precision renders like the CPU's (%zu pixels differ)", c.differ);
    mpr_image_release(&img);
    mpr_image_release(&img2);
    mpr_tape_free(t);
}

static void devices(void) {
    mpr_backend *be = NULL;
    is_int(mpr_backend_new("opencl", 9999, &be), MPR_ERR_NOBACKEND, "device 9999 does not exist");
    ok(be == NULL && strstr(mpr_errmsg(), "does not exist") != NULL, "  and says so: %s",
       mpr_errmsg());
    mpr_backend_options o;
    mpr_backend_options_init(&o);
    o.device = -7;
    is_int(mpr_backend_new_with("opencl", &o, &be), MPR_ERR_INVALID, "a device index below -1 is refused");
    o.device = 0;
    mpr_status st = mpr_backend_new_with("opencl", &o, &be);
    is_int(st, MPR_OK, "options.device = 0 selects device 0");
    mpr_backend *be0 = NULL;
    if (st == MPR_OK && mpr_backend_new("opencl", 0, &be0) == MPR_OK)
        ok(strcmp(mpr_backend_device(be), mpr_backend_device(be0)) == 0,
           "  the same device as index 0");
    else
        ok(0, "  the same device as index 0");
    mpr_backend_free(be);
    mpr_backend_free(be0);
    /* A program that does not compile: the driver's log is in the message. */
    be = NULL;
    mpr_backend_options_init(&o);
    o.compiler_options = "-Dget_local_id=no_such_function";
    st = mpr_backend_new_with("opencl", &o, &be);
    is_int(st, MPR_ERR_DEVICE, "a build failure is a device error");
    ok(be == NULL && strstr(mpr_errmsg(), "CL_BUILD_PROGRAM_FAILURE") &&
       strstr(mpr_errmsg(), "no_such_function"), "  with the compiler log in the message");
    diag("  %.200s", mpr_errmsg());
}

int main(void) {
    tap_plan(0);
    mpr_status st = mpr_backend_new("opencl", -1, &ocl);
    if (st == MPR_ERR_NOBACKEND || st == MPR_ERR_UNSUPPORTED) {
        char why[1200];
        snprintf(why, sizeof why, "no usable OpenCL device: %s", mpr_errmsg());
        tap_skip_all(why);
    }
    if (!ok(st == MPR_OK, "OpenCL backend created")) {
        diag("%s: %s", mpr_status_name(st), mpr_errmsg());
        return tap_done();
    }
    diag("device: %s", mpr_backend_device(ocl));
    if (mpr_backend_new("cpu", 0, &cpu) != MPR_OK) {
        ok(0, "CPU backend created");
        return tap_done();
    }
    ops();
    random_exprs();
    sizes();
    models();
    pool();
    switching();
    stats();
    devices();
    mpr_backend_free(ocl);
    mpr_backend_free(cpu);
    return tap_done();
}
