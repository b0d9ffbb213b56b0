/*
 * mesh-bench - times libmpr's mesher on a model and measures its meshes;
 * also measures a mesh from elsewhere (libfive's, through bench/mesh-run)
 * the same way, so the two compare on one yardstick.
 *
 *   mesh-bench [-t THREADS] [-r REPEAT] [-a ADAPT] [-A ANGLE] [-B BACKEND] [-T TUNING] [-q] [-o OUT.stl] MODEL RES
 *   mesh-bench --check FILE.stl MODEL RES
 *
 * -B names the backend whose mesh evaluator does the point work (cpu,
 * cuda, opencl; default the CPU's); with one other than cpu the
 * mesh is also compared with an untimed CPU mesh of the same inputs
 * ("same as cpu: identical", or the largest vertex difference in cells
 * when only the rounding differs). -T passes the backend's tuning string
 * (gpu/README.md: mesh=0..3 picks the evaluator's device passes); -q
 * skips the quality measures below (timings only, as on a device whose
 * minutes count).
 *
 * The region is [-1, 1]^3 with RES cells a side (the shared models'
 * convention). Timed: the wall clock around mpr_mesh_build, after one
 * untimed warm-up run; prints min / median / max over REPEAT runs, the CPU
 * time of the process per run, the triangle and vertex counts, and the
 * mesh's quality:
 *   closed     every edge in exactly two triangles, wound oppositely
 *              (tests/test-mesh-check.h; an STL's vertices are welded by
 *              exact position first);
 *   distance   of the triangles' centroids to the surface along each
 *              triangle's normal (the nearest sign change of f, in
 *              double, bisected), in cells: root mean square and maximum
 *              over up to 20000 triangles; it shows how far the flat
 *              triangles stray from the surface between their vertices.
 */
#include "mpr.h"
#include "prog-time.h"
#include "test-mesh-check.h"

#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <time.h>

static double cpu_ms(void) {
    struct rusage ru;
    getrusage(RUSAGE_SELF, &ru);
    return (ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) * 1e3 + (ru.ru_utime.tv_usec + ru.ru_stime.tv_usec) / 1e3;
}

/* The field of (shape ∩ [-1, 1]^3) at x, NaN as outside. */
static double field(dd_prog *p, const double x[3]) {
    mpr__dvd g = dd_eval(p, x[0], x[1], x[2]);
    double box = -INFINITY;
    for (int d = 0; d < 3; d++) box = fmax(box, fabs(x[d]) - 1.0);
    return fmax(g.v != g.v ? INFINITY : g.v, box);
}

/* Distance from c to the surface along the unit direction n, searched in
 * [-2h, 2h]: the sign change nearest c, bisected; -1 if none. */
static double ray_distance(dd_prog *p, const double c[3], const double n[3], double h) {
    double x[3];
    for (int d = 0; d < 3; d++) x[d] = c[d];
    double f0 = field(p, x);
    if (f0 == 0.0) return 0.0;
    for (int k = 1; k <= 16; k++)
        for (int sgn = 1; sgn >= -1; sgn -= 2) {
            double t = sgn * 2.0 * h * k / 16.0;
            for (int d = 0; d < 3; d++) x[d] = c[d] + t * n[d];
            if ((field(p, x) < 0.0) == (f0 < 0.0)) continue;
            double lo = sgn * 2.0 * h * (k - 1) / 16.0, hi = t;
            for (int it = 0; it < 24; it++) {
                double mid = 0.5 * (lo + hi);
                for (int d = 0; d < 3; d++) x[d] = c[d] + mid * n[d];
                if ((field(p, x) < 0.0) == (f0 < 0.0)) lo = mid;
                else hi = mid;
            }
            return fabs(0.5 * (lo + hi));
        }
    return -1.0;
}

/* Quality of a mesh against the model: topology (test-mesh-check.h) and
 * the distance of triangle centroids to the surface along the triangle's
 * normal (a search for the sign change, so fields that are not distances
 * measure right too), in cells, over up to 20000 triangles. */
static void quality(const mpr_mesh *m, const mpr_tree *t, double h) {
    mesh_report r;
    if (mesh_topology(m, &r) != 0) { printf("quality: out of memory\n"); return; }
    dd_prog p;
    if (dd_build(&p, t) != 0) { printf("quality: out of memory\n"); return; }
    size_t step = m->triangle_count / 20000 + 1, n = 0, lost = 0;
    double sum = 0.0, worst = 0.0;
    for (size_t k = 0; k < m->triangle_count; k += step) {
        const float *v[3];
        for (int j = 0; j < 3; j++) v[j] = m->vertices + 3 * (size_t)m->triangles[3 * k + j];
        double c[3], u[3], w[3], nn[3];
        for (int a = 0; a < 3; a++) {
            c[a] = ((double)v[0][a] + v[1][a] + v[2][a]) / 3.0;
            u[a] = (double)v[1][a] - v[0][a];
            w[a] = (double)v[2][a] - v[0][a];
        }
        nn[0] = u[1] * w[2] - u[2] * w[1];
        nn[1] = u[2] * w[0] - u[0] * w[2];
        nn[2] = u[0] * w[1] - u[1] * w[0];
        double l = sqrt(nn[0] * nn[0] + nn[1] * nn[1] + nn[2] * nn[2]);
        if (!(l > 0.0)) continue;
        for (int a = 0; a < 3; a++) nn[a] /= l;
        double d = ray_distance(&p, c, nn, h);
        if (d < 0.0) { lost++; continue; }
        d /= h;
        sum += d * d;
        worst = fmax(worst, d);
        n++;
    }
    printf("quality: closed %s (unpaired edges %zu, pinched %zu, bad %zu, zero-area %zu), volume %.5f; "
           "centroid distance in cells: rms %.4f max %.3f over %zu triangles (%zu without surface within 2 cells)\n",
           mesh_report_ok(&r) ? "yes" : "no", r.unpaired, r.pinched, r.bad_tris, r.zero_area, r.volume,
           n ? sqrt(sum / n) : 0.0, worst, n, lost);
    dd_free(&p);
}

/* Reads a binary STL, welding vertices at exactly equal positions. */
static int read_stl(const char *path, mpr_mesh *m) {
    FILE *f = fopen(path, "rb");
    if (!f) return -1;
    unsigned char head[84];
    if (fread(head, 1, 84, f) != 84) { fclose(f); return -1; }
    uint32_t n = head[80] | head[81] << 8 | head[82] << 16 | (uint32_t)head[83] << 24;
    m->triangle_count = n;
    m->triangles = malloc((n ? n : 1) * 12);
    m->vertices = malloc((n ? n : 1) * 36);
    size_t cap = 64;
    while (cap < 6 * (size_t)n + 2) cap *= 2;
    uint32_t *tab = malloc(cap * sizeof *tab);
    if (!m->triangles || !m->vertices || !tab) { fclose(f); free(tab); return -1; }
    for (size_t i = 0; i < cap; i++) tab[i] = UINT32_MAX;
    size_t nv = 0;
    unsigned char rec[50];
    for (uint32_t k = 0; k < n; k++) {
        if (fread(rec, 1, 50, f) != 50) { fclose(f); free(tab); return -1; }
        for (int j = 0; j < 3; j++) {
            float v[3];
            memcpy(v, rec + 12 + 12 * j, 12);
            uint32_t bits[3];
            memcpy(bits, v, 12);
            uint64_t hsh = (bits[0] * 0x9e3779b1u) ^ (bits[1] * 0x85ebca77u) ^ (bits[2] * 0xc2b2ae3du);
            size_t s = (size_t)(hsh * 0x9e3779b97f4a7c15ull >> 20) & (cap - 1);
            while (tab[s] != UINT32_MAX && memcmp(m->vertices + 3 * (size_t)tab[s], v, 12) != 0)
                s = (s + 1) & (cap - 1);
            if (tab[s] == UINT32_MAX) {
                tab[s] = (uint32_t)nv;
                memcpy(m->vertices + 3 * nv, v, 12);
                nv++;
            }
            m->triangles[3 * (size_t)k + j] = tab[s];
        }
    }
    fclose(f);
    free(tab);
    m->vertex_count = nv;
    return 0;
}

int main(int argc, char **argv) {
    static const struct option longopts[] = {{"check", required_argument, 0, 'c'}, {0, 0, 0, 0}};
    unsigned threads = 0, repeat = 5;
    double adapt = 0.0, angle = 0.0;
    const char *out = NULL, *check = NULL, *backend = NULL, *tuning = NULL;
    int c, noq = 0;
    while ((c = getopt_long(argc, argv, "t:r:a:A:o:c:B:T:q", longopts, NULL)) != -1) {
        switch (c) {
        case 't': threads = (unsigned)atoi(optarg); break;
        case 'r': repeat = (unsigned)atoi(optarg); break;
        case 'a': adapt = atof(optarg); break;
        case 'A': angle = atof(optarg); break;
        case 'o': out = optarg; break;
        case 'c': check = optarg; break;
        case 'B': backend = optarg; break;
        case 'T': tuning = optarg; break;
        case 'q': noq = 1; break;
        default: return 2;
        }
    }
    if (optind + 2 != argc || repeat < 1) {
        fprintf(stderr, "usage: mesh-bench [-t THREADS] [-r REPEAT] [-a ADAPT] [-A ANGLE] [-B BACKEND] [-T TUNING] [-q] [-o OUT.stl] MODEL RES\n"
                        "       mesh-bench --check FILE.stl MODEL RES\n");
        return 2;
    }
    const char *model = argv[optind];
    uint32_t res = (uint32_t)atoi(argv[optind + 1]);
    mpr_tree *tree = NULL;
    if (mpr_tree_load(model, MPR_FORMAT_AUTO, 0, &tree) != MPR_OK) {
        fprintf(stderr, "mesh-bench: %s\n", mpr_errmsg());
        return 1;
    }
    double h = 2.0 / res;
    if (check) {
        mpr_mesh m = {0, 0, NULL, NULL};
        if (read_stl(check, &m) != 0) {
            fprintf(stderr, "mesh-bench: cannot read %s\n", check);
            return 1;
        }
        printf("%s: %zu triangles, %zu vertices (welded)\n", check, m.triangle_count, m.vertex_count);
        quality(&m, tree, h);
        free(m.vertices);
        free(m.triangles);
        mpr_tree_unref(tree);
        return 0;
    }
    mpr_tape *tape = NULL;
    if (mpr_tape_compile(tree, &tape) != MPR_OK) return 1;
    mpr_mesh_region g = {{-1, -1, -1}, {1, 1, 1}, res};
    mpr_mesh_stats s;
    mpr_mesh_options o;
    mpr_mesh_options_init(&o);
    o.threads = threads;
    o.adapt_error = adapt;
    o.feature_angle = angle;
    o.stats = &s;
    mpr_backend *be = NULL;
    mpr_backend_options bo;
    mpr_backend_options_init(&bo);
    bo.tuning = tuning;
    if (backend && mpr_backend_new_with(backend, &bo, &be) != MPR_OK) {
        fprintf(stderr, "mesh-bench: %s\n", mpr_errmsg());
        return 1;
    }
    o.backend = be;
    mpr_mesh *m = NULL;
    if (mpr_mesh_build(tape, &g, &o, &m) != MPR_OK) {      /* warm-up */
        fprintf(stderr, "mesh-bench: %s\n", mpr_errmsg());
        return 1;
    }
    double *ms = calloc(repeat, sizeof *ms), cpu = 0.0, stage[5] = {0, 0, 0, 0, 0};
    for (unsigned r = 0; r < repeat; r++) {
        mpr_mesh_free(m);
        m = NULL;
        double c0 = cpu_ms(), t0 = now_ms();
        mpr_status st = mpr_mesh_build(tape, &g, &o, &m);
        ms[r] = now_ms() - t0;
        cpu += cpu_ms() - c0;
        if (st != MPR_OK) { fprintf(stderr, "mesh-bench: %s\n", mpr_errmsg()); return 1; }
        for (int k = 0; k < 5; k++) stage[k] += s.ms[k] / repeat;
    }
    double med = median_ms(ms, repeat);
    printf("mpr %s %u adapt %g: %u runs, min %.1f ms, median %.1f ms, max %.1f ms, cpu %.1f ms/run "
           "(%u threads, %s)\n", model, res, adapt, repeat, ms[0], med, ms[repeat - 1], cpu / repeat,
           threads, be ? mpr_backend_device(be) : "cpu");
    if (be && strcmp(backend, "cpu") != 0) {
        mpr_mesh_options oc = o;
        mpr_mesh *ref = NULL;
        oc.backend = NULL;
        oc.stats = NULL;
        if (mpr_mesh_build(tape, &g, &oc, &ref) != MPR_OK) {
            fprintf(stderr, "mesh-bench: %s\n", mpr_errmsg());
            return 1;
        }
        if (ref->vertex_count != m->vertex_count || ref->triangle_count != m->triangle_count) {
            printf("same as cpu: different (cpu %zu vertices, %zu triangles)\n", ref->vertex_count, ref->triangle_count);
        } else {
            double d = 0.0;
            size_t tri = 0;
            for (size_t i = 0; i < 3 * m->vertex_count; i++) d = fmax(d, fabs((double)m->vertices[i] - ref->vertices[i]));
            for (size_t i = 0; i < 3 * m->triangle_count; i++) tri += m->triangles[i] != ref->triangles[i];
            if (d == 0.0 && tri == 0) printf("same as cpu: identical\n");
            else printf("same as cpu: rounding (max vertex difference %.3g cells, %zu triangle corners differ)\n", d / h, tri);
        }
        mpr_mesh_free(ref);
    }
    printf("mesh: %zu triangles, %zu vertices (before merging %llu triangles); %llu leaf blocks, %llu "
           "surface cells, %llu faces split, %llu feature points moved, %llu merges\n",
           m->triangle_count, m->vertex_count, (unsigned long long)s.leaf_triangles,
           (unsigned long long)s.leaf_blocks, (unsigned long long)s.surface_cells,
           (unsigned long long)s.split_faces, (unsigned long long)s.escaped, (unsigned long long)s.merges);
    printf("stages (mean ms): surface %.1f, topology %.1f, vertices %.1f, triangles %.1f, merging %.1f\n",
           stage[0], stage[1], stage[2], stage[3], stage[4]);
    if (!noq) quality(m, tree, h);
    if (out && mpr_mesh_write(m, out, MPR_MESH_AUTO) != MPR_OK) fprintf(stderr, "mesh-bench: %s\n", mpr_errmsg());
    free(ms);
    mpr_mesh_free(m);
    mpr_backend_free(be);
    mpr_tape_free(tape);
    mpr_tree_unref(tree);
    return 0;
}
