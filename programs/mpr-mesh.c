/*
 * mpr-mesh - mesh a model file into STL, OBJ or PLY (see --help and README
 * "Meshes").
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
#include <strings.h>
#include <time.h>
#include <unistd.h>

static const char *prog = "mpr-mesh";

static void usage(FILE *f) {
    fprintf(f,
"Usage: %s [OPTIONS] MODEL\n"
"Mesh the surface of an implicit model (.sexp, .vm, .frep, .scm, .io, or - for\n"
"stdin) into a closed triangle mesh: STL (binary), OBJ or PLY (binary).\n"
"\n"
"  -r, --resolution N        cells along the longest side of the bounds (default 128;\n"
"                            at most %u)\n"
"  -b, --bounds X0,X1,Y0,Y1[,Z0,Z1]  region per axis (default -1,1 each)\n"
"  -a, --adapt E             merge vertices where the error stays within E cells\n"
"                            (default 0: no merging; 0.05 .. 0.5 are useful)\n"
"  -A, --feature-angle DEG   keep creases sharper than DEG degrees (default 30)\n"
"  -B, --backend NAME        evaluation backend (default cpu)\n"
"  -t, --threads N           worker threads (default: all cores)\n"
"  -M, --max-memory MIB      refuse meshes needing more (default: half the RAM)\n"
"  -o, --output FILE         .stl, .obj or .ply (default out.stl)\n"
"  -f, --format FMT          sexp | vm | frep | scm: override the format guess\n"
"      --trusted             run a Scheme script with all of Guile, no sandbox\n"
"      --time-limit S        seconds a sandboxed script may run (default 30)\n"
"  -S, --stats               print cell, vertex and triangle counts and stage times\n"
"  -q, --quiet               no progress line\n"
"  -h, --help                this text\n"
"  -V, --version             print the version\n"
"\n"
"The mesh is the boundary of the model within the bounds: closed where the\n"
"model leaves them. A Scheme script's settings (libfive Studio's set-bounds!\n"
"and set-resolution!, in voxels per unit) are the defaults for --bounds and\n"
"--resolution; a script with several top-level shapes meshes their union.\n"
"Exit status: 0 success, 1 bad input or failure, 2 bad usage.\n",
            prog, MPR_MESH_MAX_RESOLUTION);
}

static int finish(int rc) { return prog_finish(prog, rc); }
static int bad_usage(const char *fmt, const char *arg) { return prog_bad_usage(prog, fmt, arg); }

typedef struct progress {
    double t0;
    int shown, tty;
} progress;

/* A progress line on a terminal, once a mesh has taken half a second. */
static int on_progress(void *user, double done) {
    progress *p = user;
    if (!p->tty || now_ms() - p->t0 < 500.0) return 0;
    fprintf(stderr, "\r%s: meshing %3.0f%%", prog, 100.0 * done);
    fflush(stderr);
    p->shown = 1;
    return 0;
}

int main(int argc, char **argv) {
    enum { OPT_TRUSTED = 1000, OPT_TIME_LIMIT };
    static const struct option longopts[] = {
        {"resolution", required_argument, 0, 'r'}, {"bounds", required_argument, 0, 'b'},
        {"adapt", required_argument, 0, 'a'},      {"feature-angle", required_argument, 0, 'A'},
        {"backend", required_argument, 0, 'B'},    {"threads", required_argument, 0, 't'},
        {"max-memory", required_argument, 0, 'M'}, {"output", required_argument, 0, 'o'},
        {"format", required_argument, 0, 'f'},     {"stats", no_argument, 0, 'S'},
        {"quiet", no_argument, 0, 'q'},            {"help", no_argument, 0, 'h'},
        {"version", no_argument, 0, 'V'},          {"trusted", no_argument, 0, OPT_TRUSTED},
        {"time-limit", required_argument, 0, OPT_TIME_LIMIT}, {0, 0, 0, 0}};
    unsigned long resolution = 128;
    unsigned threads = 0;
    double adapt = 0.0, angle = 0.0, maxmib = 0.0;
    const char *backend = "cpu", *output = "out.stl", *bounds = NULL;
    mpr_format fmt = MPR_FORMAT_AUTO;
    int stats = 0, quiet = 0, scm = 0, res_given = 0, c;
    model_script_opts so = {0, NULL};
    opterr = 0;     /* our messages name the program, not argv[0]'s path */
    while ((c = getopt_long(argc, argv, ":r:b:a:A:B:t:M:o:f:SqhV", longopts, NULL)) != -1) {
        char *end;
        switch (c) {
        case 'r':
            errno = 0;
            resolution = strtoul(optarg, &end, 10);
            if (errno || *end || end == optarg || resolution == 0 || optarg[0] == '-')
                return bad_usage("bad --resolution '%s'", optarg);
            res_given = 1;
            break;
        case 'b': bounds = optarg; break;
        case 'a':
            adapt = strtod(optarg, &end);
            if (*end || end == optarg || !(adapt >= 0.0) || adapt > 1e6) return bad_usage("bad --adapt '%s'", optarg);
            break;
        case 'A':
            angle = strtod(optarg, &end);
            if (*end || end == optarg || !(angle > 0.0 && angle < 180.0))
                return bad_usage("bad --feature-angle '%s' (0 < DEG < 180)", optarg);
            break;
        case 'B': backend = optarg; break;
        case 't': {
            long v = strtol(optarg, &end, 10);
            if (*end || end == optarg || v < 1 || v > 256) return bad_usage("bad --threads '%s'", optarg);
            threads = (unsigned)v;
            break;
        }
        case 'M':
            maxmib = strtod(optarg, &end);
            if (*end || end == optarg || !(maxmib >= 1.0) || maxmib > 1e12) return bad_usage("bad --max-memory '%s'", optarg);
            break;
        case 'o': output = optarg; break;
        case 'f':
            if (model_parse_format(optarg, &fmt, &scm))
                return bad_usage("bad --format '%s' (sexp, vm, frep, scm)", optarg);
            break;
        case OPT_TRUSTED: so.trusted = 1; break;
        case OPT_TIME_LIMIT:
            if (model_parse_time_limit(optarg, &so)) return bad_usage("bad --time-limit '%s'", optarg);
            break;
        case 'S': stats = 1; break;
        case 'q': quiet = 1; break;
        case 'h': usage(stdout); return finish(0);
        case 'V': printf("mpr-mesh (libmpr) %s\n", mpr_version()); return finish(0);
        case ':': return bad_usage("option '%s' needs a value", argv[optind - 1]);
        default:
            if (optopt) {
                char o[3] = {'-', (char)optopt, 0};
                return bad_usage("unknown option '%s'", o);
            }
            return bad_usage("unknown option '%s'", argv[optind - 1]);
        }
    }
    if (optind != argc - 1)
        return bad_usage("%s", optind >= argc ? "no MODEL given" : "more than one MODEL given");
    const char *model = argv[optind];
    {
        size_t n = strlen(output);
        const char *ext = n >= 4 ? output + n - 4 : "";
        if (strcasecmp(ext, ".stl") && strcasecmp(ext, ".obj") && strcasecmp(ext, ".ply"))
            return bad_usage("--output '%s' must end in .stl, .obj or .ply", output);
    }

    /* The bounds given, checked before anything runs. */
    double bvals[6];
    int nbounds = 0;
    if (bounds) {
        const char *why = model_parse_bounds(bounds, bvals, &nbounds);
        if (why) return bad_usage(why, bounds);
    }

    /* Load.  A script's settings are defaults that the options override. */
    mpr_tree *tree = NULL;
    model_info info;
    if (model_load(prog, model, fmt, scm, MPR_FREP_AUTO, &so, &tree, &info) != MPR_OK) return finish(1);
    if (info.shapes > 1)
        fprintf(stderr, "%s: %s: %d top-level shapes, meshed as their union\n", prog, model,
                info.shapes);
    mpr_mesh_region region;
    for (int a = 0; a < 3; a++) {
        region.lower[a] = info.has_bounds ? info.bounds[2 * a] : -1.0;
        region.upper[a] = info.has_bounds ? info.bounds[2 * a + 1] : 1.0;
    }
    for (int a = 0; a < nbounds / 2; a++) {
        region.lower[a] = bvals[2 * a];
        region.upper[a] = bvals[2 * a + 1];
    }
    if (!res_given && info.resolution > 0.0) {
        /* libfive's resolution is per unit length; ours is along the
         * longest side (rounded up, as (mpr mesh)'s shape-save-mesh). */
        double side = 0.0;
        for (int a = 0; a < 3; a++)
            if (region.upper[a] - region.lower[a] > side) side = region.upper[a] - region.lower[a];
        double r = ceil(info.resolution * side * (1.0 - 1e-12));
        resolution = r < 1.0 ? 1 : r > 4294967295.0 ? 0xffffffffUL : (unsigned long)r;
    }
    /* Out-of-range resolutions go to the library, which says why. */
    region.resolution = resolution > 0xffffffffUL ? 0xffffffffu : (uint32_t)resolution;

    mpr_tape *tape = model_compile(prog, model, tree);
    if (!tape) return finish(1);
    /* The backend's own thread count is the one asked for, so that what it
     * reports (mpr_backend_device) is what meshes. */
    mpr_backend *be = NULL;
    mpr_backend_options bopts;
    mpr_backend_options_init(&bopts);
    bopts.threads = threads;
    if (mpr_backend_new_with(backend, &bopts, &be) != MPR_OK) {
        fprintf(stderr, "%s: %s\n", prog, mpr_errmsg());
        mpr_tape_free(tape);
        return finish(1);
    }
    progress pr = {now_ms(), 0, !quiet && isatty(STDERR_FILENO)};
    mpr_mesh_stats s;
    mpr_mesh_options o;
    mpr_mesh_options_init(&o);
    o.threads = threads;
    o.adapt_error = adapt;
    o.feature_angle = angle;
    o.backend = be;
    o.max_bytes = (uint64_t)(maxmib * 1048576.0);
    o.progress = on_progress;
    o.progress_user = &pr;
    o.stats = &s;
    mpr_mesh *m = NULL;
    double t0 = now_ms();
    mpr_status st = mpr_mesh_build(tape, &region, &o, &m);
    double ms = now_ms() - t0;
    if (pr.shown) fprintf(stderr, "\r%*s\r", 40, "");
    int rc = 1;
    if (st != MPR_OK) {
        fprintf(stderr, "%s: %s: %s\n", prog, model, mpr_errmsg());
        goto done;
    }
    printf("%s: %zu triangles, %zu vertices, %ux%ux%u cells, %.1f ms (%s)\n", model, m->triangle_count,
           m->vertex_count, s.cells[0], s.cells[1], s.cells[2], ms, mpr_backend_device(be));
    if (stats) {
        printf("stats: %llu leaf blocks, %llu surface cells, %llu crossings, %llu faces split, "
               "%llu feature points moved\n",
               (unsigned long long)s.leaf_blocks, (unsigned long long)s.surface_cells,
               (unsigned long long)s.crossings, (unsigned long long)s.split_faces,
               (unsigned long long)s.escaped);
        printf("  before merging: %llu vertices, %llu triangles; %llu merges, %llu refused by the "
               "topology or shape checks\n",
               (unsigned long long)s.leaf_vertices, (unsigned long long)s.leaf_triangles,
               (unsigned long long)s.merges, (unsigned long long)s.merge_rejects);
        printf("  stage ms: surface %.1f, topology %.1f, vertices %.1f, triangles %.1f, merging %.1f\n",
               s.ms[0], s.ms[1], s.ms[2], s.ms[3], s.ms[4]);
    }
    if (mpr_mesh_write(m, output, MPR_MESH_AUTO) != MPR_OK) {
        fprintf(stderr, "%s: %s\n", prog, mpr_errmsg());
        goto done;
    }
    rc = 0;
done:
    mpr_mesh_free(m);
    mpr_backend_free(be);
    mpr_tape_free(tape);
    return finish(rc);
}
