/*
 * test-backends - every backend of the build against the CPU brute force.
 *
 * Every backend in mpr_backend_list() is opened (one that cannot start,
 * such as CUDA without a GPU, reports one TAP SKIP) and, for every
 * precision its capabilities offer, renders each group of scenes below;
 * the images are judged against the CPU backend's brute force at the same
 * precision by the one rule of tests/render-check.h (differing samples only
 * where |f| is within rounding of zero; normals within a byte but at
 * creases). One TAP line per group, backend and precision gives the counts.
 *
 * The groups:
 *  - every op of the opcode table, found through mpr_op_arity and the tree
 *    constructors over 0 .. MPR_OP__MAX, so that a new op is tested without
 *    an edit here: op(L1[, L2]) on linear arguments and on wider quadratic
 *    ones, its level set moved through the view, in a union with a disc (a
 *    min to shorten), 2D and 3D; brute force on the backend too. Ops the
 *    trees refuse (kind TAPE: copy) are written by tape shortening, which
 *    every min/max here exercises;
 *  - constant results, and domain edges (division by ranges holding 0,
 *    sqrt / log / asin / acos outside their domains, exp overflow, pow of
 *    negative bases, atan2's cut, mod by 0, tan's poles, huge sin arguments,
 *    NaN and Inf constants, the steps of floor / ceil / round / compare,
 *    and / or / not / nanfill deciding, nth-root's odd, even and negative
 *    indices);
 *  - odd and degenerate sizes (1x1, 1x1x1, sizes around the 64 / 8 / 16 / 4
 *    tile edges), bounds away from [-1, 1], perspective, shear and rotation;
 *  - free variables (at their defaults and bound with mpr_tape_bind) and
 *    double constants;
 *  - random expressions over every op with wild constants;
 *  - the shared models (MPR_MODELS), 2D and 3D;
 * and per backend: outputs requested one at a time equal all at once,
 * statistics are consistent, a tape switch re-uploads, 1-bit masks hold
 * the GRAY8 masks' pixels.
 */
#include "mpr.h"
#include "randexpr.h"
#include "render-check.h"
#include "tap.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MAX_BACKENDS 8
#define NPREC 3

static const char *const prec_name[NPREC] = {"sound", "fast", "f64"};

typedef struct backend {
    const char *name;
    mpr_backend *be;
    mpr_backend_caps caps;
} backend;

static mpr_backend *cpu;
static backend backends[MAX_BACKENDS];
static int nbackends;

/* ---- groups: scenes judged together, one TAP line per backend and mode - */

#define MAX_SCENES 96
#define G_BRUTE 1          /* also compare the backend's own brute force */

static struct {
    const char *name;
    rc_scene scenes[MAX_SCENES];
    int flags[MAX_SCENES];
    int n;
} group;

static void group_begin(const char *name) {
    group.name = name;
    group.n = 0;
}

static void group_add(const char *name, const mpr_tape *t, const mpr_view *v, int dims, int flags) {
    if (!t) { ok(0, "%s: %s compiles", group.name, name); return; }
    if (group.n == MAX_SCENES) { ok(0, "%s: too many scenes", group.name); return; }
    rc_scene *s = &group.scenes[group.n];
    s->name = name;
    s->tape = t;
    s->view = *v;
    s->dims = dims;
    s->shade = (group.n & 1) ? MPR_PIXEL_RGB8 : MPR_PIXEL_GRAY8;
    group.flags[group.n++] = flags;
}

/* Renders every scene of the group on every backend in every precision it
 * offers, against the CPU brute force (one reference per scene and
 * precision: brute force evaluates points only, so the sound and fast
 * references are the same render). */
static void group_end(void) {
    rc_result res[MAX_BACKENDS][NPREC][2];
    memset(res, 0, sizeof res);
    for (int s = 0; s < group.n; s++) {
        const rc_scene *sc = &group.scenes[s];
        rc_images ref[2];
        mpr_status rs[2];
        rs[0] = rc_reference(cpu, sc, MPR_PRECISION_SOUND, &ref[0]);
        rs[1] = rc_reference(cpu, sc, MPR_PRECISION_F64, &ref[1]);
        for (int b = 0; b < nbackends; b++) {
            backend *B = &backends[b];
            if (!(B->caps.features & (sc->dims == 3 ? MPR_CAP_3D : MPR_CAP_2D))) continue;
            for (int p = 0; p < NPREC; p++) {
                if (!(B->caps.precisions & (1u << p))) continue;
                for (int brute = 0; brute < 2; brute++) {
                    /* The CPU's own brute force is the reference. */
                    if (brute && (!(group.flags[s] & G_BRUTE) || B->be == cpu)) continue;
                    rc_result *r = &res[b][p][brute];
                    const rc_images *rf = &ref[p == MPR_PRECISION_F64];
                    if (rs[p == MPR_PRECISION_F64] != MPR_OK) {
                        r->failed++;
                        diag("  %s: the reference failed: %s", sc->name, mpr_backend_errmsg(cpu));
                        continue;
                    }
                    mpr_render_params prm;
                    mpr_render_params_init(&prm);
                    prm.precision = (mpr_precision)p;
                    prm.brute = brute;
                    rc_images got;
                    mpr_status st = rc_render(B->be, sc, &prm, &got);
                    if (st != MPR_OK) {
                        r->failed++;
                        diag("  %s on %s: %s: %s", sc->name, B->name, mpr_status_name(st),
                             mpr_backend_errmsg(B->be));
                    } else {
                        rc_compare(r, sc, rf, &got);
                    }
                    rc_release(&got);
                }
            }
        }
        rc_release(&ref[0]);
        rc_release(&ref[1]);
    }
    for (int b = 0; b < nbackends; b++)
        for (int p = 0; p < NPREC; p++)
            for (int brute = 0; brute < 2; brute++) {
                rc_result *r = &res[b][p][brute];
                if (!r->renders && !r->failed) continue;
                char what[256];
                snprintf(what, sizeof what, "%s, %s %s%s (%d scenes)", group.name, backends[b].name,
                         prec_name[p], brute ? " brute force" : "", group.n);
                rc_ok(r, what);
            }
}

/* ---- scene helpers ----------------------------------------------------- */

/* Tapes made for the groups live until the end (scenes borrow them). */
static mpr_tape *tapes[4096];
static int ntapes;

static const mpr_tape *keep(mpr_tape *t) {
    if (t && ntapes < (int)(sizeof tapes / sizeof *tapes)) tapes[ntapes++] = t;
    else if (t) { mpr_tape_free(t); t = NULL; }
    return t;
}

static const mpr_tape *tape_of(mpr_tree *t) { return keep(rc_compile(t)); }

static const mpr_tape *tape_sexp(const char *text) {
    mpr_tree *t = NULL;
    if (mpr_tree_parse(text, strlen(text), MPR_FORMAT_SEXP, 0, &t) != MPR_OK) {
        diag("cannot parse %s: %s", text, mpr_errmsg());
        return NULL;
    }
    return tape_of(t);
}

static mpr_tree *k(float v) { return mpr_tree_const(v); }

static mpr_tree *lin(float a, float b, float c, float d) {
    return mpr_tree_add(mpr_tree_add(mpr_tree_add(mpr_tree_mul(k(a), mpr_tree_x()), mpr_tree_mul(k(b), mpr_tree_y())),
                                     mpr_tree_mul(k(c), mpr_tree_z())),
                        k(d));
}

/* a x y + b z^2 + c x + d: a quadratic whose range over the view is wide
 * enough to reach domain edges, poles and several periods. */
static mpr_tree *quad(float a, float b, float c, float d) {
    return mpr_tree_add(mpr_tree_add(mpr_tree_mul(k(a), mpr_tree_mul(mpr_tree_x(), mpr_tree_y())),
                                     mpr_tree_mul(k(b), mpr_tree_square(mpr_tree_z()))),
                        mpr_tree_add(mpr_tree_mul(k(c), mpr_tree_x()), k(d)));
}

/* e - e(p) for the first of a few points p where e is finite: the zero set
 * of any op's expression passes through the view. Consumes e. */
static mpr_tree *through_view(mpr_tree *e) {
    static const float pts[][3] = {{0.1f, 0.05f, 0.02f}, {-0.3f, 0.4f, 0.1f}, {0.6f, -0.5f, -0.2f},
                                   {-0.7f, -0.6f, 0.3f}};
    if (!e) return NULL;
    mpr_tape *t = NULL;
    if (mpr_tape_compile(e, &t) != MPR_OK) { mpr_tree_unref(e); return NULL; }
    float c = 0.0f;
    for (size_t i = 0; i < sizeof pts / sizeof *pts; i++) {
        c = mpr_tape_eval(t, pts[i][0], pts[i][1], pts[i][2]);
        if (isfinite(c)) break;
        c = 0.0f;
    }
    mpr_tape_free(t);
    return mpr_tree_sub(e, k(c));
}

/* ---- the groups -------------------------------------------------------- */

static void ops(void) {
    mpr_view v2, v2r, v3, v3b;
    mpr_view_init(&v2, 97, 61, 0);
    /* A rotated, scaled and moved slice: the projective sample path in 2D. */
    mpr_view_init(&v2r, 70, 83, 0);
    v2r.matrix[0][0] = 0.8; v2r.matrix[0][1] = -0.6;
    v2r.matrix[1][0] = 0.6; v2r.matrix[1][1] = 0.8;
    v2r.matrix[0][3] = 0.05;
    mpr_view_init(&v3, 45, 38, 29);
    mpr_view_perspective(&v3, 0.3);
    mpr_view_init(&v3b, 40, 30, 20);
    mpr_view_perspective(&v3b, 0.3);
    int tested = 0;
    for (int op = 0; op < MPR_OP__MAX; op++) {
        int ar = mpr_op_arity(op);
        if (ar < 1) continue;
        mpr_tree *probe = ar == 1 ? mpr_tree_unary(op, mpr_tree_x()) : mpr_tree_binary(op, mpr_tree_x(), mpr_tree_y());
        if (!probe) {
            diag("op %s (%d): trees cannot hold it; tape shortening writes it", mpr_op_name(op), op);
            continue;
        }
        mpr_tree_unref(probe);
        tested++;
        mpr_tree *a = ar == 1 ? mpr_tree_unary(op, lin(1.9f, 0.8f, -0.6f, 0.1f))
                              : mpr_tree_binary(op, lin(1.9f, 0.8f, -0.6f, 0.1f), lin(-0.3f, 1.5f, -0.9f, 1.3f));
        mpr_tree *b = ar == 1 ? mpr_tree_unary(op, quad(4.0f, -2.5f, 1.5f, 0.2f))
                              : mpr_tree_binary(op, quad(4.0f, -2.5f, 1.5f, 0.2f), quad(-3.0f, 2.0f, 0.5f, -0.4f));
        const mpr_tape *ta = tape_of(mpr_tree_min(through_view(a), rc_disc(0.6f, -0.5f, 0.2f)));
        const mpr_tape *tb = tape_of(mpr_tree_min(through_view(b), rc_disc(-0.6f, 0.5f, 0.15f)));
        char name[96];
        snprintf(name, sizeof name, "op %s", mpr_op_name(op));
        group_begin(name);
        group_add("linear 2D", ta, &v2, 2, G_BRUTE);
        group_add("linear 3D", ta, &v3, 3, G_BRUTE);
        group_add("quadratic 2D rotated", tb, &v2r, 2, 0);
        group_add("quadratic 3D", tb, &v3b, 3, 0);
        group_end();
    }
    ok(tested >= 20, "%d ops of the opcode table tested", tested);
}

static void constants_and_edges(void) {
    static const char *const edges[] = {
        "(- (/ x (+ y (* 0.5 z))) 0.5)", "(- (/ x x) 0.5)",
        "(- (/ 1 (+ (square x) (+ (square y) (square z)))) 4)",
        "(+ (sqrt (+ x (* 0.5 z))) (- y 0.5))", "(- (sqrt (- (* x y) 0.05)) (+ 0.2 (* 0.1 z)))",
        "(+ (log x) (+ y (* 0.2 z)))", "(- (asin (* 2 x)) (+ y (* 0.2 z)))",
        "(- (acos (* 2 x)) (+ 1.5 (+ y z)))", "(- (exp (* 100 x)) (exp (* 100 (+ y (* 0.1 z)))))",
        "(- 1 (exp (* 100 (+ x z))))", "(- (pow x (+ y 1)) (+ 0.5 (* 0.3 z)))",
        "(- (pow x 3) (+ y (* 0.5 z)))", "(- (pow x -1) (* 4 (+ y z)))",
        "(- (atan2 y x) (+ 1 (* 2 z)))", "(- (mod x (+ y (* 0.1 z))) 0.2)", "(mod x 0)",
        "(+ (- (mod (* 10 x) 1) 0.5) (* 0.3 (+ y z)))", "(- (mod x -0.45) (* 0.3 (- y z)))",
        "(- (tan (* 10 x)) (* 3 (+ y z)))", "(- (sin (* 1e6 x)) (+ y z))", "(+ (* (+ x 0.25) inf) z)",
        "(- (/ (floor (* 4 x)) 4) (+ y (* 0.2 z)))", "(- (ceil (* 3 (+ x z))) (* 3 y))",
        "(- (round (* 2.5 y)) (* 3 (- x z)))", "(+ (compare x (* y y)) (* 0.6 (+ z 0.5)))",
        "(and (max x 0) (- (+ y (* 0.3 z)) 0.3))", "(or (min (+ x 0.25) 0) (+ y z))",
        "(- (+ (not (floor (* 2 x))) (* 0.2 z)) 0.5)", "(+ (nanfill (- (sqrt x) 0.5) (- y 0.4)) (* 0.1 z))",
        "(- (nth-root (+ x (* 0.1 z)) 3) (* 1.2 y))", "(- (nth-root x -3) (* 4 (+ y z)))",
        "(- (nth-root (+ x z) 2) (+ y 0.5))"};
    mpr_view v2, v3, v3p;
    mpr_view_init(&v2, 65, 65, 0);
    mpr_view_init(&v3, 33, 33, 33);
    mpr_view_init(&v3p, 33, 33, 33);
    mpr_view_perspective(&v3p, 0.3);
    group_begin("constant results");
    const float consts[] = {-1.0f, 1.0f, NAN, 0.0f};
    for (int i = 0; i < 4; i++) {
        const mpr_tape *t = tape_of(k(consts[i]));
        group_add("constant", t, &v2, 2, G_BRUTE);
        group_add("constant", t, &v3, 3, G_BRUTE);
    }
    const mpr_tape *tx = tape_of(mpr_tree_x());
    group_add("f = x", tx, &v2, 2, G_BRUTE);
    group_add("f = x", tx, &v3p, 3, G_BRUTE);
    group_end();
    group_begin("domain edges");
    for (size_t i = 0; i < sizeof edges / sizeof *edges; i++) {
        const mpr_tape *t = tape_sexp(edges[i]);
        group_add(edges[i], t, &v2, 2, 0);
        group_add(edges[i], t, i & 1 ? &v3p : &v3, 3, 0);
    }
    /* NaN constants (the S-expression reader refuses NaN numbers). */
    const mpr_tape *n1 = tape_of(mpr_tree_add(mpr_tree_x(), k(NAN)));
    const mpr_tape *n2 = tape_of(mpr_tree_min(k(NAN), mpr_tree_add(mpr_tree_x(), mpr_tree_mul(k(0.3f), mpr_tree_z()))));
    group_add("x + NaN", n1, &v2, 2, 0);
    group_add("x + NaN", n1, &v3, 3, 0);
    group_add("min(NaN, x + 0.3z)", n2, &v2, 2, 0);
    group_add("min(NaN, x + 0.3z)", n2, &v3p, 3, 0);
    group_end();
}

static void sizes_and_views(void) {
    const mpr_tape *mm = tape_sexp("(min (max (- (abs x) 0.6) (- (abs y) 0.6)) (- (sqrt (+ (square (- x 0.5)) "
                                   "(+ (square (- y 0.5)) (square z)))) 0.3))");
    const mpr_tape *two = tape_of(mpr_tree_min(rc_disc(0.2f, 0.1f, 0.5f), rc_disc(-0.5f, -0.4f, 0.3f)));
    static const uint32_t s2[][2] = {{1, 1}, {3, 200}, {65, 63}, {129, 1}, {1, 130}, {129, 2}, {513, 70}};
    static const uint32_t s3[][3] = {{1, 1, 1}, {65, 3, 67}, {17, 70, 5}, {2, 2, 130}, {97, 61, 45}};
    mpr_view v;
    group_begin("odd sizes");
    for (size_t i = 0; i < sizeof s2 / sizeof *s2; i++) {
        mpr_view_init(&v, s2[i][0], s2[i][1], 0);
        group_add("2D", mm, &v, 2, 0);
        group_add("2D two discs", two, &v, 2, 0);
    }
    for (size_t i = 0; i < sizeof s3 / sizeof *s3; i++) {
        mpr_view_init(&v, s3[i][0], s3[i][1], s3[i][2]);
        group_add("3D", mm, &v, 3, 0);
    }
    mpr_view_init(&v, 1000, 777, 0);
    group_add("2D two discs 1000x777", two, &v, 2, 0);
    group_end();

    group_begin("bounds and views");
    mpr_view_init(&v, 50, 40, 30);
    v.lower[0] = -0.3; v.upper[0] = 1.7; v.lower[2] = -2; v.upper[2] = 0.5;
    group_add("3D shifted bounds", mm, &v, 3, 0);
    const mpr_tape *far = tape_of(rc_disc(1000.0f, -2000.0f, 0.5f));
    mpr_view_init(&v, 257, 255, 0);
    v.lower[0] = 999; v.upper[0] = 1001; v.lower[1] = -2001; v.upper[1] = -1999;
    group_add("2D disc at (1000, -2000)", far, &v, 2, 0);
    mpr_view_init(&v, 256, 256, 0);
    mpr_view_perspective(&v, 0.3);
    v.matrix[0][1] = 0.2;
    group_add("2D sheared + perspective", two, &v, 2, 0);
    const mpr_tape *sph = tape_of(rc_ball(0.6f));
    mpr_view_init(&v, 97, 61, 45);
    group_add("3D ball", sph, &v, 3, 0);
    mpr_view_perspective(&v, 0.3);
    group_add("3D ball perspective", sph, &v, 3, 0);
    const mpr_tape *cone = tape_of(mpr_tree_sub(mpr_tree_sqrt(mpr_tree_add(mpr_tree_square(mpr_tree_x()),
                                                                          mpr_tree_square(mpr_tree_y()))),
                                                mpr_tree_sub(k(0.5f), mpr_tree_z())));
    mpr_view_init(&v, 64, 64, 64);
    group_add("3D cone", cone, &v, 3, 0);
    group_end();
}

/* Free variables (their values in the tape, changed by mpr_tape_bind
 * without compiling) and double constants (the f64 mode uses them as
 * written, the f32 modes rounded). */
static void variables_and_doubles(void) {
    mpr_view v2, v3;
    mpr_view_init(&v2, 97, 61, 0);
    mpr_view_init(&v3, 45, 38, 29);
    mpr_view_perspective(&v3, 0.3);
    group_begin("free variables and double constants");
    mpr_tree *r = mpr_tree_var_named("r", 0.5), *cx = mpr_tree_var_named("cx", -0.2);
    mpr_tree *t = mpr_tree_sub(mpr_tree_sqrt(mpr_tree_add(mpr_tree_add(mpr_tree_square(mpr_tree_sub(mpr_tree_x(), cx)),
                                                                       mpr_tree_square(mpr_tree_y())),
                                                          mpr_tree_square(mpr_tree_z()))),
                               r);
    mpr_tape *tape = rc_compile(t);
    const mpr_tape *defaults = keep(tape);
    group_add("variables at their defaults", defaults, &v2, 2, G_BRUTE);
    group_add("variables at their defaults", defaults, &v3, 3, G_BRUTE);
    mpr_tape *bound = NULL;
    double values[2] = {0.7, 0.15};
    if (tape && mpr_tape_bind(tape, values, 2, &bound) != MPR_OK) bound = NULL;
    const mpr_tape *b = keep(bound);
    group_add("variables bound", b, &v2, 2, G_BRUTE);
    group_add("variables bound", b, &v3, 3, G_BRUTE);
    /* 0.1 and 0.3 are not floats: the f64 mode sees the doubles. */
    const mpr_tape *d = tape_of(mpr_tree_sub(mpr_tree_add(mpr_tree_mul(mpr_tree_const_d(0.1), mpr_tree_x()),
                                                          mpr_tree_square(mpr_tree_sub(mpr_tree_y(), mpr_tree_const_d(0.3)))),
                                             mpr_tree_const_d(0.0123456789012345)));
    group_add("double constants", d, &v2, 2, G_BRUTE);
    group_add("double constants", d, &v3, 3, G_BRUTE);
    group_end();
}

static void random_exprs(void) {
    rx_rng rng = {0x9e3779b97f4a7c15ull};
    mpr_view v2, v3;
    mpr_view_init(&v2, 33, 29, 0);
    mpr_view_init(&v3, 21, 17, 19);
    mpr_view_perspective(&v3, 0.3);
    v3.lower[0] = -2; v3.upper[0] = 2;
    group_begin("random expressions");
    for (int i = 0; i < 30; i++) {
        const mpr_tape *t = tape_of(rx_tree(&rng, 5, 1));
        if (!t) continue;
        group_add("random", t, &v2, 2, 0);
        group_add("random", t, &v3, 3, 0);
    }
    group_end();
}

static void models(void) {
    static const struct { const char *file; uint32_t w, h, d; double persp, shear; } m[] = {
        {"text.vm", 333, 187, 0, 0, 0}, {"text.vm", 1, 1, 0, 0, 0}, {"gears-2d.vm", 256, 256, 0, 0, 0},
        {"gears-2d.vm", 100, 90, 0, 0.3, 0.2}, {"architecture.vm", 96, 96, 96, 0.3, 0},
        {"gears-3d.vm", 80, 67, 72, 0.3, 0}, {"bear.vm", 64, 64, 64, 0.3, 0},
        {"hello-world.vm", 96, 80, 64, 0, 0}, {"architecture.vm", 1, 1, 1, 0.3, 0}};
    if (!tap_models_dir()) { tap_skip(1, "models: MPR_MODELS not set (no ../shared/models)"); return; }
    group_begin("models");
    for (size_t i = 0; i < sizeof m / sizeof *m; i++) {
        const mpr_tape *t = keep(rc_model(m[i].file));
        mpr_view v;
        mpr_view_init(&v, m[i].w, m[i].h, m[i].d);
        mpr_view_perspective(&v, m[i].persp);
        v.matrix[0][1] = m[i].shear;
        if (m[i].d && m[i].persp == 0) { v.lower[2] = -1.5; v.upper[2] = 1.2; }
        group_add(m[i].file, t, &v, m[i].d ? 3 : 2, 0);
    }
    group_end();
}

/* ---- per backend ------------------------------------------------------- */

static int same_bytes(const mpr_image *a, const mpr_image *b) {
    size_t row = a->width * mpr_pixel_size(a->format);
    for (uint32_t r = 0; r < a->height; r++)
        if (memcmp((const uint8_t *)a->data + r * a->stride, (const uint8_t *)b->data + r * b->stride, row))
            return 0;
    return 1;
}

/* 3D outputs asked for one at a time equal those of one render. */
static void outputs_one_at_a_time(backend *B, const mpr_tape *t) {
    rc_scene sc = {"outputs", t, {0}, 3, MPR_PIXEL_RGB8};
    mpr_view_init(&sc.view, 50, 40, 30);
    rc_images all, one;
    mpr_status st = rc_render(B->be, &sc, NULL, &all);
    memset(&one, 0, sizeof one);
    int good = st == MPR_OK && rc_image(&one.depth, &sc.view, MPR_PIXEL_GRAY16) == MPR_OK &&
               rc_image(&one.normals, &sc.view, MPR_PIXEL_RGB8) == MPR_OK &&
               rc_image(&one.shaded, &sc.view, MPR_PIXEL_RGB8) == MPR_OK &&
               mpr_render_3d(B->be, t, &sc.view, NULL, &one.depth, NULL, NULL) == MPR_OK &&
               mpr_render_3d(B->be, t, &sc.view, NULL, NULL, &one.normals, NULL) == MPR_OK &&
               mpr_render_3d(B->be, t, &sc.view, NULL, NULL, NULL, &one.shaded) == MPR_OK &&
               same_bytes(&one.depth, &all.depth) && same_bytes(&one.normals, &all.normals) &&
               same_bytes(&one.shaded, &all.shaded);
    ok(good, "%s: 3D outputs one at a time = all at once", B->name);
    rc_release(&all);
    rc_release(&one);
}

/* Counters every backend fills the same way. */
static void stats(backend *B, const mpr_tape *t) {
    mpr_view v;
    mpr_view_init(&v, 130, 70, 0);
    mpr_stats s;
    memset(&s, 0xff, sizeof s);
    mpr_render_params p;
    mpr_render_params_init(&p);
    p.stats = &s;
    mpr_image img;
    mpr_image_alloc(&img, 130, 70, MPR_PIXEL_GRAY8);
    int r = mpr_render_2d(B->be, t, &v, &p, &img) == MPR_OK;
    if (r && s.levels == 1 && !strncmp(B->name, "cuda", 4)) {
        /* cuda's compiled leaves (auto, the default) drew it: the root
         * level, then every pixel of its ambiguous tiles as a point */
        const uint32_t e = s.tile_size[0];
        ok((e == 16 || e == 32 || e == 64) && s.tiles[0] == s.filled[0] + s.empty[0] + s.ambiguous[0] &&
               s.points == s.ambiguous[0] * e * e && s.root_clauses == mpr_tape_clause_count(t) &&
               s.samples == 130 * 70,
           "%s: 2D statistics are consistent (the compiled leaves drew it, %u^2 roots)", B->name, e);
    } else {
        ok(r && s.levels == 2 && s.tile_size[0] == 64 && s.tile_size[1] == 8 && s.tiles[0] == 3 * 2 &&
               s.tiles[0] == s.filled[0] + s.empty[0] + s.ambiguous[0] &&
               s.tiles[1] == s.filled[1] + s.empty[1] + s.ambiguous[1] && s.tiles[1] <= 64 * s.ambiguous[0] &&
               s.tiles[1] > 0 && s.points <= 64 * s.ambiguous[1] && s.points > 0 &&
               s.root_clauses == mpr_tape_clause_count(t) && s.samples == 130 * 70 &&
               s.tape_sum[0] == (double)s.tiles[0] * s.root_clauses &&
               s.interval_clauses == s.tape_sum[0] + s.tape_sum[1] && s.culled[0] == 0 &&
               s.point_clauses <= (double)s.points * s.root_clauses,
           "%s: 2D statistics are consistent", B->name);
    }
    mpr_image_release(&img);
    mpr_view_init(&v, 70, 70, 70);
    mpr_image d;
    mpr_image_alloc(&d, 70, 70, MPR_PIXEL_GRAY16);
    r = mpr_render_3d(B->be, t, &v, &p, &d, NULL, NULL) == MPR_OK;
    ok(r && s.levels == 3 && s.tile_size[2] == 4 && s.tiles[0] + s.culled[0] == 8 &&
           s.tiles[0] == s.filled[0] + s.empty[0] + s.ambiguous[0] &&
           s.tiles[1] + s.culled[1] <= 64 * s.ambiguous[0] && s.tiles[2] + s.culled[2] <= 64 * s.ambiguous[1] &&
           s.tiles[2] > 0 && s.points <= 64 * s.ambiguous[2] && s.points > 0 && s.samples == 70 * 70 * 70,
       "%s: 3D statistics are consistent", B->name);
    mpr_image_release(&d);
    p.brute = 1;
    mpr_view_init(&v, 130, 70, 0);
    mpr_image_alloc(&img, 130, 70, MPR_PIXEL_GRAY8);
    r = mpr_render_2d(B->be, t, &v, &p, &img) == MPR_OK;
    ok(r && s.points == 130 * 70 && s.tiles[0] == 0 && s.point_clauses == (double)s.points * s.root_clauses,
       "%s: 2D brute force runs the whole tape at every pixel", B->name);
    mpr_image_release(&img);
}

/* Two tapes in turn on one backend, then the first again. */
static void switching(backend *B, const mpr_tape *t1, const mpr_tape *t2) {
    rc_scene a = {"switch 1", t1, {0}, 2, MPR_PIXEL_GRAY8}, b = a;
    b.name = "switch 2";
    b.tape = t2;
    mpr_view_init(&a.view, 64, 64, 0);
    b.view = a.view;
    rc_result r;
    memset(&r, 0, sizeof r);
    rc_check(&r, cpu, B->be, &a, NULL);
    rc_check(&r, cpu, B->be, &b, NULL);
    rc_check(&r, cpu, B->be, &a, NULL);
    char what[128];
    snprintf(what, sizeof what, "%s: switching tapes", B->name);
    rc_ok(&r, what);
}

/* 1-bit masks (MPR_PIXEL_BIT1) hold the GRAY8 mask's pixels, with the
 * bits past the width 0 and the stride's padding untouched: sizes around
 * a byte and the tile edges, an off-centre view, and a shared model. */
static void bits(backend *B, const mpr_tape *t) {
    static const uint32_t sz[][2] = {{1, 1}, {9, 3}, {64, 64}, {203, 77}, {130, 129}};
    long bad = 0, failed = 0;
    for (size_t k = 0; k < sizeof sz / sizeof *sz; k++) {
        for (int off = 0; off < 2; off++) {
            mpr_view v;
            mpr_view_init(&v, sz[k][0], sz[k][1], 0);
            if (off) { v.lower[0] = -0.35; v.upper[0] = 0.9; v.lower[1] = -0.8; v.upper[1] = 0.1; }
            const long d = rc_bits_vs_gray(B->be, t, &v);
            if (d < 0) { failed++; diag("  %ux%u: %s", sz[k][0], sz[k][1], mpr_errmsg()); }
            else bad += d;
        }
    }
    mpr_tape *text = rc_model("text.vm");
    if (text) {
        mpr_view v;
        mpr_view_init(&v, 701, 333, 0);
        const long d = rc_bits_vs_gray(B->be, text, &v);
        if (d < 0) { failed++; diag("  text 701x333: %s", mpr_errmsg()); }
        else bad += d;
        mpr_tape_free(text);
    }
    ok(failed == 0 && bad == 0, "%s: 1-bit masks equal the GRAY8 ones: %ld renders failed, %ld pixels or padding bits wrong%s",
       B->name, failed, bad, text ? "" : " (text.vm missing: the small scenes only)");
    /* A frame kept on the device is GRAY8. */
    if (B->caps.features & MPR_CAP_DEVICE_FRAMES) {
        mpr_view v;
        mpr_view_init(&v, 16, 16, 0);
        mpr_image b;
        mpr_image_alloc(&b, 16, 16, MPR_PIXEL_BIT1);
        mpr_render_params p;
        mpr_render_params_init(&p);
        p.on_device = 1;
        ok(mpr_render_2d(B->be, t, &v, &p, &b) == MPR_ERR_UNSUPPORTED, "%s: an on_device render into a 1-bit mask is refused: %s",
           B->name, mpr_backend_errmsg(B->be));
        mpr_image_release(&b);
    }
}

static void per_backend(void) {
    const mpr_tape *mm = tape_sexp("(min (max (- (abs x) 0.6) (- (abs y) 0.6)) (- (sqrt (+ (square (- x 0.5)) "
                                   "(+ (square (- y 0.5)) (square z)))) 0.3))");
    const mpr_tape *s = tape_of(rc_ball(0.7f));
    for (int b = 0; b < nbackends; b++) {
        outputs_one_at_a_time(&backends[b], mm);
        stats(&backends[b], mm);
        switching(&backends[b], mm, s);
        bits(&backends[b], mm);
    }
}

int main(void) {
    tap_plan(0);
    if (mpr_backend_new("cpu", -1, &cpu) != MPR_OK) {
        ok(0, "the CPU backend: %s", mpr_errmsg());
        return tap_done();
    }
    const char *const *names = mpr_backend_list();
    for (int i = 0; names[i] && nbackends < MAX_BACKENDS; i++) {
        mpr_backend *be = NULL;
        if (!strcmp(names[i], "cpu")) {
            be = cpu;
        } else if (mpr_backend_new(names[i], -1, &be) != MPR_OK) {
            char why[1200];
            snprintf(why, sizeof why, "backend %s cannot start: %s", names[i], mpr_errmsg());
            tap_skip(1, why);
            continue;
        }
        backend *B = &backends[nbackends++];
        B->name = names[i];
        B->be = be;
        mpr_backend_capabilities(be, &B->caps);
        diag("%s: %s; precisions %#x, features %#x", names[i], mpr_backend_device(be), B->caps.precisions,
             B->caps.features);
    }
    ops();
    constants_and_edges();
    sizes_and_views();
    variables_and_doubles();
    random_exprs();
    models();
    per_backend();
    for (int b = 0; b < nbackends; b++)
        if (backends[b].be != cpu) mpr_backend_free(backends[b].be);
    mpr_backend_free(cpu);
    for (int i = 0; i < ntapes; i++) mpr_tape_free(tapes[i]);
    return tap_done();
}
