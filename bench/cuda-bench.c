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
 * Per case and tuning: 10 warm-up frames, then FRAMES frames of each of
 *   e2e     host clock around one synchronous render into host images
 *           (mask in 2D; depth + normals in 3D, the paper's outputs;
 *           camera w = 1 + 0.3 z), copy and widening included
 *   dev     the render's device time (mpr_stats.device_ms: events from
 *           the first step to the last copy back)
 *   kern    the same render with the images left on the device (tuning
 *           output=0, as an interactive viewer would): host clock and
 *           device time
 * medians of each. The statistics of the last frame give the tiles and
 * tape lengths. Device memory: the drop of the device's free memory while
 * the series' backend lives (CUDA).
 */
#include "mpr.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static double now_ms(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

static int cmp_d(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

static double median(double *v, int n) {
    qsort(v, n, sizeof *v, cmp_d);
    return n ? (n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2])) : 0;
}

typedef struct { mpr_image d, n, m; } imgs;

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

/* One series: returns 0, or -1 when the backend failed. */
static int series(const char *backend, const char *tuning, const mpr_tape *tape, const char *name,
                  int is3d, uint32_t n, int frames, FILE *csv) {
    mpr_backend_options o;
    mpr_backend_options_init(&o);
    char tk[256];
    snprintf(tk, sizeof tk, "%s%soutput=0", tuning, *tuning ? "," : "");
    mpr_backend *be = NULL, *bk = NULL;
    mpr_backend *probe = NULL;
    uint64_t free0 = 0;
    if (mpr_backend_new(backend, -1, &probe) == MPR_OK) free0 = free_mem(probe);
    o.tuning = tuning;
    if (mpr_backend_new_with(backend, &o, &be) != MPR_OK) {
        printf("%-12s %s %5u [%s] backend: %s\n", name, is3d ? "3d" : "2d", n, tuning, mpr_errmsg());
        mpr_backend_free(probe);
        return -1;
    }
    o.tuning = tk;
    if (mpr_backend_new_with(backend, &o, &bk) != MPR_OK) bk = NULL;
    mpr_view v;
    mpr_view_init(&v, n, n, is3d ? n : 0);
    if (is3d) mpr_view_perspective(&v, 0.3);
    imgs im;
    memset(&im, 0, sizeof im);
    if (is3d) {
        mpr_image_alloc(&im.d, n, n, MPR_PIXEL_GRAY16);
        mpr_image_alloc(&im.n, n, n, MPR_PIXEL_RGB8);
    } else {
        mpr_image_alloc(&im.m, n, n, MPR_PIXEL_GRAY8);
    }
    mpr_render_params p;
    mpr_render_params_init(&p);
    mpr_stats s;
    memset(&s, 0, sizeof s);
    double *e2e = calloc(frames, sizeof *e2e), *dev = calloc(frames, sizeof *dev);
    double *kw = calloc(frames, sizeof *kw), *kd = calloc(frames, sizeof *kd);
    mpr_status st = MPR_OK;
    for (int i = 0; i < 10 && st == MPR_OK; i++) st = render(be, tape, &v, is3d, &p, &im);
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
    int kf = 0;
    if (bk && st == MPR_OK) {
        mpr_render_params_init(&p);
        for (int i = 0; i < 10; i++) render(bk, tape, &v, is3d, &p, &im);
        for (int i = 0; i < frames; i++) {
            double t0 = now_ms();
            if (render(bk, tape, &v, is3d, &p, &im) != MPR_OK) break;
            kw[i] = now_ms() - t0;
            kf++;
        }
        p.stats = &s;
        for (int i = 0; i < kf; i++) {
            render(bk, tape, &v, is3d, &p, &im);
            kd[i] = s.device_ms;
        }
    }
    if (st != MPR_OK) {
        printf("%-12s %s %5u [%s] FAILED: %s\n", name, is3d ? "3d" : "2d", n, tuning, mpr_backend_errmsg(be));
    } else {
        const double me = median(e2e, frames), md = median(dev, frames);
        const double mkw = kf ? median(kw, kf) : 0, mkd = kf ? median(kd, kf) : 0;
        const double mem = free0 && free1 && free0 > free1 ? (free0 - free1) / 1048576.0 : 0;
        const mpr_stats *k = &keep;
        printf("%-12s %s %5u [%s] e2e %8.3f dev %8.3f | kern wall %8.3f dev %8.3f ms | mem %6.0f MB\n",
               name, is3d ? "3d" : "2d", n, tuning, me, md, mkw, mkd, mem);
        printf("    levels:");
        for (unsigned l = 0; l < k->levels; l++)
            printf(" L%u(%u) %llu/%llu/%.0f c%llu", l, k->tile_size[l], (unsigned long long)k->tiles[l],
                   (unsigned long long)k->ambiguous[l], k->tiles[l] ? k->tape_sum[l] / k->tiles[l] : 0.0,
                   (unsigned long long)k->culled[l]);
        printf(" | points %llu x %.1f\n", (unsigned long long)k->points,
               k->points ? k->point_clauses / k->points : 0.0);
        if (csv) {
            fprintf(csv, "%s,%s,%s,%d,%u,\"%s\",%.4f,%.4f,%.4f,%.4f,%.0f,%llu", backend, name,
                    is3d ? "3d" : "2d", frames, n, tuning, me, md, mkw, mkd, mem,
                    (unsigned long long)k->points);
            for (unsigned l = 0; l < k->levels; l++)
                fprintf(csv, ",%llu,%llu,%.2f", (unsigned long long)k->tiles[l],
                        (unsigned long long)k->ambiguous[l], k->tiles[l] ? k->tape_sum[l] / k->tiles[l] : 0.0);
            fprintf(csv, "\n");
            fflush(csv);
        }
    }
    fflush(stdout);
    free(e2e); free(dev); free(kw); free(kd);
    mpr_image_release(&im.d); mpr_image_release(&im.n); mpr_image_release(&im.m);
    mpr_backend_free(be);
    mpr_backend_free(bk);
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
