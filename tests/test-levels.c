/*
 * test-levels - the CPU backend's 2D hierarchies (tuning tiles2d, and
 * keep: tapes shorter than it are used unshortened; split: with few root
 * tiles for the threads, the level-1 tiles are the tasks): every one draws
 * the same image as the paper's 64 -> 8 -> pixels and as brute force, and
 * fills the statistics and the trace consistently.
 *
 *  - tuning strings: the valid ones open a backend, the malformed ones are
 *    refused with MPR_ERR_INVALID and a message;
 *  - random CSG shapes (randcsg.h) and the shared models, in the sound,
 *    fast and f64 precisions, under the identity and a projective 2D view,
 *    with 1 and 3 threads: each hierarchy's mask equals the brute force's
 *    byte for byte (f64: the f64 brute force);
 *  - the statistics: levels and edges as asked, root tiles as many as the
 *    view needs, each level's tiles at most its parents' ambiguous tiles
 *    times the children a tile has, tape sums and point counts adding up;
 *    the per-tile trace adds up to them, level by level;
 *  - without a tuning the hierarchy depends on the view's size (the
 *    paper's below 512^2 pixels, deeper ones from there).
 */
#include "mpr.h"
#include "randcsg.h"
#include "render-check.h"
#include "tap.h"

#include <stdlib.h>
#include <string.h>

typedef struct hier {
    const char *tuning;         /* NULL: the default */
    unsigned n;                 /* 0: not pinned */
    uint32_t size[4];
} hier;

static const hier hiers[] = {
    {"tiles2d=64/8", 2, {64, 8}},
    {"tiles2d=256/64/8", 3, {256, 64, 8}},
    {"tiles2d=512/64/8", 3, {512, 64, 8}},
    {"tiles2d=256/64/16/4", 4, {256, 64, 16, 4}},
    {"tiles2d=24/8", 2, {24, 8}},
    {"tiles2d=8", 1, {8}},
    {"tiles2d=96/12/3/1", 4, {96, 12, 3, 1}},
    {"tiles2d=128/32/8", 3, {128, 32, 8}},
    {"tiles2d=512/128/32/8", 4, {512, 128, 32, 8}},
    {"tiles2d=512/128/32/8,split=0", 4, {512, 128, 32, 8}}, /* root tiles as the tasks */
    {"split=0,tiles2d=512/64/8", 3, {512, 64, 8}},
    {"tiles2d=128/32/8,keep=0", 3, {128, 32, 8}},           /* every tape shortened */
    {"keep=1000000,tiles2d=256/64/8", 3, {256, 64, 8}},     /* none */
    {NULL, 0, {0}},
};
#define NH (sizeof hiers / sizeof hiers[0])

static mpr_backend *open_cpu(const char *tuning) {
    mpr_backend_options o;
    mpr_backend_options_init(&o);
    o.tuning = tuning;
    mpr_backend *be = NULL;
    if (mpr_backend_new_with("cpu", &o, &be) != MPR_OK) return NULL;
    return be;
}

static void tunings(void) {
    static const char *good[] = {"tiles2d=auto", "tiles2d=0", "tiles2d=64/8", "tiles2d=256/64/8",
                                 "tiles2d=8", "tiles2d=4096/512/64/8", "", "keep=0", "keep=20,tiles2d=64/8",
                                 "split=0", "split=1,tiles2d=64/8"};
    static const char *bad[] = {"tiles2d=64/7", "tiles2d=128/8", "tiles2d=16", "tiles2d=", "tiles2d=abc",
                                "tiles2d=64/8/", "tiles2d=8/8", "tiles2d=512/64/16/4/1", "tiles2d",
                                "nosuch=1", "tiles2d=0/8", "tiles2d=99999999/8", "tiles2d=64/8,x=1",
                                "keep=", "keep=-1", "keep=12x", "keep=1000001", "split=2", "split=",
                                "split=01"};
    int g = 0;
    for (size_t i = 0; i < sizeof good / sizeof *good; i++) {
        mpr_backend *be = open_cpu(good[i]);
        if (be) g++;
        else diag("refused '%s': %s", good[i], mpr_errmsg());
        mpr_backend_free(be);
    }
    ok(g == (int)(sizeof good / sizeof *good), "valid tunings open a CPU backend (%d of %d)", g,
       (int)(sizeof good / sizeof *good));
    int b = 0;
    for (size_t i = 0; i < sizeof bad / sizeof *bad; i++) {
        mpr_backend_options o;
        mpr_backend_options_init(&o);
        o.tuning = bad[i];
        mpr_backend *be = (mpr_backend *)&o;
        mpr_status st = mpr_backend_new_with("cpu", &o, &be);
        if (st == MPR_ERR_INVALID && be == NULL && strstr(mpr_errmsg(), "tuning")) b++;
        else diag("'%s': %s (%s)", bad[i], mpr_status_name(st), mpr_errmsg());
        if (st == MPR_OK) mpr_backend_free(be);
    }
    ok(b == (int)(sizeof bad / sizeof *bad), "malformed tunings are refused with a message (%d of %d)", b,
       (int)(sizeof bad / sizeof *bad));
}

static long diff_masks(const mpr_image *a, const mpr_image *b) {
    long d = 0;
    for (uint32_t y = 0; y < a->height; y++)
        d += memcmp((const uint8_t *)a->data + y * a->stride, (const uint8_t *)b->data + y * b->stride,
                    a->width) != 0;
    return d;
}

/* Statistics of one render with hierarchy h (edges e[0 .. n - 1]). */
static int stats_ok(const mpr_stats *s, const mpr_view *v, const mpr_tape *t, unsigned n, const uint32_t *e,
                    int brute) {
    if (brute) return s->tiles[0] == 0 && s->points == (uint64_t)v->width * v->height;
    if (s->levels != n) return 0;
    double isum = 0;
    for (unsigned l = 0; l < n; l++) {
        if (s->tile_size[l] != e[l]) return 0;
        if (s->tiles[l] != s->filled[l] + s->empty[l] + s->ambiguous[l] || s->culled[l]) return 0;
        if (l > 0) {
            uint64_t k = (uint64_t)(e[l - 1] / e[l]) * (e[l - 1] / e[l]);
            if (s->tiles[l] > k * s->ambiguous[l - 1]) return 0;
            if (s->tape_sum[l] > s->tape_sum[l - 1] * (double)k) return 0;
        }
        isum += s->tape_sum[l];
    }
    uint64_t rx = (v->width + e[0] - 1) / e[0], ry = (v->height + e[0] - 1) / e[0];
    return s->tiles[0] == rx * ry && s->tape_sum[0] == (double)rx * ry * mpr_tape_clause_count(t) &&
           s->interval_clauses == isum && s->points <= (uint64_t)e[n - 1] * e[n - 1] * s->ambiguous[n - 1] &&
           s->samples == (uint64_t)v->width * v->height &&
           s->point_clauses <= (double)s->points * mpr_tape_clause_count(t);
}

/* Renders `t` on every hierarchy, in three precisions, and compares with
 * brute force; adds the counts to *bad (images) and *bads (statistics). */
static void one_shape(mpr_backend **be, const mpr_tape *t, const mpr_view *v, unsigned threads, int *bad,
                      int *bads, int *renders) {
    mpr_image ref, got;
    mpr_image_alloc(&ref, v->width, v->height, MPR_PIXEL_GRAY8);
    mpr_image_alloc(&got, v->width, v->height, MPR_PIXEL_GRAY8);
    for (int prec = 0; prec < 3; prec++) {
        mpr_render_params p;
        mpr_render_params_init(&p);
        mpr_stats st;
        p.precision = prec == 0 ? MPR_PRECISION_SOUND : prec == 1 ? MPR_PRECISION_FAST : MPR_PRECISION_F64;
        p.threads = threads;
        p.brute = 1;
        p.stats = &st;
        if (mpr_render_2d(be[0], t, v, &p, &ref) != MPR_OK || !stats_ok(&st, v, t, 0, NULL, 1)) (*bads)++;
        p.brute = 0;
        for (size_t h = 0; h < NH; h++) {
            if (!hiers[h].n) continue;
            memset(&st, 0xff, sizeof st);
            if (mpr_render_2d(be[h], t, v, &p, &got) != MPR_OK) { (*bad)++; continue; }
            (*renders)++;
            long d = diff_masks(&ref, &got);
            if (d) {
                (*bad)++;
                diag("%s, precision %d, %ux%u: %ld rows differ from brute force", hiers[h].tuning, prec,
                     v->width, v->height, d);
            }
            if (!stats_ok(&st, v, t, hiers[h].n, hiers[h].size, 0)) {
                (*bads)++;
                diag("%s: inconsistent statistics", hiers[h].tuning);
            }
        }
    }
    mpr_image_release(&ref);
    mpr_image_release(&got);
}

static void random_shapes(mpr_backend **be) {
    rx_rng r = {0x1e7e15u};
    int bad = 0, bads = 0, renders = 0, shapes = 0;
    for (int s = 0; s < 24; s++) {
        mpr_tree *tr = rnd_csg(&r, 6);
        mpr_tape *t = NULL;
        if (!tr || mpr_tape_compile(tr, &t) != MPR_OK) { mpr_tree_unref(tr); continue; }
        mpr_tree_unref(tr);
        mpr_view v;
        /* Sizes that no edge divides, and one view spanning several root
         * tiles of every hierarchy. */
        mpr_view_init(&v, s % 3 == 0 ? 1100 : 301, s % 3 == 0 ? 530 : 177, 0);
        if (s & 1) {
            /* A projective 2D view: tiles bound by their corners' hull. */
            v.matrix[0][1] = 0.3;
            v.matrix[3][0] = 0.2;
            v.matrix[3][1] = -0.1;
        }
        one_shape(be, t, &v, (s & 2) ? 3 : 1, &bad, &bads, &renders);
        shapes++;
        mpr_tape_free(t);
    }
    ok(shapes >= 20 && bad == 0, "%d random shapes, %d renders on %d hierarchies in 3 precisions: every mask equals "
       "brute force (%d differ)", shapes, renders, (int)NH - 1, bad);
    ok(shapes >= 20 && bads == 0, "  and every render's statistics are consistent (%d not)", bads);
}

static void models(mpr_backend **be) {
    static const char *names[] = {"text.vm", "prospero.vm", "gears-2d.vm"};
    for (size_t m = 0; m < sizeof names / sizeof *names; m++) {
        mpr_tape *t = rc_model(names[m]);
        if (!t) { tap_skip(1, "models missing"); continue; }
        int bad = 0, bads = 0, renders = 0;
        mpr_view v;
        mpr_view_init(&v, 400, 250, 0);
        one_shape(be, t, &v, 2, &bad, &bads, &renders);
        /* Larger, against the paper's hierarchy (brute force would take
         * long): every hierarchy, 2 threads. */
        mpr_view_init(&v, 2048, 1536, 0);
        mpr_image ref, got;
        mpr_image_alloc(&ref, v.width, v.height, MPR_PIXEL_GRAY8);
        mpr_image_alloc(&got, v.width, v.height, MPR_PIXEL_GRAY8);
        mpr_render_params p;
        mpr_render_params_init(&p);
        mpr_stats st;
        p.threads = 2;
        p.stats = &st;
        if (mpr_render_2d(be[0], t, &v, &p, &ref) != MPR_OK) bad++;
        for (size_t h = 1; h < NH; h++) {
            memset(&st, 0xff, sizeof st);
            if (mpr_render_2d(be[h], t, &v, &p, &got) != MPR_OK) { bad++; continue; }
            renders++;
            if (diff_masks(&ref, &got)) { bad++; diag("%s: differs from 64/8 at 2048x1536", hiers[h].tuning ? hiers[h].tuning : "default"); }
            if (hiers[h].n && !stats_ok(&st, &v, t, hiers[h].n, hiers[h].size, 0)) bads++;
        }
        ok(bad == 0 && bads == 0, "%s: %d renders on every hierarchy equal brute force (400x250) and 64/8 "
           "(2048x1536); statistics consistent (%d images, %d statistics differ)", names[m], renders, bad, bads);
        mpr_image_release(&ref);
        mpr_image_release(&got);
        mpr_tape_free(t);
    }
}

/* ---- the trace ---------------------------------------------------- */

typedef struct tsum {
    uint64_t tiles[MPR_STATS_LEVELS][5];
    double tape_in[MPR_STATS_LEVELS], samples, point_clauses;
    unsigned last;
    int bad;
} tsum;

/* One worker (threads = 1): no lock. */
static void on_tile(const mpr_trace_tile *t, void *user) {
    tsum *s = user;
    if (t->level > s->last || t->result < MPR_TILE_FILLED || t->result > MPR_TILE_CULLED ||
        (t->result == MPR_TILE_AMBIGUOUS) != (t->tape_out != 0)) {
        s->bad = 1;
        return;
    }
    s->tiles[t->level][t->result]++;
    s->tape_in[t->level] += t->tape_in;
    if (t->result == MPR_TILE_AMBIGUOUS && t->level == s->last) {
        double n = (double)(t->i1 - t->i0) * (t->j1 - t->j0);
        s->samples += n;
        s->point_clauses += n * t->tape_out;
    }
}

static void trace(mpr_backend **be) {
    mpr_tape *t = rc_model("prospero.vm");
    if (!t) { tap_skip(1, "models missing"); return; }
    int good = 1;
    for (size_t h = 0; h < NH; h++) {
        if (!hiers[h].n) continue;
        tsum s;
        memset(&s, 0, sizeof s);
        s.last = hiers[h].n - 1;
        mpr_view v;
        mpr_view_init(&v, 777, 555, 0);
        mpr_image m;
        mpr_image_alloc(&m, v.width, v.height, MPR_PIXEL_GRAY8);
        mpr_render_params p;
        mpr_render_params_init(&p);
        mpr_stats st;
        p.threads = 1;
        p.stats = &st;
        p.trace = on_tile;
        p.trace_user = &s;
        good = good && mpr_render_2d(be[h], t, &v, &p, &m) == MPR_OK && !s.bad;
        for (unsigned l = 0; l < hiers[h].n; l++)
            good = good && s.tiles[l][MPR_TILE_FILLED] == st.filled[l] && s.tiles[l][MPR_TILE_EMPTY] == st.empty[l] &&
                   s.tiles[l][MPR_TILE_AMBIGUOUS] == st.ambiguous[l] && s.tape_in[l] == st.tape_sum[l];
        good = good && s.samples == (double)st.points && s.point_clauses == st.point_clauses;
        mpr_image_release(&m);
    }
    ok(good, "prospero 777x555: on every hierarchy the trace adds up to the statistics, level by level");
    mpr_tape_free(t);
}

static void defaults(mpr_backend *be) {
    mpr_tape *t = rc_compile(rc_disc(0.1f, 0.2f, 0.5f));
    static const uint32_t sz[][2] = {{130, 70}, {511, 512}, {512, 512}, {1023, 1024}, {1024, 1024},
                                     {2048, 2048}, {4096, 1024}, {1500, 1000}};
    static const unsigned th[] = {1, 2, 3, 8};
    int good = 1, n = 0;
    for (int i = 0; i < 8; i++)
        for (int k = 0; k < 4; k++, n++) {
            mpr_view v;
            mpr_view_init(&v, sz[i][0], sz[i][1], 0);
            mpr_image m;
            mpr_image_alloc(&m, v.width, v.height, MPR_PIXEL_GRAY8);
            mpr_render_params p;
            mpr_render_params_init(&p);
            mpr_stats st;
            p.stats = &st;
            p.threads = th[k];
            uint64_t px = (uint64_t)sz[i][0] * sz[i][1];
            uint64_t n512 = (uint64_t)((sz[i][0] + 511) / 512) * ((sz[i][1] + 511) / 512);
            static const uint32_t paper[] = {64, 8}, mid[] = {128, 32, 8}, big[] = {512, 128, 32, 8};
            int b = px >= 1024u * 1024u && n512 >= 2u * th[k], md = !b && px >= 512u * 512u;
            const uint32_t *e = b ? big : md ? mid : paper;
            unsigned nl = b ? 4 : md ? 3 : 2;
            int r = mpr_render_2d(be, t, &v, &p, &m) == MPR_OK && st.levels == nl;
            for (unsigned l = 0; r && l < nl; l++) r = st.tile_size[l] == e[l];
            if (!r) diag("%ux%u, %u threads: %u levels, root %u", sz[i][0], sz[i][1], th[k], st.levels, st.tile_size[0]);
            good = good && r;
            mpr_image_release(&m);
        }
    ok(good, "without a tuning (%d views and thread counts): 512 -> 128 -> 32 -> 8 from 1024^2 pixels with two "
       "512^2 root tiles a thread, else 128 -> 32 -> 8 from 512^2, else 64 -> 8", n);
    mpr_tape_free(t);
}

int main(void) {
    tap_plan(0);
    if (!mpr_backend_available("cpu")) tap_skip_all("no CPU backend");
    mpr_backend *be[NH];
    for (size_t h = 0; h < NH; h++)
        if (!(be[h] = open_cpu(hiers[h].tuning))) {
            printf("Bail out! CPU backend with '%s': %s\n", hiers[h].tuning, mpr_errmsg());
            return 1;
        }
    tunings();
    defaults(be[NH - 1]);
    random_shapes(be);
    models(be);
    trace(be);
    for (size_t h = 0; h < NH; h++) mpr_backend_free(be[h]);
    return tap_done();
}
