/*
 * cuda-bench - the paper's benchmark tables on the CUDA backend.
 *
 *   cuda-bench MODELS_DIR [FRAMES] [only-model]
 *
 * For each model and size: 20 warm-up frames, then FRAMES (default 100)
 * frames timed by the host clock around one synchronous render (no stats),
 * then FRAMES frames with statistics, whose device_ms (CUDA events from the
 * first launch to the last copy back) gives the device time; medians of
 * each. One brute-force series (params.brute) as the roofline, fewer
 * frames where it is slow. 2D renders the mask; 3D depth + normals (what
 * the paper's renderer produces), camera w = 1 + 0.3 z. Device memory is
 * the growth of cudaMemGetInfo's used memory over the run.
 */
#include "mpr.h"
#include "prog-time.h"

#include <cuda_runtime.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static double median(double *v, int n) { return median_ms(v, n > 0 ? (size_t)n : 0); }

static size_t used_bytes(void) {
    size_t fr = 0, tot = 0;
    cudaMemGetInfo(&fr, &tot);
    return tot - fr;
}

typedef struct { mpr_image d, n, m; } imgs;

static mpr_status render(mpr_backend *be, const mpr_tape *t, const mpr_view *v, int is3d,
                         mpr_render_params *p, imgs *im) {
    return is3d ? mpr_render_3d(be, t, v, p, &im->d, &im->n, NULL)
                : mpr_render_2d(be, t, v, p, &im->m);
}

static void run(const char *dir, const char *name, int is3d, uint32_t n, int frames,
                size_t base_used, FILE *csv) {
    char path[1024];
    /* A backend per series, so the memory it reports is this scene's. */
    mpr_backend *be = NULL;
    if (mpr_backend_new("cuda", -1, &be) != MPR_OK) {
        fprintf(stderr, "cuda backend: %s\n", mpr_errmsg());
        return;
    }
    snprintf(path, sizeof path, "%s/%s.vm", dir, name);
    mpr_tree *tree = NULL;
    mpr_tape *tape = NULL;
    if (mpr_tree_load(path, MPR_FORMAT_AUTO, 0, &tree) != MPR_OK ||
        mpr_tape_compile(tree, &tape) != MPR_OK) {
        fprintf(stderr, "%s: %s\n", path, mpr_errmsg());
        mpr_tree_unref(tree);
        mpr_backend_free(be);
        return;
    }
    mpr_tree_unref(tree);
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
    double *wall = calloc(frames, sizeof *wall), *dev = calloc(frames, sizeof *dev);
    double *bw = calloc(frames, sizeof *bw), *bd = calloc(frames, sizeof *bd);
    mpr_status st = MPR_OK;
    for (int i = 0; i < 20 && st == MPR_OK; i++) st = render(be, tape, &v, is3d, &p, &im);
    for (int i = 0; i < frames && st == MPR_OK; i++) {
        double t0 = now_ms();
        st = render(be, tape, &v, is3d, &p, &im);
        wall[i] = now_ms() - t0;
    }
    p.stats = &s;
    for (int i = 0; i < frames && st == MPR_OK; i++) {
        st = render(be, tape, &v, is3d, &p, &im);
        dev[i] = s.device_ms;
    }
    mpr_stats keep = s;
    size_t used = used_bytes() - base_used;
    /* Brute force: fewer frames where one takes long. */
    p.stats = NULL;
    p.brute = 1;
    /* Skipped for 3D above 512^3 (an interpreted march takes seconds). */
    double t0 = now_ms();
    int bf = 0;
    if (st == MPR_OK && !(is3d && n > 512)) {
        st = render(be, tape, &v, is3d, &p, &im);
        double one = now_ms() - t0;
        bf = one > 200 ? 2 : one > 20 ? 10 : frames;
    }
    p.stats = &s;
    for (int i = 0; i < bf && st == MPR_OK; i++) {
        t0 = now_ms();
        st = render(be, tape, &v, is3d, &p, &im);
        bw[i] = now_ms() - t0;
        bd[i] = s.device_ms;
    }
    if (st != MPR_OK) {
        printf("%-13s %s %5u  FAILED: %s\n", name, is3d ? "3d" : "2d", n, mpr_backend_errmsg(be));
    } else {
        double mw = median(wall, frames), md = median(dev, frames);
        double mbw = median(bw, bf), mbd = median(bd, bf);
        const mpr_stats *k = &keep;
        printf("%-13s %s %5u  wall %8.3f ms  device %8.3f ms  | brute wall %9.3f device %9.3f ms (%d) | mem %6.1f MB\n",
               name, is3d ? "3d" : "2d", n, mw, md, mbw, mbd, bf, used / 1048576.0);
        printf("    tiles/amb/mean tape:");
        for (unsigned l = 0; l < k->levels; l++)
            printf("  L%u(%u) %llu/%llu/%.1f c%llu", l, k->tile_size[l],
                   (unsigned long long)k->tiles[l], (unsigned long long)k->ambiguous[l],
                   k->tiles[l] ? k->tape_sum[l] / k->tiles[l] : 0.0,
                   (unsigned long long)k->culled[l]);
        printf("  points %llu (mean tape %.1f)\n", (unsigned long long)k->points,
               k->points ? k->point_clauses / k->points : 0.0);
        if (csv) {
            fprintf(csv, "%s,%s,%u,%.4f,%.4f,%.4f,%.4f,%d,%.1f,%llu,%llu", name, is3d ? "3d" : "2d", n,
                    mw, md, mbw, mbd, bf, used / 1048576.0, (unsigned long long)k->points,
                    (unsigned long long)k->root_clauses);
            for (unsigned l = 0; l < k->levels; l++)
                fprintf(csv, ",%llu,%llu,%.2f,%llu", (unsigned long long)k->tiles[l],
                        (unsigned long long)k->ambiguous[l],
                        k->tiles[l] ? k->tape_sum[l] / k->tiles[l] : 0.0,
                        (unsigned long long)k->culled[l]);
            fprintf(csv, "\n");
            fflush(csv);
        }
    }
    fflush(stdout);
    free(wall); free(dev); free(bw); free(bd);
    mpr_image_release(&im.d); mpr_image_release(&im.n); mpr_image_release(&im.m);
    mpr_tape_free(tape);
    mpr_backend_free(be);
}

int main(int argc, char **argv) {
    if (argc < 2) {
        fprintf(stderr, "usage: %s MODELS_DIR [FRAMES] [MODEL] [CSV]\n", argv[0]);
        return 2;
    }
    int frames = argc > 2 ? atoi(argv[2]) : 100;
    if (frames < 1) frames = 100;
    const char *only = argc > 3 && strcmp(argv[3], "all") ? argv[3] : NULL;
    FILE *csv = argc > 4 ? fopen(argv[4], "w") : NULL;
    mpr_backend *be = NULL;
    if (mpr_backend_new("cuda", -1, &be) != MPR_OK) {
        fprintf(stderr, "cuda backend: %s\n", mpr_errmsg());
        return 1;
    }
    printf("device: %s\n", mpr_backend_device(be));
    mpr_backend_free(be);
    size_t base = used_bytes();
    static const char *m2[] = {"text", "gears-2d"};
    static const uint32_t s2[] = {256, 512, 1024, 2048, 4096};
    static const char *m3[] = {"architecture", "gears-3d", "bear"};
    static const uint32_t s3[] = {256, 512, 1024, 2048};
    for (int m = 0; m < 2; m++)
        for (int i = 0; i < 5; i++)
            if (!only || !strcmp(only, m2[m])) run(argv[1], m2[m], 0, s2[i], frames, base, csv);
    for (int m = 0; m < 3; m++)
        for (int i = 0; i < 4; i++)
            if (!only || !strcmp(only, m3[m])) run(argv[1], m3[m], 1, s3[i], frames, base, csv);
    if (csv) fclose(csv);
    return 0;
}
