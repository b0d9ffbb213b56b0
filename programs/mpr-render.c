/*
 * mpr-render - render a model file to PNG (see --help and README "CLI").
 */
#include "config.h"
#include "mpr.h"
#include "model-load.h"
#include "prog-time.h"

#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

static const char *prog = "mpr-render";

static void usage(FILE *f) {
    fprintf(f,
"Usage: %s [OPTIONS] MODEL\n"
"Render an implicit surface model (.sexp, .vm, .frep, a Scheme script .scm or\n"
"libfive Studio .io, or - for stdin) to PNG.\n"
"\n"
"  -s, --size N|WxH|WxHxD   image size (default 512; 3D depth defaults to the width)\n"
"  -2, --2d                 render a 2D slice at z = mid-bounds (default)\n"
"  -3, --3d                 render a 3D heightmap\n"
"  -m, --mode MODE          2D: mask | bits (a 1-bit mask and PNG); 3D: depth |\n"
"                           normals | shaded (default shaded)\n"
"  -b, --bounds X0,X1,Y0,Y1[,Z0,Z1]  region per axis (default -1,1 each)\n"
"  -p, --perspective P      the benchmark camera: w = 1 + P*z\n"
"  -B, --backend NAME       cpu | cuda | opencl (default cpu)\n"
"  -d, --device N           device index for GPU backends (default: first)\n"
"  -t, --threads N          CPU worker threads (default: all cores)\n"
"      --tuning KEY=V,...   backend settings (cpu: tiles2d=256/64/8 or auto, keep=N,\n"
"                           split=0|1; cuda, opencl: gpu/README.md)\n"
"  -P, --precision MODE     sound | fast | f64 (default sound)\n"
"  -o, --output FILE.png    output file (default out.png; none with --repeat unless given;\n"
"                           - for standard output)\n"
"  -r, --repeat N           render N times and print min/median/max ms\n"
"  -S, --stats              print tile counts, tape lengths and work per pixel\n"
"      --brute              every sample runs the whole tape (the reference)\n"
"  -f, --format FMT         sexp | vm | frep | scm: override the format guess\n"
"      --trusted            run a Scheme script with all of Guile, no sandbox\n"
"      --time-limit S       seconds a sandboxed script may run (default 30)\n"
"  -h, --help               this text\n"
"  -V, --version            print the version\n"
"\n"
"Scheme scripts run sandboxed (no files, no processes, limited time and\n"
"memory); what they print goes to standard error.  Their settings (libfive\n"
"Studio's set-bounds!, set-resolution!) give the default bounds and size,\n"
"a Studio script of a 3D shape renders in 3D, and a script with several\n"
"top-level shapes renders their union.\n"
"\n"
"Exit status: 0 success, 1 bad input or render failure, 2 bad usage.\n", prog);
}

static int finish(int rc) { return prog_finish(prog, rc); }
static int bad_usage(const char *fmt, const char *arg) { return prog_bad_usage(prog, fmt, arg); }

static int parse_u32(const char *s, uint32_t *out) {
    char *end;
    errno = 0;
    unsigned long v = strtoul(s, &end, 10);
    if (errno || end == s || v == 0 || v > 65536) return -1;
    *out = (uint32_t)v;
    return (int)(end - s);
}

static int parse_size(const char *s, uint32_t dims[3], int *ndims) {
    int n = 0;
    while (n < 3) {
        int used = parse_u32(s, &dims[n]);
        if (used < 0) return -1;
        n++;
        s += used;
        if (*s == 0) break;
        if (*s != 'x' && *s != 'X') return -1;
        s++;
    }
    if (*s) return -1;
    *ndims = n;
    return 0;
}

static void print_stats(FILE *f, const mpr_stats *s, uint32_t w, uint32_t h) {
    fprintf(f, "stats: %llu clauses in the full tape, %llu samples\n",
           (unsigned long long)s->root_clauses, (unsigned long long)s->samples);
    for (unsigned l = 0; l < s->levels; l++) {
        double mean = s->tiles[l] ? s->tape_sum[l] / (double)s->tiles[l] : 0.0;
        fprintf(f, "  level %u (%u^n): %llu tiles: %llu filled, %llu empty, %llu ambiguous, "
               "%llu culled; mean tape %.1f\n", l, s->tile_size[l],
               (unsigned long long)s->tiles[l], (unsigned long long)s->filled[l],
               (unsigned long long)s->empty[l], (unsigned long long)s->ambiguous[l],
               (unsigned long long)s->culled[l], mean);
    }
    double leaf = s->points ? s->point_clauses / (double)s->points : 0.0;
    fprintf(f, "  per-sample evaluations: %llu (mean tape %.1f)\n", (unsigned long long)s->points, leaf);
    if (s->root_clauses) {
        double work = (s->interval_clauses + s->point_clauses) /
                      ((double)w * h * (double)s->root_clauses);
        fprintf(f, "  normalized amortized work per pixel: %.4f (1 = the full tape once)\n", work);
    }
}

int main(int argc, char **argv) {
    enum { OPT_BRUTE = 1000, OPT_TRUSTED, OPT_TIME_LIMIT, OPT_TUNING };
    static const struct option longopts[] = {
        {"size", required_argument, 0, 's'},   {"2d", no_argument, 0, '2'},
        {"3d", no_argument, 0, '3'},           {"mode", required_argument, 0, 'm'},
        {"bounds", required_argument, 0, 'b'}, {"perspective", required_argument, 0, 'p'},
        {"backend", required_argument, 0, 'B'}, {"device", required_argument, 0, 'd'},
        {"threads", required_argument, 0, 't'}, {"precision", required_argument, 0, 'P'},
        {"output", required_argument, 0, 'o'}, {"repeat", required_argument, 0, 'r'},
        {"stats", no_argument, 0, 'S'},        {"brute", no_argument, 0, OPT_BRUTE},
        {"format", required_argument, 0, 'f'}, {"help", no_argument, 0, 'h'},
        {"version", no_argument, 0, 'V'},      {"trusted", no_argument, 0, OPT_TRUSTED},
        {"time-limit", required_argument, 0, OPT_TIME_LIMIT}, {"tuning", required_argument, 0, OPT_TUNING},
        {0, 0, 0, 0}};
    uint32_t dims[3] = {512, 512, 512};
    int ndims = 1, is3d = 0, stats = 0, brute = 0, device = -1;
    int size_given = 0, dim_given = 0, scm = 0;
    model_script_opts so = {0, NULL};
    unsigned threads = 0, repeat = 0;
    const char *mode = NULL, *backend = "cpu", *output = NULL, *bounds = NULL, *tuning = NULL;
    double persp = 0.0;
    mpr_precision prec = MPR_PRECISION_SOUND;
    mpr_format fmt = MPR_FORMAT_AUTO;
    int c;
    opterr = 0;     /* our messages name the program, not argv[0]'s path */
    while ((c = getopt_long(argc, argv, ":s:23m:b:p:B:d:t:P:o:r:Sf:hV", longopts, NULL)) != -1) {
        char *end;
        switch (c) {
        case 's':
            if (parse_size(optarg, dims, &ndims) != 0) return bad_usage("bad --size '%s'", optarg);
            size_given = 1;
            break;
        case '2': is3d = 0; dim_given = 1; break;
        case '3': is3d = 1; dim_given = 1; break;
        case 'm': mode = optarg; break;
        case 'b': bounds = optarg; break;
        case 'p':
            persp = strtod(optarg, &end);
            if (*end || end == optarg || !isfinite(persp))
                return bad_usage("bad --perspective '%s' (a finite number)", optarg);
            break;
        case 'B': backend = optarg; break;
        case 'd':
            device = (int)strtol(optarg, &end, 10);
            if (*end || end == optarg) return bad_usage("bad --device '%s'", optarg);
            break;
        case 't': {
            long v = strtol(optarg, &end, 10);
            if (*end || v < 1 || v > 256) return bad_usage("bad --threads '%s'", optarg);
            threads = (unsigned)v;
            break;
        }
        case 'P':
            if (!strcmp(optarg, "sound")) prec = MPR_PRECISION_SOUND;
            else if (!strcmp(optarg, "fast")) prec = MPR_PRECISION_FAST;
            else if (!strcmp(optarg, "f64")) prec = MPR_PRECISION_F64;
            else return bad_usage("bad --precision '%s' (sound, fast, f64)", optarg);
            break;
        case 'o': output = optarg; break;
        case 'r': {
            long v = strtol(optarg, &end, 10);
            if (*end || v < 1 || v > 1000000) return bad_usage("bad --repeat '%s'", optarg);
            repeat = (unsigned)v;
            break;
        }
        case 'S': stats = 1; break;
        case OPT_BRUTE: brute = 1; break;
        case OPT_TUNING: tuning = optarg; break;
        case 'f':
            if (model_parse_format(optarg, &fmt, &scm))
                return bad_usage("bad --format '%s' (sexp, vm, frep, scm)", optarg);
            break;
        case OPT_TRUSTED: so.trusted = 1; break;
        case OPT_TIME_LIMIT:
            if (model_parse_time_limit(optarg, &so)) return bad_usage("bad --time-limit '%s'", optarg);
            break;
        case 'h': usage(stdout); return finish(0);
        case 'V': printf("mpr-render (libmpr) %s\n", mpr_version()); return finish(0);
        case ':': return bad_usage("option '%s' needs a value", argv[optind - 1]);
        default:
            if (optopt) {
                char o[3] = {'-', (char)optopt, 0};
                return bad_usage("unknown option '%s'", o);
            }
            return bad_usage("unknown option '%s'", argv[optind - 1]);
        }
    }
    if (optind != argc - 1) return bad_usage("%s", optind >= argc ? "no MODEL given" : "more than one MODEL given");
    const char *model = argv[optind];

    /* The bounds given, checked before anything runs. */
    double bvals[6];
    int nbounds = 0;
    if (bounds) {
        const char *why = model_parse_bounds(bounds, bvals, &nbounds);
        if (why) return bad_usage(why, bounds);
    }

    /* Load.  A script's settings are defaults that the options override. */
    mpr_tree *tree = NULL;
    mpr_status st;
    model_info info;
    st = model_load(prog, model, fmt, scm, MPR_FREP_AUTO, &so, &tree, &info);
    if (st != MPR_OK) return finish(1);
    if (info.script) {
        if (info.shapes > 1)
            fprintf(stderr, "%s: %s: %d top-level shapes, drawn as their union\n", prog, model,
                    info.shapes);
        if (!dim_given && info.view) is3d = info.view == 3;
        if (!size_given && info.has_size) {
            memcpy(dims, info.size, sizeof dims);
            ndims = 3;
        }
    }

    if (ndims == 1) dims[1] = dims[2] = dims[0];
    else if (ndims == 2) dims[2] = dims[0];
    const char *usage_error = NULL, *usage_arg = "";
    if (!is3d && ndims == 3 && size_given) usage_error = "a WxHxD size needs --3d";
    if (!mode) mode = is3d ? "shaded" : "mask";
    if (!is3d && strcmp(mode, "mask") && strcmp(mode, "bits")) {
        usage_error = "2D renders have --mode mask or bits, not '%s'";
        usage_arg = mode;
    }
    if (is3d && strcmp(mode, "depth") && strcmp(mode, "normals") && strcmp(mode, "shaded")) {
        usage_error = "bad --mode '%s' for 3D (depth, normals, shaded)";
        usage_arg = mode;
    }
    if (usage_error) {
        mpr_tree_unref(tree);
        return usage_arg[0] ? bad_usage(usage_error, usage_arg) : bad_usage("%s", usage_error);
    }

    mpr_view view;
    mpr_view_init(&view, dims[0], dims[1], is3d ? dims[2] : 0);
    if (info.has_bounds)
        for (int a = 0; a < 3; a++) {
            view.lower[a] = info.bounds[2 * a];
            view.upper[a] = info.bounds[2 * a + 1];
        }
    for (int a = 0; a < nbounds / 2; a++) {
        view.lower[a] = bvals[2 * a];
        view.upper[a] = bvals[2 * a + 1];
    }
    if (persp != 0.0) mpr_view_perspective(&view, persp);
    /* Whatever the library would refuse about the view (the depth limit,
     * say) is found before anything is compiled: bad usage when the
     * options chose the view, bad input when a script did. */
    float probe[3];
    if (mpr_view_sample(&view, is3d ? 3 : 2, 0, 0, 0, probe) != MPR_OK) {
        mpr_tree_unref(tree);
        if (size_given || nbounds || persp != 0.0) return bad_usage("%s", mpr_errmsg());
        fprintf(stderr, "%s: %s: %s\n", prog, model, mpr_errmsg());
        return finish(1);
    }
    if (!output && !repeat && !stats) output = "out.png";
    int to_stdout = output && strcmp(output, "-") == 0;
    FILE *info_out = to_stdout ? stderr : stdout;   /* the PNG owns stdout then */

    mpr_tape *tape = model_compile(prog, model, tree);
    if (!tape) return finish(1);

    /* The backend's own thread count is the one asked for, so that what it
     * reports (mpr_backend_device) is what renders. */
    mpr_backend *be = NULL;
    mpr_backend_options bopts;
    mpr_backend_options_init(&bopts);
    bopts.device = device;
    bopts.threads = threads;
    bopts.tuning = tuning;
    if (mpr_backend_new_with(backend, &bopts, &be) != MPR_OK) {
        fprintf(stderr, "%s: %s\n", prog, mpr_errmsg());
        mpr_tape_free(tape);
        return finish(1);
    }

    mpr_image img;
    memset(&img, 0, sizeof img);
    int rc = 1;
    mpr_stats s;
    mpr_render_params params;
    mpr_render_params_init(&params);
    params.threads = threads;
    params.precision = prec;
    params.brute = brute;
    mpr_image *depth = NULL, *normals = NULL, *shaded = NULL, *out_img = NULL;
    mpr_pixel_format pf = !is3d && !strcmp(mode, "bits") ? MPR_PIXEL_BIT1
                          : !is3d || !strcmp(mode, "shaded") ? MPR_PIXEL_GRAY8
                          : !strcmp(mode, "depth") ? MPR_PIXEL_GRAY16 : MPR_PIXEL_RGB8;
    out_img = &img;
    if (mpr_image_alloc(out_img, dims[0], dims[1], pf) != MPR_OK) {
        fprintf(stderr, "%s: %s\n", prog, mpr_errmsg());
        goto fail;
    }
    if (is3d && !strcmp(mode, "depth")) depth = out_img;
    else if (is3d && !strcmp(mode, "normals")) normals = out_img;
    else if (is3d) shaded = out_img;
    unsigned runs = repeat ? repeat : 1;
    double *ms = calloc(runs, sizeof *ms);
    if (!ms) {
        fprintf(stderr, "%s: out of memory\n", prog);
        goto fail;
    }
    for (unsigned i = 0; i < runs; i++) {
        params.stats = (stats && i == runs - 1) ? &s : NULL;
        double t0 = now_ms();
        st = is3d ? mpr_render_3d(be, tape, &view, &params, depth, normals, shaded)
                  : mpr_render_2d(be, tape, &view, &params, out_img);
        ms[i] = now_ms() - t0;
        if (st != MPR_OK) {
            fprintf(stderr, "%s: %s: render failed: %s\n", prog, model, mpr_backend_errmsg(be));
            free(ms);
            goto fail;
        }
    }
    if (repeat) {
        qsort(ms, runs, sizeof *ms, cmp_double);
        char sz[48];
        if (is3d) snprintf(sz, sizeof sz, "%ux%ux%u", dims[0], dims[1], dims[2]);
        else snprintf(sz, sizeof sz, "%ux%u", dims[0], dims[1]);
        fprintf(info_out, "%s %s %s %s: %u runs, min %.3f ms, median %.3f ms, max %.3f ms (%s)\n",
               model, is3d ? "3d" : "2d", sz, mpr_backend_name(be), runs, ms[0],
               ms[runs / 2], ms[runs - 1], mpr_backend_device(be));
    }
    free(ms);
    if (stats) print_stats(info_out, &s, dims[0], dims[1]);
    if (to_stdout && fflush(stdout) != 0) {
        fprintf(stderr, "%s: <stdout>: write failed: %s\n", prog, strerror(errno));
        goto fail;
    }
    if (output && (to_stdout ? mpr_image_write_png_fd(out_img, STDOUT_FILENO)
                             : mpr_image_write_png(out_img, output)) != MPR_OK) {
        fprintf(stderr, "%s: %s\n", prog, mpr_errmsg());
        goto fail;
    }
    rc = 0;
fail:
    mpr_image_release(&img);
    mpr_backend_free(be);
    mpr_tape_free(tape);
    return finish(rc);
}
