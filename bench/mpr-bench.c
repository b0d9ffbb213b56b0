/*
 * mpr-bench - measurement tools on top of the public libmpr API
 * (bench/run drives them; see bench/RESULTS.md).
 *
 *   mpr-bench cgen MODEL OUT.c
 *       Writes the model as one straight-line C function
 *           void mpr_cg_eval(size_t n, const float *xs, const float *ys,
 *                            const float *zs, float *out);
 *       (one local per DAG node, each a call of the library's point rule
 *       of its op, mpr__pt_<op> of libmpr/math/mpr-math.h, found through
 *       the opcode table: any op of the table works, and the semantics are
 *       the library's) to be compiled into a shared object by gcc with
 *       -I SRC/libmpr: the "compiled brute force".
 *
 *   mpr-bench compiled LIB.so [-s N] [--3d] [-p P] [-t T] [-r R] [--check MODEL]
 *       Loads LIB.so, evaluates every pixel (2D) or marches every column
 *       from the viewer down to its first filled voxel (3D) with T threads,
 *       R times; prints min / median / max ms. --check compares the image
 *       with the library's render of MODEL. Sample points come from
 *       mpr_view_sample, tabulated before the timed runs.
 *
 *   mpr-bench tiles MODEL [-s N] [-o PREFIX]
 *       2D: renders MODEL on the CPU backend (one thread) with a per-tile
 *       trace (mpr_render_params.trace) and reports tape lengths per level
 *       (mean, sd, min, max), tile counts, and normalized amortized work
 *       per pixel; writes PREFIX-l1.txt, PREFIX-l2.txt (one tape length per
 *       ambiguous tile of each level), PREFIX-tape.dat and PREFIX-work.dat
 *       (matrices, one value per last-level tile, row 0 at the top).
 *
 *   mpr-bench tiles3d MODEL [-s N] [-p P] [-o PREFIX]
 *       3D: the same from a traced 3D render (depth only): the counters of
 *       mpr-render --stats and PREFIX-work.dat, normalized amortized work
 *       per pixel (at most 512 x 512, averaged over blocks; row 0 at the
 *       top).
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
#include "prog-time.h"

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

static long peak_rss_kib(void) {
    struct rusage ru;
    if (getrusage(RUSAGE_SELF, &ru) != 0) return -1;
    return ru.ru_maxrss;
}

static void print_times(const char *what, double *ms, unsigned n) {
    double med = median_ms(ms, n);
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

/* ---- sample coordinates ---------------------------------------------- */

/* The model points of a view's samples, from libmpr's one sample rule
 * (mpr_view_sample), tabulated so that the timed loops of `compiled` only
 * look them up: x by (k, i), y by (k, j), z by k. That holds for the views
 * this tool makes (make_view: no matrix, or the perspective M[3][2]), and
 * is checked at every 97th sample. */
typedef struct coords {
    uint32_t w, h, d;
    float *x, *y, *z;         /* d (1 in 2D) rows of w, of h; d values */
} coords;

static void coords_init(coords *c, const mpr_view *v, int is3d) {
    int dims = is3d ? 3 : 2;
    c->w = v->width; c->h = v->height; c->d = is3d ? v->depth : 1;
    c->x = malloc((size_t)c->d * c->w * sizeof *c->x);
    c->y = malloc((size_t)c->d * c->h * sizeof *c->y);
    c->z = malloc((size_t)c->d * sizeof *c->z);
    if (!c->x || !c->y || !c->z) die("%s", "out of memory");
    float p[3];
    for (uint32_t k = 0; k < c->d; k++) {
        for (uint32_t i = 0; i < c->w; i++) {
            if (mpr_view_sample(v, dims, i, 0, k, p) != MPR_OK) die("%s", mpr_errmsg());
            c->x[(size_t)k * c->w + i] = p[0];
        }
        for (uint32_t j = 0; j < c->h; j++) {
            mpr_view_sample(v, dims, 0, j, k, p);
            c->y[(size_t)k * c->h + j] = p[1];
        }
        c->z[k] = p[2];
    }
    uint64_t n = (uint64_t)c->w * c->h * c->d;
    for (uint64_t s = 0; s < n; s += 97) {
        uint32_t i = (uint32_t)(s % c->w), j = (uint32_t)(s / c->w % c->h), k = (uint32_t)(s / c->w / c->h);
        mpr_view_sample(v, dims, i, j, k, p);
        if (p[0] != c->x[(size_t)k * c->w + i] || p[1] != c->y[(size_t)k * c->h + j] || p[2] != c->z[k])
            die("%s", "the view's sample coordinates are not separable by axis");
    }
}

static void coords_release(coords *c) {
    free(c->x); free(c->y); free(c->z);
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
    else if (op == MPR_OP_CONST || op == MPR_OP_VAR) {
        /* a free variable is emitted as its value: the code is compiled
         * for one binding (rebinding means generating again) */
        float c = mpr_tree_value(t);
        if (isnan(c)) fputs("NAN", f);
        else if (isinf(c)) fputs(c > 0 ? "INFINITY" : "(-INFINITY)", f);
        else fprintf(f, "(%af)", (double)c);
    } else {
        uint32_t *id = map_slot(m, t, 0);
        fprintf(f, "v%u", id ? *id : 0u);
    }
}

/* The stem of each op's rules (mpr__pt_<stem> in libmpr/math/mpr-math.h),
 * from the opcode table; NULL for leaves and for ops trees cannot hold. */
#define RULE_STEM(NAME, name, num, arity, kind, sx, vm) [num] = RULE_STEM_##kind(name),
#define RULE_STEM_LEAF(name) NULL
#define RULE_STEM_PURE(name) #name
#define RULE_STEM_CHOICE(name) #name
#define RULE_STEM_TAPE(name) NULL
static const char *const rule_stem[MPR_OP__MAX] = {MPR_OPCODES(RULE_STEM)};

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
    /* Each node calls libmpr's own point rule (compile with -I SRC/libmpr),
     * so the compiled code has the library's semantics bit for bit and any
     * op of the table works. With MPR_CG_SIMD_LIBM the double functions
     * the float rules call get glibc's vector variants (libmvec). */
    fprintf(f, "/* generated by mpr-bench cgen from %s: straight-line C, one local per DAG node,\n"
               "   each calling libmpr's point rule of its op (libmpr/math/mpr-math.h). */\n"
               "#include <stddef.h>\n"
               "#include \"math/mpr-math.h\"\n"
               "#ifdef MPR_CG_SIMD_LIBM   /* vector libm (glibc libmvec, link -lmvec) */\n"
               "#define D(f) extern double f(double) __attribute__((simd(\"notinbranch\"), const));\n"
               "D(sin) D(cos) D(tan) D(asin) D(acos) D(atan) D(exp) D(log)\n"
               "#undef D\n"
               "extern double atan2(double, double) __attribute__((simd(\"notinbranch\"), const));\n"
               "extern double pow(double, double) __attribute__((simd(\"notinbranch\"), const));\n"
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
        if (op < 0 || op >= MPR_OP__MAX || !rule_stem[op])
            die("cgen: opcode %s has no point rule to call", mpr_op_name(op) ? mpr_op_name(op) : "?");
        uint32_t id = ++next;
        *map_slot(&m, t, 1) = id;
        fprintf(f, "        const float v%u = mpr__pt_%s(", id, rule_stem[op]);
        emit_operand(f, &m, mpr_tree_lhs(t));
        if (ar == 2) { fputs(", ", f); emit_operand(f, &m, mpr_tree_rhs(t)); }
        fputs(");\n", f);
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
    coords c;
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
    const coords *c = &j->c;
    unsigned long long pts = 0;
    for (;;) {
        uint32_t row = atomic_fetch_add(&j->next, 1);
        if (row >= j->h) break;
        uint32_t jj = j->h - 1 - row;            /* index counted from the bottom */
        if (!j->is3d) {
            for (uint32_t i = 0; i < w; i++) { xs[i] = c->x[i]; ys[i] = c->y[jj]; zs[i] = c->z[0]; }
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
                    uint32_t k = ktop - 1 - kk;
                    for (uint32_t q = 0; q < na; q++, n++) {
                        xs[n] = c->x[(size_t)k * w + act[q]];
                        ys[n] = c->y[(size_t)k * j->h + jj];
                        zs[n] = c->z[k];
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
    coords_init(&j.c, &v, o->is3d);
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
    coords_release(&j.c);
    dlclose(lib);
    return 0;
}

/* ---- the renderer's hierarchy, from its trace (params.trace) ------------- */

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

/* What the trace of one render adds up to. The render runs on one thread,
 * so the callback needs no lock and the per-tile files come out in the
 * renderer's order. Work is counted in clauses: a tile's interval pass
 * costs its tape over the tile's pixels; an ambiguous tile of the last
 * level costs its shortened tape once per sample. */
typedef struct tile_log {
    uint32_t w, h, cell;         /* view; edge of a map cell in pixels */
    uint32_t cw, ch;             /* map cells per row and per column */
    unsigned last;               /* the last level */
    uint64_t cnt[MPR_STATS_LEVELS][5];      /* by mpr_tile_result */
    double tape_sum[MPR_STATS_LEVELS];
    double interval, point;
    uint64_t points;
    acc amb[MPR_STATS_LEVELS];   /* shortened tapes of ambiguous tiles */
    FILE *files[MPR_STATS_LEVELS];
    double *work;                /* per cell and pixel (cells of `cell` px), row 0 at the bottom */
    double *tape;                /* per cell: the tape its samples ran, 0 if decided by intervals */
    size_t filled;               /* pixels filled (2D) or with a depth (3D) */
} tile_log;

static void on_tile(const mpr_trace_tile *t, void *user) {
    tile_log *L = user;
    if (t->level >= MPR_STATS_LEVELS || t->result < MPR_TILE_FILLED || t->result > MPR_TILE_CULLED) return;
    L->cnt[t->level][t->result]++;
    if (t->result == MPR_TILE_CULLED) return;
    L->tape_sum[t->level] += t->tape_in;
    L->interval += t->tape_in;
    double px = (double)(t->i1 - t->i0) * (t->j1 - t->j0), depth = (double)(t->k1 - t->k0);
    int leaf = t->result == MPR_TILE_AMBIGUOUS && t->level == L->last;
    if (leaf) {
        L->points += (uint64_t)(px * depth);
        L->point += px * depth * t->tape_out;
    }
    if (t->result == MPR_TILE_AMBIGUOUS) {
        acc_add(&L->amb[t->level], t->tape_out);
        if (L->files[t->level]) fprintf(L->files[t->level], "%u\n", t->tape_out);
    }
    /* Tiles cover whole cells (cells are last-level tiles or pixels). */
    for (uint32_t cj = t->j0 / L->cell; cj * L->cell < t->j1; cj++)
        for (uint32_t ci = t->i0 / L->cell; ci * L->cell < t->i1; ci++) {
            size_t q = (size_t)cj * L->cw + ci;
            L->work[q] += t->tape_in / px + (leaf ? depth * t->tape_out : 0.0);
            if (leaf && L->tape) L->tape[q] = t->tape_out;
        }
}

/* Renders the model on the CPU backend with a trace; fills *L (cells of
 * the last level's tile edge in 2D, of one pixel in 3D) and *st. */
static void trace_render(const opts *o, const mpr_tape *tape, tile_log *L, mpr_stats *st,
                         const char *prefix) {
    mpr_backend *be = NULL;
    if (mpr_backend_new("cpu", 0, &be) != MPR_OK) die("%s", mpr_errmsg());
    mpr_view v;
    make_view(o, &v);
    mpr_render_params p;
    mpr_render_params_init(&p);
    p.threads = 1;
    p.stats = st;
    /* A first render without a trace tells the hierarchy's levels. */
    mpr_image img;
    if (mpr_image_alloc(&img, v.width, v.height, o->is3d ? MPR_PIXEL_GRAY16 : MPR_PIXEL_GRAY8) != MPR_OK)
        die("%s", "out of memory");
    mpr_view probe = v;
    probe.width = probe.height = 1;
    if (o->is3d) probe.depth = 1;
    mpr_image one;
    if (mpr_image_alloc(&one, 1, 1, img.format) != MPR_OK) die("%s", "out of memory");
    mpr_status s = o->is3d ? mpr_render_3d(be, tape, &probe, &p, &one, NULL, NULL)
                           : mpr_render_2d(be, tape, &probe, &p, &one);
    mpr_image_release(&one);
    if (s != MPR_OK) die("render: %s", mpr_backend_errmsg(be));
    L->w = v.width; L->h = v.height;
    L->last = st->levels - 1;
    L->cell = o->is3d ? 1 : st->tile_size[L->last];
    L->cw = (L->w + L->cell - 1) / L->cell;
    L->ch = (L->h + L->cell - 1) / L->cell;
    L->work = calloc((size_t)L->cw * L->ch, sizeof *L->work);
    L->tape = o->is3d ? NULL : calloc((size_t)L->cw * L->ch, sizeof *L->tape);
    if (!L->work || (!o->is3d && !L->tape)) die("%s", "out of memory");
    if (prefix && !o->is3d)
        for (unsigned l = 0; l < 2; l++) {
            char path[4096];
            snprintf(path, sizeof path, "%s-l%u.txt", prefix, l + 1);
            if (!(L->files[l] = fopen(path, "w"))) die("cannot write %s", path);
        }
    p.trace = on_tile;
    p.trace_user = L;
    s = o->is3d ? mpr_render_3d(be, tape, &v, &p, &img, NULL, NULL) : mpr_render_2d(be, tape, &v, &p, &img);
    if (s != MPR_OK) die("render: %s", mpr_backend_errmsg(be));
    for (unsigned l = 0; l < MPR_STATS_LEVELS; l++)
        if (L->files[l] && fclose(L->files[l]) != 0) die("%s", "error writing a tape list");
    /* Filled fraction (3D: pixels with a depth). */
    size_t filled = 0;
    for (uint32_t r = 0; r < img.height; r++) {
        const uint8_t *row = (const uint8_t *)img.data + r * img.stride;
        for (uint32_t i = 0; i < img.width; i++)
            filled += o->is3d ? ((const uint16_t *)row)[i] != 0 : row[i] != 0;
    }
    L->filled = filled;
    mpr_image_release(&img);
    mpr_backend_free(be);
}

/* Writes a map of cells, row 0 at the top, each value scaled by `scale`,
 * averaged over blocks so that at most 512 columns remain. */
static void write_map(const char *path, const double *m, uint32_t cw, uint32_t ch, double scale) {
    FILE *f = fopen(path, "w");
    if (!f) die("cannot write %s", path);
    uint32_t blk = (cw + 511) / 512, nb = (cw + blk - 1) / blk, nr = (ch + blk - 1) / blk;
    for (uint32_t r = 0; r < nr; r++) {
        for (uint32_t c = 0; c < nb; c++) {
            double sum = 0.0;
            unsigned n = 0;
            for (uint32_t dy = 0; dy < blk; dy++)
                for (uint32_t dx = 0; dx < blk; dx++) {
                    uint32_t row = r * blk + dy, col = c * blk + dx;
                    if (row >= ch || col >= cw) continue;
                    sum += m[(size_t)(ch - 1 - row) * cw + col];
                    n++;
                }
            fprintf(f, c ? " %.6g" : "%.6g", n ? sum / n * scale : 0.0);
        }
        fputc('\n', f);
    }
    if (fclose(f) != 0) die("error writing %s", path);
}

/* The model of `tiles` and `tiles3d`, traced: its tape (free it), *L, *st. */
static mpr_tape *trace_model(opts *o, int is3d, tile_log *L, mpr_stats *st) {
    if (o->nargs != 1) die("usage: %s MODEL [-s N] [-p P] [-o PREFIX]", is3d ? "tiles3d" : "tiles");
    mpr_tree *t = load_model(o->args[0]);
    mpr_tape *root = compile_tree(t);
    mpr_tree_unref(t);
    o->is3d = is3d;
    memset(L, 0, sizeof *L);
    trace_render(o, root, L, st, is3d ? NULL : o->out);
    return root;
}

static int cmd_tiles(opts *o) {
    tile_log L;
    mpr_stats st;
    mpr_tape *root = trace_model(o, 0, &L, &st);
    uint32_t n = o->size;
    double L0 = (double)mpr_tape_clause_count(root), npx = (double)n * n;
    printf("tiles %s 2d %u^2: %.0f clauses in the full tape\n", o->args[0], n, L0);
    for (unsigned l = 0; l <= L.last; l++)
        printf("  level %u (%u^2): %llu filled, %llu empty, %llu ambiguous\n", l, st.tile_size[l],
               (unsigned long long)L.cnt[l][MPR_TILE_FILLED], (unsigned long long)L.cnt[l][MPR_TILE_EMPTY],
               (unsigned long long)L.cnt[l][MPR_TILE_AMBIGUOUS]);
    for (unsigned l = 0; l <= L.last; l++) {
        char what[128];
        if (l < L.last)
            snprintf(what, sizeof what, "tapes of ambiguous %u^2 tiles (run on their %u^2 tiles)", st.tile_size[l],
                     st.tile_size[l + 1]);
        else
            snprintf(what, sizeof what, "tapes of ambiguous %u^2 tiles (run per pixel)", st.tile_size[l]);
        acc_print(what, &L.amb[l]);
    }
    printf("  normalized amortized work per pixel: %.5f (interval %.5f + per-pixel %.5f)\n",
           (L.interval + L.point) / (npx * L0), L.interval / (npx * L0), L.point / (npx * L0));
    if (o->out) {
        char path[4096];
        snprintf(path, sizeof path, "%s-tape.dat", o->out);
        write_map(path, L.tape, L.cw, L.ch, 1.0);
        snprintf(path, sizeof path, "%s-work.dat", o->out);
        write_map(path, L.work, L.cw, L.ch, 1.0 / L0);
    }
    free(L.work); free(L.tape);
    mpr_tape_free(root);
    return 0;
}

static int cmd_tiles3d(opts *o) {
    tile_log L;
    mpr_stats st;
    mpr_tape *root = trace_model(o, 1, &L, &st);
    double L0 = (double)mpr_tape_clause_count(root), npx = (double)L.w * L.h;
    printf("tiles3d %s 3d %u^3%s: %.0f clauses in the full tape\n", o->args[0], o->size,
           o->persp != 0.0 ? " (perspective)" : "", L0);
    for (unsigned l = 0; l <= L.last; l++) {
        uint64_t tiles = L.cnt[l][MPR_TILE_FILLED] + L.cnt[l][MPR_TILE_EMPTY] + L.cnt[l][MPR_TILE_AMBIGUOUS];
        printf("  level %u (%u^3): %llu tiles: %llu filled, %llu empty, %llu ambiguous, %llu culled; "
               "mean tape %.1f\n", l, st.tile_size[l], (unsigned long long)tiles,
               (unsigned long long)L.cnt[l][MPR_TILE_FILLED], (unsigned long long)L.cnt[l][MPR_TILE_EMPTY],
               (unsigned long long)L.cnt[l][MPR_TILE_AMBIGUOUS], (unsigned long long)L.cnt[l][MPR_TILE_CULLED],
               tiles ? L.tape_sum[l] / (double)tiles : 0.0);
    }
    printf("  per-voxel evaluations: %llu (mean tape %.1f)\n", (unsigned long long)L.points,
           L.points ? L.point / (double)L.points : 0.0);
    printf("  normalized amortized work per pixel: %.5f (interval %.5f + per-voxel %.5f); %.2f %% filled\n",
           (L.interval + L.point) / (npx * L0), L.interval / (npx * L0), L.point / (npx * L0),
           100.0 * (double)L.filled / npx);
    if (o->out) {
        char path[4096];
        snprintf(path, sizeof path, "%s-work.dat", o->out);
        write_map(path, L.work, L.cw, L.ch, 1.0 / L0);
    }
    free(L.work);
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
