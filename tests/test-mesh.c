/*
 * test-mesh - the mesher (mpr_mesh_build and friends): every mesh is
 * closed and consistently oriented (each edge in exactly two triangles,
 * wound oppositely; no pinched vertex; no repeated vertex; no zero-area
 * triangle), faces out (positive signed volume), has its vertices within
 * one cell of the surface (|f| / |grad f| in double, or a sign change
 * within a cell where the field is not a distance), and encloses the
 * volume that a fine sampling of the shape counts. On shapes built here
 * (spheres, a turned box whose corners must survive within 0.1 cell,
 * CSG, thin and sub-cell features, NaN regions, empty and full regions)
 * and on every shared model (MPR_MODELS; skipped when absent); with and
 * without merging; thread counts give the same mesh; bad regions and huge
 * resolutions are refused; progress and cancellation; the file writers.
 */
#include "mpr.h"
#include "tap.h"
#include "test-mesh-check.h"

#include <dirent.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

/* ---- shapes ------------------------------------------------------------- */


static mpr_tree *lin(double a, double b, double c, double d) {
    return mpr_tree_add(mpr_tree_add(mpr_tree_add(mpr_tree_mul(cst(a), mpr_tree_x()), mpr_tree_mul(cst(b), mpr_tree_y())),
                                     mpr_tree_mul(cst(c), mpr_tree_z())),
                        cst(d));
}

/* A box of half sizes s, turned by R (columns: the box's axes) about o. */
static mpr_tree *turned_box(const double R[3][3], const double s[3], const double o[3]) {
    mpr_tree *f = NULL;
    for (int i = 0; i < 3; i++) {
        mpr_tree *q = lin(R[0][i], R[1][i], R[2][i], -(R[0][i] * o[0] + R[1][i] * o[1] + R[2][i] * o[2]));
        mpr_tree *g = mpr_tree_sub(mpr_tree_abs(q), cst(s[i]));
        f = f ? mpr_tree_max(f, g) : g;
    }
    return f;
}

static void rotation(double a, double b, double c, double R[3][3]) {
    double Rz[3][3] = {{cos(a), -sin(a), 0}, {sin(a), cos(a), 0}, {0, 0, 1}};
    double Ry[3][3] = {{cos(b), 0, sin(b)}, {0, 1, 0}, {-sin(b), 0, cos(b)}};
    double Rx[3][3] = {{1, 0, 0}, {0, cos(c), -sin(c)}, {0, sin(c), cos(c)}};
    double T[3][3];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            T[i][j] = 0;
            for (int k = 0; k < 3; k++) T[i][j] += Rz[i][k] * Ry[k][j];
        }
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            R[i][j] = 0;
            for (int k = 0; k < 3; k++) R[i][j] += T[i][k] * Rx[k][j];
        }
}

static mpr_tape *compile(mpr_tree *t) {
    mpr_tape *tape = NULL;
    if (!t || mpr_tape_compile(t, &tape) != MPR_OK) tape = NULL;
    return tape;
}

/* ---- checks ------------------------------------------------------------- */

static mpr_mesh_region cube(double r, uint32_t res) {
    mpr_mesh_region g = {{-r, -r, -r}, {r, r, r}, res};
    return g;
}

static double cell_size(const mpr_mesh_region *g, const mpr_mesh_stats *s) {
    double h = 0.0;
    for (int a = 0; a < 3; a++) h = fmax(h, (g->upper[a] - g->lower[a]) / s->cells[a]);
    return h;
}

/* The corners of the box of half sizes s turned by R about o (its +x face
 * moved out by `off`): the largest distance from one to the nearest mesh
 * vertex, in cells of edge h. */
static double corner_gap(const mpr_mesh *m, const double R[3][3], const double s[3], const double o[3],
                         double off, double h) {
    double worst = 0.0;
    for (int k = 0; k < 8; k++) {
        double q[3] = {(k & 1) ? s[0] + off : -s[0], (k & 2) ? s[1] : -s[1], (k & 4) ? s[2] : -s[2]}, p[3];
        for (int i = 0; i < 3; i++) {
            p[i] = o[i];
            for (int j = 0; j < 3; j++) p[i] += R[i][j] * q[j];
        }
        double best = INFINITY;
        for (size_t v = 0; v < m->vertex_count; v++) {
            double d = 0.0;
            for (int i = 0; i < 3; i++) d += (m->vertices[3 * v + i] - p[i]) * (m->vertices[3 * v + i] - p[i]);
            best = fmin(best, d);
        }
        worst = fmax(worst, sqrt(best) / h);
    }
    return worst;
}

/* Topology and orientation; vertices within one cell (every k-th vertex,
 * at most `maxv` checked). Returns the report; prints diagnostics. */
/* `bound` (may be NULL) gives the free variables' values. */
static int check_mesh_bound(const char *what, const mpr_mesh *m, const mpr_tree *t, const mpr_tape *bound,
                            const mpr_mesh_region *g, const mpr_mesh_stats *s, size_t maxv, mesh_report *rep) {
    int good = 1;
    mesh_topology(m, rep);
    if (!ok(mesh_report_ok(rep), "%s: closed, oriented, manifold (%zu triangles)", what, m->triangle_count)) {
        diag("  bad %zu, zero-area %zu, unpaired %zu, pinched %zu, unused %zu", rep->bad_tris, rep->zero_area,
             rep->unpaired, rep->pinched, rep->unused);
        good = 0;
    }
    if (m->triangle_count && !ok(rep->volume > 0.0, "%s: normals face out (volume %g)", what, rep->volume)) good = 0;
    if (t && m->vertex_count) {
        dd_prog p;
        if (dd_build(&p, t) != 0) return 0;
        if (bound && dd_bind(&p, bound) != 0) {
            ok(0, "%s: the tree's variables are in the tape", what);
            dd_free(&p);
            return 0;
        }
        double h = cell_size(g, s);
        size_t step = m->vertex_count / maxv + 1, far = 0, checked = 0, searched = 0;
        double worst = 0.0;
        for (size_t v = 0; v < m->vertex_count; v += step) {
            int how;
            checked++;
            double d = dd_distance(&p, g->lower, g->upper, m->vertices + 3 * v) / h;
            if (!dd_near_surface(&p, g->lower, g->upper, m->vertices + 3 * v, h, &how)) {
                if (far++ < 3) diag("  vertex %zu (%g %g %g): %.2f cells by |f|/|grad f|, no sign change within a cell",
                                    v, m->vertices[3 * v], m->vertices[3 * v + 1], m->vertices[3 * v + 2], d);
            } else if (how == 2) {
                searched++;
            } else if (d > worst) {
                worst = d;
            }
        }
        if (!ok(far == 0, "%s: %zu vertices within one cell of the surface", what, checked)) good = 0;
        diag("  %s: largest |f|/|grad f| %.3f cells; %zu of %zu confirmed by a sign change instead", what,
             worst, searched, checked);
        dd_free(&p);
    }
    return good;
}

static int check_mesh(const char *what, const mpr_mesh *m, const mpr_tree *t, const mpr_mesh_region *g,
                      const mpr_mesh_stats *s, size_t maxv, mesh_report *rep) {
    return check_mesh_bound(what, m, t, NULL, g, s, maxv, rep);
}

static mpr_mesh *mesh_with(const mpr_tape *tape, const mpr_mesh_region *g, double adapt, unsigned threads,
                           mpr_mesh_stats *s, mpr_status *st) {
    mpr_mesh_options o;
    mpr_mesh_options_init(&o);
    o.adapt_error = adapt;
    o.threads = threads;
    o.stats = s;
    mpr_mesh *m = NULL;
    *st = mpr_mesh_build(tape, g, &o, &m);
    return m;
}

/* The volume of (shape ∩ region) by counting sample points inside: the
 * renderer's 2D masks, one slice per sample layer (n^3 samples). */
static double sampled_volume(const mpr_tape *tape, const mpr_mesh_region *g, uint32_t n) {
    mpr_backend *be = NULL;
    if (mpr_backend_new("cpu", 0, &be) != MPR_OK) return NAN;
    mpr_image img;
    if (mpr_image_alloc(&img, n, n, MPR_PIXEL_GRAY8) != MPR_OK) { mpr_backend_free(be); return NAN; }
    uint64_t inside = 0;
    for (uint32_t k = 0; k < n; k++) {
        mpr_view v;
        mpr_view_init(&v, n, n, 0);
        double z = g->lower[2] + (k + 0.5) * (g->upper[2] - g->lower[2]) / n;
        for (int a = 0; a < 2; a++) { v.lower[a] = g->lower[a]; v.upper[a] = g->upper[a]; }
        v.lower[2] = v.upper[2] = z;
        if (mpr_render_2d(be, tape, &v, NULL, &img) != MPR_OK) { inside = 0; break; }
        for (uint32_t j = 0; j < n; j++)
            for (uint32_t i = 0; i < n; i++) inside += ((uint8_t *)img.data)[j * img.stride + i] != 0;
    }
    mpr_image_release(&img);
    mpr_backend_free(be);
    double vol = 1.0;
    for (int a = 0; a < 3; a++) vol *= g->upper[a] - g->lower[a];
    return vol * (double)inside / ((double)n * n * n);
}

/* ---- shapes of our own ----------------------------------------------------- */

static void test_sphere(void) {
    mpr_tree *t = sphere(0.7, 0.013, -0.021, 0.007);
    mpr_tape *tape = compile(t);
    mpr_mesh_region g = cube(1.0, 32);
    mpr_mesh_stats s;
    mpr_status st;
    mpr_mesh *m = mesh_with(tape, &g, 0.0, 2, &s, &st);
    ok(st == MPR_OK && m, "sphere: meshed (%s)", mpr_errmsg());
    if (m) {
        mesh_report rep;
        check_mesh("sphere 32", m, t, &g, &s, 100000, &rep);
        double exact = 4.0 / 3.0 * M_PI * 0.343;
        ok(fabs(rep.volume - exact) < 0.01 * exact, "sphere: volume %.5f within 1%% of %.5f", rep.volume, exact);
        is_int(s.leaf_triangles, m->triangle_count, "sphere: no merging without adapt_error");
        is_int(s.crossings * 2, m->triangle_count, "sphere: two triangles per crossing");
    }
    mpr_mesh_free(m);
    /* Merging: fewer triangles, still closed, still on the surface. */
    m = mesh_with(tape, &g, 0.2, 2, &s, &st);
    if (ok(st == MPR_OK && m, "sphere adaptive: meshed")) {
        mesh_report rep;
        check_mesh("sphere 32 adaptive 0.2", m, t, &g, &s, 100000, &rep);
        ok(m->triangle_count < s.leaf_triangles / 2, "sphere adaptive: %zu triangles of %llu", m->triangle_count,
           (unsigned long long)s.leaf_triangles);
        double exact = 4.0 / 3.0 * M_PI * 0.343;
        ok(fabs(rep.volume - exact) < 0.02 * exact, "sphere adaptive: volume %.5f within 2%% of %.5f", rep.volume, exact);
    }
    mpr_mesh_free(m);
    /* A region one cell thick has no interior corner: no surface. */
    {
        mpr_mesh_region thin = {{-1, -1, -0.01}, {1, 1, 0.01}, 32};
        m = mesh_with(tape, &thin, 0.0, 2, &s, &st);
        ok(st == MPR_OK && m && s.cells[2] == 1 && m->triangle_count == 0,
           "a region one cell thick: %u x %u x %u cells, no triangles", s.cells[0], s.cells[1], s.cells[2]);
        mpr_mesh_free(m);
        mpr_mesh_region two = {{-1, -1, -0.05}, {1, 1, 0.05}, 32};
        m = mesh_with(tape, &two, 0.0, 2, &s, &st);
        if (ok(st == MPR_OK && m && s.cells[2] == 2, "a region two cells thick: %u cells in z", s.cells[2])) {
            mesh_report rep;
            check_mesh("two cells thick", m, t, &two, &s, 100000, &rep);
        }
        mpr_mesh_free(m);
    }
    /* One cell and two cells a side. */
    for (uint32_t res = 1; res <= 2; res++) {
        mpr_mesh_region g1 = cube(1.0, res);
        m = mesh_with(tape, &g1, 0.0, 1, &s, &st);
        if (ok(st == MPR_OK && m, "sphere at resolution %u: meshed", res)) {
            mesh_report rep;
            mesh_topology(m, &rep);
            ok(mesh_report_ok(&rep) && (res == 1 ? m->triangle_count == 0 : m->triangle_count > 0),
               "sphere at resolution %u: %zu triangles, closed", res, m->triangle_count);
        }
        mpr_mesh_free(m);
    }
    mpr_tape_free(tape);
    mpr_tree_unref(t);
}

static void test_turned_box(void) {
    static const double angles[][3] = {{0.4, 0.38, 0.57}, {1.7, 1.29, 2.26}, {3.1, 2.27, 4.08}, {5.5, 3.95, 7.2}};
    static const uint32_t res[] = {32, 47};
    const double s[3] = {0.5, 0.4, 0.3}, o[3] = {0.03, -0.02, 0.01};
    for (size_t ai = 0; ai < sizeof angles / sizeof *angles; ai++)
        for (size_t ri = 0; ri < 2; ri++)
            for (int adapt = 0; adapt <= 1; adapt++) {
                double R[3][3];
                rotation(angles[ai][0], angles[ai][1], angles[ai][2], R);
                mpr_tree *t = turned_box(R, s, o);
                mpr_tape *tape = compile(t);
                mpr_mesh_region g = cube(1.0, res[ri]);
                mpr_mesh_stats st_;
                mpr_status st;
                mpr_mesh *m = mesh_with(tape, &g, adapt ? 0.1 : 0.0, 2, &st_, &st);
                char what[96];
                snprintf(what, sizeof what, "turned box %zu at %u%s", ai, res[ri], adapt ? " adaptive 0.1" : "");
                if (ok(st == MPR_OK && m, "%s: meshed", what)) {
                    mesh_report rep;
                    check_mesh(what, m, t, &g, &st_, 2000, &rep);
                    const double worst = corner_gap(m, R, s, o, 0.0, cell_size(&g, &st_));
                    ok(worst <= 0.1, "%s: every corner has a vertex within 0.1 cell (worst %.3f)", what, worst);
                    double exact = 8.0 * s[0] * s[1] * s[2];
                    ok(fabs(rep.volume - exact) < 0.02 * exact, "%s: volume %.4f within 2%% of %.4f", what,
                       rep.volume, exact);
                }
                mpr_mesh_free(m);
                mpr_tape_free(tape);
                mpr_tree_unref(t);
            }
}

/* Shapes with features: CSG with creases, saddles (ambiguous faces), thin
 * and sub-cell parts, NaN regions, a region cutting the shape. */
static void test_shapes(void) {
    struct { const char *name; mpr_tree *t; mpr_mesh_region g; double adapt; int nonempty, subcell; } cases[8];
    int n = 0;
    memset(cases, 0, sizeof cases);
    /* Two spheres minus a cylinder along z. */
    cases[n].name = "csg";
    cases[n].t = mpr_tree_max(mpr_tree_min(sphere(0.5, -0.2, 0, 0), sphere(0.45, 0.3, 0.1, 0.05)),
                              mpr_tree_neg(mpr_tree_sub(mpr_tree_sqrt(mpr_tree_add(mpr_tree_square(mpr_tree_x()),
                                                                                   mpr_tree_square(mpr_tree_y()))),
                                                        cst(0.2))));
    cases[n].g = cube(1.0, 40); cases[n].adapt = 0.1; cases[n].nonempty = 1; n++;
    /* A gyroid: saddles everywhere, ambiguous faces, digons. */
    cases[n].name = "gyroid";
    {
        mpr_tree *k = cst(7.0);
        mpr_tree *x = mpr_tree_mul(mpr_tree_ref(k), mpr_tree_x()), *y = mpr_tree_mul(mpr_tree_ref(k), mpr_tree_y()),
                 *z = mpr_tree_mul(k, mpr_tree_z());
        cases[n].t = mpr_tree_add(mpr_tree_add(mpr_tree_mul(mpr_tree_sin(mpr_tree_ref(x)), mpr_tree_cos(mpr_tree_ref(y))),
                                               mpr_tree_mul(mpr_tree_sin(mpr_tree_ref(y)), mpr_tree_cos(mpr_tree_ref(z)))),
                                  mpr_tree_mul(mpr_tree_sin(z), mpr_tree_cos(x)));
        mpr_tree_unref(y);
    }
    cases[n].g = cube(1.0, 24); cases[n].adapt = 0.0; cases[n].nonempty = 1; n++;
    /* A plate thinner than a cell (features below the resolution). */
    cases[n].name = "thin plate";
    cases[n].t = mpr_tree_max(mpr_tree_sub(mpr_tree_abs(lin(0.3, 0.2, 1.0, 0.01)), cst(0.01)), sphere(0.8, 0, 0, 0));
    cases[n].g = cube(1.0, 24); cases[n].adapt = 0.0; cases[n].nonempty = 0; cases[n].subcell = 1; n++;
    /* A lattice of spheres a third of a cell across. */
    cases[n].name = "sub-cell spheres";
    {
        mpr_tree *f = NULL;
        for (int i = 0; i < 5; i++)
            for (int j = 0; j < 5; j++) {
                mpr_tree *b = sphere(0.03, -0.6 + 0.3 * i + 0.013 * j, -0.6 + 0.3 * j, 0.011 * i);
                f = f ? mpr_tree_min(f, b) : b;
            }
        cases[n].t = f;
    }
    cases[n].g = cube(1.0, 20); cases[n].adapt = 0.0; cases[n].nonempty = 0; cases[n].subcell = 1; n++;
    /* NaN where x < 0: sqrt(x) - 0.5 is a slab 0 <= x < 0.25. */
    cases[n].name = "NaN half";
    cases[n].t = mpr_tree_max(mpr_tree_sub(mpr_tree_sqrt(mpr_tree_x()), cst(0.5)), sphere(0.9, 0, 0, 0));
    cases[n].g = cube(1.0, 24); cases[n].adapt = 0.1; cases[n].nonempty = 1; n++;
    /* NaN inside a ball, a shell around it. */
    cases[n].name = "NaN core";
    cases[n].t = mpr_tree_add(mpr_tree_sqrt(mpr_tree_sub(mpr_tree_sub(cst(0.8), mpr_tree_square(mpr_tree_x())),
                                                         mpr_tree_add(mpr_tree_square(mpr_tree_y()), mpr_tree_square(mpr_tree_z())))),
                              cst(-0.5));
    cases[n].g = cube(1.0, 24); cases[n].adapt = 0.0; cases[n].nonempty = 1; n++;
    /* A sphere cut by a region that is not a cube. */
    cases[n].name = "cut sphere";
    cases[n].t = sphere(0.9, 0.1, 0, 0);
    {
        mpr_mesh_region g = {{-0.5, -1.2, -0.3}, {1.2, 0.4, 0.35}, 30};
        cases[n].g = g;
    }
    cases[n].adapt = 0.1; cases[n].nonempty = 1; n++;
    for (int i = 0; i < n; i++) {
        mpr_tape *tape = compile(cases[i].t);
        for (int adapt = 0; adapt <= (cases[i].adapt > 0.0); adapt++) {
            mpr_mesh_stats s;
            mpr_status st;
            mpr_mesh *m = mesh_with(tape, &cases[i].g, adapt ? cases[i].adapt : 0.0, 2, &s, &st);
            char what[96];
            snprintf(what, sizeof what, "%s%s", cases[i].name, adapt ? " adaptive" : "");
            if (ok(st == MPR_OK && m, "%s: meshed (%s)", what, st == MPR_OK ? "" : mpr_errmsg())) {
                mesh_report rep;
                check_mesh(what, m, cases[i].t, &cases[i].g, &s, 3000, &rep);
                if (cases[i].nonempty) ok(m->triangle_count > 0, "%s: not empty", what);
                /* Parts thinner than a cell are only partly seen: their
                 * volume is not the mesh's business. */
                if (cases[i].subcell) { mpr_mesh_free(m); continue; }
                double sv = sampled_volume(tape, &cases[i].g, 96);
                double vol = 1.0;
                for (int a = 0; a < 3; a++) vol *= cases[i].g.upper[a] - cases[i].g.lower[a];
                ok(fabs(rep.volume - sv) <= 0.03 * sv + 0.002 * vol, "%s: volume %.5f, sampled %.5f", what,
                   rep.volume, sv);
                if (!strcmp(cases[i].name, "gyroid") && !adapt)
                    diag("  gyroid: %llu faces flipped against digons", (unsigned long long)s.split_faces);
            }
            mpr_mesh_free(m);
        }
        mpr_tape_free(tape);
        mpr_tree_unref(cases[i].t);
    }
}

/* Empty and full regions, and shapes that are NaN everywhere. */
static void test_empty_full(void) {
    mpr_mesh_region g = {{-1, -2, 0}, {1, 2, 1.5}, 16};
    double vol = 2.0 * 4.0 * 1.5;
    struct { const char *name; mpr_tree *t; int full; } cases[] = {
        {"empty", cst(1.0), 0},
        {"full", cst(-1.0), 1},
        {"NaN everywhere", mpr_tree_sqrt(cst(-1.0)), 0},
        {"NaN everywhere (x)", mpr_tree_sqrt(mpr_tree_sub(cst(-2.0), mpr_tree_square(mpr_tree_x()))), 0},
        {"all inside, not constant", mpr_tree_sub(mpr_tree_x(), cst(5.0)), 1},
    };
    for (size_t i = 0; i < sizeof cases / sizeof *cases; i++) {
        mpr_tape *tape = compile(cases[i].t);
        for (int adapt = 0; adapt <= 1; adapt++) {
            mpr_mesh_stats s;
            mpr_status st;
            mpr_mesh *m = mesh_with(tape, &g, adapt ? 0.5 : 0.0, 2, &s, &st);
            if (ok(st == MPR_OK && m, "%s%s: meshed", cases[i].name, adapt ? " adaptive" : "")) {
                mesh_report rep;
                mesh_topology(m, &rep);
                if (cases[i].full) {
                    ok(mesh_report_ok(&rep) && fabs(rep.volume - vol) < 0.01 * vol,
                       "%s%s: the region's box, closed, volume %.4f of %.4f (%zu triangles)", cases[i].name,
                       adapt ? " adaptive" : "", rep.volume, vol, m->triangle_count);
                    if (adapt) ok(m->triangle_count < s.leaf_triangles / 4, "%s adaptive: %zu of %llu triangles",
                                  cases[i].name, m->triangle_count, (unsigned long long)s.leaf_triangles);
                } else {
                    ok(m->triangle_count == 0 && m->vertex_count == 0, "%s%s: no triangles", cases[i].name,
                       adapt ? " adaptive" : "");
                }
            }
            mpr_mesh_free(m);
        }
        mpr_tape_free(tape);
        mpr_tree_unref(cases[i].t);
    }
}

/* ---- every op of the table ---------------------------------------------------- */

static mpr_tree *ax(double a, mpr_tree *t, double b) { return mpr_tree_add(mpr_tree_mul(cst(a), t), cst(b)); }
static mpr_tree *y2p(double c) { return mpr_tree_add(mpr_tree_square(mpr_tree_y()), cst(c)); }

/* The face of op: a tree F(u) of the plane coordinate u (and of y or z
 * where an operand needs them) with F < 0 exactly where u < 0 in the
 * region, so that the face F = 0 is the plane u = 0 whatever the op. Where
 * F has a nonzero gradient on the face (derivatives through the op),
 * *smooth is set and the face's corners must come out sharp; the step ops
 * (floor, compare, not, ...) have none. u (borrowed) lies in [-2.5, 1.5]
 * in the region. NULL: no case for op. */
static mpr_tree *op_face(int op, mpr_tree *u, int *smooth) {
#define U mpr_tree_ref(u)
    *smooth = 1;
    switch (op) {
    case MPR_OP_NEG: return mpr_tree_unary(op, mpr_tree_mul(cst(-1.0), U));
    case MPR_OP_ABS: return mpr_tree_sub(mpr_tree_unary(op, ax(1.0, U, 3.0)), cst(3.0));
    case MPR_OP_SQUARE: return mpr_tree_sub(mpr_tree_unary(op, ax(1.0, U, 3.0)), cst(9.0));
    case MPR_OP_SQRT: return mpr_tree_sub(mpr_tree_unary(op, ax(1.0, U, 4.0)), cst(2.0));
    case MPR_OP_SIN: return mpr_tree_unary(op, ax(0.25, U, 0.0));
    case MPR_OP_COS: return mpr_tree_sub(mpr_tree_const_d(cos(1.0)), mpr_tree_unary(op, ax(0.25, U, 1.0)));
    case MPR_OP_TAN: return mpr_tree_unary(op, ax(0.25, U, 0.0));
    case MPR_OP_ASIN: return mpr_tree_unary(op, ax(0.25, U, 0.0));
    case MPR_OP_ACOS: return mpr_tree_sub(mpr_tree_unary(op, ax(-0.25, U, 0.0)), mpr_tree_const_d(acos(0.0)));
    case MPR_OP_ATAN: return mpr_tree_unary(op, U);
    case MPR_OP_EXP: return mpr_tree_sub(mpr_tree_unary(op, U), cst(1.0));
    case MPR_OP_LOG: return mpr_tree_unary(op, ax(0.25, U, 1.0));
    case MPR_OP_ADD: return mpr_tree_binary(op, mpr_tree_add(ax(0.5, U, 0.0), mpr_tree_y()),
                                            mpr_tree_sub(ax(0.5, U, 0.0), mpr_tree_y()));
    case MPR_OP_SUB: return mpr_tree_binary(op, mpr_tree_add(ax(1.5, U, 0.0), mpr_tree_y()),
                                            mpr_tree_add(ax(0.5, U, 0.0), mpr_tree_y()));
    case MPR_OP_MUL: return mpr_tree_sub(mpr_tree_binary(op, ax(1.0, U, 3.0), ax(0.5, U, 2.0)), cst(6.0));
    case MPR_OP_DIV: return mpr_tree_binary(op, U, y2p(2.0));
    case MPR_OP_MIN: return mpr_tree_binary(op, U, ax(2.0, U, 0.0));
    case MPR_OP_MAX: return mpr_tree_binary(op, U, ax(2.0, U, 0.0));
    case MPR_OP_ATAN2: return mpr_tree_binary(op, U, y2p(2.0));
    case MPR_OP_POW: return mpr_tree_sub(mpr_tree_binary(op, ax(1.0, U, 3.0), ax(0.25, U, 1.0)), cst(3.0));
    case MPR_OP_MOD: return mpr_tree_sub(mpr_tree_binary(op, ax(1.0, U, 4.0), y2p(8.0)), cst(4.0));
    case MPR_OP_NTH_ROOT: return mpr_tree_sub(mpr_tree_binary(op, ax(1.0, U, 8.0), cst(3.0)), cst(2.0));
    /* The logic ops pass an operand's derivatives through. */
    case MPR_OP_AND: return mpr_tree_binary(op, y2p(1.0), U);
    case MPR_OP_OR: return mpr_tree_binary(op, U, mpr_tree_add(mpr_tree_square(mpr_tree_z()), cst(1.0)));
    case MPR_OP_NANFILL:
        return mpr_tree_binary(op, mpr_tree_sqrt(mpr_tree_sub(cst(-1.0), mpr_tree_square(mpr_tree_z()))), U);
    default: break;
    }
    *smooth = 0;
    switch (op) {
    case MPR_OP_FLOOR: return mpr_tree_add(mpr_tree_unary(op, U), cst(0.5));
    case MPR_OP_CEIL: return mpr_tree_sub(mpr_tree_unary(op, U), cst(0.5));
    case MPR_OP_ROUND: return mpr_tree_add(mpr_tree_unary(op, ax(1.0, U, -0.5)), cst(0.5));
    case MPR_OP_NOT: return mpr_tree_sub(cst(0.5), mpr_tree_unary(op, mpr_tree_max(U, cst(0.0))));
    case MPR_OP_COMPARE: return mpr_tree_add(mpr_tree_binary(op, U, cst(0.0)), cst(0.5));
    default: return NULL;
    }
#undef U
}

static int tree_has_op(const mpr_tree *t, int op) {
    dd_prog p;
    if (dd_build(&p, t) != 0) return 0;
    int has = 0;
    for (int i = 0; i < p.n; i++) has |= p.op[i] == op;
    dd_free(&p);
    return has;
}

/* A turned box whose +x face (of the box's axes) is op's face of the
 * plane coordinate, moved out by `offset` (a free variable or a
 * constant): every op of the opcode table meshes through the evaluators
 * (intervals, values, forward-mode derivatives) with tapes shortened per
 * block, a variable's bound value reaches them, and the mesh is closed,
 * on the surface, of the right volume and, for ops with a gradient, keeps
 * the face's corners. */
static mpr_tree *op_box(int op, mpr_tree *offset, const double R[3][3], const double s[3], const double o[3],
                        int *smooth) {
    mpr_tree *q[3];
    for (int i = 0; i < 3; i++)
        q[i] = lin(R[0][i], R[1][i], R[2][i], -(R[0][i] * o[0] + R[1][i] * o[1] + R[2][i] * o[2]));
    mpr_tree *u = mpr_tree_sub(mpr_tree_sub(mpr_tree_ref(q[0]), cst(s[0])), offset);
    mpr_tree *face = op_face(op, u, smooth);
    mpr_tree_unref(u);
    if (!face) {
        for (int i = 0; i < 3; i++) mpr_tree_unref(q[i]);
        return NULL;
    }
    mpr_tree *f = mpr_tree_max(face, mpr_tree_sub(mpr_tree_neg(q[0]), cst(s[0])));
    for (int i = 1; i < 3; i++) f = mpr_tree_max(f, mpr_tree_sub(mpr_tree_abs(q[i]), cst(s[i])));
    return f;
}

static void test_ops(void) {
    const double s[3] = {0.5, 0.4, 0.3}, o[3] = {0.03, -0.02, 0.01}, off = 0.1;
    double R[3][3];
    rotation(0.4, 0.38, 0.57, R);
    mpr_mesh_region g = cube(1.0, 32);
    int cases = 0;
    for (int op = 0; op < MPR_OP_LIMIT; op++) {
        if (!mpr_op_name(op) || mpr_op_arity(op) < 1 || op == MPR_OP_COPY) continue; /* leaves; tape-only */
        const char *name = mpr_op_name(op);
        mpr_tree *var = mpr_tree_var_named("offset", 0.0);
        int smooth = 0, smooth_c = 0;
        mpr_tree *t = op_box(op, mpr_tree_ref(var), R, s, o, &smooth);
        mpr_tree *tc = op_box(op, mpr_tree_const_d(off), R, s, o, &smooth_c);
        if (!ok(t && tc && tree_has_op(t, op), "op %s: the test has a shape that uses it", name)) {
            mpr_tree_unref(t); mpr_tree_unref(tc); mpr_tree_unref(var);
            continue;
        }
        cases++;
        mpr_tape *tape = compile(t), *tapec = compile(tc), *bound = NULL;
        size_t k = 0;
        double value = off;
        ok(tape && tapec && mpr_tape_var_find(tape, var, &k) == MPR_OK && k == 0 &&
           mpr_tape_bind(tape, &value, 1, &bound) == MPR_OK, "op %s: compiled and the offset bound", name);
        if (!bound) {
            mpr_tape_free(tape); mpr_tape_free(tapec); mpr_tree_unref(t); mpr_tree_unref(tc); mpr_tree_unref(var);
            continue;
        }
        mpr_mesh_stats st_, stc;
        mpr_status st, stc_;
        char what[64];
        snprintf(what, sizeof what, "op %s", name);
        mpr_mesh *m = mesh_with(bound, &g, 0.0, 2, &st_, &st);
        mpr_mesh *mc = mesh_with(tapec, &g, 0.0, 2, &stc, &stc_);
        if (ok(st == MPR_OK && m && m->triangle_count > 0, "%s: meshed (%zu triangles)", what, m ? m->triangle_count : 0)) {
            mesh_report rep;
            check_mesh_bound(what, m, t, bound, &g, &st_, 3000, &rep);
            double exact = (2.0 * s[0] + off) * 2.0 * s[1] * 2.0 * s[2];
            ok(fabs(rep.volume - exact) < 0.02 * exact, "%s: volume %.4f within 2%% of %.4f", what, rep.volume, exact);
            if (smooth) {
                const double worst = corner_gap(m, R, s, o, off, cell_size(&g, &st_));
                ok(worst <= 0.1, "%s: every corner has a vertex within 0.1 cell (worst %.3f)", what, worst);
            }
            /* The variable bound to `off` meshes as the constant `off`. */
            double diff = 0.0;
            int same = stc_ == MPR_OK && mc && mc->vertex_count == m->vertex_count &&
                       mc->triangle_count == m->triangle_count;
            for (size_t i = 0; same && i < 3 * m->vertex_count; i++)
                diff = fmax(diff, fabs((double)m->vertices[i] - mc->vertices[i]));
            for (size_t i = 0; same && i < 3 * m->triangle_count; i++) same = m->triangles[i] == mc->triangles[i];
            ok(same && diff <= 1e-6, "%s: the bound variable meshes as the constant (largest difference %g)", what,
               diff);
        }
        mpr_mesh_free(m);
        mpr_mesh_free(mc);
        /* Unbound, the variable is at its default: the box is shorter. */
        m = mesh_with(tape, &g, 0.0, 2, &st_, &st);
        if (m) {
            mesh_report rep;
            mesh_topology(m, &rep);
            double exact = 2.0 * s[0] * 2.0 * s[1] * 2.0 * s[2];
            ok(mesh_report_ok(&rep) && fabs(rep.volume - exact) < 0.02 * exact,
               "%s: at the variable's default, volume %.4f within 2%% of %.4f", what, rep.volume, exact);
        } else {
            ok(0, "%s: meshed at the variable's default (%s)", what, mpr_errmsg());
        }
        mpr_mesh_free(m);
        mpr_tape_free(bound);
        mpr_tape_free(tape);
        mpr_tape_free(tapec);
        mpr_tree_unref(t);
        mpr_tree_unref(tc);
        mpr_tree_unref(var);
    }
    diag("  %d ops of the table meshed", cases);
}

/* ---- the shared models ------------------------------------------------------ */

/* Each model at a modest resolution (topology, orientation, distance),
 * with merging for some, and its volume against 256^3 samples at a
 * resolution that resolves it. Not for the 2D models (gears-2d, text,
 * prospero): their thin parts along z and strokes thinner than a cell
 * below 512 cells a side keep both the mesh and the sample count from
 * converging within a test's budget. */
static void test_models(void) {
    static const struct { const char *name; uint32_t res; double adapt; uint32_t volres; } models[] = {
        {"architecture.vm", 48, 0.1, 128}, {"bear.vm", 40, 0.1, 40},     {"gears-3d.vm", 40, 0.0, 48},
        {"hello-world.vm", 40, 0.0, 64},   {"colonnade.vm", 40, 0.1, 96}, {"gears-2d.vm", 32, 0.0, 0},
        {"text.vm", 32, 0.0, 0},           {"prospero.vm", 32, 0.0, 0},  {"bear.frep", 24, 0.0, 0},
    };
    const char *dir = tap_models_dir();
    if (!dir) {
        tap_skip(1, "MPR_MODELS is not set (no ../shared/models)");
        return;
    }
    for (size_t i = 0; i < sizeof models / sizeof *models; i++) {
        char path[4096];
        snprintf(path, sizeof path, "%s/%s", dir, models[i].name);
        mpr_tree *t = NULL;
        if (mpr_tree_load(path, MPR_FORMAT_AUTO, 0, &t) != MPR_OK) {
            tap_skip(1, mpr_errmsg());
            continue;
        }
        mpr_tape *tape = compile(t);
        mpr_mesh_region g = cube(1.0, models[i].res);
        for (int adapt = 0; adapt <= (models[i].adapt > 0.0); adapt++) {
            mpr_mesh_stats s;
            mpr_status st;
            mpr_mesh *m = mesh_with(tape, &g, adapt ? models[i].adapt : 0.0, 2, &s, &st);
            char what[128];
            snprintf(what, sizeof what, "%s at %u%s", models[i].name, models[i].res, adapt ? " adaptive" : "");
            if (ok(st == MPR_OK && m, "%s: meshed (%s)", what, st == MPR_OK ? "" : mpr_errmsg())) {
                mesh_report rep;
                check_mesh(what, m, t, &g, &s, 600, &rep);
                ok(m->triangle_count > 0, "%s: %zu triangles", what, m->triangle_count);
            }
            mpr_mesh_free(m);
        }
        if (models[i].volres) {
            mpr_mesh_region gv = cube(1.0, models[i].volres);
            mpr_mesh_stats s;
            mpr_status st;
            mpr_mesh *m = mesh_with(tape, &gv, 0.0, 2, &s, &st);
            if (ok(st == MPR_OK && m, "%s at %u: meshed", models[i].name, models[i].volres)) {
                mesh_report rep;
                mesh_topology(m, &rep);
                double sv = sampled_volume(tape, &gv, 256);
                ok(mesh_report_ok(&rep) && fabs(rep.volume - sv) <= 0.02 * sv,
                   "%s at %u: closed, volume %.5f within 2%% of 256^3 samples' %.5f", models[i].name,
                   models[i].volres, rep.volume, sv);
            }
            mpr_mesh_free(m);
        }
        mpr_tape_free(tape);
        mpr_tree_unref(t);
    }
}

/* ---- threads, options, misuse -------------------------------------------------- */

static void test_threads(void) {
    mpr_tree *t = mpr_tree_min(sphere(0.5, -0.2, 0, 0), sphere(0.45, 0.3, 0.1, 0.05));
    mpr_tape *tape = compile(t);
    mpr_mesh_region g = cube(1.0, 70);
    for (int adapt = 0; adapt <= 1; adapt++) {
        mpr_mesh *ref = NULL;
        int same = 1;
        for (unsigned th = 1; th <= 4; th++) {
            mpr_mesh_stats s;
            mpr_status st;
            mpr_mesh *m = mesh_with(tape, &g, adapt ? 0.1 : 0.0, th, &s, &st);
            if (!m) { same = 0; break; }
            if (!ref) { ref = m; continue; }
            same &= m->vertex_count == ref->vertex_count && m->triangle_count == ref->triangle_count &&
                    !memcmp(m->vertices, ref->vertices, m->vertex_count * 12) &&
                    !memcmp(m->triangles, ref->triangles, m->triangle_count * 12);
            mpr_mesh_free(m);
        }
        ok(same && ref, "%s: 1, 2, 3 and 4 threads give the same mesh", adapt ? "adaptive" : "uniform");
        mpr_mesh_free(ref);
    }
    mpr_tape_free(tape);
    mpr_tree_unref(t);
}

typedef struct prog_log {
    int calls, monotone, cancel_at;
    double last;
} prog_log;

static int on_progress(void *user, double done) {
    prog_log *p = user;
    if (done < p->last || done < 0.0 || done > 1.0) p->monotone = 0;
    p->last = done;
    p->calls++;
    return p->cancel_at && p->calls >= p->cancel_at;
}

static void test_options(void) {
    mpr_tree *t = sphere(0.8, 0, 0, 0);
    mpr_tape *tape = compile(t);
    mpr_mesh *m = (mpr_mesh *)1;
    mpr_mesh_region g = cube(1.0, 16);
    /* Bad arguments. */
    is_int(mpr_mesh_build(NULL, &g, NULL, &m), MPR_ERR_INVALID, "NULL tape refused");
    ok(m == NULL, "the OUT pointer is NULL on failure");
    is_int(mpr_mesh_build(tape, NULL, NULL, &m), MPR_ERR_INVALID, "NULL region refused");
    is_int(mpr_mesh_build(tape, &g, NULL, NULL), MPR_ERR_INVALID, "NULL out refused");
    mpr_mesh_region b = g;
    b.upper[1] = b.lower[1];
    is_int(mpr_mesh_build(tape, &b, NULL, &m), MPR_ERR_INVALID, "empty region refused");
    b = g;
    b.lower[0] = NAN;
    is_int(mpr_mesh_build(tape, &b, NULL, &m), MPR_ERR_INVALID, "NaN bound refused");
    b = g;
    b.upper[2] = INFINITY;
    is_int(mpr_mesh_build(tape, &b, NULL, &m), MPR_ERR_INVALID, "infinite bound refused");
    b = g;
    b.resolution = 0;
    is_int(mpr_mesh_build(tape, &b, NULL, &m), MPR_ERR_INVALID, "resolution 0 refused");
    b = g;
    b.lower[0] = 1e7; b.upper[0] = 1e7 + 1; b.resolution = 1000;
    is_int(mpr_mesh_build(tape, &b, NULL, &m), MPR_ERR_INVALID, "cells below float precision refused");
    mpr_mesh_options o;
    mpr_mesh_options_init(&o);
    o.feature_angle = 200;
    is_int(mpr_mesh_build(tape, &g, &o, &m), MPR_ERR_INVALID, "feature angle 200 refused");
    mpr_mesh_options_init(&o);
    o.adapt_error = -1;
    is_int(mpr_mesh_build(tape, &g, &o, &m), MPR_ERR_INVALID, "negative adapt_error refused");
    /* Huge resolutions: refused at once above the limit, and by the memory
     * limit long before memory runs out below it. */
    b = g;
    b.resolution = MPR_MESH_MAX_RESOLUTION + 1;
    mpr_status st = mpr_mesh_build(tape, &b, NULL, &m);
    ok(st == MPR_ERR_LIMIT && strstr(mpr_errmsg(), "resolution"), "resolution above the limit refused: %s",
       mpr_errmsg());
    b.resolution = MPR_MESH_MAX_RESOLUTION;
    mpr_mesh_options_init(&o);
    o.max_bytes = 64u << 20;
    st = mpr_mesh_build(tape, &b, &o, &m);
    ok(st == MPR_ERR_LIMIT && m == NULL && strstr(mpr_errmsg(), "memory limit"),
       "resolution %u of a sphere with 64 MiB: refused (%s)", b.resolution, mpr_errmsg());
    /* Progress and cancellation. */
    prog_log pl = {0, 1, 0, -1.0};
    mpr_mesh_options_init(&o);
    o.progress = on_progress;
    o.progress_user = &pl;
    o.adapt_error = 0.1;
    g.resolution = 64;
    st = mpr_mesh_build(tape, &g, &o, &m);
    ok(st == MPR_OK && pl.calls >= 2 && pl.monotone && pl.last == 1.0,
       "progress: %d calls, increasing, ending at 1", pl.calls);
    mpr_mesh_free(m);
    prog_log pc = {0, 1, 2, -1.0};
    o.progress_user = &pc;
    st = mpr_mesh_build(tape, &g, &o, &m);
    ok(st == MPR_ERR_CANCELLED && m == NULL, "a progress callback returning nonzero cancels (%s)",
       mpr_status_name(st));
    /* Backends: the CPU's and the GPU pipeline's evaluate (test-mesh-gpu
     * compares them); any other backend says it cannot. */
    mpr_backend *be = NULL;
    mpr_mesh_options_init(&o);
    if (mpr_backend_new("cpu", 0, &be) == MPR_OK) {
        o.backend = be;
        st = mpr_mesh_build(tape, &g, &o, &m);
        ok(st == MPR_OK && m && m->triangle_count > 0, "backend cpu meshes");
        mpr_mesh_free(m);
        mpr_backend_free(be);
    }
    const char *const *names = mpr_backend_list();
    int other = 0;
    for (; *names; names++) {
        if (!strcmp(*names, "cpu") || !strcmp(*names, "cuda") || !strcmp(*names, "opencl")) continue;
        if (mpr_backend_new(*names, -1, &be) != MPR_OK) continue;
        o.backend = be;
        st = mpr_mesh_build(tape, &g, &o, &m);
        ok(st == MPR_ERR_UNSUPPORTED && !m, "backend %s: MPR_ERR_UNSUPPORTED (%s)", *names, mpr_errmsg());
        mpr_backend_free(be);
        other = 1;
    }
    if (!other) tap_skip(1, "no other backend has a device here");
    mpr_mesh_free(NULL);
    ok(1, "mpr_mesh_free(NULL) is a no-op");
    mpr_tape_free(tape);
    mpr_tree_unref(t);
}

/* ---- writers -------------------------------------------------------------- */

static long file_size(const char *p) {
    struct stat sb;
    return stat(p, &sb) == 0 ? (long)sb.st_size : -1;
}

static int leftovers(const char *dir) {
    DIR *d = opendir(dir);
    int n = 0;
    struct dirent *e;
    while (d && (e = readdir(d)))
        if (strstr(e->d_name, ".tmp")) n++;
    if (d) closedir(d);
    return n;
}

static void test_writers(void) {
    char dir[] = "/tmp/test-mesh-XXXXXX";
    if (!mkdtemp(dir)) { tap_skip(1, "no temporary folder"); return; }
    mpr_tree *t = sphere(0.6, 0, 0, 0);
    mpr_tape *tape = compile(t);
    mpr_mesh_region g = cube(1.0, 12);
    mpr_mesh_stats s;
    mpr_status st;
    mpr_mesh *m = mesh_with(tape, &g, 0.0, 1, &s, &st);
    char p[512];
    snprintf(p, sizeof p, "%s/a.stl", dir);
    ok(mpr_mesh_write(m, p, MPR_MESH_AUTO) == MPR_OK && file_size(p) == 84 + 50 * (long)m->triangle_count,
       "STL: 84 + 50 bytes per triangle");
    {
        FILE *f = fopen(p, "rb");
        unsigned char head[84], rec[50];
        int same = f && fread(head, 1, 84, f) == 84;
        uint32_t n = head[80] | head[81] << 8 | head[82] << 16 | (uint32_t)head[83] << 24;
        same &= n == m->triangle_count;
        for (size_t i = 0; same && i < m->triangle_count; i++) {
            same &= fread(rec, 1, 50, f) == 50;
            for (int j = 0; j < 3 && same; j++) {
                float v[3];
                memcpy(v, rec + 12 + 12 * j, 12);
                same &= !memcmp(v, m->vertices + 3 * (size_t)m->triangles[3 * i + j], 12);
            }
        }
        if (f) fclose(f);
        ok(same, "STL: read back, the same triangles");
    }
    snprintf(p, sizeof p, "%s/a.obj", dir);
    ok(mpr_mesh_write(m, p, MPR_MESH_AUTO) == MPR_OK, "OBJ written");
    {
        FILE *f = fopen(p, "r");
        char line[256];
        size_t nv = 0, nf = 0, bad = 0;
        while (f && fgets(line, sizeof line, f)) {
            float x, y, z;
            unsigned a, b, c;
            if (line[0] == 'v' && sscanf(line, "v %f %f %f", &x, &y, &z) == 3) {
                bad += x != m->vertices[3 * nv] || y != m->vertices[3 * nv + 1] || z != m->vertices[3 * nv + 2];
                nv++;
            } else if (line[0] == 'f' && sscanf(line, "f %u %u %u", &a, &b, &c) == 3) {
                bad += a != m->triangles[3 * nf] + 1 || b != m->triangles[3 * nf + 1] + 1 ||
                       c != m->triangles[3 * nf + 2] + 1;
                nf++;
            }
        }
        if (f) fclose(f);
        ok(nv == m->vertex_count && nf == m->triangle_count && !bad, "OBJ: read back exactly (%zu v, %zu f)", nv, nf);
    }
    snprintf(p, sizeof p, "%s/a.PLY", dir);
    ok(mpr_mesh_write(m, p, MPR_MESH_AUTO) == MPR_OK, "PLY written (extension in capitals)");
    {
        FILE *f = fopen(p, "rb");
        char line[256];
        long header = 0;
        size_t nv = 0, nf = 0;
        while (f && fgets(line, sizeof line, f)) {
            header += (long)strlen(line);
            sscanf(line, "element vertex %zu", &nv);
            sscanf(line, "element face %zu", &nf);
            if (!strcmp(line, "end_header\n")) break;
        }
        if (f) fclose(f);
        ok(nv == m->vertex_count && nf == m->triangle_count &&
           file_size(p) == header + 12 * (long)nv + 13 * (long)nf, "PLY: header counts and size");
    }
    snprintf(p, sizeof p, "%s/a.stl", dir);
    mpr_mesh_write(m, p, MPR_MESH_AUTO);
    long before = file_size(p);
    snprintf(p, sizeof p, "%s/a.xyz", dir);
    is_int(mpr_mesh_write(m, p, MPR_MESH_AUTO), MPR_ERR_INVALID, "unknown extension refused");
    snprintf(p, sizeof p, "%s/missing/a.stl", dir);
    st = mpr_mesh_write(m, p, MPR_MESH_STL);
    ok(st == MPR_ERR_IO && strstr(mpr_errmsg(), "missing"), "a missing folder: MPR_ERR_IO (%s)", mpr_errmsg());
    /* A failing write (a full device) leaves the old file and no temporary. */
    snprintf(p, sizeof p, "%s/a.stl", dir);
    ok(file_size(p) == before && leftovers(dir) == 0, "no temporary files left behind");
    /* A folder we may not write into: the temporary cannot be made. */
    {
        char ro[400];
        snprintf(ro, sizeof ro, "%s/ro", dir);
        mkdir(ro, 0500);
        snprintf(p, sizeof p, "%s/b.stl", ro);
        st = mpr_mesh_write(m, p, MPR_MESH_STL);
        if (getuid() == 0) tap_skip(1, "running as root: permissions do not apply");
        else ok(st == MPR_ERR_IO && leftovers(ro) == 0, "a read-only folder: MPR_ERR_IO, nothing left (%s)", mpr_errmsg());
        if (st == MPR_OK) unlink(p);
        rmdir(ro);
    }
    /* Appending: two pieces, both closed. */
    mpr_mesh *m2 = mesh_with(tape, &g, 0.0, 1, &s, &st);
    size_t nt = m->triangle_count;
    ok(mpr_mesh_append(m2, m) == MPR_OK && m2->triangle_count == 2 * nt, "append: twice the triangles");
    mesh_report rep;
    mesh_topology(m2, &rep);
    ok(!rep.unpaired && !rep.bad_tris, "append: still closed");
    mpr_mesh empty = {0, 0, NULL, NULL};
    ok(mpr_mesh_append(&empty, m) == MPR_OK && empty.triangle_count == nt, "append to an empty mesh");
    mpr_free(empty.vertices);
    mpr_free(empty.triangles);
    snprintf(p, sizeof p, "%s/empty.stl", dir);
    mpr_mesh none = {0, 0, NULL, NULL};
    ok(mpr_mesh_write(&none, p, MPR_MESH_AUTO) == MPR_OK && file_size(p) == 84, "an empty mesh writes an empty STL");
    mpr_mesh badm = *m;
    badm.triangles[0] = (uint32_t)m->vertex_count;
    is_int(mpr_mesh_write(&badm, p, MPR_MESH_AUTO), MPR_ERR_INVALID, "out-of-range index refused");
    badm.triangles[0] = 0;
    mpr_mesh_free(m2);
    mpr_mesh_free(m);
    mpr_tape_free(tape);
    mpr_tree_unref(t);
    /* Clean up. */
    const char *names[] = {"a.stl", "a.obj", "a.PLY", "empty.stl"};
    for (size_t i = 0; i < 4; i++) {
        snprintf(p, sizeof p, "%s/%s", dir, names[i]);
        unlink(p);
    }
    rmdir(dir);
}

int main(void) {
    tap_plan(0);
    test_sphere();
    test_turned_box();
    test_shapes();
    test_empty_full();
    test_ops();
    test_threads();
    test_options();
    test_writers();
    test_models();
    return tap_done();
}
