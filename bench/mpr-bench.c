/*
 * mpr-bench - measurement tools on top of the public libmpr API
 * (bench/run drives them; see bench/RESULTS.md).
 *
 *   mpr-bench cgen MODEL OUT.c
 *       Writes the model as one straight-line C function
 *           void mpr_cg_eval(size_t n, const float *xs, const float *ys,
 *                            const float *zs, float *out);
 *       (one local per DAG node, the library's point semantics) to be
 *       compiled into a shared object by gcc: the "compiled brute force".
 *
 *   mpr-bench compiled LIB.so [-s N] [--3d] [-p P] [-t T] [-r R] [--check MODEL]
 *       Loads LIB.so, evaluates every pixel (2D) or marches every column
 *       from the viewer down to its first filled voxel (3D) with T threads,
 *       R times; prints min / median / max ms. --check compares the image
 *       with the library's render of MODEL.
 *
 *   mpr-bench tiles MODEL [-s N] [-o PREFIX]
 *       2D: redoes the renderer's hierarchy with mpr_tape_shorten over each
 *       tile box and reports tape lengths per level (mean, sd, min, max),
 *       tile counts, and normalized amortized work per pixel; writes
 *       PREFIX-l1.txt, PREFIX-l2.txt (one tape length per ambiguous tile),
 *       PREFIX-tape.dat and PREFIX-work.dat (matrices, one value per 8x8
 *       tile, row 0 at the top).
 *
 *   mpr-bench tiles3d MODEL [-s N] [-p P] [-o PREFIX]
 *       3D: redoes the renderer's hierarchy (64^3 -> 16^3 -> 4^3 -> voxels,
 *       nearest first, heightmap culling) with mpr_tape_shorten and
 *       mpr_tape_eval_batch; prints the counters of mpr-render --stats and
 *       writes PREFIX-work.dat, normalized amortized work per pixel (at most
 *       512 x 512, averaged over blocks; row 0 at the top).
 *
 *   mpr-bench union -k K [--3d] [-s N] [-p P] [-t T] [-r R] [--brute] [-o FILE.vm]
 *       Builds the union (a balanced min tree) of K random circles (2D) or
 *       spheres (3D) with the C API, then renders it R times (or writes it
 *       to FILE.vm); prints clauses, min / median / max ms and statistics.
 *
 *   mpr-bench render MODEL [-s N] [--3d] [-p P] [-t T] [-r R] [--brute]
 *       Like mpr-render --repeat, plus the peak RSS of this process.
 */
#include "config.h"
#include "mpr.h"

#include <dlfcn.h>
#include <errno.h>
#include <math.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <time.h>
#include <unistd.h>

static const char *prog = "mpr-bench";

static void die(const char *fmt, const char *arg) {
    fprintf(stderr, "%s: ", prog);
    fprintf(stderr, fmt, arg);
    fputc('\n', stderr);
    exit(1);
}

static double now_ms(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec * 1e3 + ts.tv_nsec / 1e6;
}

static int cmp_double(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

static long peak_rss_kib(void) {
    struct rusage ru;
    if (getrusage(RUSAGE_SELF, &ru) != 0) return -1;
    return ru.ru_maxrss;
}

static void print_times(const char *what, double *ms, unsigned n) {
    qsort(ms, n, sizeof *ms, cmp_double);
    double med = n % 2 ? ms[n / 2] : 0.5 * (ms[n / 2 - 1] + ms[n / 2]);
    printf("%s: %u runs, min %.3f ms, median %.3f ms, max %.3f ms\n", what, n, ms[0], med,
           ms[n - 1]);
}

static mpr_tree *load_model(const char *path) {
    mpr_tree *t = NULL;
    if (mpr_tree_load(path, MPR_FORMAT_AUTO, MPR_FREP_AUTO, &t) != MPR_OK)
        die("%s", mpr_errmsg());
    return t;
}

static mpr_tape *compile_tree(const mpr_tree *t) {
    mpr_tape *tape = NULL;
    if (mpr_tape_compile(t, &tape) != MPR_OK) die("compile: %s", mpr_errmsg());
    return tape;
}

/* ---- common options ------------------------------------------------ */

typedef struct opts {
    uint32_t size;
    int is3d, brute, stats;
    double persp;
    unsigned threads, repeat, k;
    const char *out, *check;
    const char *args[4];
    int nargs;
} opts;

static void parse_opts(int argc, char **argv, opts *o) {
    memset(o, 0, sizeof *o);
    o->size = 512;
    o->threads = 0;
    o->repeat = 1;
    for (int i = 0; i < argc; i++) {
        const char *a = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--3d")) o->is3d = 1;
        else if (!strcmp(a, "--brute")) o->brute = 1;
        else if (!strcmp(a, "--stats")) o->stats = 1;
        else if (!strcmp(a, "-s") || !strcmp(a, "-p") || !strcmp(a, "-t") || !strcmp(a, "-r") ||
                 !strcmp(a, "-k") || !strcmp(a, "-o") || !strcmp(a, "--check")) {
            if (!v) die("option %s needs a value", a);
            char *end = NULL;
            errno = 0;
            if (a[1] == 'o') o->out = v;
            else if (a[1] == '-') o->check = v;
            else if (a[1] == 'p') {
                o->persp = strtod(v, &end);
                if (*end || end == v) die("bad number '%s'", v);
            } else {
                unsigned long n = strtoul(v, &end, 10);
                if (errno || *end || end == v || n == 0 || n > 100000000ul) die("bad count '%s'", v);
                if (a[1] == 's') o->size = (uint32_t)n;
                else if (a[1] == 't') o->threads = (unsigned)n;
                else if (a[1] == 'r') o->repeat = (unsigned)n;
                else o->k = (unsigned)n;
            }
            i++;
        } else if (a[0] == '-' && a[1]) die("unknown option %s", a);
        else if (o->nargs < 4) o->args[o->nargs++] = a;
        else die("too many arguments (%s)", a);
    }
    if (o->threads == 0) {
        long n = sysconf(_SC_NPROCESSORS_ONLN);
        o->threads = n > 0 ? (unsigned)n : 1;
    }
}

static void make_view(const opts *o, mpr_view *v) {
    mpr_view_init(v, o->size, o->size, o->is3d ? o->size : 0);
    if (o->persp != 0.0) mpr_view_perspective(v, o->persp);
}

/* ---- sample coordinates: the rule of libmpr's mpr-sample.h ---------- */

typedef struct sampler {
    double m[4][4];
    double lo[3], step[3], z2d;
    int identity;
} sampler;

static void sampler_init(sampler *s, const mpr_view *v) {
    uint32_t n[3] = {v->width, v->height, v->depth ? v->depth : 1};
    s->identity = 1;
    for (int r = 0; r < 4; r++)
        for (int c = 0; c < 4; c++) {
            s->m[r][c] = v->matrix[r][c];
            if (v->matrix[r][c] != (r == c ? 1.0 : 0.0)) s->identity = 0;
        }
    for (int a = 0; a < 3; a++) {
        s->lo[a] = v->lower[a];
        s->step[a] = (v->upper[a] - v->lower[a]) / (double)n[a];
    }
    s->z2d = 0.5 * (v->lower[2] + v->upper[2]);
}

/* World coordinate of sample index idx on axis a (double, unfused). */
static double sampler_world(const sampler *s, int a, double idx) {
    double t = (idx + 0.5) * s->step[a];
    return s->lo[a] + t;
}

static void sampler_point(const sampler *s, double sx, double sy, double sz, float *p) {
    if (s->identity) { p[0] = (float)sx; p[1] = (float)sy; p[2] = (float)sz; return; }
    double q[4];
    for (int r = 0; r < 4; r++) {
        double a = s->m[r][0] * sx, b = s->m[r][1] * sy, c = s->m[r][2] * sz;
        q[r] = ((a + b) + c) + s->m[r][3];
    }
    p[0] = (float)(q[0] / q[3]);
    p[1] = (float)(q[1] / q[3]);
    p[2] = (float)(q[2] / q[3]);
}

/* ---- DAG walk (shared by cgen) ------------------------------------- */

typedef struct node_map {
    const mpr_tree **keys;
    uint32_t *vals;
    size_t cap, n;
} node_map;

static size_t ptr_hash(const void *p) {
    uintptr_t u = (uintptr_t)p;
    u ^= u >> 17; u *= 0x9E3779B97F4A7C15ull; u ^= u >> 29;
    return (size_t)u;
}

static uint32_t *map_slot(node_map *m, const mpr_tree *t, int insert) {
    if (insert && (m->n + 1) * 2 > m->cap) {
        size_t ncap = m->cap ? m->cap * 2 : 1024;
        const mpr_tree **nk = calloc(ncap, sizeof *nk);
        uint32_t *nv = calloc(ncap, sizeof *nv);
        if (!nk || !nv) die("%s", "out of memory");
        for (size_t i = 0; i < m->cap; i++)
            if (m->keys[i]) {
                size_t h = ptr_hash(m->keys[i]) & (ncap - 1);
                while (nk[h]) h = (h + 1) & (ncap - 1);
                nk[h] = m->keys[i];
                nv[h] = m->vals[i];
            }
        free(m->keys); free(m->vals);
        m->keys = nk; m->vals = nv; m->cap = ncap;
    }
    if (!m->cap) return NULL;
    size_t h = ptr_hash(t) & (m->cap - 1);
    while (m->keys[h] && m->keys[h] != t) h = (h + 1) & (m->cap - 1);
    if (m->keys[h] == t) return &m->vals[h];
    if (!insert) return NULL;
    m->keys[h] = t;
    m->n++;
    return &m->vals[h];
}

static void emit_operand(FILE *f, node_map *m, const mpr_tree *t) {
    int op = mpr_tree_op(t);
    if (op == MPR_OP_VAR_X) fputs("x", f);
    else if (op == MPR_OP_VAR_Y) fputs("y", f);
    else if (op == MPR_OP_VAR_Z) fputs("z", f);
    else if (op == MPR_OP_CONST) {
        float c = mpr_tree_value(t);
        if (isnan(c)) fputs("NAN", f);
        else if (isinf(c)) fputs(c > 0 ? "INFINITY" : "(-INFINITY)", f);
        else fprintf(f, "(%af)", (double)c);
    } else {
        uint32_t *id = map_slot(m, t, 0);
        fprintf(f, "v%u", id ? *id : 0u);
    }
}

static int cmd_cgen(opts *o) {
    if (o->nargs != 2) die("%s", "usage: cgen MODEL OUT.c");
    mpr_tree *root = load_model(o->args[0]);
    FILE *f = fopen(o->args[1], "w");
    if (!f) die("cannot write %s", o->args[1]);
    node_map m = {0};
    /* Iterative post-order: stack of (node, state). */
    size_t cap = 1024, sp = 0;
    const mpr_tree **stk = malloc(cap * sizeof *stk);
    unsigned char *st = malloc(cap);
    if (!stk || !st) die("%s", "out of memory");
    uint32_t next = 0;
    fprintf(f, "/* generated by mpr-bench cgen from %s: straight-line C, one local per DAG node,\n"
               "   libmpr's point semantics (fmin/fmax ignore NaN). */\n"
               "#include <math.h>\n#include <stddef.h>\n"
               "#define MPR_CG_MIN(a, b) (((a) < (b) || (b) != (b)) ? (a) : (b))\n"
               "#define MPR_CG_MAX(a, b) (((a) > (b) || (b) != (b)) ? (a) : (b))\n"
               "#ifdef MPR_CG_SIMD_LIBM   /* vector libm (glibc libmvec, link -lmvec) */\n"
               "#define D(f) extern float f(float) __attribute__((simd(\"notinbranch\"), const));\n"
               "D(sinf) D(cosf) D(tanf) D(asinf) D(acosf) D(atanf) D(expf) D(logf)\n"
               "#undef D\n"
               "extern float atan2f(float, float) __attribute__((simd(\"notinbranch\"), const));\n"
               "extern float powf(float, float) __attribute__((simd(\"notinbranch\"), const));\n"
               "#endif\n"
               "void mpr_cg_eval(size_t n, const float *restrict xs, const float *restrict ys,\n"
               "                 const float *restrict zs, float *restrict out);\n"
               "void mpr_cg_eval(size_t n, const float *restrict xs, const float *restrict ys,\n"
               "                 const float *restrict zs, float *restrict out) {\n"
               "    for (size_t i = 0; i < n; i++) {\n"
               "        const float x = xs[i], y = ys[i], z = zs[i];\n"
               "        (void)x; (void)y; (void)z;\n", o->args[0]);
    stk[sp] = root; st[sp++] = 0;
    while (sp) {
        const mpr_tree *t = stk[sp - 1];
        int op = mpr_tree_op(t), ar = mpr_op_arity(op);
        if (ar == 0 || map_slot(&m, t, 0)) { sp--; continue; }
        if (st[sp - 1] == 0) {
            st[sp - 1] = 1;
            if (sp + 2 >= cap) {
                cap *= 2;
                stk = realloc(stk, cap * sizeof *stk);
                st = realloc(st, cap);
                if (!stk || !st) die("%s", "out of memory");
            }
            if (ar == 2) { stk[sp] = mpr_tree_rhs(t); st[sp++] = 0; }
            stk[sp] = mpr_tree_lhs(t); st[sp++] = 0;
            continue;
        }
        sp--;
        uint32_t id = ++next;
        *map_slot(&m, t, 1) = id;
        const mpr_tree *a = mpr_tree_lhs(t), *b = ar == 2 ? mpr_tree_rhs(t) : NULL;
        fprintf(f, "        const float v%u = ", id);
        const char *fn = NULL, *inf = NULL;
        switch (op) {
        case MPR_OP_NEG: inf = "-"; break;
        case MPR_OP_ABS: fn = "fabsf"; break;
        case MPR_OP_SQRT: fn = "sqrtf"; break;
        case MPR_OP_SIN: fn = "sinf"; break;
        case MPR_OP_COS: fn = "cosf"; break;
        case MPR_OP_TAN: fn = "tanf"; break;
        case MPR_OP_ASIN: fn = "asinf"; break;
        case MPR_OP_ACOS: fn = "acosf"; break;
        case MPR_OP_ATAN: fn = "atanf"; break;
        case MPR_OP_EXP: fn = "expf"; break;
        case MPR_OP_LOG: fn = "logf"; break;
        case MPR_OP_ADD: inf = " + "; break;
        case MPR_OP_SUB: inf = " - "; break;
        case MPR_OP_MUL: inf = " * "; break;
        case MPR_OP_DIV: inf = " / "; break;
        case MPR_OP_MIN: fn = "MPR_CG_MIN"; break;
        case MPR_OP_MAX: fn = "MPR_CG_MAX"; break;
        case MPR_OP_ATAN2: fn = "atan2f"; break;
        case MPR_OP_POW: fn = "powf"; break;
        case MPR_OP_SQUARE: case MPR_OP_MOD: break;
        default: die("cgen: opcode %s not handled", mpr_op_name(op) ? mpr_op_name(op) : "?");
        }
        if (op == MPR_OP_SQUARE) {
            emit_operand(f, &m, a); fputs(" * ", f); emit_operand(f, &m, a);
        } else if (op == MPR_OP_MOD) {
            emit_operand(f, &m, a); fputs(" - ", f); emit_operand(f, &m, b);
            fputs(" * floorf(", f); emit_operand(f, &m, a); fputs(" / ", f);
            emit_operand(f, &m, b); fputs(")", f);
        } else if (inf && !b) {
            fputs(inf, f); emit_operand(f, &m, a);
        } else if (inf) {
            emit_operand(f, &m, a); fputs(inf, f); emit_operand(f, &m, b);
        } else {
            fprintf(f, "%s(", fn); emit_operand(f, &m, a);
            if (b) { fputs(", ", f); emit_operand(f, &m, b); }
            fputs(")", f);
        }
        fputs(";\n", f);
    }
    fputs("        out[i] = ", f);
    emit_operand(f, &m, root);
    fprintf(f, ";\n    }\n}\nconst unsigned long mpr_cg_clauses = %luul;\n", (unsigned long)next);
    if (fclose(f) != 0) die("error writing %s", o->args[1]);
    printf("%s: %u clauses -> %s\n", o->args[0], next, o->args[1]);
    free(stk); free(st); free(m.keys); free(m.vals);
    mpr_tree_unref(root);
    return 0;
}

/* ---- compiled brute force ------------------------------------------ */

typedef void (*cg_fn)(size_t, const float *, const float *, const float *, float *);

typedef struct cjob {
    cg_fn fn;
    sampler s;
    uint32_t w, h, d;
    int is3d;
    atomic_uint next;
    uint8_t *mask;          /* 2D, row 0 top */
    uint16_t *depth;        /* 3D, row 0 top */
    atomic_ullong points;
} cjob;

/* 3D: G pixels of one row march down K layers at a time. */
#define CG_G 16
#define CG_K 4

static void *cjob_main(void *arg) {
    cjob *j = arg;
    uint32_t w = j->w;
    float *xs = malloc(sizeof(float) * (w > CG_G * CG_K ? w : CG_G * CG_K));
    float *ys = malloc(sizeof(float) * (w > CG_G * CG_K ? w : CG_G * CG_K));
    float *zs = malloc(sizeof(float) * (w > CG_G * CG_K ? w : CG_G * CG_K));
    float *out = malloc(sizeof(float) * (w > CG_G * CG_K ? w : CG_G * CG_K));
    if (!xs || !ys || !zs || !out) die("%s", "out of memory");
    unsigned long long pts = 0;
    for (;;) {
        uint32_t row = atomic_fetch_add(&j->next, 1);
        if (row >= j->h) break;
        uint32_t jj = j->h - 1 - row;            /* index counted from the bottom */
        double sy = sampler_world(&j->s, 1, jj);
        if (!j->is3d) {
            for (uint32_t i = 0; i < w; i++) {
                float p[3];
                sampler_point(&j->s, sampler_world(&j->s, 0, i), sy, j->s.z2d, p);
                xs[i] = p[0]; ys[i] = p[1]; zs[i] = p[2];
            }
            j->fn(w, xs, ys, zs, out);
            pts += w;
            uint8_t *m = j->mask + (size_t)row * w;
            for (uint32_t i = 0; i < w; i++) m[i] = out[i] < 0.0f ? 255 : 0;
            continue;
        }
        uint16_t *drow = j->depth + (size_t)row * w;
        for (uint32_t i0 = 0; i0 < w; i0 += CG_G) {
            uint32_t g = w - i0 < CG_G ? w - i0 : CG_G;
            uint32_t act[CG_G], na = 0;
            for (uint32_t q = 0; q < g; q++) { act[na++] = i0 + q; drow[i0 + q] = 0; }
            for (uint32_t ktop = j->d; ktop > 0 && na > 0;) {
                uint32_t kn = ktop < CG_K ? ktop : CG_K, n = 0;
                for (uint32_t kk = 0; kk < kn; kk++) {
                    double sz = sampler_world(&j->s, 2, ktop - 1 - kk);
                    for (uint32_t q = 0; q < na; q++, n++) {
                        float p[3];
                        sampler_point(&j->s, sampler_world(&j->s, 0, act[q]), sy, sz, p);
                        xs[n] = p[0]; ys[n] = p[1]; zs[n] = p[2];
                    }
                }
                j->fn(n, xs, ys, zs, out);
                pts += n;
                uint32_t keep = 0;
                for (uint32_t q = 0; q < na; q++) {
                    uint32_t hit = 0;
                    for (uint32_t kk = 0; kk < kn; kk++)
                        if (out[kk * na + q] < 0.0f) { hit = ktop - kk; break; }
                    if (hit) drow[act[q]] = (uint16_t)hit;
                    else act[keep++] = act[q];
                }
                na = keep;
                ktop -= kn;
            }
        }
    }
    atomic_fetch_add(&j->points, pts);
    free(xs); free(ys); free(zs); free(out);
    return NULL;
}

static void cjob_run(cjob *j, unsigned threads) {
    pthread_t th[256];
    if (threads > 256) threads = 256;
    atomic_store(&j->next, 0);
    atomic_store(&j->points, 0);
    unsigned started = 1;
    for (; started < threads; started++)
        if (pthread_create(&th[started], NULL, cjob_main, j) != 0) break;
    cjob_main(j);
    for (unsigned i = 1; i < started; i++) pthread_join(th[i], NULL);
}

static int cmd_compiled(opts *o) {
    if (o->nargs != 1) die("%s", "usage: compiled LIB.so [options]");
    void *lib = dlopen(o->args[0], RTLD_NOW | RTLD_LOCAL);
    if (!lib) die("%s", dlerror());
    cjob j;
    memset(&j, 0, sizeof j);
    void *sym = dlsym(lib, "mpr_cg_eval");
    if (!sym) die("%s: no mpr_cg_eval", o->args[0]);
    memcpy(&j.fn, &sym, sizeof sym);     /* object pointer -> function pointer */
    const unsigned long *ncl = dlsym(lib, "mpr_cg_clauses");
    mpr_view v;
    make_view(o, &v);
    sampler_init(&j.s, &v);
    j.w = j.h = o->size;
    j.d = o->is3d ? o->size : 0;
    j.is3d = o->is3d;
    size_t npix = (size_t)j.w * j.h;
    if (o->is3d) j.depth = calloc(npix, sizeof *j.depth);
    else j.mask = calloc(npix, 1);
    double *ms = calloc(o->repeat, sizeof *ms);
    if ((!j.depth && !j.mask) || !ms) die("%s", "out of memory");
    for (unsigned r = 0; r < o->repeat; r++) {
        double t0 = now_ms();
        cjob_run(&j, o->threads);
        ms[r] = now_ms() - t0;
    }
    char what[256];
    snprintf(what, sizeof what, "compiled %s %s %u%s %u threads", o->args[0], o->is3d ? "3d" : "2d",
             o->size, o->is3d ? "^3" : "^2", o->threads);
    print_times(what, ms, o->repeat);
    printf("  %lu clauses, %llu point evaluations per frame, peak RSS %ld KiB\n",
           ncl ? *ncl : 0ul, (unsigned long long)atomic_load(&j.points), peak_rss_kib());
    if (o->check) {
        mpr_tree *t = load_model(o->check);
        mpr_tape *tape = compile_tree(t);
        mpr_tree_unref(t);
        mpr_backend *be = NULL;
        if (mpr_backend_new("cpu", 0, &be) != MPR_OK) die("%s", mpr_errmsg());
        mpr_image img;
        mpr_status st;
        if (o->is3d) {
            mpr_image_alloc(&img, j.w, j.h, MPR_PIXEL_GRAY16);
            st = mpr_render_3d(be, tape, &v, NULL, &img, NULL, NULL);
        } else {
            mpr_image_alloc(&img, j.w, j.h, MPR_PIXEL_GRAY8);
            st = mpr_render_2d(be, tape, &v, NULL, &img);
        }
        if (st != MPR_OK) die("render: %s", mpr_backend_errmsg(be));
        size_t diff = 0, filled = 0;
        for (uint32_t r = 0; r < j.h; r++)
            for (uint32_t i = 0; i < j.w; i++) {
                const uint8_t *row = (const uint8_t *)img.data + r * img.stride;
                unsigned a = o->is3d ? ((const uint16_t *)row)[i] : row[i];
                unsigned b = o->is3d ? j.depth[(size_t)r * j.w + i] : j.mask[(size_t)r * j.w + i];
                diff += a != b;
                filled += b != 0;
            }
        printf("  check against libmpr: %zu of %zu pixels differ; %.2f %% filled\n", diff, npix,
               100.0 * (double)filled / (double)npix);
        mpr_image_release(&img);
        mpr_backend_free(be);
        mpr_tape_free(tape);
    }
    free(ms); free(j.depth); free(j.mask);
    dlclose(lib);
    return 0;
}

/* ---- per-tile tape lengths and work (2D) ----------------------------- */

typedef struct acc { double sum, sum2; size_t n, min, max; } acc;

static void acc_add(acc *a, size_t v) {
    if (!a->n || v < a->min) a->min = v;
    if (!a->n || v > a->max) a->max = v;
    a->sum += (double)v; a->sum2 += (double)v * (double)v; a->n++;
}

static void acc_print(const char *what, const acc *a) {
    double mean = a->n ? a->sum / (double)a->n : 0.0;
    double var = a->n > 1 ? (a->sum2 - a->sum * mean) / (double)(a->n - 1) : 0.0;
    printf("  %s: %zu tapes, mean %.1f, sd %.1f, min %zu, max %zu\n", what, a->n, mean,
           var > 0 ? sqrt(var) : 0.0, a->min, a->max);
}

/* The box of samples [i0, i1] x [j0, j1] (inclusive; j from the bottom)
 * under the identity: the floats of the end samples. */
static void tile_box(const sampler *s, uint32_t i0, uint32_t i1, uint32_t j0, uint32_t j1,
                     mpr_interval *bx, mpr_interval *by, mpr_interval *bz) {
    float x0 = (float)sampler_world(s, 0, i0), x1 = (float)sampler_world(s, 0, i1);
    float y0 = (float)sampler_world(s, 1, j0), y1 = (float)sampler_world(s, 1, j1);
    bx->lower = x0 < x1 ? x0 : x1; bx->upper = x0 < x1 ? x1 : x0;
    by->lower = y0 < y1 ? y0 : y1; by->upper = y0 < y1 ? y1 : y0;
    bz->lower = bz->upper = (float)s->z2d;
}

static int cmd_tiles(opts *o) {
    if (o->nargs != 1) die("%s", "usage: tiles MODEL [-s N] [-o PREFIX]");
    mpr_tree *t = load_model(o->args[0]);
    mpr_tape *root = compile_tree(t);
    mpr_tree_unref(t);
    o->is3d = 0;
    mpr_view v;
    make_view(o, &v);
    if (o->persp != 0.0) die("%s", "tiles: 2D views have no perspective");
    sampler s;
    sampler_init(&s, &v);
    uint32_t n = o->size, nt8 = (n + 7) / 8;
    double L0 = (double)mpr_tape_clause_count(root);
    /* Per 8x8 tile: the tape its pixels run (0 = decided by intervals) and
     * the amortized work of its pixels, normalized by L0. */
    double *tape8 = calloc((size_t)nt8 * nt8, sizeof *tape8);
    double *work8 = calloc((size_t)nt8 * nt8, sizeof *work8);
    if (!tape8 || !work8) die("%s", "out of memory");
    FILE *f1 = NULL, *f2 = NULL;
    char path[4096];
    if (o->out) {
        snprintf(path, sizeof path, "%s-l1.txt", o->out);
        f1 = fopen(path, "w");
        snprintf(path, sizeof path, "%s-l2.txt", o->out);
        f2 = fopen(path, "w");
        if (!f1 || !f2) die("cannot write %s", path);
    }
    acc a1 = {0}, a2 = {0};
    size_t cnt[2][3] = {{0}};   /* level x {filled, empty, ambiguous} */
    double work_total = 0.0, interval_clauses = 0.0, point_clauses = 0.0;
    for (uint32_t j0 = 0; j0 < n; j0 += 64)
        for (uint32_t i0 = 0; i0 < n; i0 += 64) {
            uint32_t i1 = i0 + 64 < n ? i0 + 64 : n, j1 = j0 + 64 < n ? j0 + 64 : n;
            mpr_interval bx, by, bz, iv;
            tile_box(&s, i0, i1 - 1, j0, j1 - 1, &bx, &by, &bz);
            mpr_tape *t1 = NULL;
            if (mpr_tape_shorten(root, bx, by, bz, &iv, &t1) != MPR_OK) die("%s", mpr_errmsg());
            double npx0 = (double)(i1 - i0) * (j1 - j0);
            interval_clauses += L0;
            int c0 = iv.upper < 0.0f ? 0 : (iv.lower >= 0.0f ? 1 : 2);
            cnt[0][c0]++;
            size_t len1 = mpr_tape_clause_count(t1);
            if (c0 == 2) { acc_add(&a1, len1); if (f1) fprintf(f1, "%zu\n", len1); }
            for (uint32_t sj = j0; sj < j1; sj += 8)
                for (uint32_t si = i0; si < i1; si += 8) {
                    uint32_t si1 = si + 8 < i1 ? si + 8 : i1, sj1 = sj + 8 < j1 ? sj + 8 : j1;
                    double npx = (double)(si1 - si) * (sj1 - sj);
                    double wk = L0 / npx0, tp = 0.0;
                    if (c0 == 2) {
                        tile_box(&s, si, si1 - 1, sj, sj1 - 1, &bx, &by, &bz);
                        mpr_tape *t2 = NULL;
                        if (mpr_tape_shorten(t1, bx, by, bz, &iv, &t2) != MPR_OK)
                            die("%s", mpr_errmsg());
                        interval_clauses += (double)len1;
                        wk += (double)len1 / npx;
                        int c1 = iv.upper < 0.0f ? 0 : (iv.lower >= 0.0f ? 1 : 2);
                        cnt[1][c1]++;
                        if (c1 == 2) {
                            size_t len2 = mpr_tape_clause_count(t2);
                            acc_add(&a2, len2);
                            if (f2) fprintf(f2, "%zu\n", len2);
                            wk += (double)len2;
                            tp = (double)len2;
                            point_clauses += (double)len2 * npx;
                        }
                        mpr_tape_free(t2);
                    }
                    size_t cell = (size_t)(nt8 - 1 - sj / 8) * nt8 + si / 8;   /* row 0 top */
                    tape8[cell] = tp;
                    work8[cell] = wk / L0;
                    work_total += wk * npx;
                }
            mpr_tape_free(t1);
        }
    printf("tiles %s 2d %u^2: %.0f clauses in the full tape\n", o->args[0], n, L0);
    printf("  level 0 (64^2): %zu filled, %zu empty, %zu ambiguous\n", cnt[0][0], cnt[0][1],
           cnt[0][2]);
    printf("  level 1 (8^2): %zu filled, %zu empty, %zu ambiguous\n", cnt[1][0], cnt[1][1],
           cnt[1][2]);
    acc_print("tapes of ambiguous 64^2 tiles (run on their 8^2 tiles)", &a1);
    acc_print("tapes of ambiguous 8^2 tiles (run per pixel)", &a2);
    printf("  normalized amortized work per pixel: %.5f (interval %.5f + per-pixel %.5f)\n",
           work_total / ((double)n * n * L0), interval_clauses / ((double)n * n * L0),
           point_clauses / ((double)n * n * L0));
    if (o->out) {
        fclose(f1); fclose(f2);
        const char *names[2] = {"tape", "work"};
        double *mats[2] = {tape8, work8};
        for (int q = 0; q < 2; q++) {
            snprintf(path, sizeof path, "%s-%s.dat", o->out, names[q]);
            FILE *f = fopen(path, "w");
            if (!f) die("cannot write %s", path);
            for (uint32_t r = 0; r < nt8; r++) {
                for (uint32_t c = 0; c < nt8; c++)
                    fprintf(f, c ? " %.6g" : "%.6g", mats[q][(size_t)r * nt8 + c]);
                fputc('\n', f);
            }
            fclose(f);
        }
    }
    free(tape8); free(work8);
    mpr_tape_free(root);
    return 0;
}

/* ---- the 3D hierarchy, redone with the public API ---------------------- */

static float d2f_dn(double d) { float f = (float)d; return (double)f > d ? nextafterf(f, -INFINITY) : f; }
static float d2f_up(double d) { float f = (float)d; return (double)f < d ? nextafterf(f, INFINITY) : f; }

/* The renderer's box of samples [i0, i1] x [j0, j1] x [k0, k1] (inclusive;
 * j from the bottom, k from the far side): the end samples' floats under
 * the identity, else the hull of the projected corners widened by a
 * relative 1e-9 and rounded outward (full when w may be <= 0). */
static void box3(const sampler *s, uint32_t i0, uint32_t i1, uint32_t j0, uint32_t j1,
                 uint32_t k0, uint32_t k1, mpr_interval *b) {
    double s0[3] = {sampler_world(s, 0, i0), sampler_world(s, 1, j0), sampler_world(s, 2, k0)};
    double s1[3] = {sampler_world(s, 0, i1), sampler_world(s, 1, j1), sampler_world(s, 2, k1)};
    if (s->identity) {
        for (int a = 0; a < 3; a++) {
            float u = (float)s0[a], v = (float)s1[a];
            b[a].lower = u < v ? u : v;
            b[a].upper = u < v ? v : u;
        }
        return;
    }
    double lo[3] = {1e308, 1e308, 1e308}, hi[3] = {-1e308, -1e308, -1e308};
    for (int c = 0; c < 8; c++) {
        double p[3] = {(c & 1) ? s1[0] : s0[0], (c & 2) ? s1[1] : s0[1], (c & 4) ? s1[2] : s0[2]};
        double q[4];
        for (int r = 0; r < 4; r++) {
            double x = s->m[r][0] * p[0], y = s->m[r][1] * p[1], z = s->m[r][2] * p[2];
            q[r] = ((x + y) + z) + s->m[r][3];
        }
        if (!(q[3] > 0.0)) {
            for (int a = 0; a < 3; a++) { b[a].lower = -INFINITY; b[a].upper = INFINITY; }
            return;
        }
        for (int a = 0; a < 3; a++) {
            double v = q[a] / q[3];
            lo[a] = v < lo[a] ? v : lo[a];
            hi[a] = v > hi[a] ? v : hi[a];
        }
    }
    for (int a = 0; a < 3; a++) {
        double ml = 1e-9 * (1.0 + fabs(lo[a])), mh = 1e-9 * (1.0 + fabs(hi[a]));
        b[a].lower = d2f_dn(lo[a] - ml);
        b[a].upper = d2f_up(hi[a] + mh);
    }
}

typedef struct walk3 {
    sampler s;
    uint32_t w, h, d;
    uint32_t *height;          /* z index + 1, row 0 at the BOTTOM here */
    double *work;              /* clauses per pixel, same layout */
    double L0;
    uint64_t tiles[3], filled[3], empty[3], amb[3], culled[3];
    double tape_sum[3], interval, point;
    uint64_t points;
    float *xs, *ys, *zs, *out;
} walk3;

static const uint32_t sizes3[4] = {64, 16, 4, 1};

static void walk3_tile(walk3 *W, const mpr_tape *t, int lvl, uint32_t i0, uint32_t j0, uint32_t k0) {
    uint32_t s = sizes3[lvl];
    uint32_t i1 = i0 + s < W->w ? i0 + s : W->w, j1 = j0 + s < W->h ? j0 + s : W->h;
    uint32_t k1 = k0 + s < W->d ? k0 + s : W->d;
    int culled = 1;
    for (uint32_t j = j0; j < j1 && culled; j++)
        for (uint32_t i = i0; i < i1; i++)
            if (W->height[(size_t)j * W->w + i] < k1) { culled = 0; break; }
    if (culled) { W->culled[lvl]++; return; }
    mpr_interval b[3], iv;
    box3(&W->s, i0, i1 - 1, j0, j1 - 1, k0, k1 - 1, b);
    mpr_tape *sub = NULL;
    if (mpr_tape_shorten(t, b[0], b[1], b[2], &iv, &sub) != MPR_OK) die("%s", mpr_errmsg());
    double L = (double)mpr_tape_clause_count(t), fp = (double)(i1 - i0) * (j1 - j0);
    W->tiles[lvl]++;
    W->tape_sum[lvl] += L;
    W->interval += L;
    for (uint32_t j = j0; j < j1; j++)
        for (uint32_t i = i0; i < i1; i++) W->work[(size_t)j * W->w + i] += L / fp;
    if (iv.lower >= 0.0f) { W->empty[lvl]++; mpr_tape_free(sub); return; }
    if (iv.upper < 0.0f) {
        W->filled[lvl]++;
        for (uint32_t j = j0; j < j1; j++)
            for (uint32_t i = i0; i < i1; i++)
                if (W->height[(size_t)j * W->w + i] < k1) W->height[(size_t)j * W->w + i] = k1;
        mpr_tape_free(sub);
        return;
    }
    W->amb[lvl]++;
    if (lvl == 2) {
        uint32_t n = 0, ni = i1 - i0, nj = j1 - j0;
        for (uint32_t k = k0; k < k1; k++) {
            double sz = sampler_world(&W->s, 2, k);
            for (uint32_t j = j0; j < j1; j++)
                for (uint32_t i = i0; i < i1; i++, n++) {
                    float p[3];
                    sampler_point(&W->s, sampler_world(&W->s, 0, i), sampler_world(&W->s, 1, j), sz, p);
                    W->xs[n] = p[0]; W->ys[n] = p[1]; W->zs[n] = p[2];
                }
        }
        if (mpr_tape_eval_batch(sub, n, W->xs, W->ys, W->zs, W->out) != MPR_OK) die("%s", mpr_errmsg());
        double Ls = (double)mpr_tape_clause_count(sub);
        W->points += n;
        W->point += (double)n * Ls;
        for (uint32_t j = j0; j < j1; j++)
            for (uint32_t i = i0; i < i1; i++) {
                size_t p = (size_t)j * W->w + i;
                W->work[p] += (double)(k1 - k0) * Ls;
                for (uint32_t k = k1; k-- > k0;) {
                    if (W->height[p] > k) break;
                    if (W->out[((k - k0) * nj + (j - j0)) * ni + (i - i0)] < 0.0f) { W->height[p] = k + 1; break; }
                }
            }
        mpr_tape_free(sub);
        return;
    }
    uint32_t ss = sizes3[lvl + 1], nk = (k1 - k0 + ss - 1) / ss;
    for (uint32_t kk = nk; kk-- > 0;)
        for (uint32_t sj = j0; sj < j1; sj += ss)
            for (uint32_t si = i0; si < i1; si += ss)
                walk3_tile(W, sub, lvl + 1, si, sj, k0 + kk * ss);
    mpr_tape_free(sub);
}

static int cmd_tiles3d(opts *o) {
    if (o->nargs != 1) die("%s", "usage: tiles3d MODEL [-s N] [-p P] [-o PREFIX]");
    mpr_tree *t = load_model(o->args[0]);
    mpr_tape *root = compile_tree(t);
    mpr_tree_unref(t);
    o->is3d = 1;
    mpr_view v;
    make_view(o, &v);
    walk3 W;
    memset(&W, 0, sizeof W);
    sampler_init(&W.s, &v);
    W.w = W.h = W.d = o->size;
    size_t npix = (size_t)W.w * W.h;
    W.height = calloc(npix, sizeof *W.height);
    W.work = calloc(npix, sizeof *W.work);
    W.xs = malloc(64 * sizeof(float)); W.ys = malloc(64 * sizeof(float));
    W.zs = malloc(64 * sizeof(float)); W.out = malloc(64 * sizeof(float));
    if (!W.height || !W.work || !W.xs || !W.ys || !W.zs || !W.out) die("%s", "out of memory");
    W.L0 = (double)mpr_tape_clause_count(root);
    uint32_t tx = (W.w + 63) / 64, ty = (W.h + 63) / 64, tz = (W.d + 63) / 64;
    for (uint32_t c = 0; c < tx * ty; c++)
        for (uint32_t kt = tz; kt-- > 0;)
            walk3_tile(&W, root, 0, (c % tx) * 64, (c / tx) * 64, kt * 64);
    printf("tiles3d %s 3d %u^3%s: %.0f clauses in the full tape\n", o->args[0], o->size,
           o->persp != 0.0 ? " (perspective)" : "", W.L0);
    for (int l = 0; l < 3; l++)
        printf("  level %d (%u^3): %llu tiles: %llu filled, %llu empty, %llu ambiguous, %llu culled; "
               "mean tape %.1f\n", l, sizes3[l], (unsigned long long)W.tiles[l],
               (unsigned long long)W.filled[l], (unsigned long long)W.empty[l],
               (unsigned long long)W.amb[l], (unsigned long long)W.culled[l],
               W.tiles[l] ? W.tape_sum[l] / (double)W.tiles[l] : 0.0);
    printf("  per-voxel evaluations: %llu (mean tape %.1f)\n", (unsigned long long)W.points,
           W.points ? W.point / (double)W.points : 0.0);
    size_t filled = 0;
    for (size_t p = 0; p < npix; p++) filled += W.height[p] != 0;
    printf("  normalized amortized work per pixel: %.5f (interval %.5f + per-voxel %.5f); %.2f %% filled\n",
           (W.interval + W.point) / ((double)npix * W.L0), W.interval / ((double)npix * W.L0),
           W.point / ((double)npix * W.L0), 100.0 * (double)filled / (double)npix);
    if (o->out) {
        char path[4096];
        snprintf(path, sizeof path, "%s-work.dat", o->out);
        FILE *f = fopen(path, "w");
        if (!f) die("cannot write %s", path);
        /* At most 512 columns: average blocks of pixels. */
        uint32_t blk = (W.w + 511) / 512, nb = (W.w + blk - 1) / blk;
        for (uint32_t r = 0; r < nb; r++) {
            for (uint32_t c = 0; c < nb; c++) {
                double sum = 0.0;
                unsigned n = 0;
                for (uint32_t dy = 0; dy < blk; dy++)
                    for (uint32_t dx = 0; dx < blk; dx++) {
                        uint32_t row = r * blk + dy, col = c * blk + dx;
                        if (row >= W.h || col >= W.w) continue;
                        sum += W.work[(size_t)(W.h - 1 - row) * W.w + col];
                        n++;
                    }
                fprintf(f, c ? " %.6g" : "%.6g", n ? sum / n / W.L0 : 0.0);
            }
            fputc('\n', f);
        }
        fclose(f);
    }
    free(W.height); free(W.work); free(W.xs); free(W.ys); free(W.zs); free(W.out);
    mpr_tape_free(root);
    return 0;
}

/* ---- timed renders ---------------------------------------------------- */

static void time_render(const opts *o, const mpr_tape *tape, const char *what) {
    mpr_backend *be = NULL;
    if (mpr_backend_new("cpu", 0, &be) != MPR_OK) die("%s", mpr_errmsg());
    mpr_view v;
    make_view(o, &v);
    mpr_image img;
    if (mpr_image_alloc(&img, o->size, o->size, o->is3d ? MPR_PIXEL_GRAY16 : MPR_PIXEL_GRAY8) !=
        MPR_OK)
        die("%s", "out of memory");
    mpr_render_params p;
    mpr_render_params_init(&p);
    p.threads = o->threads;
    p.brute = o->brute;
    mpr_stats st;
    double *ms = calloc(o->repeat, sizeof *ms);
    if (!ms) die("%s", "out of memory");
    for (unsigned r = 0; r < o->repeat; r++) {
        memset(&st, 0, sizeof st);
        p.stats = r + 1 == o->repeat ? &st : NULL;
        double t0 = now_ms();
        mpr_status s = o->is3d ? mpr_render_3d(be, tape, &v, &p, &img, NULL, NULL)
                               : mpr_render_2d(be, tape, &v, &p, &img);
        ms[r] = now_ms() - t0;
        if (s != MPR_OK) die("render: %s", mpr_backend_errmsg(be));
    }
    size_t filled = 0;
    for (uint32_t r = 0; r < img.height; r++) {
        const uint8_t *row = (const uint8_t *)img.data + r * img.stride;
        for (uint32_t i = 0; i < img.width; i++)
            filled += o->is3d ? ((const uint16_t *)row)[i] != 0 : row[i] != 0;
    }
    char line[512];
    snprintf(line, sizeof line, "%s %s %u%s%s %u threads", what, o->is3d ? "3d" : "2d", o->size,
             o->is3d ? "^3" : "^2", o->brute ? " brute" : "", o->threads);
    print_times(line, ms, o->repeat);
    double mt[MPR_STATS_LEVELS];
    for (unsigned l = 0; l < MPR_STATS_LEVELS; l++)
        mt[l] = st.tiles[l] ? st.tape_sum[l] / (double)st.tiles[l] : 0.0;
    printf("  %llu clauses; %.2f %% filled; mean tape per level %.1f %.1f %.1f; per sample %.1f; "
           "%llu point evaluations; normalized amortized work per pixel %.4f; peak RSS %ld KiB\n",
           (unsigned long long)st.root_clauses, 100.0 * (double)filled / ((double)o->size * o->size),
           mt[0], mt[1], mt[2], st.points ? st.point_clauses / (double)st.points : 0.0,
           (unsigned long long)st.points,
           st.root_clauses ? (st.interval_clauses + st.point_clauses) /
                                 ((double)o->size * o->size * (double)st.root_clauses) : 0.0,
           peak_rss_kib());
    free(ms);
    mpr_image_release(&img);
    mpr_backend_free(be);
}

static int cmd_render(opts *o) {
    if (o->nargs != 1) die("%s", "usage: render MODEL [options]");
    mpr_tree *t = load_model(o->args[0]);
    mpr_tape *tape = compile_tree(t);
    mpr_tree_unref(t);
    time_render(o, tape, o->args[0]);
    mpr_tape_free(tape);
    return 0;
}

/* ---- synthetic unions ---------------------------------------------------- */

static uint64_t rng_state = 0x853c49e6748fea9bull;
static double rng_unit(void) {           /* xorshift64*, [0, 1) */
    rng_state ^= rng_state >> 12; rng_state ^= rng_state << 25; rng_state ^= rng_state >> 27;
    return (double)((rng_state * 2685821657736338717ull) >> 11) * (1.0 / 9007199254740992.0);
}

/* Balanced min over items[lo, hi). Consumes the references. */
static mpr_tree *min_tree(mpr_tree **items, size_t lo, size_t hi) {
    if (hi - lo == 1) return items[lo];
    size_t mid = lo + (hi - lo) / 2;
    return mpr_tree_min(min_tree(items, lo, mid), min_tree(items, mid, hi));
}

static int cmd_union(opts *o) {
    if (!o->k) die("%s", "usage: union -k K [options]");
    size_t k = o->k;
    mpr_tree **items = malloc(k * sizeof *items);
    if (!items) die("%s", "out of memory");
    /* Radius for a filled fraction of about 30 % (2D area, 3D volume)
     * whatever K. */
    double r = o->is3d ? cbrt(0.3 * 8.0 * 3.0 / (4.0 * M_PI * (double)k))
                       : sqrt(0.3 * 4.0 / (M_PI * (double)k));
    for (size_t i = 0; i < k; i++) {
        float cx = (float)(rng_unit() * 1.8 - 0.9), cy = (float)(rng_unit() * 1.8 - 0.9);
        float cz = (float)(rng_unit() * 1.8 - 0.9);
        mpr_tree *d2 = mpr_tree_add(mpr_tree_square(mpr_tree_sub(mpr_tree_x(), mpr_tree_const(cx))),
                                    mpr_tree_square(mpr_tree_sub(mpr_tree_y(), mpr_tree_const(cy))));
        if (o->is3d)
            d2 = mpr_tree_add(d2, mpr_tree_square(mpr_tree_sub(mpr_tree_z(), mpr_tree_const(cz))));
        items[i] = mpr_tree_sub(mpr_tree_sqrt(d2), mpr_tree_const((float)r));
    }
    mpr_tree *t = min_tree(items, 0, k);
    free(items);
    if (!t) die("%s", "out of memory building the union");
    if (o->out) {
        char *txt = NULL;
        size_t len = 0;
        if (mpr_tree_print(t, MPR_FORMAT_VM, &txt, &len) != MPR_OK) die("%s", mpr_errmsg());
        FILE *f = fopen(o->out, "w");
        if (!f || fwrite(txt, 1, len, f) != len || fclose(f) != 0) die("cannot write %s", o->out);
        free(txt);
        printf("union of %zu %s -> %s\n", k, o->is3d ? "spheres" : "circles", o->out);
        mpr_tree_unref(t);
        return 0;
    }
    mpr_tape *tape = compile_tree(t);
    mpr_tree_unref(t);
    char what[64];
    snprintf(what, sizeof what, "union of %zu %s", k, o->is3d ? "spheres" : "circles");
    time_render(o, tape, what);
    mpr_tape_free(tape);
    return 0;
}

int main(int argc, char **argv) {
    if (argc < 2) {
        fprintf(stderr, "usage: %s cgen|compiled|tiles|tiles3d|union|render ARGS (see the source)\n", prog);
        return 2;
    }
    opts o;
    parse_opts(argc - 2, argv + 2, &o);
    const char *c = argv[1];
    if (!strcmp(c, "cgen")) return cmd_cgen(&o);
    if (!strcmp(c, "compiled")) return cmd_compiled(&o);
    if (!strcmp(c, "tiles")) return cmd_tiles(&o);
    if (!strcmp(c, "tiles3d")) return cmd_tiles3d(&o);
    if (!strcmp(c, "union")) return cmd_union(&o);
    if (!strcmp(c, "render")) return cmd_render(&o);
    fprintf(stderr, "%s: unknown command '%s'\n", prog, c);
    return 2;
}
