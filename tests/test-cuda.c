/*
 * test-cuda - the CUDA backend renders what the CPU backend renders.
 *
 * Every op and the shared models, 2D and 3D, at odd and even sizes, with
 * and without perspective, sound and fast, brute force, a tiny tape pool.
 *
 * Images are compared pixel by pixel. Mask and depth may differ only at
 * samples where the CPU's full-tape value is within rounding of zero:
 * |f| <= F_BOUND (1e-3; the models are unit-scale, the GPU's library
 * functions differ from the CPU's by a few ulps, and + - * / sqrt are
 * identical on both, so models without transcendental ops must match
 * exactly). Normals, where the depths agree, may differ by at most 1 per
 * 8-bit channel (rounding of a gradient computed by the same ops), except
 * at no more than 0.1 % of the pixels (gradients of ill-conditioned
 * transcendental terms); the maximum is reported.
 *
 * No CUDA device (or no CUDA build): "1..0 # SKIP".
 * MPR_CUDA_TEST_QUICK=1 runs a few small renders only (for
 * compute-sanitizer).
 */
#include "mpr.h"
#include "tap.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define F_BOUND 1e-3

static mpr_backend *cpu, *gpu;
static int quick;

/* The sample point of (i, j, k), computed as mpr.h specifies it (the
 * backends share this rule; see libmpr/mpr-sample.h). */
static void sample_point(const mpr_view *v, int is3d, uint32_t i, uint32_t j, uint32_t k,
                         float p[3]) {
    double s[3];
    uint32_t n[3] = {v->width, v->height, v->depth ? v->depth : 1};
    uint32_t idx[3] = {i, j, k};
    for (int a = 0; a < 3; a++) {
        volatile double step = (v->upper[a] - v->lower[a]) / (double)n[a];
        volatile double m = ((double)idx[a] + 0.5) * step;
        s[a] = v->lower[a] + m;
    }
    if (!is3d) s[2] = 0.5 * (v->lower[2] + v->upper[2]);
    int id = 1;
    for (int r = 0; r < 4; r++)
        for (int c = 0; c < 4; c++)
            if (v->matrix[r][c] != (r == c ? 1.0 : 0.0)) id = 0;
    if (id) { p[0] = (float)s[0]; p[1] = (float)s[1]; p[2] = (float)s[2]; return; }
    double q[4];
    for (int r = 0; r < 4; r++) {
        volatile double t0 = v->matrix[r][0] * s[0];
        volatile double t1 = v->matrix[r][1] * s[1];
        volatile double t2 = v->matrix[r][2] * s[2];
        volatile double u = t0 + t1;
        volatile double w = u + t2;
        q[r] = w + v->matrix[r][3];
    }
    p[0] = (float)(q[0] / q[3]); p[1] = (float)(q[1] / q[3]); p[2] = (float)(q[2] / q[3]);
}

static double f_at(const mpr_tape *t, const mpr_view *v, int is3d, uint32_t i, uint32_t j,
                   uint32_t k) {
    float p[3];
    sample_point(v, is3d, i, j, k, p);
    return mpr_tape_eval(t, p[0], p[1], p[2]);
}

/* Renders 2D on both backends and compares. */
static void cmp_2d(const char *name, const mpr_tape *t, const mpr_view *v,
                   const mpr_render_params *prm) {
    mpr_image a, b;
    mpr_image_alloc(&a, v->width, v->height, MPR_PIXEL_GRAY8);
    /* The GPU image gets a padded stride, to check strides are honoured. */
    b.width = v->width; b.height = v->height; b.format = MPR_PIXEL_GRAY8;
    b.stride = v->width + 13;
    b.data = malloc(b.stride * v->height);
    memset(b.data, 0x5a, b.stride * v->height);
    mpr_render_params cpu_prm;
    mpr_render_params_init(&cpu_prm);
    mpr_status sa = mpr_render_2d(cpu, t, v, &cpu_prm, &a);
    mpr_status sb = mpr_render_2d(gpu, t, v, prm, &b);
    if (sa != MPR_OK || sb != MPR_OK) {
        ok(0, "%s: renders (cpu %s, cuda %s: %s)", name, mpr_status_name(sa), mpr_status_name(sb),
           mpr_backend_errmsg(gpu));
        goto done;
    }
    {
        size_t diff = 0, bad = 0, pad_bad = 0;
        double fmax = 0;
        for (uint32_t r = 0; r < v->height; r++) {
            const uint8_t *ra = (uint8_t *)a.data + r * a.stride;
            const uint8_t *rb = (uint8_t *)b.data + r * b.stride;
            for (uint32_t i = 0; i < b.stride - v->width; i++) pad_bad += rb[v->width + i] != 0x5a;
            for (uint32_t i = 0; i < v->width; i++) {
                if (rb[i] != 0 && rb[i] != 255) { bad++; continue; }
                if (ra[i] == rb[i]) continue;
                diff++;
                double f = fabs(f_at(t, v, 0, i, v->height - 1 - r, 0));
                if (!(f <= F_BOUND)) bad++;
                if (f > fmax) fmax = f;
            }
        }
        if (!ok(bad == 0 && pad_bad == 0, "%s: %ux%u mask equals the CPU's (%zu differ, all |f| <= %g)",
                name, v->width, v->height, diff, F_BOUND))
            diag("  %zu pixels differ beyond the bound (max |f| %g), %zu padding bytes written",
                 bad, fmax, pad_bad);
        else if (diff)
            diag("  %zu pixels differ, max |f| there %g", diff, fmax);
    }
done:
    mpr_image_release(&a);
    free(b.data);
}

/* Renders 3D on both backends and compares depth, normals and shading. */
static void cmp_3d(const char *name, const mpr_tape *t, const mpr_view *v,
                   const mpr_render_params *prm) {
    mpr_image da, na, sa_, db, nb, sb_;
    mpr_image_alloc(&da, v->width, v->height, MPR_PIXEL_GRAY16);
    mpr_image_alloc(&na, v->width, v->height, MPR_PIXEL_RGB8);
    mpr_image_alloc(&sa_, v->width, v->height, MPR_PIXEL_GRAY8);
    mpr_image_alloc(&db, v->width, v->height, MPR_PIXEL_GRAY16);
    mpr_image_alloc(&nb, v->width, v->height, MPR_PIXEL_RGB8);
    mpr_image_alloc(&sb_, v->width, v->height, MPR_PIXEL_GRAY8);
    mpr_render_params cpu_prm;
    mpr_render_params_init(&cpu_prm);
    mpr_status s1 = mpr_render_3d(cpu, t, v, &cpu_prm, &da, &na, &sa_);
    mpr_status s2 = mpr_render_3d(gpu, t, v, prm, &db, &nb, &sb_);
    if (s1 != MPR_OK || s2 != MPR_OK) {
        ok(0, "%s: renders (cpu %s, cuda %s: %s)", name, mpr_status_name(s1), mpr_status_name(s2),
           mpr_backend_errmsg(gpu));
        goto done;
    }
    {
        size_t ddiff = 0, dbad = 0, same = 0, nbig = 0, sbig = 0;
        int nmax = 0, smax = 0;
        double fmax = 0;
        for (uint32_t r = 0; r < v->height; r++) {
            const uint16_t *a = (uint16_t *)((uint8_t *)da.data + r * da.stride);
            const uint16_t *b = (uint16_t *)((uint8_t *)db.data + r * db.stride);
            const uint8_t *an = (uint8_t *)na.data + r * na.stride;
            const uint8_t *bn = (uint8_t *)nb.data + r * nb.stride;
            const uint8_t *as = (uint8_t *)sa_.data + r * sa_.stride;
            const uint8_t *bs = (uint8_t *)sb_.data + r * sb_.stride;
            uint32_t j = v->height - 1 - r;
            for (uint32_t i = 0; i < v->width; i++) {
                if (a[i] != b[i]) {
                    ddiff++;
                    if (b[i] > v->depth) { dbad++; continue; }
                    /* The nearer of the two voxels is filled on one side only. */
                    uint32_t k = (a[i] > b[i] ? a[i] : b[i]) - 1;
                    double f = fabs(f_at(t, v, 1, i, j, k));
                    if (!(f <= F_BOUND)) dbad++;
                    if (f > fmax) fmax = f;
                    continue;
                }
                same++;
                int m = 0;
                for (int c = 0; c < 3; c++) {
                    int d = abs((int)an[3 * i + c] - (int)bn[3 * i + c]);
                    if (d > m) m = d;
                }
                if (m > 1) nbig++;
                if (m > nmax) nmax = m;
                int ds = abs((int)as[i] - (int)bs[i]);
                if (ds > 1) sbig++;
                if (ds > smax) smax = ds;
            }
        }
        if (!ok(dbad == 0, "%s: %ux%ux%u depth equals the CPU's (%zu differ, all |f| <= %g)", name,
                v->width, v->height, v->depth, ddiff, F_BOUND))
            diag("  %zu pixels differ beyond the bound (max |f| %g)", dbad, fmax);
        else if (ddiff)
            diag("  %zu pixels differ, max |f| there %g", ddiff, fmax);
        size_t lim = same / 1000;
        if (!ok(nbig <= lim && sbig <= lim, "%s: normals and shading within 1/255 (max %d, %d)",
                name, nmax, smax))
            diag("  %zu normals and %zu shades differ by more than 1 (of %zu pixels)", nbig, sbig, same);
    }
done:
    mpr_image_release(&da); mpr_image_release(&na); mpr_image_release(&sa_);
    mpr_image_release(&db); mpr_image_release(&nb); mpr_image_release(&sb_);
}

static mpr_tape *compile(mpr_tree *t) {
    mpr_tape *tape = NULL;
    if (!t || mpr_tape_compile(t, &tape) != MPR_OK) tape = NULL;
    mpr_tree_unref(t);
    return tape;
}

static mpr_tree *lin(float a, float b, float c, float d) {
    return mpr_tree_add(mpr_tree_add(mpr_tree_add(mpr_tree_mul(mpr_tree_const(a), mpr_tree_x()),
                                                  mpr_tree_mul(mpr_tree_const(b), mpr_tree_y())),
                                     mpr_tree_mul(mpr_tree_const(c), mpr_tree_z())),
                        mpr_tree_const(d));
}

/* Each op on shapes whose boundary crosses the view; a union keeps a
 * min/max to shorten around it. */
static void test_ops(void) {
    static const int ops[] = {MPR_OP_NEG, MPR_OP_ABS, MPR_OP_SQUARE, MPR_OP_SQRT, MPR_OP_SIN,
                              MPR_OP_COS, MPR_OP_TAN, MPR_OP_ASIN, MPR_OP_ACOS, MPR_OP_ATAN,
                              MPR_OP_EXP, MPR_OP_LOG, MPR_OP_ADD, MPR_OP_SUB, MPR_OP_MUL,
                              MPR_OP_DIV, MPR_OP_MIN, MPR_OP_MAX, MPR_OP_ATAN2, MPR_OP_POW,
                              MPR_OP_MOD};
    mpr_view v2, v3;
    mpr_view_init(&v2, 100, 37, 0);
    mpr_view_init(&v3, 40, 30, 20);
    mpr_view_perspective(&v3, 0.3);
    mpr_render_params prm;
    mpr_render_params_init(&prm);
    for (size_t o = 0; o < sizeof ops / sizeof *ops; o++) {
        int op = ops[o];
        mpr_tree *e = mpr_op_arity(op) == 1
            ? mpr_tree_unary(op, lin(1.9f, 0.8f, -0.6f, 0.1f))
            : mpr_tree_binary(op, lin(1.9f, 0.8f, -0.6f, 0.1f), lin(-0.3f, 1.5f, -0.9f, 1.3f));
        /* f = min(op(...) - 0.3, |(x - 0.6, y + 0.5)| - 0.2): a small disc too. */
        mpr_tree *disc = mpr_tree_sub(mpr_tree_sqrt(mpr_tree_add(
            mpr_tree_square(mpr_tree_sub(mpr_tree_x(), mpr_tree_const(0.6f))),
            mpr_tree_square(mpr_tree_add(mpr_tree_y(), mpr_tree_const(0.5f))))), mpr_tree_const(0.2f));
        mpr_tape *t = compile(mpr_tree_min(mpr_tree_sub(e, mpr_tree_const(0.3f)), disc));
        char name[64];
        snprintf(name, sizeof name, "op %s", mpr_op_name(op));
        if (!t) { ok(0, "%s: compiles", name); continue; }
        cmp_2d(name, t, &v2, &prm);
        cmp_3d(name, t, &v3, &prm);
        mpr_tape_free(t);
    }
    /* Degenerate tapes: a variable, a constant, NaN. */
    mpr_tape *tx = compile(mpr_tree_x());
    mpr_tape *tc = compile(mpr_tree_const(-1.0f));
    mpr_tape *tn = compile(mpr_tree_const(NAN));
    if (tx) { cmp_2d("f = x", tx, &v2, &prm); cmp_3d("f = x", tx, &v3, &prm); }
    if (tc) { cmp_2d("f = -1", tc, &v2, &prm); cmp_3d("f = -1", tc, &v3, &prm); }
    if (tn) { cmp_2d("f = NaN", tn, &v2, &prm); cmp_3d("f = NaN", tn, &v3, &prm); }
    mpr_tape_free(tx); mpr_tape_free(tc); mpr_tape_free(tn);
}

static mpr_tape *load_model(const char *name) {
    const char *dir = tap_models_dir();
    if (!dir) return NULL;
    char path[1024];
    snprintf(path, sizeof path, "%s/%s.vm", dir, name);
    mpr_tree *tree = NULL;
    if (mpr_tree_load(path, MPR_FORMAT_AUTO, 0, &tree) != MPR_OK) return NULL;
    return compile(tree);
}

static void test_models(void) {
    static const char *m2[] = {"text", "gears-2d"};
    static const char *m3[] = {"architecture", "gears-3d", "bear", "hello-world"};
    static const uint32_t s2[][2] = {{1, 1}, {100, 37}, {256, 256}, {1000, 777}};
    static const uint32_t s3[][3] = {{1, 1, 1}, {100, 37, 50}, {64, 64, 64}, {256, 256, 256}};
    mpr_render_params prm;
    mpr_render_params_init(&prm);
    if (!tap_models_dir()) { tap_skip(1, "MPR_MODELS not set"); return; }
    for (size_t m = 0; m < 2; m++) {
        mpr_tape *t = load_model(m2[m]);
        if (!ok(t != NULL, "%s loads", m2[m])) continue;
        for (size_t s = 0; s < sizeof s2 / sizeof *s2; s++) {
            mpr_view v;
            mpr_view_init(&v, s2[s][0], s2[s][1], 0);
            cmp_2d(m2[m], t, &v, &prm);
        }
        mpr_view v;
        mpr_view_init(&v, 333, 256, 0);
        mpr_view_perspective(&v, 0.3);
        v.matrix[0][1] = 0.2;          /* a shear, so x depends on y */
        cmp_2d(m2[m], t, &v, &prm);
        mpr_tape_free(t);
    }
    for (size_t m = 0; m < 4; m++) {
        mpr_tape *t = load_model(m3[m]);
        if (!ok(t != NULL, "%s loads", m3[m])) continue;
        for (size_t s = 0; s < sizeof s3 / sizeof *s3; s++) {
            mpr_view v;
            mpr_view_init(&v, s3[s][0], s3[s][1], s3[s][2]);
            mpr_view_perspective(&v, 0.3);
            cmp_3d(m3[m], t, &v, &prm);
        }
        mpr_view v;
        mpr_view_init(&v, 200, 150, 120);     /* no perspective, other bounds */
        v.lower[2] = -1.5; v.upper[2] = 1.2;
        cmp_3d(m3[m], t, &v, &prm);
        mpr_tape_free(t);
    }
}

/* Precision, brute force, stats, misuse, tape switching. */
static void test_modes(void) {
    mpr_tape *text = load_model("text"), *arch = load_model("architecture");
    if (!text || !arch) { tap_skip(1, "models missing"); mpr_tape_free(text); mpr_tape_free(arch); return; }
    mpr_view v2, v3;
    mpr_view_init(&v2, 512, 384, 0);
    mpr_view_init(&v3, 160, 128, 144);
    mpr_view_perspective(&v3, 0.3);
    mpr_render_params prm;
    mpr_render_params_init(&prm);
    prm.precision = MPR_PRECISION_FAST;
    cmp_2d("text, fast", text, &v2, &prm);
    cmp_3d("architecture, fast", arch, &v3, &prm);
    mpr_render_params_init(&prm);
    prm.brute = 1;
    cmp_2d("text, brute", text, &v2, &prm);
    cmp_3d("architecture, brute", arch, &v3, &prm);

    /* Switching tapes re-uploads. */
    mpr_render_params_init(&prm);
    cmp_2d("text again", text, &v2, &prm);
    cmp_3d("architecture again", arch, &v3, &prm);

    /* f64 against the CPU's f64. */
    mpr_render_params_init(&prm);
    prm.precision = MPR_PRECISION_F64;
    cmp_2d("text, f64", text, &v2, &prm);
    cmp_3d("architecture, f64", arch, &v3, &prm);
    mpr_image img;
    mpr_image_alloc(&img, v2.width, v2.height, MPR_PIXEL_GRAY8);
    mpr_status st;

    /* Statistics add up and agree with the CPU's. */
    mpr_view vs;
    mpr_view_init(&vs, 1024, 1024, 0);
    mpr_stats sc, sg;
    mpr_render_params pc, pg;
    mpr_render_params_init(&pc); mpr_render_params_init(&pg);
    pc.stats = &sc; pg.stats = &sg;
    mpr_image m1;
    mpr_image_alloc(&m1, 1024, 1024, MPR_PIXEL_GRAY8);
    mpr_render_2d(cpu, text, &vs, &pc, &m1);
    st = mpr_render_2d(gpu, text, &vs, &pg, &m1);
    ok(st == MPR_OK && sg.levels == 2 && sg.tiles[0] == 256 &&
           sg.tiles[0] == sg.filled[0] + sg.empty[0] + sg.ambiguous[0] &&
           sg.tiles[1] == 64 * sg.ambiguous[0] &&
           sg.tiles[1] == sg.filled[1] + sg.empty[1] + sg.ambiguous[1] &&
           sg.points == 64 * sg.ambiguous[1] && sg.samples == 1024u * 1024u &&
           sg.root_clauses == mpr_tape_clause_count(text),
       "2D stats add up (tiles %llu/%llu, ambiguous %llu/%llu, points %llu)",
       (unsigned long long)sg.tiles[0], (unsigned long long)sg.tiles[1],
       (unsigned long long)sg.ambiguous[0], (unsigned long long)sg.ambiguous[1],
       (unsigned long long)sg.points);
    double r1 = sc.ambiguous[1] ? (double)sg.ambiguous[1] / sc.ambiguous[1] : 0;
    ok(r1 > 0.9 && r1 < 1.1 && sg.tape_sum[1] > 0 && sg.device_ms > 0,
       "2D stats near the CPU's: ambiguous 8^2 %llu vs %llu, mean tape %.1f vs %.1f, device %.3f ms",
       (unsigned long long)sg.ambiguous[1], (unsigned long long)sc.ambiguous[1],
       sg.tiles[1] ? sg.tape_sum[1] / sg.tiles[1] : 0, sc.tiles[1] ? sc.tape_sum[1] / sc.tiles[1] : 0,
       sg.device_ms);
    mpr_image_release(&m1);
    mpr_image d3;
    mpr_image_alloc(&d3, v3.width, v3.height, MPR_PIXEL_GRAY16);
    st = mpr_render_3d(gpu, arch, &v3, &pg, &d3, NULL, NULL);
    uint64_t sum3 = 0;
    for (int l = 0; l < 3; l++) sum3 += sg.tiles[l];
    ok(st == MPR_OK && sg.levels == 3 && sum3 > 0 &&
           sg.tiles[0] + sg.culled[0] == 3ull * 2 * 3 &&
           sg.tiles[1] == sg.filled[1] + sg.empty[1] + sg.ambiguous[1] &&
           sg.tiles[1] + sg.culled[1] <= 64 * sg.ambiguous[0] && sg.points > 0,
       "3D stats add up (tiles %llu %llu %llu, culled %llu %llu %llu, points %llu)",
       (unsigned long long)sg.tiles[0], (unsigned long long)sg.tiles[1], (unsigned long long)sg.tiles[2],
       (unsigned long long)sg.culled[0], (unsigned long long)sg.culled[1], (unsigned long long)sg.culled[2],
       (unsigned long long)sg.points);
    mpr_image_release(&d3);
    mpr_image_release(&img);
    mpr_tape_free(text);
    mpr_tape_free(arch);
}

/* A tape pool far too small: tiles keep their parents' tapes and the
 * pool grows for the next frame (right images), or, when growing is
 * forbidden, the render fails with a message. */
static void test_tiny_pool(void) {
    mpr_tape *text = load_model("text"), *bear = load_model("bear");
    if (!text || !bear) { tap_skip(1, "models missing"); mpr_tape_free(text); mpr_tape_free(bear); return; }
    mpr_backend *saved = gpu, *small = NULL;
    mpr_backend_options opts;
    mpr_backend_options_init(&opts);
    opts.pool_bytes = 4096;
    mpr_status st = mpr_backend_new_with("cuda", &opts, &small);
    if (ok(st == MPR_OK, "backend with a 4 KiB pool")) {
        gpu = small;
        mpr_render_params prm;
        mpr_render_params_init(&prm);
        mpr_view v2, v3;
        mpr_view_init(&v2, 640, 480, 0);
        mpr_view_init(&v3, 128, 128, 128);
        mpr_view_perspective(&v3, 0.3);
        cmp_2d("text, tiny pool", text, &v2, &prm);
        cmp_3d("bear, tiny pool", bear, &v3, &prm);
        gpu = saved;
        mpr_backend_free(small);
    }
    opts.pool_fixed = 1;
    small = NULL;
    st = mpr_backend_new_with("cuda", &opts, &small);
    if (ok(st == MPR_OK, "backend with a fixed 4 KiB pool")) {
        mpr_view v2;
        mpr_view_init(&v2, 640, 480, 0);
        mpr_image img;
        mpr_image_alloc(&img, 640, 480, MPR_PIXEL_GRAY8);
        st = mpr_render_2d(small, text, &v2, NULL, &img);
        ok(st == MPR_ERR_LIMIT && strstr(mpr_backend_errmsg(small), "pool"),
           "fixed tiny pool: %s (%s)", mpr_status_name(st), mpr_backend_errmsg(small));
        mpr_image_release(&img);
        mpr_backend_free(small);
    }
    mpr_tape_free(text);
    mpr_tape_free(bear);
}

/* The pipeline's other shapes (gpu/README.md "tuning"): larger root
 * tiles (another level), slot arrays in device memory, other root group
 * sizes, rebalanced tapes, no graphs; each frame twice (the second adapts
 * its buffers). */
static void test_paths(void) {
    mpr_tape *text = load_model("text"), *gears = load_model("gears-3d"), *pros = load_model("prospero");
    if (!text || !gears) { tap_skip(1, "models missing"); mpr_tape_free(text); mpr_tape_free(gears); mpr_tape_free(pros); return; }
    static const char *const tunings[] = {"root2d=256,root3d=256", "root2d=512", "space=1",
                                          "threads2d=96,threads3d=32", "rebalance=1", "graph=0,keep=2"};
    static const uint32_t sizes[][3] = {{256, 200, 120}, {700, 513, 130}};
    mpr_backend *saved = gpu;
    for (size_t k = 0; k < sizeof tunings / sizeof *tunings; k++) {
        mpr_backend_options o;
        mpr_backend_options_init(&o);
        o.tuning = tunings[k];
        mpr_backend *be = NULL;
        if (!ok(mpr_backend_new_with("cuda", &o, &be) == MPR_OK, "backend with tuning %s", tunings[k])) continue;
        gpu = be;
        for (int m = 0; m < 2; m++) {
            mpr_render_params prm;
            mpr_render_params_init(&prm);
            mpr_view v2, v3;
            mpr_view_init(&v2, sizes[m][0], sizes[m][1], 0);
            mpr_view_init(&v3, sizes[m][1], sizes[m][1], sizes[m][2]);
            mpr_view_perspective(&v3, 0.3);
            char n2[96], n3[96];
            snprintf(n2, sizeof n2, "%s: text %ux%u", tunings[k], sizes[m][0], sizes[m][1]);
            snprintf(n3, sizeof n3, "%s: gears-3d %ux%ux%u", tunings[k], sizes[m][1], sizes[m][1], sizes[m][2]);
            for (int rep = 0; rep < 2; rep++) {
                cmp_2d(n2, text, &v2, &prm);
                cmp_3d(n3, gears, &v3, &prm);
            }
            if (pros && m == 1) cmp_2d(n2, pros, &v2, &prm);
        }
        gpu = saved;
        mpr_backend_free(be);
    }
    {
        mpr_backend_options o;
        mpr_backend_options_init(&o);
        o.tuning = "root2d=100";
        mpr_backend *be = NULL;
        mpr_status st = mpr_backend_new_with("cuda", &o, &be);
        ok(st == MPR_ERR_INVALID && be == NULL, "a bad tuning string is refused: %s", mpr_errmsg());
    }
    mpr_tape_free(text);
    mpr_tape_free(gears);
    mpr_tape_free(pros);
}

static void test_quick(void) {
    mpr_tape *text = load_model("text"), *arch = load_model("architecture");
    mpr_render_params prm;
    mpr_render_params_init(&prm);
    if (text) {
        mpr_view v;
        mpr_view_init(&v, 300, 200, 0);
        cmp_2d("text (quick)", text, &v, &prm);
    }
    if (arch) {
        mpr_view v;
        mpr_view_init(&v, 96, 80, 72);
        mpr_view_perspective(&v, 0.3);
        cmp_3d("architecture (quick)", arch, &v, &prm);
    }
    if (!text && !arch) tap_skip(1, "models missing");
    mpr_tape_free(text);
    mpr_tape_free(arch);
}

int main(void) {
    if (!mpr_backend_available("cuda")) tap_skip_all("CUDA backend not compiled in");
    mpr_status st = mpr_backend_new("cuda", -1, &gpu);
    if (st == MPR_ERR_NOBACKEND) {
        char why[600];
        snprintf(why, sizeof why, "no CUDA device (%s)", mpr_errmsg());
        tap_skip_all(why);
    }
    tap_plan(0);
    if (!ok(st == MPR_OK, "cuda backend opens (%s)", mpr_errmsg())) return tap_done();
    diag("device: %s", mpr_backend_device(gpu));
    if (mpr_backend_new("cpu", -1, &cpu) != MPR_OK) { ok(0, "cpu backend"); return tap_done(); }
    const char *q = getenv("MPR_CUDA_TEST_QUICK");
    quick = q && *q && *q != '0';
    if (quick) {
        test_quick();
    } else {
        test_ops();
        test_models();
        test_modes();
        test_paths();
        test_tiny_pool();
    }
    mpr_backend_free(gpu);
    mpr_backend_free(cpu);
    return tap_done();
}
