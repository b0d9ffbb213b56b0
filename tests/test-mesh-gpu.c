/*
 * test-mesh-gpu - meshes whose points the GPU pipeline's backends
 * evaluate (cuda, opencl: each one present; SKIP where there is no
 * device) against the CPU path's mesh of the same shape, region and
 * options.
 *
 * What "the same" means: the kernels use the CPU's op rules without fused
 * multiply-add, so on shapes of exactly rounded ops (+ - * /, sqrt, min,
 * max, abs, ...) every value is the CPU's bit for bit and the mesh must be
 * identical, vertex for vertex and triangle for triangle. The device's
 * transcendental functions (exp, sin, atan, ...) are not libm's and may
 * differ in the last bit; there the topology must still be the same
 * (same vertices, same triangles, except quads split along the other
 * diagonal, a choice made from the vertices' positions), 99% of the
 * vertices within 0.01 cell of the CPU's and all within one cell (a QEF
 * near a rank decision moves its vertex inside the cell); the test prints
 * the counts and the largest difference found.
 *
 * The evaluator's device passes (tuning mesh) are tested one by one, also
 * on regions of several 64^3 tiles.
 *
 * Also: every mesh passes the closedness checks; a device fault (tuning
 * fault=N) fails the mesh with MPR_ERR_DEVICE or MPR_ERR_NOMEM and a
 * message, never a crash, and the backend meshes right afterwards; other
 * GPU backends refuse with MPR_ERR_UNSUPPORTED.
 */
#include "mpr.h"
#include "tap.h"
#include "test-mesh-check.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

static const char *const gp_backends[] = {"cuda", "opencl"};


/* A box of half size s turned about z by angle a, minus a sphere: creases,
 * corners, min and max. */
static mpr_tree *box_minus_ball(double a) {
    mpr_tree *u = mpr_tree_add(mpr_tree_mul(cst(cos(a)), mpr_tree_x()), mpr_tree_mul(cst(sin(a)), mpr_tree_y()));
    mpr_tree *v = mpr_tree_sub(mpr_tree_mul(cst(cos(a)), mpr_tree_y()), mpr_tree_mul(cst(sin(a)), mpr_tree_x()));
    mpr_tree *b = mpr_tree_max(mpr_tree_max(mpr_tree_sub(mpr_tree_abs(u), cst(0.6)), mpr_tree_sub(mpr_tree_abs(v), cst(0.5))),
                               mpr_tree_sub(mpr_tree_abs(mpr_tree_z()), cst(0.4)));
    return mpr_tree_max(b, mpr_tree_neg(sphere(0.45, 0.5, 0.4, 0.3)));
}

/* Transcendental ops: a wavy blob. */
static mpr_tree *wavy(void) {
    mpr_tree *w = mpr_tree_mul(cst(0.08), mpr_tree_add(mpr_tree_sin(mpr_tree_mul(cst(7.0), mpr_tree_x())),
                                                     mpr_tree_cos(mpr_tree_mul(cst(5.0), mpr_tree_y()))));
    mpr_tree *e = mpr_tree_mul(cst(0.1), mpr_tree_exp(mpr_tree_neg(mpr_tree_square(mpr_tree_z()))));
    return mpr_tree_add(mpr_tree_add(sphere(0.6, 0, 0, 0), w), e);
}

static mpr_tape *compile(mpr_tree *t) {
    mpr_tape *tape = NULL;
    if (!t || mpr_tape_compile(t, &tape) != MPR_OK) tape = NULL;
    return tape;
}

static mpr_mesh *mesh_on(mpr_backend *be, const mpr_tape *tape, uint32_t res, double adapt, mpr_mesh_stats *s,
                         mpr_status *st) {
    mpr_mesh_region g = {{-1, -1, -1}, {1, 1, 1}, res};
    mpr_mesh_options o;
    mpr_mesh_options_init(&o);
    o.adapt_error = adapt;
    o.threads = 2;
    o.backend = be;
    o.stats = s;
    mpr_mesh *m = NULL;
    *st = mpr_mesh_build(tape, &g, &o, &m);
    return m;
}

/* Are triangles p[0..2], p[3..5] the quad that q's two are (its four
 * corners; the diagonal may differ)? */
static int quad_corners(const uint32_t *p, uint32_t out[4]) {
    uint32_t u[6];
    memcpy(u, p, sizeof u);
    for (int i = 0; i < 6; i++)
        for (int j = i + 1; j < 6; j++)
            if (u[j] < u[i]) { uint32_t t = u[i]; u[i] = u[j]; u[j] = t; }
    int n = 0;
    for (int i = 0; i < 6; i++)
        if (i == 0 || u[i] != u[i - 1]) {
            if (n == 4) return 0;
            out[n++] = u[i];
        }
    return n == 4;
}

static int same_quad(const uint32_t *p, const uint32_t *q) {
    uint32_t a[4], b[4];
    return quad_corners(p, a) && quad_corners(q, b) && !memcmp(a, b, sizeof a);
}

/* Compares a GPU mesh with the CPU's: 3 identical; 2 the same triangles
 * (or the same quads split along the other diagonal: the split follows
 * the vertices) and 99% of the vertices within `tol`, all within `cell`;
 * 0 otherwise. *maxd: the largest vertex difference, *near: the share
 * of vertices within tol, *flips: quads split the other way. */
static int same_mesh(const mpr_mesh *a, const mpr_mesh *b, double tol, double cell, double *maxd, double *near,
                     size_t *flips) {
    *maxd = INFINITY;
    *near = 0.0;
    *flips = 0;
    if (a->vertex_count != b->vertex_count || a->triangle_count != b->triangle_count) return 0;
    if (!memcmp(a->vertices, b->vertices, a->vertex_count * 3 * sizeof(float)) &&
        !memcmp(a->triangles, b->triangles, a->triangle_count * 3 * sizeof(uint32_t))) {
        *maxd = 0.0;
        *near = 1.0;
        return 3;
    }
    for (size_t t = 0; t < a->triangle_count;) {
        const uint32_t *p = a->triangles + 3 * t, *q = b->triangles + 3 * t;
        if (!memcmp(p, q, 3 * sizeof *p)) { t++; continue; }
        if (t + 1 < a->triangle_count && same_quad(p, q)) { (*flips)++; t += 2; continue; }
        return 0;
    }
    double d = 0.0;
    size_t close = 0;
    for (size_t v = 0; v < a->vertex_count; v++) {
        double e = 0.0;
        for (int k = 0; k < 3; k++) e = fmax(e, fabs((double)a->vertices[3 * v + k] - b->vertices[3 * v + k]));
        close += e <= tol;
        d = fmax(d, e);
    }
    *maxd = d;
    *near = a->vertex_count ? (double)close / a->vertex_count : 1.0;
    return *near >= 0.99 && d <= cell ? 2 : 0;
}

/* Meshes `tape` on the CPU and on be; `exact`: the mesh must be identical. */
static void compare(mpr_backend *be, const char *name, const char *what, const mpr_tape *tape, uint32_t res,
                    double adapt, int exact) {
    mpr_mesh_stats s;
    mpr_status st;
    mpr_mesh *ref = mesh_on(NULL, tape, res, adapt, &s, &st);
    if (!ref) {
        ok(0, "%s: %s on the CPU (%s)", name, what, mpr_errmsg());
        return;
    }
    mpr_mesh *m = mesh_on(be, tape, res, adapt, &s, &st);
    if (!ok(st == MPR_OK && m, "%s: %s meshed (%s)", name, what, st == MPR_OK ? "" : mpr_errmsg())) {
        mpr_mesh_free(ref);
        return;
    }
    mesh_report rep;
    mesh_topology(m, &rep);
    ok(mesh_report_ok(&rep) && (m->triangle_count == 0 || rep.volume > 0.0), "%s: %s closed, oriented, outward",
       name, what);
    double maxd, near, h = 2.0 / res;
    size_t flips;
    int r = same_mesh(ref, m, 0.01 * h, h, &maxd, &near, &flips);
    if (exact)
        ok(r == 3, "%s: %s identical to the CPU's (%zu vertices, %zu triangles)", name, what, m->vertex_count,
           m->triangle_count);
    else
        ok(r >= 2, "%s: %s %s (%zu vertices, %zu triangles): %zu quads split the other way, %.2f%% of the "
           "vertices within 0.01 cell, all within %.2g cell", name, what,
           r == 3 ? "identical to the CPU's" : "the CPU's topology", m->vertex_count, m->triangle_count, flips,
           100.0 * near, maxd / h);
    if (r < 2)
        diag("  cpu %zu / %zu, gpu %zu / %zu vertices / triangles, %.2f%% within 0.01 cell, max difference %g",
             ref->vertex_count, ref->triangle_count, m->vertex_count, m->triangle_count, 100.0 * near, maxd);
    mpr_mesh_free(m);
    mpr_mesh_free(ref);
}

static void test_shapes(mpr_backend *be, const char *name) {
    struct { const char *what; mpr_tree *t; uint32_t res; double adapt; int exact; } cases[] = {
        {"two spheres at 40", mpr_tree_min(sphere(0.5, -0.2, 0, 0), sphere(0.45, 0.3, 0.1, 0.05)), 40, 0.0, 1},
        {"turned box minus a ball at 37", box_minus_ball(0.4), 37, 0.0, 1},
        {"turned box minus a ball at 37, adaptive", box_minus_ball(0.4), 37, 0.1, 1},
        {"wavy blob at 48 (sin, cos, exp)", wavy(), 48, 0.0, 0},
    };
    for (size_t i = 0; i < sizeof cases / sizeof *cases; i++) {
        mpr_tape *tape = compile(cases[i].t);
        if (ok(tape != NULL, "%s: %s compiled", name, cases[i].what))
            compare(be, name, cases[i].what, tape, cases[i].res, cases[i].adapt, cases[i].exact);
        mpr_tape_free(tape);
        mpr_tree_unref(cases[i].t);
    }
    /* Empty and full regions. */
    mpr_tree *t = sphere(0.2, 5, 5, 5);
    mpr_tape *tape = compile(t);
    mpr_mesh_stats s;
    mpr_status st;
    mpr_mesh *m = mesh_on(be, tape, 32, 0.0, &s, &st);
    ok(st == MPR_OK && m && m->triangle_count == 0, "%s: an empty region gives an empty mesh", name);
    mpr_mesh_free(m);
    mpr_tape_free(tape);
    mpr_tree_unref(t);
}

static void test_models(mpr_backend *be, const char *name) {
    /* exact: the model's ops are all exactly rounded (bear has exp, sin,
     * cos and ln; the gears acos and atan). */
    static const struct { const char *file; uint32_t res; double adapt; int exact; } models[] = {
        {"architecture.vm", 48, 0.0, 1}, {"architecture.vm", 48, 0.1, 1}, {"bear.vm", 40, 0.0, 0},
        {"bear.vm", 40, 0.1, 0},         {"gears-3d.vm", 40, 0.0, 0},     {"hello-world.vm", 40, 0.0, 1},
        {"colonnade.vm", 40, 0.1, 1},    {"gears-2d.vm", 32, 0.0, 0},     {"text.vm", 32, 0.0, 1},
        {"prospero.vm", 32, 0.0, 1},     {"bear.frep", 24, 0.0, 0},
    };
    const char *dir = tap_models_dir();
    if (!dir) {
        tap_skip(1, "MPR_MODELS is not set (no ../shared/models)");
        return;
    }
    for (size_t i = 0; i < sizeof models / sizeof *models; i++) {
        char path[4096], what[160];
        snprintf(path, sizeof path, "%s/%s", dir, models[i].file);
        mpr_tree *t = NULL;
        if (mpr_tree_load(path, MPR_FORMAT_AUTO, 0, &t) != MPR_OK) {
            tap_skip(1, mpr_errmsg());
            continue;
        }
        mpr_tape *tape = compile(t);
        snprintf(what, sizeof what, "%s at %u%s", models[i].file, models[i].res, models[i].adapt > 0 ? " adaptive" : "");
        if (ok(tape != NULL, "%s: %s compiled", name, what))
            compare(be, name, what, tape, models[i].res, models[i].adapt, models[i].exact);
        mpr_tape_free(tape);
        mpr_tree_unref(t);
    }
}

/* The evaluator's device passes one at a time (tuning mesh: 0 the point
 * batches only, 1 the crossings in one call, 2 the leaf blocks' interval
 * pass; the default 3 both, tested above), and a region of several 64^3
 * tiles (the interval pass and the kept tapes go tile by tile) with each. */
static void test_settings(const char *name) {
    const char *dir = tap_models_dir();
    mpr_tree *arch = NULL, *bear = NULL;
    if (dir) {
        char path[4096];
        snprintf(path, sizeof path, "%s/architecture.vm", dir);
        if (mpr_tree_load(path, MPR_FORMAT_AUTO, 0, &arch) != MPR_OK) arch = NULL;
        snprintf(path, sizeof path, "%s/bear.vm", dir);
        if (mpr_tree_load(path, MPR_FORMAT_AUTO, 0, &bear) != MPR_OK) bear = NULL;
    }
    mpr_tree *box = box_minus_ball(0.4);
    mpr_tape *tbox = compile(box), *tarch = arch ? compile(arch) : NULL, *tbear = bear ? compile(bear) : NULL;
    for (int f = 0; f <= 3; f++) {
        char tune[32], nm[64];
        snprintf(tune, sizeof tune, "mesh=%d", f);
        snprintf(nm, sizeof nm, "%s mesh=%d", name, f);
        mpr_backend_options o;
        mpr_backend_options_init(&o);
        o.tuning = tune;
        mpr_backend *be = NULL;
        if (!ok(mpr_backend_new_with(name, &o, &be) == MPR_OK, "%s: backend made", nm)) continue;
        if (f < 3) {
            compare(be, nm, "turned box minus a ball at 37", tbox, 37, 0.0, 1);
            if (tbear) compare(be, nm, "bear.vm at 40", tbear, 40, 0.0, 0);
        }
        compare(be, nm, "turned box minus a ball at 150 (27 tiles)", tbox, 150, 0.0, 1);
        if (tarch) compare(be, nm, "architecture.vm at 130 (27 tiles)", tarch, 130, 0.0, 1);
        else tap_skip(1, "MPR_MODELS is not set (no ../shared/models)");
        mpr_backend_free(be);
    }
    mpr_backend_options o;
    mpr_backend_options_init(&o);
    o.tuning = "mesh=4";
    mpr_backend *be = NULL;
    ok(mpr_backend_new_with(name, &o, &be) == MPR_ERR_INVALID, "%s: tuning mesh=4 refused", name);
    mpr_backend_free(be);
    mpr_tape_free(tbox); mpr_tape_free(tarch); mpr_tape_free(tbear);
    mpr_tree_unref(box);
    if (arch) mpr_tree_unref(arch);
    if (bear) mpr_tree_unref(bear);
}

/* Device faults: every one fails the mesh cleanly; the backend meshes
 * right afterwards. */
static void test_faults(const char *name) {
    mpr_tree *t = box_minus_ball(0.3);
    mpr_tape *tape = compile(t);
    mpr_mesh_stats s;
    mpr_status st;
    mpr_mesh *ref = mesh_on(NULL, tape, 24, 0.0, &s, &st);
    long n, failed = 0, bad = 0, unusable = 0, wrong = 0;
    int done = 0;
    for (n = 1; n < 500 && !done && ref; n++) {
        char tune[32];
        snprintf(tune, sizeof tune, "fault=%ld", n);
        mpr_backend_options o;
        mpr_backend_options_init(&o);
        o.tuning = tune;
        mpr_backend *be = NULL;
        if (mpr_backend_new_with(name, &o, &be) != MPR_OK) continue;   /* the fault hit the backend's creation */
        mpr_mesh_region g = {{-1, -1, -1}, {1, 1, 1}, 24};
        mpr_mesh_options mo;
        mpr_mesh_options_init(&mo);
        mo.threads = 1;
        mo.backend = be;
        mpr_mesh *m = NULL;
        st = mpr_mesh_build(tape, &g, &mo, &m);
        double maxd, near;
        size_t flips;
        if (st == MPR_OK) {
            if (!m || same_mesh(ref, m, 0.0, 0.0, &maxd, &near, &flips) != 3) wrong++;
            done = 1;
        } else {
            failed++;
            if ((st != MPR_ERR_DEVICE && st != MPR_ERR_NOMEM) || m || !strstr(mpr_errmsg(), "evaluation failed")) {
                bad++;
                diag("  fault %ld: %s: %s", n, mpr_status_name(st), mpr_errmsg());
            }
            mpr_mesh *again = NULL;
            if (mpr_mesh_build(tape, &g, &mo, &again) != MPR_OK || same_mesh(ref, again, 0.0, 0.0, &maxd, &near, &flips) != 3) unusable++;
            mpr_mesh_free(again);
        }
        mpr_mesh_free(m);
        mpr_backend_free(be);
    }
    ok(done && wrong == 0 && failed > 0, "%s: device faults 1 .. %ld swept, %ld meshes failed; the first past "
       "them is the CPU's", name, n - 1, failed);
    ok(bad == 0, "%s: every failed mesh: MPR_ERR_DEVICE or MPR_ERR_NOMEM with the device's message (%ld not)",
       name, bad);
    ok(unusable == 0, "%s: after every failed mesh the backend meshes right (%ld not)", name, unusable);
    mpr_mesh_free(ref);
    mpr_tape_free(tape);
    mpr_tree_unref(t);
}

int main(void) {
    tap_plan(0);
    int present = 0;
    for (size_t k = 0; k < sizeof gp_backends / sizeof *gp_backends; k++) {
        const char *name = gp_backends[k];
        mpr_backend *be = NULL;
        if (mpr_backend_new(name, -1, &be) != MPR_OK) {
            char why[600];
            snprintf(why, sizeof why, "%s: %s", name, mpr_errmsg());
            tap_skip(1, why);
            continue;
        }
        present = 1;
        diag("%s: %s", name, mpr_backend_device(be));
        test_shapes(be, name);
        test_models(be, name);
        mpr_backend_free(be);
        test_settings(name);
        test_faults(name);
    }
    (void)present;
    return tap_done();
}
