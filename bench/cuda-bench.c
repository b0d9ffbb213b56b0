/*
 * cuda-bench - frame times of a GPU backend (cuda or opencl) on the shared
 * models, with variants of the pipeline side by side.
 *
 *   cuda-bench BACKEND MODELS_DIR FRAMES CASES [TUNINGS] [CSV]
 *
 * CASES: comma-separated model:dims:size (text:2:1024, bear:3:512; "all"
 * = the paper's table plus prospero). TUNINGS: ';'-separated tuning
 * strings (options.tuning, see gpu/README.md), each one a series per case
 * ("" = defaults); the first is the reference.
 *
 * Per case and tuning: the first frame (tape upload included), 9 more
 * warm-up frames, then FRAMES frames of each of
 *   e2e     host clock around one synchronous render into host images
 *           (mask in 2D; depth + normals in 3D, the paper's outputs;
 *           camera w = 1 + 0.3 z), copy and widening included
 *   bits    2D: e2e into a 1-bit mask (MPR_PIXEL_BIT1: the device's bits
 *           copied back as they are, no widening to GRAY8)
 *   dev     the render's device time (mpr_stats.device_ms: events from
 *           the first step to the last copy back), the device's counters
 *           off (tuning counters=0), so the kernels are those of e2e
 *   kern    the same render with the images left on the device
 *           (params.on_device, as an interactive viewer would: in 2D the
 *           mask widened to GRAY8 there, no copy back): host clock and
 *           device time
 * medians of each. One more frame with every statistic gives the tiles and
 * tape lengths. Device memory: the drop of the device's free memory while
 * the series' backend lives (CUDA). MPR_BENCH_CHECK=1 also counts the
 * pixels (mask / depth) and normals of the timed images that differ from
 * the CPU backend's.
 *
 * Built with -DCUDA_BENCH_NO_TUNING it runs against a libmpr without
 * options.tuning (an older main, as the baseline): e2e, and dev with the
 * statistics that backend counts; no kern series.
 */
#include "mpr.h"
#include "prog-time.h"

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static double median(double *v, int n) { return median_ms(v, n > 0 ? (size_t)n : 0); }

typedef struct { mpr_image d, n, m, b; } imgs;

static mpr_status render(mpr_backend *be, const mpr_tape *t, const mpr_view *v, int is3d,
                         mpr_render_params *p, imgs *im) {
    return is3d ? mpr_render_3d(be, t, v, p, &im->d, &im->n, NULL)
                : mpr_render_2d(be, t, v, p, &im->m);
}

static uint64_t free_mem(mpr_backend *be) {
    mpr_backend_caps c;
    if (mpr_backend_capabilities(be, &c) != MPR_OK) return 0;
    return c.memory_free_bytes;
}

/* Pixels of a that differ from b (mask / depth), and normals that differ
 * where the depths agree. */
static void count_diff(const imgs *a, const imgs *b, int is3d, uint32_t n, long *px, long *nrm) {
    *px = 0;
    *nrm = 0;
    for (uint32_t y = 0; y < n; y++)
        for (uint32_t x = 0; x < n; x++) {
            if (!is3d) {
                *px += ((const uint8_t *)a->m.data)[(size_t)y * a->m.stride + x] !=
                       ((const uint8_t *)b->m.data)[(size_t)y * b->m.stride + x];
                continue;
            }
            const uint16_t da = ((const uint16_t *)((const uint8_t *)a->d.data + (size_t)y * a->d.stride))[x];
            const uint16_t db = ((const uint16_t *)((const uint8_t *)b->d.data + (size_t)y * b->d.stride))[x];
            if (da != db) { (*px)++; continue; }
            const uint8_t *na = (const uint8_t *)a->n.data + (size_t)y * a->n.stride + 3 * (size_t)x;
            const uint8_t *nb = (const uint8_t *)b->n.data + (size_t)y * b->n.stride + 3 * (size_t)x;
            *nrm += memcmp(na, nb, 3) != 0;
        }
}

static mpr_backend *open_be(const char *backend, const char *tuning, const char *extra) {
    mpr_backend *be = NULL;
#ifdef CUDA_BENCH_NO_TUNING
    (void)tuning; (void)extra;
    if (mpr_backend_new(backend, -1, &be) != MPR_OK) return NULL;
#else
    char tk[256];
    snprintf(tk, sizeof tk, "%s%s%s", tuning, *tuning && *extra ? "," : "", extra);
    mpr_backend_options o;
    mpr_backend_options_init(&o);
    o.tuning = tk;
    if (mpr_backend_new_with(backend, &o, &be) != MPR_OK) return NULL;
#endif
    return be;
}

static void alloc_imgs(imgs *im, int is3d, uint32_t n) {
    memset(im, 0, sizeof *im);
    if (is3d) {
        mpr_image_alloc(&im->d, n, n, MPR_PIXEL_GRAY16);
        mpr_image_alloc(&im->n, n, n, MPR_PIXEL_RGB8);
    } else {
        mpr_image_alloc(&im->m, n, n, MPR_PIXEL_GRAY8);
    }
}

static void free_imgs(imgs *im) {
    mpr_image_release(&im->d); mpr_image_release(&im->n); mpr_image_release(&im->m);
    mpr_image_release(&im->b);
}

/* One series: returns 0, or -1 when the backend failed. */
static int series(const char *backend, const char *tuning, const mpr_tape *tape, const char *name,
                  int is3d, uint32_t n, int frames, FILE *csv) {
    mpr_backend *probe = NULL;
    uint64_t free0 = 0;
    if (mpr_backend_new(backend, -1, &probe) == MPR_OK) free0 = free_mem(probe);
    /* be: the timed frames (device counters off, so a frame with
     * statistics runs the kernels of one without); bk: the same with the
     * images left on the device; bs: one frame with every statistic. */
    mpr_backend *be = open_be(backend, tuning, "counters=0");
    if (!be) {
        printf("%-12s %s %5u [%s] backend: %s\n", name, is3d ? "3d" : "2d", n, tuning, mpr_errmsg());
        mpr_backend_free(probe);
        return -1;
    }
#ifdef CUDA_BENCH_NO_TUNING
    mpr_backend *bk = NULL, *bs = NULL;
#else
    mpr_backend *bk = open_be(backend, tuning, "counters=0");
    mpr_backend *bs = open_be(backend, tuning, "");
#endif
    mpr_view v;
    mpr_view_init(&v, n, n, is3d ? n : 0);
    if (is3d) mpr_view_perspective(&v, 0.3);
    imgs im;
    alloc_imgs(&im, is3d, n);
    mpr_render_params p;
    mpr_render_params_init(&p);
    mpr_stats s;
    memset(&s, 0, sizeof s);
    double *e2e = calloc(frames, sizeof *e2e), *dev = calloc(frames, sizeof *dev);
    double *kw = calloc(frames, sizeof *kw), *kd = calloc(frames, sizeof *kd);
    mpr_status st = MPR_OK;
    double first = now_ms();
    st = render(be, tape, &v, is3d, &p, &im);
    first = now_ms() - first;
    for (int i = 0; i < 9 && st == MPR_OK; i++) st = render(be, tape, &v, is3d, &p, &im);
    uint64_t free1 = free0 ? free_mem(probe) : 0;
    for (int i = 0; i < frames && st == MPR_OK; i++) {
        double t0 = now_ms();
        st = render(be, tape, &v, is3d, &p, &im);
        e2e[i] = now_ms() - t0;
    }
    p.stats = &s;
    for (int i = 0; i < frames && st == MPR_OK; i++) {
        st = render(be, tape, &v, is3d, &p, &im);
        dev[i] = s.device_ms;
    }
    mpr_stats keep = s;
    /* 2D into a 1-bit mask; its bits must be the GRAY8 mask's */
    double *bt = calloc(frames, sizeof *bt);
    int bf = 0;
    long bdiff = -1;
#ifndef CUDA_BENCH_NO_TUNING
    if (!is3d && st == MPR_OK && mpr_image_alloc(&im.b, n, n, MPR_PIXEL_BIT1) == MPR_OK) {
        mpr_render_params_init(&p);
        int ok = 1;
        for (int i = 0; i < 10 && ok; i++) ok = mpr_render_2d(be, tape, &v, &p, &im.b) == MPR_OK;
        for (int i = 0; i < frames && ok; i++) {
            double t0 = now_ms();
            ok = mpr_render_2d(be, tape, &v, &p, &im.b) == MPR_OK;
            bt[i] = now_ms() - t0;
            bf += ok;
        }
        if (ok) {
            bdiff = 0;
            for (uint32_t y = 0; y < n; y++)
                for (uint32_t x = 0; x < n; x++)
                    bdiff += (((const uint8_t *)im.b.data)[(size_t)y * im.b.stride + x / 8] >> (x & 7) & 1) !=
                             (((const uint8_t *)im.m.data)[(size_t)y * im.m.stride + x] != 0);
        }
    }
#endif
    int kf = 0;
    if (bk && st == MPR_OK) {
        mpr_render_params_init(&p);
#ifndef CUDA_BENCH_NO_TUNING
        p.on_device = 1;
#endif
        imgs ik;
        alloc_imgs(&ik, is3d, n);
        for (int i = 0; i < 10; i++) render(bk, tape, &v, is3d, &p, &ik);
        for (int i = 0; i < frames; i++) {
            double t0 = now_ms();
            if (render(bk, tape, &v, is3d, &p, &ik) != MPR_OK) break;
            kw[i] = now_ms() - t0;
            kf++;
        }
        p.stats = &s;
        for (int i = 0; i < kf; i++) {
            render(bk, tape, &v, is3d, &p, &ik);
            kd[i] = s.device_ms;
        }
        free_imgs(&ik);
    }
    if (bs && st == MPR_OK) {
        mpr_render_params_init(&p);
        p.stats = &keep;
        imgs is;
        alloc_imgs(&is, is3d, n);
        if (render(bs, tape, &v, is3d, &p, &is) != MPR_OK) memset(&keep, 0, sizeof keep);
        free_imgs(&is);
    }
    /* MPR_BENCH_CHECK=1: the timed images against the CPU backend's. */
    long dpx = -1, dn = -1;
    const char *chk = getenv("MPR_BENCH_CHECK");
    if (st == MPR_OK && chk && *chk == '1') {
        mpr_backend *cpu = NULL;
        if (mpr_backend_new("cpu", 0, &cpu) == MPR_OK) {
            imgs ic;
            alloc_imgs(&ic, is3d, n);
            mpr_render_params_init(&p);
            if (render(cpu, tape, &v, is3d, &p, &ic) == MPR_OK) count_diff(&im, &ic, is3d, n, &dpx, &dn);
            free_imgs(&ic);
            mpr_backend_free(cpu);
        }
    }
    if (st != MPR_OK) {
        printf("%-12s %s %5u [%s] FAILED: %s\n", name, is3d ? "3d" : "2d", n, tuning, mpr_backend_errmsg(be));
    } else {
        const double me = median(e2e, frames), md = median(dev, frames);
        const double mkw = kf ? median(kw, kf) : 0, mkd = kf ? median(kd, kf) : 0;
        const double mem = free0 && free1 && free0 > free1 ? (free0 - free1) / 1048576.0 : 0;
        const mpr_stats *k = &keep;
        const double mb = bf ? median(bt, bf) : 0;
        printf("%-12s %s %5u [%s] first %8.3f e2e %8.3f bits %8.3f dev %8.3f | kern wall %8.3f dev %8.3f ms | mem %6.0f MB",
               name, is3d ? "3d" : "2d", n, tuning, first, me, mb, md, mkw, mkd, mem);
        if (bdiff > 0) printf(" | BITS DIFFER from the mask in %ld px", bdiff);
        if (dpx >= 0) printf(" | vs cpu %ld px, %ld normals", dpx, dn);
        printf("\n    levels:");
        for (unsigned l = 0; l < k->levels; l++)
            printf(" L%u(%u) %llu/%llu/%.0f c%llu", l, k->tile_size[l], (unsigned long long)k->tiles[l],
                   (unsigned long long)k->ambiguous[l], k->tiles[l] ? k->tape_sum[l] / k->tiles[l] : 0.0,
                   (unsigned long long)k->culled[l]);
        printf(" | points %llu x %.1f\n", (unsigned long long)k->points,
               k->points ? k->point_clauses / k->points : 0.0);
        if (csv) {
            fprintf(csv, "%s,%s,%s,%d,%u,\"%s\",%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.0f,%ld,%ld,%ld,%llu", backend, name,
                    is3d ? "3d" : "2d", frames, n, tuning, first, me, mb, md, mkw, mkd, mem, dpx, dn, bdiff,
                    (unsigned long long)k->points);
            for (unsigned l = 0; l < k->levels; l++)
                fprintf(csv, ",%llu,%llu,%.2f", (unsigned long long)k->tiles[l],
                        (unsigned long long)k->ambiguous[l], k->tiles[l] ? k->tape_sum[l] / k->tiles[l] : 0.0);
            fprintf(csv, "\n");
            fflush(csv);
        }
    }
    fflush(stdout);
    free(e2e); free(dev); free(kw); free(kd); free(bt);
    free_imgs(&im);
    mpr_backend_free(be);
    mpr_backend_free(bk);
    mpr_backend_free(bs);
    mpr_backend_free(probe);
    return st == MPR_OK ? 0 : -1;
}

static const char *const all_cases =
    "text:2:256,text:2:512,text:2:1024,text:2:2048,text:2:4096,"
    "prospero:2:512,prospero:2:1024,prospero:2:2048,prospero:2:4096,"
    "gears-2d:2:512,gears-2d:2:1024,gears-2d:2:2048,"
    "architecture:3:256,architecture:3:512,architecture:3:1024,"
    "gears-3d:3:256,gears-3d:3:512,gears-3d:3:1024,"
    "bear:3:256,bear:3:512,bear:3:1024,bear:3:2048,colonnade:3:512";

int main(int argc, char **argv) {
    if (argc < 5) {
        fprintf(stderr, "usage: %s BACKEND MODELS_DIR FRAMES CASES [TUNINGS] [CSV]\n", argv[0]);
        return 2;
    }
    const char *backend = argv[1], *dir = argv[2];
    int frames = atoi(argv[3]);
    if (frames < 1) frames = 50;
    const char *cases = strcmp(argv[4], "all") ? argv[4] : all_cases;
    const char *tunings = argc > 5 ? argv[5] : "";
    FILE *csv = argc > 6 ? fopen(argv[6], "a") : NULL;
    mpr_backend *be = NULL;
    if (mpr_backend_new(backend, -1, &be) != MPR_OK) {
        fprintf(stderr, "%s backend: %s\n", backend, mpr_errmsg());
        return 1;
    }
    printf("device: %s\n", mpr_backend_device(be));
    mpr_backend_free(be);
    char *cs = strdup(cases);
    for (char *save = NULL, *c = strtok_r(cs, ",", &save); c; c = strtok_r(NULL, ",", &save)) {
        char model[64];
        int dims = 0;
        unsigned size = 0;
        if (sscanf(c, "%63[^:]:%d:%u", model, &dims, &size) != 3 || (dims != 2 && dims != 3)) {
            fprintf(stderr, "bad case '%s'\n", c);
            continue;
        }
        char path[1024];
        snprintf(path, sizeof path, "%s/%s.vm", dir, model);
        mpr_tree *tree = NULL;
        mpr_tape *tape = NULL;
        if (mpr_tree_load(path, MPR_FORMAT_AUTO, 0, &tree) != MPR_OK || mpr_tape_compile(tree, &tape) != MPR_OK) {
            fprintf(stderr, "%s: %s\n", path, mpr_errmsg());
            mpr_tree_unref(tree);
            continue;
        }
        mpr_tree_unref(tree);
        char *ts = strdup(tunings);
        char *t = ts;
        for (;;) {
            char *semi = strchr(t, ';');
            if (semi) *semi = 0;
            series(backend, t, tape, model, dims == 3, size, frames, csv);
            if (!semi) break;
            t = semi + 1;
        }
        free(ts);
        mpr_tape_free(tape);
    }
    free(cs);
    if (csv) fclose(csv);
    return 0;
}
