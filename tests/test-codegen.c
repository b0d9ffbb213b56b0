/*
 * test-codegen.c - generated code (libmpr/core/codegen.h) against the
 * interpreter, in C (compiled by the C compiler that built this test) and
 * in OpenCL C (built and run by the first OpenCL device, when there is
 * one).
 *
 * Tapes: random expressions (every op, wild constants) and the shared
 * models hello-world and bear when MPR_MODELS has them. For each tape:
 *   - points: PREFIX_pt = mpr__eval_point, bit for bit;
 *   - boxes: PREFIX_iv = mpr__eval_interval (bounds bit for bit, and the
 *     packed choice words = the interpreter's per-clause choices);
 *   - derivatives: PREFIX_dv = mpr__eval_deriv, bit for bit;
 *   - guided, with the choices cin of a box B: PREFIX_pt_g and PREFIX_dv_g
 *     at points of B = the unguided values; PREFIX_iv_g over a sub-box S
 *     of B = mpr__eval_interval of the tape shortened by cin
 *     (mpr__tape_shorten) over S; its cout keeps cin's decided choices, and
 *     PREFIX_pt_g with cout at points of S = the unguided values.
 * OpenCL's library functions (sin, exp, ...) may differ from glibc's by
 * ulps, so there values must agree to 1e-4 (relative) where C demands bits,
 * and choices may differ only where an interval bound is within 1e-4 of
 * deciding (counted; at most 1 % of them).
 */
#include "config.h"
#include "mpr.h"
#include "core/codegen.h"
#include "core/eval.h"
#include "core/tape.h"
#include "backend/backend.h"
#include "randexpr.h"
#include "tap.h"

#include <dlfcn.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#ifdef MPR_HAVE_OPENCL
#include "opencl/opencl-jit.h"
#endif

#ifdef MPR_HAVE_CUDA
#include "cuda/cuda-jit.h"
#include <cuda_runtime_api.h>
#endif

#ifndef MPR_TEST_CC
#define MPR_TEST_CC "cc"
#endif

#define N_RANDOM 24
#define N_PTS 128
#define N_BOX 24
#define MAX_TAPES (N_RANDOM + 4)

typedef struct tcase {
    char name[64];
    mpr_tape *tape;
    const mpr__tape *t;
    uint32_t n_choices, words;
} tcase;

static tcase cases[MAX_TAPES];
static int n_cases;

/* ---- how a dialect runs the kernels ------------------------------------- */

enum { K_PT = 0, K_DV = 1, K_IV = 2 };

/* Runs kernel `kind` of tape tc over n items: points (x, y, z; out 1 or 4
 * floats per item) or boxes (box: 6 floats; out: 2), guided by cin when
 * not NULL (stride n), recording cout (iv only; stride n). ref does the
 * same with the dialect's reference: the interpreter, where a guided
 * interval evaluates the tape shortened by cin and points ignore cin. */
typedef int (*run_fn)(void *ctx, int tc, int kind, uint32_t n, const float *x, const float *y, const float *z,
                      const float *box, const uint32_t *cin, float *out, uint32_t *cout);

typedef struct runner {
    const char *name;
    void *ctx;
    run_fn run, ref;
} runner;

static uint32_t bits(float f) { uint32_t u; memcpy(&u, &f, 4); return u; }
static int same(float a, float b) { return (a != a && b != b) || bits(a) == bits(b); }

static void add_case(const char *name, mpr_tape *tape) {
    tcase *c = &cases[n_cases++];
    snprintf(c->name, sizeof c->name, "%s", name);
    c->tape = tape;
    c->t = mpr__tape_get(tape);
    c->n_choices = mpr__cg_choice_count(c->t);
    c->words = (c->n_choices + 15) / 16;
}

/* ---- the checks, for one runner ----------------------------------------- */

static void rnd_box(rx_rng *r, float *b) {
    mpr_interval pb[3];
    rx_box(r, pb);
    for (int a = 0; a < 3; a++) {
        /* Mostly small boxes, where choices decide something. */
        if (rx_next(r) % 3) {
            float c = rx_in(r, pb[a]), w = (float)(rx_unit(r) * 0.3);
            pb[a].lower = c - w;
            pb[a].upper = c + w;
        }
        b[2 * a] = pb[a].lower;
        b[2 * a + 1] = pb[a].upper;
    }
}

static float rnd_in(rx_rng *r, float lo, float hi) {
    mpr_interval i = {lo, hi};
    return rx_in(r, i);
}

static int count_diff(const float *a, const float *b, size_t n) {
    int d = 0;
    for (size_t i = 0; i < n; i++) d += !same(a[i], b[i]);
    return d;
}

static void check_case(const runner *R, int ci, rx_rng *rng) {
    const tcase *c = &cases[ci];
    size_t W = c->words ? c->words : 1;
    float *xs = calloc(N_PTS, 4), *ys = calloc(N_PTS, 4), *zs = calloc(N_PTS, 4);
    float *o1 = calloc(4 * N_PTS, 4), *o2 = calloc(4 * N_PTS, 4);
    float *box = calloc(6 * N_BOX, 4), *sub = calloc(6 * N_BOX, 4);
    uint32_t *cin = calloc(W * N_PTS, 4), *cb = calloc(W * N_BOX, 4), *cb2 = calloc(W * N_BOX, 4);
    uint32_t *cg = calloc(W * N_BOX, 4);
    if (!xs || !ys || !zs || !o1 || !o2 || !box || !sub || !cin || !cb || !cb2 || !cg) {
        ok(0, "%s %s: out of memory", R->name, c->name);
        goto done;
    }
    for (int i = 0; i < N_PTS; i++) {
        xs[i] = (float)(rx_unit(rng) * 2.4 - 1.2);
        ys[i] = (float)(rx_unit(rng) * 2.4 - 1.2);
        zs[i] = (float)(rx_unit(rng) * 2.4 - 1.2);
    }
    xs[0] = ys[0] = zs[0] = 0.0f;
    for (int k = K_PT; k <= K_DV; k++) {
        size_t m = (k == K_DV ? 4 : 1) * (size_t)N_PTS;
        int bad = R->run(R->ctx, ci, k, N_PTS, xs, ys, zs, NULL, NULL, o1, NULL) ||
                  R->ref(R->ctx, ci, k, N_PTS, xs, ys, zs, NULL, NULL, o2, NULL);
        int d = bad ? -1 : count_diff(o1, o2, m);
        for (size_t i = 0; i < m && d > 0; i++)
            if (!same(o1[i], o2[i])) { diag("%s: %a, reference %a (item %zu)", c->name, o1[i], o2[i], i); break; }
        ok(d == 0, "%s %s: %s (%d differ)", R->name, c->name, k == K_PT ? "points" : "derivatives", d);
    }
    for (int b = 0; b < N_BOX; b++) rnd_box(rng, box + 6 * b);
    int bad = R->run(R->ctx, ci, K_IV, N_BOX, NULL, NULL, NULL, box, NULL, o1, cb) ||
              R->ref(R->ctx, ci, K_IV, N_BOX, NULL, NULL, NULL, box, NULL, o2, cb2);
    int d = bad ? -1 : count_diff(o1, o2, 2 * N_BOX);
    int dc = bad ? -1 : memcmp(cb, cb2, 4 * c->words * N_BOX) != 0;
    ok(d == 0 && dc == 0, "%s %s: intervals (%d bounds differ), choice words (%s)", R->name, c->name, d,
       dc ? "differ" : "equal");

    /* Guided by the choices of box b: points of b, and a sub-box of b. */
    int gp = 0, gi = 0, gc = 0;
    for (int b = 0; b < N_BOX && !bad; b++) {
        const float *B = box + 6 * b;
        for (int i = 0; i < N_PTS; i++) {
            xs[i] = rnd_in(rng, B[0], B[1]);
            ys[i] = rnd_in(rng, B[2], B[3]);
            zs[i] = rnd_in(rng, B[4], B[5]);
            for (uint32_t w = 0; w < c->words; w++) cin[(size_t)w * N_PTS + i] = cb2[(size_t)w * N_BOX + b];
        }
        for (int k = K_PT; k <= K_DV && !bad; k++) {
            size_t m = (k == K_DV ? 4 : 1) * (size_t)N_PTS;
            bad = R->run(R->ctx, ci, k, N_PTS, xs, ys, zs, NULL, cin, o1, NULL) ||
                  R->ref(R->ctx, ci, k, N_PTS, xs, ys, zs, NULL, NULL, o2, NULL);
            if (!bad) gp += count_diff(o1, o2, m);
        }
        for (int a = 0; a < 3; a++) {
            float u = rnd_in(rng, B[2 * a], B[2 * a + 1]), v = rnd_in(rng, B[2 * a], B[2 * a + 1]);
            sub[6 * b + 2 * a] = fminf(u, v);
            sub[6 * b + 2 * a + 1] = fmaxf(u, v);
        }
    }
    if (!bad)
        bad = R->run(R->ctx, ci, K_IV, N_BOX, NULL, NULL, NULL, sub, cb2, o1, cg) ||
              R->ref(R->ctx, ci, K_IV, N_BOX, NULL, NULL, NULL, sub, cb2, o2, NULL);
    if (!bad) gi = count_diff(o1, o2, 2 * N_BOX);
    for (int b = 0; b < N_BOX && !bad; b++) {
        /* Decided choices stay decided; the new ones steer points of the sub-box. */
        for (uint32_t k = 0; k < c->n_choices; k++) {
            size_t w = (size_t)(k / 16) * N_BOX + b;
            uint32_t s = 2 * (k % 16), was = (cb2[w] >> s) & 3u, now = (cg[w] >> s) & 3u;
            gc += was && was != now;
        }
        const float *S = sub + 6 * b;
        for (int i = 0; i < N_PTS; i++) {
            xs[i] = rnd_in(rng, S[0], S[1]);
            ys[i] = rnd_in(rng, S[2], S[3]);
            zs[i] = rnd_in(rng, S[4], S[5]);
            for (uint32_t w = 0; w < c->words; w++) cin[(size_t)w * N_PTS + i] = cg[(size_t)w * N_BOX + b];
        }
        bad = R->run(R->ctx, ci, K_PT, N_PTS, xs, ys, zs, NULL, cin, o1, NULL) ||
              R->ref(R->ctx, ci, K_PT, N_PTS, xs, ys, zs, NULL, NULL, o2, NULL);
        if (!bad) gc += count_diff(o1, o2, N_PTS);
    }
    ok(!bad && !gp && !gi && !gc, "%s %s: guided (%d points, %d interval bounds, %d choices differ)", R->name,
       c->name, gp, gi, gc);
done:
    free(xs); free(ys); free(zs); free(o1); free(o2); free(box); free(sub); free(cin); free(cb); free(cb2);
    free(cg);
}

/* The OpenCL compiler (PoCL) is slow on large modules: it gets a few of the
 * random tapes and hello-world. */
static int subset_models = 1;      /* 0: random tapes only (NVRTC without a GPU) */
static int in_subset(int i) { return i < 3 || (subset_models && !strcmp(cases[i].name, "hello-world")); }

static void check_all(const runner *R, int subset) {
    rx_rng rng = {0x9e3779b97f4a7c15ull};
    for (int i = 0; i < n_cases; i++)
        if (!subset || in_subset(i)) check_case(R, i, &rng);
}

/* ---- the module text ------------------------------------------------------- */

static char *module_text(mpr__cg_dialect d, const char *extra, size_t *len) {
    mpr__cg_text all = {0};
    int first = 1, last = n_cases - 1;
    if (d != MPR__CG_C) while (last > 0 && !in_subset(last)) last--;
    for (int i = 0; i < n_cases; i++) {
        if (d != MPR__CG_C && !in_subset(i)) continue;
        char prefix[32];
        snprintf(prefix, sizeof prefix, "t%d", i);
        mpr__cg_options o = {0};
        o.dialect = d;
        o.what = MPR__CG_PT | MPR__CG_IV | MPR__CG_DV | MPR__CG_GUIDED | MPR__CG_KERNELS;
        if (d == MPR__CG_C) o.what |= MPR__CG_BRUTE | MPR__CG_TILED;
        o.sound = 1;
        o.prefix = prefix;
        o.no_prelude = !first;
        o.extra = i == last ? extra : NULL;
        first = 0;
        o.outline = (i % 3 == 1) ? MPR__CG_IV | MPR__CG_DV : 0;   /* both ways of calling rules */
        mpr__cg_text one;
        if (mpr__cg_generate(cases[i].t, &o, &one) != MPR_OK) {
            diag("codegen %s: %s", cases[i].name, mpr_errmsg());
            mpr__cg_text_free(&one);
            mpr__cg_text_free(&all);
            return NULL;
        }
        mpr__cg_append(&all, one.s, one.len);
        mpr__cg_text_free(&one);
    }
    if (all.failed) { mpr__cg_text_free(&all); return NULL; }
    *len = all.len;
    return all.s;
}

/* ---- C ----------------------------------------------------------------------- */

typedef void (*k_pt_t)(uint32_t, const float *, const float *, const float *, float *);
typedef void (*k_pt_g_t)(uint32_t, const float *, const float *, const float *, float *, const uint32_t *);
typedef void (*k_iv_t)(uint32_t, const float *, float *, uint32_t *);
typedef void (*k_iv_g_t)(uint32_t, const float *, float *, const uint32_t *, uint32_t *);

static const char *const kname[3] = {"k_pt", "k_dv", "k_iv"};

static int c_run(void *ctx, int tc, int kind, uint32_t n, const float *x, const float *y, const float *z,
                 const float *box, const uint32_t *cin, float *out, uint32_t *cout) {
    char name[64];
    snprintf(name, sizeof name, "t%d_%s%s", tc, kname[kind], cin ? "_g" : "");
    void *p = dlsym(ctx, name);
    if (!p) { diag("no %s", name); return 1; }
    if (kind == K_IV && cin) { k_iv_g_t f; memcpy(&f, &p, sizeof p); f(n, box, out, cin, cout); }
    else if (kind == K_IV) { k_iv_t f; memcpy(&f, &p, sizeof p); f(n, box, out, cout); }
    else if (cin) { k_pt_g_t f; memcpy(&f, &p, sizeof p); f(n, x, y, z, out, cin); }
    else { k_pt_t f; memcpy(&f, &p, sizeof p); f(n, x, y, z, out); }
    return 0;
}

/* The host interpreter (eval.c, shorten.c). */
static int c_ref(void *ctx, int tc, int kind, uint32_t n, const float *x, const float *y, const float *z,
                 const float *box, const uint32_t *cin, float *out, uint32_t *cout) {
    (void)ctx;
    const tcase *c = &cases[tc];
    const mpr__tape *t = c->t;
    size_t ns = t->n_slots + 1, W = c->words ? c->words : 1;
    void *slots = calloc(ns, sizeof(mpr__dv));
    uint8_t *ch = calloc(t->n_clauses + 1, 1);
    uint32_t *w = calloc(W, 4);
    mpr__clause *sc = calloc(t->n_clauses + 1, sizeof *sc);
    mpr__shorten_scratch scr = {0};
    int bad = !slots || !ch || !w || !sc || mpr__shorten_scratch_reserve(&scr, t->n_slots) != 0;
    for (uint32_t i = 0; i < n && !bad; i++) {
        if (kind == K_PT) {
            out[i] = mpr__eval_point(t, slots, x[i], y[i], z[i]);
        } else if (kind == K_DV) {
            mpr__dv r = mpr__eval_deriv(t, slots, mpr__dv_make(x[i], 1, 0, 0), mpr__dv_make(y[i], 0, 1, 0),
                                       mpr__dv_make(z[i], 0, 0, 1));
            out[4 * i] = r.v; out[4 * i + 1] = r.dx; out[4 * i + 2] = r.dy; out[4 * i + 3] = r.dz;
        } else {
            const float *b = box + 6 * (size_t)i;
            mpr__iv bx = mpr__iv_make(b[0], b[1]), by = mpr__iv_make(b[2], b[3]), bz = mpr__iv_make(b[4], b[5]);
            mpr__iv r;
            if (cin) {
                for (size_t k = 0; k < c->words; k++) w[k] = cin[k * n + i];
                mpr__cg_choices_unpack(t, w, ch);
                mpr__tape st;
                bad = mpr__tape_shorten(t, ch, &scr, sc, &st) != 0;
                if (!bad) r = mpr__eval_interval(&st, slots, bx, by, bz, NULL, 1);
            } else {
                r = mpr__eval_interval(t, slots, bx, by, bz, ch, 1);
                mpr__cg_choices_pack(t, ch, w);
                for (size_t k = 0; k < c->words; k++) cout[k * n + i] = w[k];
            }
            if (!bad) { out[2 * i] = r.lo; out[2 * i + 1] = r.hi; }
        }
    }
    mpr__shorten_scratch_release(&scr);
    free(slots); free(ch); free(w); free(sc);
    return bad;
}

/* The one-level compiled hierarchy = the brute force, bit for bit, in 2D
 * and in 3D under the benchmark camera. */
typedef void (*k_b2_t)(mpr__xform, uint32_t, uint32_t, uint8_t *);
typedef void (*k_b3_t)(mpr__xform, uint32_t, uint32_t, uint32_t, uint16_t *);
typedef void (*k_t2_t)(mpr__xform, uint32_t, uint32_t, uint32_t, float *, uint32_t *);
typedef void (*k_g2_t)(mpr__xform, uint32_t, uint32_t, uint32_t, const float *, const uint32_t *, uint8_t *);
typedef void (*k_t3_t)(mpr__xform, uint32_t, uint32_t, uint32_t, uint32_t, float *, uint32_t *);
typedef void (*k_g3_t)(mpr__xform, uint32_t, uint32_t, uint32_t, uint32_t, const float *, const uint32_t *, uint16_t *);
typedef void (*k_s2_t)(mpr__xform, uint32_t, uint32_t, uint32_t, uint32_t, const float *, const uint32_t *, float *,
                       uint32_t *);
typedef void (*k_s3_t)(mpr__xform, uint32_t, uint32_t, uint32_t, uint32_t, uint32_t, const float *, const uint32_t *,
                       float *, uint32_t *);

static void *c_sym(void *lib, int tc, const char *what) {
    char name[64];
    snprintf(name, sizeof name, "t%d_%s", tc, what);
    return dlsym(lib, name);
}

static void check_tiled(void *lib) {
    enum { W = 37, D = 24, T = 8, P = 16 };
    int bad2 = 0, bad3 = 0, bad22 = 0, bad33 = 0, decided = 0, tiles = 0;
    for (int tc = 0; tc < n_cases; tc++) {
        size_t words = cases[tc].words ? cases[tc].words : 1;
        void *p[8] = {c_sym(lib, tc, "k_brute2d"), c_sym(lib, tc, "k_tiles2d"), c_sym(lib, tc, "k_guided2d"),
                      c_sym(lib, tc, "k_brute3d"), c_sym(lib, tc, "k_tiles3d"), c_sym(lib, tc, "k_guided3d"),
                      c_sym(lib, tc, "k_subtiles2d"), c_sym(lib, tc, "k_subtiles3d")};
        if (!p[0] || !p[1] || !p[2] || !p[3] || !p[4] || !p[5] || !p[6] || !p[7]) { bad2++; continue; }
        k_s2_t s2; k_s3_t s3;
        memcpy(&s2, &p[6], sizeof s2); memcpy(&s3, &p[7], sizeof s3);
        k_b2_t b2; k_t2_t t2; k_g2_t g2; k_b3_t b3; k_t3_t t3; k_g3_t g3;
        memcpy(&b2, &p[0], sizeof b2); memcpy(&t2, &p[1], sizeof t2); memcpy(&g2, &p[2], sizeof g2);
        memcpy(&b3, &p[3], sizeof b3); memcpy(&t3, &p[4], sizeof t3); memcpy(&g3, &p[5], sizeof g3);
        uint32_t nt2 = ((W + T - 1) / T) * ((W + T - 1) / T), nt3 = nt2 * ((D + T - 1) / T);
        float *iv = calloc(2 * nt3, 4), *piv = calloc(2 * nt3, 4);
        uint32_t *ch = calloc(words * nt3, 4), *pch = calloc(words * nt3, 4);
        uint8_t m1[W * W], m2[W * W];
        uint16_t d1[W * W], d2[W * W];
        if (!iv || !ch || !piv || !pch) { free(iv); free(ch); free(piv); free(pch); bad2++; continue; }
        mpr_view v;
        mpr__xform xf;
        mpr_view_init(&v, W, W, 0);
        mpr__xform_from_view(&v, &xf);
        b2(xf, W, W, m1);
        t2(xf, W, W, T, iv, ch);
        g2(xf, W, W, T, iv, ch, m2);
        bad2 += memcmp(m1, m2, sizeof m1) != 0;
        for (uint32_t t = 0; t < nt2; t++) decided += iv[2 * t + 1] < 0.0f || iv[2 * t] >= 0.0f;
        tiles += (int)nt2;
        t2(xf, W, W, P, piv, pch);                  /* two levels: P, then T */
        s2(xf, W, W, P, T, piv, pch, iv, ch);
        memset(m2, 0x55, sizeof m2);
        g2(xf, W, W, T, iv, ch, m2);
        bad22 += memcmp(m1, m2, sizeof m1) != 0;
        mpr_view_init(&v, W, W, D);
        mpr_view_perspective(&v, 0.3);
        mpr__xform_from_view(&v, &xf);
        b3(xf, W, W, D, d1);
        t3(xf, W, W, D, T, iv, ch);
        g3(xf, W, W, D, T, iv, ch, d2);
        bad3 += memcmp(d1, d2, sizeof d1) != 0;
        t3(xf, W, W, D, P, piv, pch);
        s3(xf, W, W, D, P, T, piv, pch, iv, ch);
        memset(d2, 0x55, sizeof d2);
        g3(xf, W, W, D, T, iv, ch, d2);
        bad33 += memcmp(d1, d2, sizeof d1) != 0;
        free(iv); free(ch); free(piv); free(pch);
    }
    ok(bad2 == 0, "C: tiled 2D = brute force on %d tapes (%d of %d tiles decided)", n_cases, decided, tiles);
    ok(bad3 == 0, "C: tiled 3D = brute force on %d tapes (benchmark camera)", n_cases);
    ok(bad22 == 0 && bad33 == 0, "C: two levels (%u, then %u) = brute force, 2D (%d differ) and 3D (%d differ)", P, T,
       bad22, bad33);
}

static void test_c(void) {
    char dir[] = "/tmp/mpr-codegen-XXXXXX";
    if (!mkdtemp(dir)) { ok(0, "C: mkdtemp"); return; }
    char src[256], so[256], cmd[1024], log[256];
    snprintf(src, sizeof src, "%s/m.c", dir);
    snprintf(so, sizeof so, "%s/m.so", dir);
    snprintf(log, sizeof log, "%s/cc.log", dir);
    size_t len = 0;
    char *text = module_text(MPR__CG_C, NULL, &len);
    FILE *f = text ? fopen(src, "w") : NULL;
    int wrote = f && fwrite(text, 1, len, f) == len;
    if (f && fclose(f) != 0) wrote = 0;
    free(text);
    ok(wrote, "C: module written (%zu bytes)", len);
    /* The library's floating-point flags: no contraction. Unoptimized, to
     * keep make check quick (the rounding is the same). */
    snprintf(cmd, sizeof cmd, "%s -std=gnu11 -O0 -ffp-contract=off -Wall -Wextra -Werror -shared -fPIC -o %s %s -lm > %s 2>&1",
             MPR_TEST_CC, so, src, log);
    int rc = wrote ? system(cmd) : -1;
    if (!ok(rc == 0, "C: %s compiles the module", MPR_TEST_CC)) {
        char line[512];
        FILE *l = fopen(log, "r");
        for (int i = 0; l && i < 20 && fgets(line, sizeof line, l); i++) diag("%s", line);
        if (l) fclose(l);
    }
    void *lib = rc == 0 ? dlopen(so, RTLD_NOW | RTLD_LOCAL) : NULL;
    if (rc == 0 && !ok(lib != NULL, "C: dlopen the module")) diag("%s", dlerror());
    if (lib) {
        runner R = {"C", lib, c_run, c_ref};
        check_all(&R, 0);
        check_tiled(lib);
        dlclose(lib);
    }
    remove(src); remove(so); remove(log); rmdir(dir);
}

/* The GPU reference: an interpreter of tapes written with the module's
 * dialect macros (OpenCL C and CUDA), built from the same rules (the
 * dispatchers of mpr-math.h), so device code and reference share the
 * compiler and the library functions. A guided interval takes a decided
 * min/max's operand, as the shortened tape's COPY does. */
static const char ref_src[] =
    "typedef struct { uint8_t op, flags; uint16_t pad; mpr__u32 out, a, b; } ref_clause;\n"
    "#define REF_SLOTS 256\n"
    "MPR__CG_KERNEL ref_pt(mpr__u32 n, const MPR__CG_G float *xs, const MPR__CG_G float *ys,\n"
    "                      const MPR__CG_G float *zs, MPR__CG_G float *out, const MPR__CG_G ref_clause *cl,\n"
    "                      mpr__u32 ncl, const MPR__CG_G float *k, mpr__u32 res, mpr__u32 res_const) {\n"
    "    MPR__CG_FOR(i, n) {\n"
    "    float s[REF_SLOTS]; s[0] = xs[i]; s[1] = ys[i]; s[2] = zs[i];\n"
    "    for (mpr__u32 c = 0; c < ncl; c++) { ref_clause q = cl[c];\n"
    "        float a = (q.flags & 1u) ? k[q.a] : s[q.a], b = (q.flags & 2u) ? k[q.b] : s[q.b];\n"
    "        s[q.out] = mpr__pt_op(q.op, a, b); }\n"
    "    out[i] = res_const ? k[res] : s[res];\n"
    "    }\n"
    "}\n"
    "MPR__CG_KERNEL ref_dv(mpr__u32 n, const MPR__CG_G float *xs, const MPR__CG_G float *ys,\n"
    "                      const MPR__CG_G float *zs, MPR__CG_G float *out, const MPR__CG_G ref_clause *cl,\n"
    "                      mpr__u32 ncl, const MPR__CG_G float *k, mpr__u32 res, mpr__u32 res_const) {\n"
    "    MPR__CG_FOR(i, n) {\n"
    "    mpr__dv s[REF_SLOTS]; s[0] = mpr__dv_make(xs[i], 1.0f, 0.0f, 0.0f);\n"
    "    s[1] = mpr__dv_make(ys[i], 0.0f, 1.0f, 0.0f); s[2] = mpr__dv_make(zs[i], 0.0f, 0.0f, 1.0f);\n"
    "    for (mpr__u32 c = 0; c < ncl; c++) { ref_clause q = cl[c];\n"
    "        mpr__dv a = (q.flags & 1u) ? mpr__dv_make(k[q.a], 0.0f, 0.0f, 0.0f) : s[q.a];\n"
    "        mpr__dv b = (q.flags & 2u) ? mpr__dv_make(k[q.b], 0.0f, 0.0f, 0.0f) : s[q.b];\n"
    "        s[q.out] = mpr__dv_op(q.op, a, b); }\n"
    "    mpr__dv r = res_const ? mpr__dv_make(k[res], 0.0f, 0.0f, 0.0f) : s[res];\n"
    "    out[4 * i] = r.v; out[4 * i + 1] = r.dx; out[4 * i + 2] = r.dy; out[4 * i + 3] = r.dz;\n"
    "    }\n"
    "}\n"
    "MPR__CG_KERNEL ref_iv(mpr__u32 n, const MPR__CG_G float *box, MPR__CG_G float *out,\n"
    "                      MPR__CG_G mpr__u32 *cout, const MPR__CG_G mpr__u32 *cin, mpr__u32 use_cin,\n"
    "                      const MPR__CG_G ref_clause *cl, mpr__u32 ncl, const MPR__CG_G float *k,\n"
    "                      mpr__u32 res, mpr__u32 res_const, mpr__u32 words) {\n"
    "    MPR__CG_FOR(i, n) {\n"
    "    const MPR__CG_G float *bx = box + 6 * i;\n"
    "    mpr__iv s[REF_SLOTS]; s[0] = mpr__iv_norm(mpr__iv_make(bx[0], bx[1]));\n"
    "    s[1] = mpr__iv_norm(mpr__iv_make(bx[2], bx[3])); s[2] = mpr__iv_norm(mpr__iv_make(bx[4], bx[5]));\n"
    "    for (mpr__u32 w = 0; w < words; w++) cout[w * n + i] = 0u;\n"
    "    mpr__u32 kk = 0;\n"
    "    for (mpr__u32 c = 0; c < ncl; c++) { ref_clause q = cl[c];\n"
    "        mpr__iv a = (q.flags & 1u) ? mpr__iv_norm(mpr__iv_make(k[q.a], k[q.a])) : s[q.a];\n"
    "        mpr__iv b = (q.flags & 2u) ? mpr__iv_norm(mpr__iv_make(k[q.b], k[q.b])) : s[q.b];\n"
    "        int ch = 0; mpr__iv r;\n"
    "        if (mpr__op_is_choice(q.op)) {\n"
    "            mpr__u32 g = use_cin ? (cin[(kk / 16u) * n + i] >> (2u * (kk % 16u))) & 3u : 0u;\n"
    "            if (g == 1u) r = a; else if (g == 2u) r = b; else r = mpr__iv_op(q.op, a, b, 1, &ch);\n"
    "            cout[(kk / 16u) * n + i] |= (mpr__u32)ch << (2u * (kk % 16u)); kk++;\n"
    "        } else r = mpr__iv_op(q.op, a, b, 1, &ch);\n"
    "        s[q.out] = r; }\n"
    "    mpr__iv r = res_const ? mpr__iv_norm(mpr__iv_make(k[res], k[res])) : s[res];\n"
    "    out[2 * i] = r.lo; out[2 * i + 1] = r.hi;\n"
    "    }\n"
    "}\n";

/* ---- OpenCL -------------------------------------------------------------------- */

#ifdef MPR_HAVE_OPENCL
typedef struct cl_ctx {
    cl_context cx;
    cl_command_queue q;
    cl_program prog;
    cl_mem clauses[MAX_TAPES], consts[MAX_TAPES];
} cl_ctx;

/* A kernel argument: a scalar, or a buffer copied in and/or read back. */
typedef struct cl_arg { int kind; const void *in; void *out; size_t bytes; uint32_t u; cl_mem mem; } cl_arg;
enum { A_U32, A_IN, A_OUT, A_INOUT, A_MEM };

static int cl_call(cl_ctx *c, const char *name, uint32_t n, cl_arg *args, int na) {
    cl_int e;
    cl_kernel k = clCreateKernel(c->prog, name, &e);
    if (e != CL_SUCCESS) { diag("clCreateKernel %s: %d", name, e); return 1; }
    cl_mem made[16];
    int nm = 0, bad = clSetKernelArg(k, 0, sizeof n, &n) != CL_SUCCESS;
    for (int i = 0; i < na && !bad; i++) {
        cl_arg *a = &args[i];
        if (a->kind == A_U32) { bad |= clSetKernelArg(k, (cl_uint)(i + 1), 4, &a->u) != CL_SUCCESS; continue; }
        if (a->kind != A_MEM) {
            size_t bytes = a->bytes ? a->bytes : 4;
            int copy = (a->kind == A_IN || a->kind == A_INOUT) && a->in && a->bytes;
            a->mem = clCreateBuffer(c->cx, CL_MEM_READ_WRITE | (copy ? CL_MEM_COPY_HOST_PTR : 0), bytes,
                                    copy ? (void *)a->in : NULL, &e);
            if (e != CL_SUCCESS) { bad = 1; break; }
            made[nm++] = a->mem;
        }
        bad |= clSetKernelArg(k, (cl_uint)(i + 1), sizeof(cl_mem), &a->mem) != CL_SUCCESS;
    }
    size_t gs = n ? n : 1;
    if (!bad) bad |= clEnqueueNDRangeKernel(c->q, k, 1, NULL, &gs, NULL, 0, NULL, NULL) != CL_SUCCESS;
    for (int i = 0; i < na && !bad; i++)
        if ((args[i].kind == A_OUT || args[i].kind == A_INOUT) && args[i].out && args[i].bytes)
            bad |= clEnqueueReadBuffer(c->q, args[i].mem, CL_TRUE, 0, args[i].bytes, args[i].out, 0, NULL, NULL) !=
                   CL_SUCCESS;
    for (int i = 0; i < nm; i++) clReleaseMemObject(made[i]);
    clReleaseKernel(k);
    if (bad) diag("OpenCL: running %s failed", name);
    return bad;
}

static int cl_go(void *ctx, int tc, int kind, uint32_t n, const float *x, const float *y, const float *z,
                 const float *box, const uint32_t *cin, float *out, uint32_t *cout, int ref) {
    cl_ctx *c = ctx;
    const tcase *tcs = &cases[tc];
    size_t cb = (size_t)(tcs->words ? tcs->words : 1) * n * 4;
    char name[64];
    cl_arg a[16];
    int na = 0;
    memset(a, 0, sizeof a);
    if (kind == K_IV) {
        a[na++] = (cl_arg){A_IN, box, NULL, 24u * n, 0, NULL};
        a[na++] = (cl_arg){A_OUT, NULL, out, 8u * n, 0, NULL};
        if (ref) {
            a[na++] = (cl_arg){A_OUT, NULL, cout, cb, 0, NULL};
            a[na++] = (cl_arg){A_IN, cin, NULL, cin ? cb : 0, 0, NULL};
            a[na++] = (cl_arg){A_U32, NULL, NULL, 0, cin != NULL, NULL};
        } else if (cin) {
            a[na++] = (cl_arg){A_IN, cin, NULL, cb, 0, NULL};
            a[na++] = (cl_arg){A_OUT, NULL, cout, cb, 0, NULL};
        } else {
            a[na++] = (cl_arg){A_OUT, NULL, cout, cb, 0, NULL};
        }
    } else {
        a[na++] = (cl_arg){A_IN, x, NULL, 4u * n, 0, NULL};
        a[na++] = (cl_arg){A_IN, y, NULL, 4u * n, 0, NULL};
        a[na++] = (cl_arg){A_IN, z, NULL, 4u * n, 0, NULL};
        a[na++] = (cl_arg){A_OUT, NULL, out, (kind == K_DV ? 16u : 4u) * n, 0, NULL};
        if (cin && !ref) a[na++] = (cl_arg){A_IN, cin, NULL, cb, 0, NULL};
    }
    if (ref) {
        const mpr__tape *t = tcs->t;
        a[na++] = (cl_arg){A_MEM, NULL, NULL, 0, 0, c->clauses[tc]};
        a[na++] = (cl_arg){A_U32, NULL, NULL, 0, t->n_clauses, NULL};
        a[na++] = (cl_arg){A_MEM, NULL, NULL, 0, 0, c->consts[tc]};
        a[na++] = (cl_arg){A_U32, NULL, NULL, 0, t->out, NULL};
        a[na++] = (cl_arg){A_U32, NULL, NULL, 0, t->out_is_const, NULL};
        if (kind == K_IV) a[na++] = (cl_arg){A_U32, NULL, NULL, 0, tcs->words, NULL};
        snprintf(name, sizeof name, "ref_%s", kname[kind] + 2);
    } else {
        snprintf(name, sizeof name, "t%d_%s%s", tc, kname[kind], cin ? "_g" : "");
    }
    return cl_call(c, name, n, a, na);
}

static int cl_run_k(void *ctx, int tc, int kind, uint32_t n, const float *x, const float *y, const float *z,
                    const float *box, const uint32_t *cin, float *out, uint32_t *cout) {
    return cl_go(ctx, tc, kind, n, x, y, z, box, cin, out, cout, 0);
}
static int cl_ref_k(void *ctx, int tc, int kind, uint32_t n, const float *x, const float *y, const float *z,
                    const float *box, const uint32_t *cin, float *out, uint32_t *cout) {
    uint32_t *scratch = NULL;
    if (!cout) {            /* the reference always records */
        size_t w = cases[tc].words ? cases[tc].words : 1;
        cout = scratch = calloc(w * n, 4);
        if (!cout) return 1;
    }
    int r = cl_go(ctx, tc, kind, n, x, y, z, box, cin, out, cout, 1);
    free(scratch);
    return r;
}

static void test_opencl(void) {
    cl_platform_id plats[8];
    cl_uint np = 0;
    cl_device_id dev = NULL;
    if (clGetPlatformIDs(8, plats, &np) == CL_SUCCESS)
        for (cl_uint i = 0; i < np && !dev; i++)
            if (clGetDeviceIDs(plats[i], CL_DEVICE_TYPE_ALL, 1, &dev, NULL) != CL_SUCCESS) dev = NULL;
    if (!dev) { diag("no OpenCL device: OpenCL checks skipped"); return; }
    char dname[256] = "";
    clGetDeviceInfo(dev, CL_DEVICE_NAME, sizeof dname, dname, NULL);
    cl_ctx c;
    memset(&c, 0, sizeof c);
    cl_int e;
    c.cx = clCreateContext(NULL, 1, &dev, NULL, NULL, &e);
    if (e != CL_SUCCESS) { ok(0, "OpenCL: clCreateContext %d", e); return; }
    c.q = clCreateCommandQueue(c.cx, dev, 0, &e);
    int bad = e != CL_SUCCESS;
    for (int i = 0; i < n_cases && !bad; i++) {
        const mpr__tape *t = cases[i].t;
        c.clauses[i] = clCreateBuffer(c.cx, CL_MEM_READ_ONLY | (t->n_clauses ? CL_MEM_COPY_HOST_PTR : 0),
                                      t->n_clauses ? t->n_clauses * sizeof *t->clauses : 16,
                                      t->n_clauses ? (void *)t->clauses : NULL, &e);
        bad |= e != CL_SUCCESS;
        c.consts[i] = clCreateBuffer(c.cx, CL_MEM_READ_ONLY | (t->n_consts ? CL_MEM_COPY_HOST_PTR : 0),
                                     t->n_consts ? t->n_consts * 4 : 4, t->n_consts ? (void *)t->consts : NULL, &e);
        bad |= e != CL_SUCCESS;
    }
    size_t len = 0;
    char *text = bad ? NULL : module_text(MPR__CG_OPENCL, ref_src, &len);
    /* Through the jit: a build in its worker thread. */
    mpr__opencl_jit *jit = NULL;
    mpr__opencl_jit_mod *mod = NULL;
    mpr_status st = text ? mpr__opencl_jit_new(c.cx, dev, NULL, &jit) : MPR_ERR_NOMEM;
    if (st == MPR_OK) st = mpr__opencl_jit_submit(jit, text, len, &mod);
    mpr__jit_state s0 = mpr__jit_poll(mod);
    ok(st == MPR_OK && (s0 == MPR__JIT_QUEUED || s0 == MPR__JIT_COMPILING), "OpenCL: submitted, building (%d)", (int)s0);
    if (st == MPR_OK) st = mpr__jit_wait(mod, -1);
    c.prog = mpr__opencl_jit_program(mod);
    mpr__jit_info info;
    mpr__jit_get_info(mod, &info);
    if (!ok(st == MPR_OK && c.prog, "OpenCL (%s): the module builds (%zu bytes, %.0f ms)", dname, len, info.compile_ms))
        diag("%.2000s", mpr_errmsg());
    else {
        runner R = {"OpenCL", &c, cl_run_k, cl_ref_k};
        check_all(&R, 1);
    }
    /* A failed build: the log reaches the message. */
    static const char bad_src[] = "__kernel void k(__global float *o) { o[0] = undefined_name; }\n";
    mpr__opencl_jit_mod *bm = NULL;
    mpr_status bst = jit ? mpr__opencl_jit_submit(jit, bad_src, sizeof bad_src - 1, &bm) : MPR_ERR_INVALID;
    if (bst == MPR_OK) bst = mpr__jit_wait(bm, -1);
    ok(bst == MPR_ERR_INVALID && strstr(mpr_errmsg(), "clBuildProgram") && strstr(mpr_errmsg(), "undefined_name"),
       "OpenCL: a failed build comes back with its log (%s)", mpr_status_name(bst));
    cl_kernel kk = NULL;
    ok(mpr__opencl_jit_kernel(bm, "k", &kk) == MPR_ERR_INVALID && !kk, "OpenCL: no kernel from a failed build");
    mpr__jit_release(bm);
    c.prog = NULL;              /* the jit owns it */
    mpr__jit_release(mod);
    mpr__opencl_jit_free(jit);
    free(text);
    for (int i = 0; i < n_cases; i++) {
        if (c.clauses[i]) clReleaseMemObject(c.clauses[i]);
        if (c.consts[i]) clReleaseMemObject(c.consts[i]);
    }
    if (c.prog) clReleaseProgram(c.prog);
    if (c.q) clReleaseCommandQueue(c.q);
    clReleaseContext(c.cx);
}
#endif

/* ---- CUDA (NVRTC) -------------------------------------------------------------- */

#ifdef MPR_HAVE_CUDA
typedef struct cu_ctx {
    mpr__cuda_jit_mod *mod;
    void *clauses[MAX_TAPES], *consts[MAX_TAPES];
} cu_ctx;

/* Arguments as in cl_go: scalars, or buffers copied in and/or back. */
static int cu_go(void *ctx, int tc, int kind, uint32_t n, const float *x, const float *y, const float *z,
                 const float *box, const uint32_t *cin, float *out, uint32_t *cout, int ref) {
    cu_ctx *c = ctx;
    const tcase *tcs = &cases[tc];
    size_t cb = (size_t)(tcs->words ? tcs->words : 1) * n * 4;
    struct { int kind; const void *in; void *out; size_t bytes; uint32_t u; void *dev; } a[16];
    int na = 0;
    memset(a, 0, sizeof a);
#define ARG(K_, I_, O_, B_, U_) (a[na].kind = (K_), a[na].in = (I_), a[na].out = (O_), a[na].bytes = (B_), a[na].u = (U_), na++)
    enum { U, IN, OUT, DEV };
    ARG(U, NULL, NULL, 0, n);
    if (kind == K_IV) {
        ARG(IN, box, NULL, 24u * n, 0);
        ARG(OUT, NULL, out, 8u * n, 0);
        if (ref) { ARG(OUT, NULL, cout, cb, 0); ARG(IN, cin, NULL, cin ? cb : 0, 0); ARG(U, NULL, NULL, 0, cin != NULL); }
        else if (cin) { ARG(IN, cin, NULL, cb, 0); ARG(OUT, NULL, cout, cb, 0); }
        else ARG(OUT, NULL, cout, cb, 0);
    } else {
        ARG(IN, x, NULL, 4u * n, 0);
        ARG(IN, y, NULL, 4u * n, 0);
        ARG(IN, z, NULL, 4u * n, 0);
        ARG(OUT, NULL, out, (kind == K_DV ? 16u : 4u) * n, 0);
        if (cin && !ref) ARG(IN, cin, NULL, cb, 0);
    }
    char name[64];
    if (ref) {
        const mpr__tape *t = tcs->t;
        a[na].kind = DEV; a[na++].dev = c->clauses[tc];
        ARG(U, NULL, NULL, 0, t->n_clauses);
        a[na].kind = DEV; a[na++].dev = c->consts[tc];
        ARG(U, NULL, NULL, 0, t->out);
        ARG(U, NULL, NULL, 0, t->out_is_const);
        if (kind == K_IV) ARG(U, NULL, NULL, 0, tcs->words);
        snprintf(name, sizeof name, "ref_%s", kname[kind] + 2);
    } else {
        snprintf(name, sizeof name, "t%d_%s%s", tc, kname[kind], cin ? "_g" : "");
    }
#undef ARG
    void *argp[16];
    int bad = 0;
    for (int i = 0; i < na && !bad; i++) {
        if (a[i].kind == U) { argp[i] = &a[i].u; continue; }
        if (a[i].kind == IN || a[i].kind == OUT) {
            bad |= cudaMalloc(&a[i].dev, a[i].bytes ? a[i].bytes : 4) != cudaSuccess;
            if (!bad && a[i].kind == IN && a[i].in && a[i].bytes)
                bad |= cudaMemcpy(a[i].dev, a[i].in, a[i].bytes, cudaMemcpyHostToDevice) != cudaSuccess;
        }
        argp[i] = &a[i].dev;
    }
    cudaKernel_t k = NULL;
    if (!bad && mpr__cuda_jit_kernel(c->mod, name, &k) != MPR_OK) { diag("%s", mpr_errmsg()); bad = 1; }
    if (!bad) {
        dim3 grid = {(n + 127) / 128, 1, 1}, block = {128, 1, 1};
        bad |= cudaLaunchKernel((const void *)k, grid, block, argp, 0, 0) != cudaSuccess;
        bad |= cudaDeviceSynchronize() != cudaSuccess;
    }
    for (int i = 0; i < na && !bad; i++)
        if (a[i].kind == OUT && a[i].out && a[i].bytes)
            bad |= cudaMemcpy(a[i].out, a[i].dev, a[i].bytes, cudaMemcpyDeviceToHost) != cudaSuccess;
    for (int i = 0; i < na; i++)
        if (a[i].kind == IN || a[i].kind == OUT) cudaFree(a[i].dev);
    if (bad) diag("CUDA: running %s failed: %s", name, cudaGetErrorString(cudaGetLastError()));
    return bad;
}

static int cu_run_k(void *ctx, int tc, int kind, uint32_t n, const float *x, const float *y, const float *z,
                    const float *box, const uint32_t *cin, float *out, uint32_t *cout) {
    return cu_go(ctx, tc, kind, n, x, y, z, box, cin, out, cout, 0);
}
static int cu_ref_k(void *ctx, int tc, int kind, uint32_t n, const float *x, const float *y, const float *z,
                    const float *box, const uint32_t *cin, float *out, uint32_t *cout) {
    uint32_t *scratch = NULL;
    if (!cout) {
        size_t w = cases[tc].words ? cases[tc].words : 1;
        cout = scratch = calloc(w * n, 4);
        if (!cout) return 1;
    }
    int r = cu_go(ctx, tc, kind, n, x, y, z, box, cin, out, cout, 1);
    free(scratch);
    return r;
}

static void test_cuda(void) {
    int ndev = 0;
    if (cudaGetDeviceCount(&ndev) != cudaSuccess) { ndev = 0; cudaGetLastError(); }
    mpr__cuda_jit_config cfg;
    memset(&cfg, 0, sizeof cfg);
    cfg.arch = ndev > 0 ? 0 : 90;       /* without a GPU: compile for sm_90 */
    cfg.cache_dir = "";
    mpr__cuda_jit *j = NULL;
    if (mpr__cuda_jit_new(&cfg, &j) != MPR_OK) { ok(0, "CUDA: jit: %s", mpr_errmsg()); return; }
    if (!mpr__cuda_jit_available(j, NULL)) {
        diag("no NVRTC: CUDA checks skipped");
        mpr__cuda_jit_free(j);
        return;
    }
    size_t len = 0;
    subset_models = ndev > 0;       /* NVRTC is slow: without a GPU, compile little */
    char *text = module_text(MPR__CG_CUDA, ref_src, &len);
    cu_ctx c;
    memset(&c, 0, sizeof c);
    mpr_status st = text ? mpr__cuda_jit_submit(j, text, len, &c.mod) : MPR_ERR_NOMEM;
    if (st == MPR_OK) st = mpr__cuda_jit_wait(c.mod, -1);
    mpr__cuda_jit_info in;
    mpr__cuda_jit_get_info(c.mod, &in);
    if (!ok(st == MPR_OK, "CUDA: NVRTC compiles the module for sm_%d (%zu bytes, %.0f ms)", mpr__cuda_jit_arch(j), len,
            in.compile_ms))
        diag("%.3000s", mpr_errmsg());
    free(text);
    if (st == MPR_OK && ndev > 0) {
        int bad = 0;
        for (int i = 0; i < n_cases && !bad; i++) {
            const mpr__tape *t = cases[i].t;
            if (!in_subset(i)) continue;
            size_t cbytes = (t->n_clauses ? t->n_clauses : 1) * sizeof *t->clauses;
            size_t kbytes = (t->n_consts ? t->n_consts : 1) * 4;
            bad |= cudaMalloc(&c.clauses[i], cbytes) != cudaSuccess || cudaMalloc(&c.consts[i], kbytes) != cudaSuccess;
            if (!bad && t->n_clauses)
                bad |= cudaMemcpy(c.clauses[i], t->clauses, t->n_clauses * sizeof *t->clauses, cudaMemcpyHostToDevice) != cudaSuccess;
            if (!bad && t->n_consts)
                bad |= cudaMemcpy(c.consts[i], t->consts, t->n_consts * 4, cudaMemcpyHostToDevice) != cudaSuccess;
        }
        if (ok(!bad, "CUDA: tapes uploaded")) {
            runner R = {"CUDA", &c, cu_run_k, cu_ref_k};
            check_all(&R, 1);
        }
        for (int i = 0; i < n_cases; i++) { cudaFree(c.clauses[i]); cudaFree(c.consts[i]); }
    } else if (st == MPR_OK) {
        diag("no CUDA device: the generated CUDA was compiled, not run");
    }
    mpr__cuda_jit_release(c.mod);
    mpr__cuda_jit_free(j);
}
#endif

/* ---- codegen's own checks ------------------------------------------------------- */

static void test_errors(void) {
    mpr__cg_text t;
    mpr__cg_options o = {0};
    ok(mpr__cg_generate(NULL, &o, &t) == MPR_ERR_INVALID, "no tape: MPR_ERR_INVALID");
    o.prefix = "9bad";
    ok(mpr__cg_generate(cases[0].t, &o, &t) == MPR_ERR_INVALID, "bad prefix: MPR_ERR_INVALID");
    mpr__cg_text_free(&t);
    /* A tape that reads a slot nobody wrote. */
    mpr__clause cl = {MPR_OP_ADD, 0, 0, 3, 0, 7};
    float k = 1.0f;
    mpr__tape bad = {.clauses = &cl, .n_clauses = 1, .n_slots = 8, .consts = &k, .n_consts = 1, .out = 3};
    o.prefix = NULL;
    ok(mpr__cg_generate(&bad, &o, &t) == MPR_ERR_INVALID && strstr(mpr_errmsg(), "slot 7"),
       "a tape reading an unwritten slot: MPR_ERR_INVALID (%s)", mpr_errmsg());
    mpr__cg_text_free(&t);
    mpr__clause cl2 = {MPR_OP_VAR_X, 0, 0, 3, 0, 0};
    mpr__tape bad2 = {.clauses = &cl2, .n_clauses = 1, .n_slots = 8, .consts = &k, .n_consts = 1, .out = 3};
    ok(mpr__cg_generate(&bad2, &o, &t) == MPR_ERR_INVALID, "a leaf opcode as a clause: MPR_ERR_INVALID");
    mpr__cg_text_free(&t);
    /* Packing round trip. */
    const mpr__tape *tp = cases[n_cases - 1].t;
    uint8_t *a = calloc(tp->n_clauses + 1, 1), *b = calloc(tp->n_clauses + 1, 1);
    uint32_t *w = calloc(cases[n_cases - 1].words + 1, 4);
    if (a && b && w) {
        for (uint32_t i = 0; i < tp->n_clauses; i++)
            a[i] = mpr__op_is_choice(tp->clauses[i].op) ? (uint8_t)(i % 3) : 0;
        mpr__cg_choices_pack(tp, a, w);
        mpr__cg_choices_unpack(tp, w, b);
        ok(memcmp(a, b, tp->n_clauses) == 0, "choices pack and unpack (%u choices)", cases[n_cases - 1].n_choices);
    }
    free(a); free(b); free(w);
}

int main(void) {
    tap_plan(0);
    rx_rng rng = {0x2545f4914f6cdd1dull};
    for (int i = 0; i < N_RANDOM; i++) {
        mpr_tree *tr = rx_tree(&rng, 3 + i % 5, 1);
        mpr_tape *tp = NULL;
        if (!tr || mpr_tape_compile(tr, &tp) != MPR_OK) { mpr_tree_unref(tr); continue; }
        mpr_tree_unref(tr);
        char name[32];
        snprintf(name, sizeof name, "random-%d", i);
        add_case(name, tp);
    }
    const char *dir = getenv("MPR_MODELS");
    static const char *const models[] = {"hello-world", "bear"};
    for (int i = 0; i < 2; i++) {
        char path[1024];
        snprintf(path, sizeof path, "%s/%s.vm", dir ? dir : ".", models[i]);
        mpr_tree *tr = NULL;
        mpr_tape *tp = NULL;
        if (!dir || !*dir || access(path, R_OK) != 0) { diag("%s: not found, skipped", path); continue; }
        if (mpr_tree_load(path, MPR_FORMAT_AUTO, 0, &tr) == MPR_OK && mpr_tape_compile(tr, &tp) == MPR_OK)
            add_case(models[i], tp);
        mpr_tree_unref(tr);
    }
    ok(n_cases > N_RANDOM / 2, "%d tapes", n_cases);
    test_errors();
    test_c();
#ifdef MPR_HAVE_OPENCL
    test_opencl();
#endif
#ifdef MPR_HAVE_CUDA
    test_cuda();
#endif
    for (int i = 0; i < n_cases; i++) mpr_tape_free(cases[i].tape);
    return tap_done();
}
