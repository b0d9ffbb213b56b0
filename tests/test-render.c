/*
 * test-render - what is particular to the CPU renderer: where it samples
 * (1x1, orientation, far bounds, empty and full scenes), that thread counts
 * do not change an image, depths and normals of a known shape, the
 * per-tile trace, the statistics of the paper's text model, and API misuse.
 * Its images against the brute force, on every shared model, size, view and
 * precision, are in tests/test-backends.c (the cpu rows).
 */
#include "mpr.h"
#include "render-check.h"
#include "tap.h"

#include <math.h>
#include <png.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static mpr_backend *cpu;
static int render2d(mpr_tape *tape, const mpr_view *v, unsigned threads, mpr_image *img) {
    mpr_render_params p;
    mpr_render_params_init(&p);
    p.threads = threads;
    if (mpr_image_alloc(img, v->width, v->height, MPR_PIXEL_GRAY8) != MPR_OK) return -1;
    memset(img->data, 0x5a, img->stride * img->height);     /* poison */
    return mpr_render_2d(cpu, tape, v, &p, img) == MPR_OK ? 0 : -1;
}

static int render3d(mpr_tape *tape, const mpr_view *v, unsigned threads, mpr_image *d,
                    mpr_image *n) {
    mpr_render_params p;
    mpr_render_params_init(&p);
    p.threads = threads;
    if (mpr_image_alloc(d, v->width, v->height, MPR_PIXEL_GRAY16) != MPR_OK) return -1;
    if (n && mpr_image_alloc(n, v->width, v->height, MPR_PIXEL_RGB8) != MPR_OK) return -1;
    memset(d->data, 0x5a, d->stride * d->height);
    return mpr_render_3d(cpu, tape, v, &p, d, n, NULL) == MPR_OK ? 0 : -1;
}

static long count_filled(const mpr_image *m) {
    long n = 0;
    for (uint32_t r = 0; r < m->height; r++)
        for (uint32_t i = 0; i < m->width; i++) n += ((uint8_t *)m->data)[r * m->stride + i] == 255;
    return n;
}

static void edge_cases(void) {
    mpr_tape *t = rc_compile(mpr_tree_min(rc_disc(0.2f, 0.1f, 0.5f), rc_disc(-0.5f, -0.4f, 0.3f)));
    mpr_view v;
    /* 1x1: the single sample at the centre (0, 0) is inside the circle. */
    mpr_image m;
    mpr_view_init(&v, 1, 1, 0);
    render2d(t, &v, 0, &m);
    ok(((uint8_t *)m.data)[0] == 255, "1x1 image samples the centre of the bounds");
    mpr_image_release(&m);
    /* Orientation: row 0 is the top (largest y). The circle at (0.2, 0.1)
     * of radius 0.5 covers the top-right pixel region more than bottom-left
     * ... check a pixel at y = +0.55 (top half) and x = 0.2. */
    mpr_view_init(&v, 100, 100, 0);
    render2d(t, &v, 0, &m);
    ok(((uint8_t *)m.data)[22 * m.stride + 60] == 255 && ((uint8_t *)m.data)[77 * m.stride + 60] == 0,
       "row 0 is the top of the picture");
    mpr_image_release(&m);
    /* Bounds far from the origin, shape moved with them. */
    mpr_tape *far = rc_compile(rc_disc(1000.0f, -2000.0f, 0.5f));
    mpr_view_init(&v, 257, 255, 0);
    v.lower[0] = 999; v.upper[0] = 1001; v.lower[1] = -2001; v.upper[1] = -1999;
    render2d(far, &v, 0, &m);
    double frac = count_filled(&m) / (257.0 * 255.0);
    ok(fabs(frac - M_PI * 0.25 / 4.0) < 0.01, "far circle covers pi r^2 / area (%.4f)", frac);
    mpr_image_release(&m);
    mpr_tape_free(far);
    /* Nothing in view; everything in view. */
    mpr_tape *none = rc_compile(rc_disc(5, 5, 0.5f)), *all = rc_compile(rc_disc(0, 0, 10));
    mpr_view_init(&v, 300, 200, 0);
    render2d(none, &v, 0, &m);
    ok(count_filled(&m) == 0, "a shape outside the view renders empty");
    mpr_image_release(&m);
    render2d(all, &v, 0, &m);
    ok(count_filled(&m) == 300 * 200, "a shape covering the view renders full");
    mpr_image_release(&m);
    mpr_tape_free(none);
    mpr_tape_free(all);
    /* Threads 1 vs N give the same image. */
    mpr_image a, b;
    mpr_view_init(&v, 700, 500, 0);
    render2d(t, &v, 1, &a);
    render2d(t, &v, 7, &b);
    ok(memcmp(a.data, b.data, a.stride * a.height) == 0, "1 thread and 7 threads give the same image");
    mpr_image_release(&a); mpr_image_release(&b);
    mpr_tape_free(t);

    /* 3D: a sphere. */
    mpr_tape *s = rc_compile(rc_ball(0.6f));
    mpr_view_init(&v, 1, 1, 1);
    mpr_image d, n;
    render3d(s, &v, 0, &d, &n);
    ok(((uint16_t *)d.data)[0] == 1, "1x1x1: the centre voxel is filled, depth 1");
    mpr_image_release(&d); mpr_image_release(&n);
    mpr_view_init(&v, 64, 64, 64);
    render3d(s, &v, 0, &d, &n);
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
    mpr_tape *cone = rc_compile(mpr_tree_sub(mpr_tree_sqrt(mpr_tree_add(mpr_tree_square(mpr_tree_x()),
                                                                     mpr_tree_square(mpr_tree_y()))),
                                          mpr_tree_sub(mpr_tree_const(0.5f), mpr_tree_z())));
    mpr_view_init(&v, 64, 64, 64);
    ok(render3d(cone, &v, 0, &d, &n) == 0, "cone renders");
    mpr_image_release(&d); mpr_image_release(&n);
    mpr_tape_free(cone);
}

/* ---- the per-tile trace ---------------------------------------------- */

#define TR_WORKERS 8

/* Sums of the trace, one accumulator per worker (no lock needed). */
typedef struct trace_sum {
    uint64_t tiles[TR_WORKERS][MPR_STATS_LEVELS][5];   /* by mpr_tile_result */
    double tape_in[TR_WORKERS][MPR_STATS_LEVELS];
    double samples[TR_WORKERS];                       /* of last-level ambiguous tiles */
    double point_clauses[TR_WORKERS];
    uint32_t w, h, d, last;
    int bad_box, bad_worker, bad_tape;
} trace_sum;

static void on_tile(const mpr_trace_tile *t, void *user) {
    trace_sum *s = user;
    if (t->worker >= TR_WORKERS || t->level >= MPR_STATS_LEVELS || t->result < MPR_TILE_FILLED ||
        t->result > MPR_TILE_CULLED) {
        s->bad_worker = 1;
        return;
    }
    if (!(t->i0 < t->i1 && t->i1 <= s->w && t->j0 < t->j1 && t->j1 <= s->h && t->k0 < t->k1 &&
          t->k1 <= (s->d ? s->d : 1)))
        s->bad_box = 1;
    if ((t->result == MPR_TILE_AMBIGUOUS && (t->tape_out == 0 || t->tape_out > t->tape_in)) ||
        (t->result == MPR_TILE_EMPTY && t->tape_out) || (t->result == MPR_TILE_CULLED && t->tape_out))
        s->bad_tape = 1;
    s->tiles[t->worker][t->level][t->result]++;
    if (t->result != MPR_TILE_CULLED) s->tape_in[t->worker][t->level] += t->tape_in;
    if (t->result == MPR_TILE_AMBIGUOUS && t->level == s->last) {
        double n = (double)(t->i1 - t->i0) * (t->j1 - t->j0) * (t->k1 - t->k0);
        s->samples[t->worker] += n;
        s->point_clauses[t->worker] += n * t->tape_out;
    }
}

/* Renders with a trace and checks that it adds up to the statistics. */
static void check_trace(const char *what, mpr_tape *tape, const mpr_view *v, int is3d,
                        unsigned threads, int normals) {
    trace_sum *s = calloc(1, sizeof *s);
    mpr_stats st;
    mpr_render_params p;
    mpr_render_params_init(&p);
    p.threads = threads;
    p.stats = &st;
    p.trace = on_tile;
    p.trace_user = s;
    s->w = v->width; s->h = v->height; s->d = is3d ? v->depth : 0;
    s->last = is3d ? 2 : 1;
    mpr_image a, n;
    mpr_status rs;
    if (is3d) {
        mpr_image_alloc(&a, v->width, v->height, MPR_PIXEL_GRAY16);
        mpr_image_alloc(&n, v->width, v->height, MPR_PIXEL_RGB8);
        rs = mpr_render_3d(cpu, tape, v, &p, &a, normals ? &n : NULL, NULL);
    } else {
        mpr_image_alloc(&a, v->width, v->height, MPR_PIXEL_GRAY8);
        mpr_image_alloc(&n, 1, 1, MPR_PIXEL_GRAY8);
        rs = mpr_render_2d(cpu, tape, v, &p, &a);
    }
    int same = rs == MPR_OK;
    double samples = 0, pclauses = 0;
    uint64_t total = 0;
    for (unsigned l = 0; l < MPR_STATS_LEVELS; l++) {
        uint64_t c[5] = {0};
        double tin = 0;
        for (int w = 0; w < TR_WORKERS; w++) {
            for (int r = 1; r <= 4; r++) c[r] += s->tiles[w][l][r];
            tin += s->tape_in[w][l];
        }
        total += c[1] + c[2] + c[3] + c[4];
        same = same && c[MPR_TILE_FILLED] == st.filled[l] && c[MPR_TILE_EMPTY] == st.empty[l] &&
               c[MPR_TILE_AMBIGUOUS] == st.ambiguous[l] && c[MPR_TILE_CULLED] == st.culled[l] &&
               c[1] + c[2] + c[3] == st.tiles[l] && tin == st.tape_sum[l];
    }
    for (int w = 0; w < TR_WORKERS; w++) { samples += s->samples[w]; pclauses += s->point_clauses[w]; }
    same = same && samples == (double)st.points && pclauses == st.point_clauses;
    ok(same && !s->bad_box && !s->bad_worker && !s->bad_tape,
       "%s, %u thread%s: the trace (%llu tiles) adds up to the statistics; boxes, workers and tape "
       "lengths are sound", what, threads, threads == 1 ? "" : "s", (unsigned long long)total);
    mpr_image_release(&a);
    mpr_image_release(&n);
    free(s);
}

static void trace(void) {
    mpr_tape *t = rc_compile(mpr_tree_min(rc_disc(0.2f, 0.1f, 0.5f), rc_disc(-0.5f, -0.4f, 0.3f)));
    mpr_tape *s = rc_compile(rc_ball(0.6f));
    mpr_view v;
    mpr_view_init(&v, 333, 201, 0);
    check_trace("2D two circles", t, &v, 0, 1, 0);
    check_trace("2D two circles", t, &v, 0, 3, 0);
    mpr_view_init(&v, 150, 97, 130);
    mpr_view_perspective(&v, 0.3);
    check_trace("3D sphere", s, &v, 1, 1, 0);
    check_trace("3D sphere with normals", s, &v, 1, 2, 1);
    /* Brute force evaluates no tile; f64 traces too. */
    trace_sum *sum = calloc(1, sizeof *sum);
    sum->w = v.width; sum->h = v.height; sum->d = v.depth;
    mpr_render_params p;
    mpr_render_params_init(&p);
    p.brute = 1;
    p.trace = on_tile;
    p.trace_user = sum;
    mpr_image d;
    mpr_image_alloc(&d, v.width, v.height, MPR_PIXEL_GRAY16);
    mpr_render_3d(cpu, s, &v, &p, &d, NULL, NULL);
    uint64_t calls = 0;
    for (int l = 0; l < MPR_STATS_LEVELS; l++)
        for (int r = 1; r <= 4; r++) calls += sum->tiles[0][l][r];
    ok(calls == 0, "brute force makes no trace calls (%llu)", (unsigned long long)calls);
    p.brute = 0;
    p.precision = MPR_PRECISION_F64;
    is_int(mpr_render_3d(cpu, s, &v, &p, &d, NULL, NULL), MPR_OK, "an f64 render with a trace");
    for (int l = 0; l < MPR_STATS_LEVELS; l++)
        for (int r = 1; r <= 4; r++) calls += sum->tiles[0][l][r];
    ok(calls > 0 && !sum->bad_box && !sum->bad_tape, "  traces its tiles (%llu)", (unsigned long long)calls);
    mpr_image_release(&d);
    free(sum);
    mpr_tape_free(t);
    mpr_tape_free(s);
}

static void misuse(void) {
    mpr_tape *t = rc_compile(rc_disc(0, 0, 0.5f));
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
    ok(mpr_render_2d(cpu, t, &v, NULL, &rgb) == MPR_ERR_INVALID, "mask must be GRAY8 or BIT1");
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

/* Reads a gray PNG of any bit depth as 8-bit rows (1-bit: 0 / 255) into a
 * new GRAY8 image; its bit depth into *depth. */
static int read_gray_png(const char *path, mpr_image *out, int *depth) {
    FILE *f = fopen(path, "rb");
    if (!f) return -1;
    png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, NULL, NULL, NULL);
    png_infop info = png ? png_create_info_struct(png) : NULL;
    int rc = -1;
    memset(out, 0, sizeof *out);
    if (png && info && !setjmp(png_jmpbuf(png))) {
        png_init_io(png, f);
        png_read_info(png, info);
        *depth = png_get_bit_depth(png, info);
        if (png_get_color_type(png, info) == PNG_COLOR_TYPE_GRAY && *depth <= 8) {
            png_set_expand_gray_1_2_4_to_8(png);
            png_read_update_info(png, info);
            if (mpr_image_alloc(out, png_get_image_width(png, info), png_get_image_height(png, info),
                                MPR_PIXEL_GRAY8) == MPR_OK) {
                for (uint32_t j = 0; j < out->height; j++) png_read_row(png, (uint8_t *)out->data + j * out->stride, NULL);
                rc = 0;
            }
        }
    }
    png_destroy_read_struct(png ? &png : NULL, info ? &info : NULL, NULL);
    fclose(f);
    return rc;
}

/* 1-bit masks: their size, the CPU's bits against its bytes, a 1-bit PNG
 * read back pixel for pixel (the bit order: PNG's is the other way). */
static void bits(void) {
    mpr_image b;
    ok(mpr_image_alloc(&b, 13, 5, MPR_PIXEL_BIT1) == MPR_OK && b.stride == 2 && mpr_pixel_size(MPR_PIXEL_BIT1) == 0 &&
           mpr_image_row_bytes(MPR_PIXEL_BIT1, 17) == 3 && mpr_image_row_bytes(MPR_PIXEL_RGB8, 5) == 15 &&
           mpr_image_row_bytes((mpr_pixel_format)9, 5) == 0,
       "a 13x5 1-bit image has rows of 2 bytes; row bytes of 17 bits 3, of 5 RGB8 pixels 15");
    mpr_image_release(&b);
    mpr_tape *t = rc_compile(mpr_tree_min(rc_disc(0.2f, 0.1f, 0.5f), rc_disc(-0.6f, -0.5f, 0.3f)));
    mpr_view v;
    mpr_view_init(&v, 203, 77, 0);
    ok(rc_bits_vs_gray(cpu, t, &v) == 0, "cpu: a 203x77 1-bit mask holds the GRAY8 mask's pixels");
    mpr_image g;
    mpr_image_alloc(&g, 203, 77, MPR_PIXEL_GRAY8);
    mpr_image_alloc(&b, 203, 77, MPR_PIXEL_BIT1);
    char path[] = "/tmp/mpr-bits-XXXXXX";
    const int fd = mkstemp(path);
    mpr_image back;
    int depth = 0;
    int good = fd >= 0 && mpr_render_2d(cpu, t, &v, NULL, &g) == MPR_OK && mpr_render_2d(cpu, t, &v, NULL, &b) == MPR_OK &&
               mpr_image_write_png(&b, path) == MPR_OK && read_gray_png(path, &back, &depth) == 0;
    long differ = -1;
    if (good && back.width == 203 && back.height == 77) {
        differ = 0;
        for (uint32_t j = 0; j < 77; j++)
            differ += memcmp((uint8_t *)back.data + j * back.stride, (uint8_t *)g.data + j * g.stride, 203) != 0;
    }
    ok(good && depth == 1 && differ == 0, "a 1-bit PNG of a 1-bit mask reads back as the GRAY8 mask (bit depth %d, %ld rows differ)",
       depth, differ);
    if (fd >= 0) { close(fd); unlink(path); }
    if (good) mpr_image_release(&back);
    mpr_image_release(&g);
    mpr_image_release(&b);
    mpr_tape_free(t);
}

int main(void) {
    cpu = rc_open("cpu");
    tap_plan(0);
    edge_cases();
    trace();
    misuse();
    bits();
    /* Tape lengths per level on text at 1024^2 (the paper: 6056 -> ~356 in
     * 64^2 tiles -> ~28 in 8^2 tiles), with the paper's hierarchy (the
     * CPU's default at this size is deeper: tests/test-levels). */
    mpr_tape *text = rc_model("text.vm");
    mpr_backend *paper = NULL;
    mpr_backend_options o;
    mpr_backend_options_init(&o);
    o.tuning = "tiles2d=64/8";
    if (text && mpr_backend_new_with("cpu", &o, &paper) != MPR_OK) {
        ok(0, "a CPU backend with tiles2d=64/8: %s", mpr_errmsg());
    } else if (text) {
        mpr_view v;
        mpr_view_init(&v, 1024, 1024, 0);
        mpr_image m;
        mpr_stats st;
        mpr_render_params p;
        mpr_render_params_init(&p);
        p.stats = &st;
        mpr_image_alloc(&m, 1024, 1024, MPR_PIXEL_GRAY8);
        mpr_render_2d(paper, text, &v, &p, &m);
        double l1 = st.tape_sum[1] / (double)st.tiles[1], leaf = st.point_clauses / (double)st.points;
        diag("text 1024^2: %llu of %llu 64^2 tiles ambiguous, %llu of %llu 8^2 tiles ambiguous",
             (unsigned long long)st.ambiguous[0], (unsigned long long)st.tiles[0],
             (unsigned long long)st.ambiguous[1], (unsigned long long)st.tiles[1]);
        ok(st.root_clauses > 6000 && l1 < 500 && leaf < 50,
           "text 1024^2: tape %llu clauses -> mean %.1f in 64^2 tiles -> mean %.1f in 8^2 tiles",
           (unsigned long long)st.root_clauses, l1, leaf);
        mpr_image_release(&m);
    } else {
        tap_skip(1, "MPR_MODELS not set");
    }
    mpr_backend_free(paper);
    mpr_tape_free(text);
    mpr_backend_free(cpu);
    return tap_done();
}
