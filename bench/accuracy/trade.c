/*
 * trade - the speed / accuracy trade of the precision modes, one model and
 * size per call:
 *
 *   trade [-B BACKEND] [-r RUNS] [-t THREADS] [-p PERSPECTIVE] [-b MAX] [-o OFFSET]
 *         [-R CACHE] [-N] MODEL {2|3} SIZE
 *
 * renders MODEL with BACKEND (default cpu; e.g. cuda-gp, opencl-gp) in
 * each mode (sound, fast, f64) and prints, per mode, one line
 *
 *   model dim size mode status median_ms min_ms differing far tiles[0..3] tape[0..3] points point_tape
 *   vs_sound vs_cpu
 *
 * (far: 3D pixels whose depth is off by more than one voxel; tiles[l]:
 * tiles evaluated with intervals at level l; tape[l]: their mean tape
 * length; points: per-sample evaluations; point_tape: their mean tape
 * length; all from mpr_stats; vs_sound: pixels that differ from the sound
 * mode's image; vs_cpu: pixels that differ from the CPU backend's image in
 * the same mode, rendered once with THREADS threads ("-" for BACKEND cpu
 * and for f64-brute, which is compared with the reference only); a
 * mode the backend refuses prints its status, e.g. MPR_ERR_UNSUPPORTED)
 *
 * where `differing` counts pixels (2D mask; 3D depth) that differ from a
 * brute-force f64 REFERENCE computed here, independently of the library:
 * the model's tree is flattened through the public tree API and every
 * sample is evaluated in double (IEEE double with C's functions, min/max
 * ignoring NaN, float constants widened exactly), at the sample position
 * computed in double and never rounded to float (mpr_view_sample_d). An
 * op the reference does not know stops the program.
 * 3D columns are scanned from the front, 64 voxels at a time, up to the
 * first filled voxel. The library's own f64 brute force (params.brute) is
 * also compared with the reference ("f64-brute"; 0 expected), for views of
 * at most MAX samples (default 3e7). -o moves the model and the bounds by
 * OFFSET on each axis (x -> x - OFFSET in the tree): the f32 modes then
 * sample coarser floats, f64 does not (the model is named NAME@OFFSET).
 * -R keeps the reference in CACHE (read if present, else written); -N
 * stops after the reference (so it can be computed at low priority and
 * the renders timed separately).
 *
 * Times are the median (and minimum) of RUNS renders after one warm-up
 * frame per mode, the modes interleaved round by round, with THREADS
 * workers (default 0 = all cores); on a GPU backend each is the host clock
 * around one synchronous render into host images (end to end). The
 * reference uses THREADS threads too (all cores when 0). The reference is
 * always this program's double evaluator on the CPU, whatever BACKEND.
 */
#include "mpr.h"
#include "prog-time.h"

#include <math.h>
#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

/* ---- the model as a flat DAG -------------------------------------- */

typedef struct {
    int n;
    int *op, *a, *b;
    double *val;
    const mpr_tree **node;
    /* open-addressing map from node pointer to index */
    const mpr_tree **hkey;
    int *hval;
    size_t hcap;
} flat;

static size_t fl_hash(const flat *f, const mpr_tree *t) {
    return (size_t)((((uintptr_t)t >> 4) * 0x9E3779B97F4A7C15ULL) >> 20) & (f->hcap - 1);
}

static int fl_find(const flat *f, const mpr_tree *t) {
    size_t h = fl_hash(f, t);
    while (f->hkey[h]) {
        if (f->hkey[h] == t) return f->hval[h];
        h = (h + 1) & (f->hcap - 1);
    }
    return -1;
}

/* Iterative post-order (models are deep: no recursion). */
static int fl_build(flat *f, const mpr_tree *root) {
    size_t cap = mpr_tree_size(root) + 1;
    f->n = 0;
    f->op = malloc(cap * sizeof *f->op);
    f->a = malloc(cap * sizeof *f->a);
    f->b = malloc(cap * sizeof *f->b);
    f->val = malloc(cap * sizeof *f->val);
    f->node = malloc(cap * sizeof *f->node);
    f->hcap = 1;
    while (f->hcap < 2 * cap) f->hcap <<= 1;
    f->hkey = calloc(f->hcap, sizeof *f->hkey);
    f->hval = malloc(f->hcap * sizeof *f->hval);
    const mpr_tree **stack = malloc(2 * cap * sizeof *stack);
    if (!f->op || !f->a || !f->b || !f->val || !f->node || !f->hkey || !f->hval || !stack) return -1;
    size_t sp = 0;
    stack[sp++] = root;
    while (sp) {
        const mpr_tree *t = stack[sp - 1];
        if (fl_find(f, t) >= 0) { sp--; continue; }
        int op = mpr_tree_op(t), ar = mpr_op_arity(op);
        const mpr_tree *l = ar >= 1 ? mpr_tree_lhs(t) : NULL, *r = ar == 2 ? mpr_tree_rhs(t) : NULL;
        int pending = 0;
        if (l && fl_find(f, l) < 0) { stack[sp++] = l; pending = 1; }
        if (r && fl_find(f, r) < 0) { stack[sp++] = r; pending = 1; }
        if (pending) continue;
        sp--;
        int i = f->n++;
        f->op[i] = op;
        f->a[i] = l ? fl_find(f, l) : -1;
        f->b[i] = r ? fl_find(f, r) : -1;
        /* the double constant (a free variable: its value) */
        f->val[i] = (op == MPR_OP_CONST || op == MPR_OP_VAR) ? mpr_tree_value_d(t) : 0.0;
        f->node[i] = t;
        size_t h = fl_hash(f, t);
        while (f->hkey[h]) h = (h + 1) & (f->hcap - 1);
        f->hkey[h] = t;
        f->hval[h] = i;
    }
    free(stack);
    return f->n;
}

/* The tree moved by (ox, oy, oz): x -> x - ox, ... (a new reference). */
static mpr_tree *translate(const flat *f, double ox, double oy, double oz) {
    mpr_tree **b = calloc((size_t)f->n, sizeof *b);
    if (!b) return NULL;
    for (int i = 0; i < f->n; i++) {
        int op = f->op[i];
        switch (op) {
        case MPR_OP_VAR_X: b[i] = mpr_tree_sub(mpr_tree_x(), mpr_tree_const_d(ox)); break;
        case MPR_OP_VAR_Y: b[i] = mpr_tree_sub(mpr_tree_y(), mpr_tree_const_d(oy)); break;
        case MPR_OP_VAR_Z: b[i] = mpr_tree_sub(mpr_tree_z(), mpr_tree_const_d(oz)); break;
        case MPR_OP_CONST: b[i] = mpr_tree_const_d(f->val[i]); break;
        case MPR_OP_VAR: b[i] = mpr_tree_ref((mpr_tree *)f->node[i]); break;
        default:
            b[i] = mpr_op_arity(op) == 1 ? mpr_tree_unary(op, mpr_tree_ref(b[f->a[i]]))
                                         : mpr_tree_binary(op, mpr_tree_ref(b[f->a[i]]), mpr_tree_ref(b[f->b[i]]));
        }
    }
    mpr_tree *root = b[f->n - 1];
    for (int i = 0; i < f->n - 1; i++) mpr_tree_unref(b[i]);
    free(b);
    return root;
}

static void fl_free(flat *f) {
    free(f->op); free(f->a); free(f->b); free(f->val); free(f->node); free(f->hkey); free(f->hval);
}

/* ---- double point evaluation, LANES points at a time -------------- */

#define LANES 64

static double dmod(double a, double b) {
    double r = fmod(a, b);
    if (r != 0.0 && ((r < 0.0) != (b < 0.0))) r += b;
    return r;
}

/* The real n-th root (libmpr's nth-root). */
static double droot(double a, double n) {
    if (n != floor(n) || n == 0 || fabs(n) >= 16777216) return NAN;
    if (a < 0) return fmod(n, 2) != 0 ? -pow(-a, 1 / n) : NAN;
    return pow(fabs(a), 1 / n);
}

/* slots: f->n * LANES doubles. Returns the root's lanes. */
static const double *fl_eval(const flat *f, double *slots, int n, const double *x, const double *y,
                             const double *z) {
    for (int i = 0; i < f->n; i++) {
        double *o = slots + (size_t)i * LANES;
        const double *A = f->a[i] >= 0 ? slots + (size_t)f->a[i] * LANES : NULL;
        const double *B = f->b[i] >= 0 ? slots + (size_t)f->b[i] * LANES : NULL;
        int k;
        switch (f->op[i]) {
        case MPR_OP_CONST: case MPR_OP_VAR: for (k = 0; k < n; k++) o[k] = f->val[i]; break;
        case MPR_OP_VAR_X: memcpy(o, x, n * sizeof *o); break;
        case MPR_OP_VAR_Y: memcpy(o, y, n * sizeof *o); break;
        case MPR_OP_VAR_Z: memcpy(o, z, n * sizeof *o); break;
        case MPR_OP_NEG: for (k = 0; k < n; k++) o[k] = -A[k]; break;
        case MPR_OP_ABS: for (k = 0; k < n; k++) o[k] = fabs(A[k]); break;
        case MPR_OP_SQUARE: for (k = 0; k < n; k++) o[k] = A[k] * A[k]; break;
        case MPR_OP_SQRT: for (k = 0; k < n; k++) o[k] = sqrt(A[k]); break;
        case MPR_OP_SIN: for (k = 0; k < n; k++) o[k] = sin(A[k]); break;
        case MPR_OP_COS: for (k = 0; k < n; k++) o[k] = cos(A[k]); break;
        case MPR_OP_TAN: for (k = 0; k < n; k++) o[k] = tan(A[k]); break;
        case MPR_OP_ASIN: for (k = 0; k < n; k++) o[k] = asin(A[k]); break;
        case MPR_OP_ACOS: for (k = 0; k < n; k++) o[k] = acos(A[k]); break;
        case MPR_OP_ATAN: for (k = 0; k < n; k++) o[k] = atan(A[k]); break;
        case MPR_OP_EXP: for (k = 0; k < n; k++) o[k] = exp(A[k]); break;
        case MPR_OP_LOG: for (k = 0; k < n; k++) o[k] = log(A[k]); break;
        case MPR_OP_ADD: for (k = 0; k < n; k++) o[k] = A[k] + B[k]; break;
        case MPR_OP_SUB: for (k = 0; k < n; k++) o[k] = A[k] - B[k]; break;
        case MPR_OP_MUL: for (k = 0; k < n; k++) o[k] = A[k] * B[k]; break;
        case MPR_OP_DIV: for (k = 0; k < n; k++) o[k] = A[k] / B[k]; break;
        case MPR_OP_MIN: for (k = 0; k < n; k++) o[k] = fmin(A[k], B[k]); break;
        case MPR_OP_MAX: for (k = 0; k < n; k++) o[k] = fmax(A[k], B[k]); break;
        case MPR_OP_ATAN2: for (k = 0; k < n; k++) o[k] = atan2(A[k], B[k]); break;
        case MPR_OP_POW: for (k = 0; k < n; k++) o[k] = pow(A[k], B[k]); break;
        case MPR_OP_MOD: for (k = 0; k < n; k++) o[k] = dmod(A[k], B[k]); break;
        case MPR_OP_FLOOR: for (k = 0; k < n; k++) o[k] = floor(A[k]); break;
        case MPR_OP_CEIL: for (k = 0; k < n; k++) o[k] = ceil(A[k]); break;
        case MPR_OP_ROUND: for (k = 0; k < n; k++) o[k] = round(A[k]); break;
        case MPR_OP_NOT: for (k = 0; k < n; k++) o[k] = A[k] == 0 ? 1 : 0; break;
        case MPR_OP_COMPARE: for (k = 0; k < n; k++) o[k] = A[k] < B[k] ? -1 : A[k] > B[k] ? 1 : 0; break;
        case MPR_OP_AND: for (k = 0; k < n; k++) o[k] = A[k] == 0 ? A[k] : B[k]; break;
        case MPR_OP_OR: for (k = 0; k < n; k++) o[k] = A[k] != 0 ? A[k] : B[k]; break;
        case MPR_OP_NANFILL: for (k = 0; k < n; k++) o[k] = A[k] != A[k] ? B[k] : A[k]; break;
        case MPR_OP_NTH_ROOT: for (k = 0; k < n; k++) o[k] = droot(A[k], B[k]); break;
        default:
            /* An op of the table this independent reference does not
             * know: no reference, rather than a wrong one. */
            fprintf(stderr, "trade: no double reference for opcode %d (%s): add it to fl_eval\n", f->op[i],
                    mpr_op_name(f->op[i]) ? mpr_op_name(f->op[i]) : "?");
            exit(1);
        }
    }
    return slots + (size_t)(f->n - 1) * LANES;
}

/* ---- the reference, threaded over image rows ----------------------- */

typedef struct {
    const flat *f;
    const mpr_view *v;
    int dim;
    uint16_t *out;          /* 2D: 1 = filled; 3D: depth */
    int next_row;
    pthread_mutex_t lock;
} ref_job;

static void *ref_worker(void *arg) {
    ref_job *j = arg;
    const mpr_view *v = j->v;
    double *slots = malloc((size_t)j->f->n * LANES * sizeof *slots);
    double xs[LANES], ys[LANES], zs[LANES];
    if (!slots) return NULL;
    for (;;) {
        pthread_mutex_lock(&j->lock);
        int row = j->next_row++;
        pthread_mutex_unlock(&j->lock);
        if (row >= (int)v->height) break;
        uint32_t jy = v->height - 1 - (uint32_t)row;
        /* Sample points in double, never rounded to float: the library's
         * rule (mpr_view_sample_d). */
        if (j->dim == 2) {
            for (uint32_t i0 = 0; i0 < v->width; i0 += LANES) {
                int n = (int)(v->width - i0 < LANES ? v->width - i0 : LANES);
                for (int k = 0; k < n; k++) {
                    double p[3];
                    mpr_view_sample_d(v, 2, i0 + (uint32_t)k, jy, 0, p);
                    xs[k] = p[0]; ys[k] = p[1]; zs[k] = p[2];
                }
                const double *r = fl_eval(j->f, slots, n, xs, ys, zs);
                for (int k = 0; k < n; k++) j->out[(size_t)row * v->width + i0 + k] = r[k] < 0.0;
            }
        } else {
            for (uint32_t i = 0; i < v->width; i++) {
                uint16_t depth = 0;
                for (int k1 = (int)v->depth - 1; k1 >= 0 && !depth; k1 -= LANES) {
                    int n = k1 + 1 < LANES ? k1 + 1 : LANES;
                    for (int k = 0; k < n; k++) {
                        double p[3];
                        mpr_view_sample_d(v, 3, i, jy, (uint32_t)(k1 - k), p);
                        xs[k] = p[0]; ys[k] = p[1]; zs[k] = p[2];
                    }
                    const double *r = fl_eval(j->f, slots, n, xs, ys, zs);
                    for (int k = 0; k < n; k++)
                        if (r[k] < 0.0) { depth = (uint16_t)(k1 - k + 1); break; }
                }
                j->out[(size_t)row * v->width + i] = depth;
            }
        }
    }
    free(slots);
    return NULL;
}

static void reference(const flat *f, const mpr_view *v, int dim, unsigned threads, uint16_t *out) {
    ref_job j = {f, v, dim, out, 0, PTHREAD_MUTEX_INITIALIZER};
    if (threads == 0) threads = (unsigned)sysconf(_SC_NPROCESSORS_ONLN);
    if (threads < 1) threads = 1;
    pthread_t *th = malloc(threads * sizeof *th);
    for (unsigned t = 0; t < threads; t++) pthread_create(&th[t], NULL, ref_worker, &j);
    for (unsigned t = 0; t < threads; t++) pthread_join(th[t], NULL);
    free(th);
}

/* ---- renders ------------------------------------------------------- */


/* Renders once into img (mask or depth); returns the status. */
static mpr_status render(mpr_backend *be, const mpr_tape *tape, const mpr_view *v, int dim,
                         const mpr_render_params *p, mpr_image *img) {
    return dim == 2 ? mpr_render_2d(be, tape, v, p, img) : mpr_render_3d(be, tape, v, p, img, NULL, NULL);
}

/* Pixels (mask / depth) where two images of one view differ. */
static long count_vs(const mpr_image *a, const mpr_image *b, const mpr_view *v, int dim) {
    long n = 0;
    const size_t ps = dim == 2 ? 1 : 2;
    for (uint32_t r = 0; r < v->height; r++)
        for (uint32_t i = 0; i < v->width; i++)
            n += memcmp((const uint8_t *)a->data + r * a->stride + i * ps,
                        (const uint8_t *)b->data + r * b->stride + i * ps, ps) != 0;
    return n;
}

static long count_diff(const mpr_image *img, const mpr_view *v, int dim, const uint16_t *ref, long *far) {
    long n = 0;
    *far = 0;
    for (uint32_t r = 0; r < v->height; r++)
        for (uint32_t i = 0; i < v->width; i++) {
            uint16_t got = dim == 2 ? (((const uint8_t *)img->data)[r * img->stride + i] == 255)
                                    : ((const uint16_t *)((const uint8_t *)img->data + r * img->stride))[i];
            uint16_t want = ref[(size_t)r * v->width + i];
            if (got != want) {
                n++;
                if (dim == 3 && abs((int)got - (int)want) > 1) (*far)++;
            }
        }
    return n;
}

int main(int argc, char **argv) {
    int runs = 5, opt;
    double brute_max = 3e7;        /* skip the library's brute force above this many samples */
    unsigned threads = 0;
    double persp = -1, offset = 0;
    const char *cache = NULL, *bname = "cpu";
    int ref_only = 0;
    while ((opt = getopt(argc, argv, "B:r:t:p:b:o:R:N")) != -1) {
        if (opt == 'B') bname = optarg;
        else if (opt == 'o') offset = atof(optarg);
        else if (opt == 'R') cache = optarg;
        else if (opt == 'N') ref_only = 1;
        else if (opt == 'r') runs = atoi(optarg);
        else if (opt == 'b') brute_max = atof(optarg);
        else if (opt == 't') threads = (unsigned)atoi(optarg);
        else if (opt == 'p') persp = atof(optarg);
        else { fprintf(stderr, "usage: trade [-B BACKEND] [-r RUNS] [-t THREADS] [-p P] [-b MAX] [-o OFFSET] [-R CACHE] [-N] MODEL {2|3} SIZE\n"); return 2; }
    }
    if (argc - optind != 3) { fprintf(stderr, "usage: trade [-B BACKEND] [-r RUNS] [-t THREADS] [-p P] [-b MAX] [-o OFFSET] [-R CACHE] [-N] MODEL {2|3} SIZE\n"); return 2; }
    const char *path = argv[optind];
    int dim = atoi(argv[optind + 1]);
    uint32_t size = (uint32_t)atoi(argv[optind + 2]);
    if (runs < 1) runs = 1;
    if (persp < 0) persp = dim == 3 ? 0.3 : 0.0;

    mpr_tree *tree = NULL;
    if (mpr_tree_load(path, MPR_FORMAT_AUTO, 0, &tree) != MPR_OK) { fprintf(stderr, "%s\n", mpr_errmsg()); return 1; }
    flat f;
    if (fl_build(&f, tree) < 1) { fprintf(stderr, "out of memory\n"); return 1; }
    if (offset != 0) {       /* the model and the bounds moved by (offset, offset, offset in 3D) */
        mpr_tree *moved = translate(&f, offset, offset, dim == 3 ? offset : 0);
        if (!moved) { fprintf(stderr, "out of memory\n"); return 1; }
        mpr_tree_unref(tree);
        tree = moved;
        fl_free(&f);
        if (fl_build(&f, tree) < 1) { fprintf(stderr, "out of memory\n"); return 1; }
    }
    mpr_tape *tape = NULL;
    if (mpr_tape_compile(tree, &tape) != MPR_OK) { fprintf(stderr, "%s\n", mpr_errmsg()); return 1; }
    const char *name = strrchr(path, '/');
    name = name ? name + 1 : path;
    char model[256];
    snprintf(model, sizeof model, "%s", name);
    char *dot = strrchr(model, '.');
    if (dot) *dot = 0;
    if (offset != 0) snprintf(model + strlen(model), sizeof model - strlen(model), "@%g", offset);

    mpr_view v;
    mpr_view_init(&v, size, size, dim == 3 ? size : 0);
    if (persp > 0) mpr_view_perspective(&v, persp);
    for (int a = 0; a < 3; a++) {
        if (a == 2 && dim == 2) break;
        v.lower[a] += offset;
        v.upper[a] += offset;
    }
    if (persp > 0 && offset != 0 && dim == 3) {
        /* the same camera about the moved centre o: model point
         * o + (s - o) / w with w = 1 + p (s_z - o), i.e. q = s + o p (s_z - o) */
        double o = offset, P = persp;
        for (int r = 0; r < 3; r++) {
            v.matrix[r][2] += o * P;
            v.matrix[r][3] = -o * P * o;
        }
        v.matrix[3][3] = 1.0 - P * o;
    }
    uint16_t *ref = malloc((size_t)size * size * sizeof *ref);
    double t0 = now_ms();
    size_t npx = (size_t)size * size;
    FILE *cf = cache ? fopen(cache, "rb") : NULL;
    int cached = cf && fread(ref, sizeof *ref, npx, cf) == npx && fgetc(cf) == EOF;
    if (cf) fclose(cf);
    if (!cached) {
        reference(&f, &v, dim, threads, ref);
        if (cache && (cf = fopen(cache, "wb"))) {
            fwrite(ref, sizeof *ref, npx, cf);
            fclose(cf);
        }
    }
    double tref = now_ms() - t0;
    long filled = 0;
    for (size_t i = 0; i < (size_t)size * size; i++) filled += ref[i] != 0;
    printf("# %s %dD %u: reference %.0f ms%s (%zu clauses), %.1f%% filled, perspective %g\n", model, dim, size,
           tref, cached ? " (cached)" : "", mpr_tape_clause_count(tape), 100.0 * filled / ((double)size * size), persp);
    if (ref_only) return 0;

    mpr_backend *be = NULL, *cpu = NULL;
    if (mpr_backend_new(bname, 0, &be) != MPR_OK) { fprintf(stderr, "trade: backend %s: %s\n", bname, mpr_errmsg()); return 1; }
    const int on_cpu = !strcmp(bname, "cpu");
    if (!on_cpu && mpr_backend_new("cpu", 0, &cpu) != MPR_OK) { fprintf(stderr, "%s\n", mpr_errmsg()); return 1; }
    printf("# backend %s: %s\n", bname, mpr_backend_device(be));
    mpr_image img, cimg;
    if (mpr_image_alloc(&img, size, size, dim == 2 ? MPR_PIXEL_GRAY8 : MPR_PIXEL_GRAY16) != MPR_OK) return 1;
    if (mpr_image_alloc(&cimg, size, size, dim == 2 ? MPR_PIXEL_GRAY8 : MPR_PIXEL_GRAY16) != MPR_OK) return 1;
    static const struct { const char *name; mpr_precision p; int brute; } modes[] = {
        {"sound", MPR_PRECISION_SOUND, 0}, {"fast", MPR_PRECISION_FAST, 0}, {"f64", MPR_PRECISION_F64, 0},
        {"f64-brute", MPR_PRECISION_F64, 1}};
    double *ms = malloc((size_t)runs * sizeof *ms);
    uint8_t *sound_img = NULL;
    enum { NM = sizeof modes / sizeof *modes };
    mpr_render_params pm[NM];
    mpr_stats stm[NM];
    mpr_status stat[NM];
    long ndm[NM], farm[NM], vsm[NM], vcm[NM];
    double *times = malloc((size_t)NM * (size_t)runs * sizeof *times);
    int skipped[NM];
    /* 1. one frame per mode, with statistics: the pixel counts */
    for (size_t m = 0; m < NM; m++) {
        mpr_render_params *p = &pm[m];
        mpr_render_params_init(p);
        p->threads = threads;
        p->precision = modes[m].p;
        p->brute = modes[m].brute;
        memset(&stm[m], 0, sizeof stm[m]);
        p->stats = &stm[m];
        double samples = (double)size * size * (dim == 3 ? size : 1);
        skipped[m] = modes[m].brute && samples > brute_max;
        ndm[m] = farm[m] = vsm[m] = vcm[m] = 0;
        stat[m] = MPR_OK;
        if (skipped[m]) continue;
        double tw = now_ms();
        stat[m] = render(be, tape, &v, dim, p, &img);
        times[m * (size_t)runs] = now_ms() - tw;       /* brute force: this one frame */
        p->stats = NULL;
        if (stat[m] != MPR_OK) {
            fprintf(stderr, "trade: %s %s: %s\n", bname, modes[m].name, mpr_backend_errmsg(be));
            continue;
        }
        ndm[m] = count_diff(&img, &v, dim, ref, &farm[m]);
        vcm[m] = -1;            /* printed as '-' */
        if (cpu && !modes[m].brute) {
            /* the CPU backend's image in the same mode */
            mpr_render_params cp = *p;
            cp.stats = NULL;
            if (render(cpu, tape, &v, dim, &cp, &cimg) == MPR_OK) vcm[m] = count_vs(&img, &cimg, &v, dim);
        }
        /* pixels that differ from the sound image (the first mode) */
        size_t bytes = img.stride * img.height;
        if (m == 0) { sound_img = malloc(bytes); if (sound_img) memcpy(sound_img, img.data, bytes); }
        else if (sound_img) {
            size_t ps = dim == 2 ? 1 : 2;
            for (size_t q = 0; q < bytes; q += ps) vsm[m] += memcmp((uint8_t *)img.data + q, sound_img + q, ps) != 0;
        }
    }
    /* 2. timed frames, the modes interleaved round by round so that a
     *    change of machine load hits them alike */
    for (int r = 0; r < runs; r++)
        for (size_t m = 0; m < NM; m++) {
            if (skipped[m] || stat[m] != MPR_OK || modes[m].brute) continue;
            double a = now_ms();
            render(be, tape, &v, dim, &pm[m], &img);
            times[m * (size_t)runs + (size_t)r] = now_ms() - a;
        }
    /* 3. report */
    for (size_t m = 0; m < NM; m++) {
        if (skipped[m] || stat[m] != MPR_OK) {
            printf("%s %d %u %s %s - - - - - - - - - - - - - - -\n", model, dim, size, modes[m].name,
                   skipped[m] ? "SKIPPED" : mpr_status_name(stat[m]));
            continue;
        }
        int nr = modes[m].brute ? 1 : runs;
        memcpy(ms, times + m * (size_t)runs, (size_t)nr * sizeof *ms);
        qsort(ms, (size_t)nr, sizeof *ms, cmp_double);
        double med = nr % 2 ? ms[nr / 2] : 0.5 * (ms[nr / 2 - 1] + ms[nr / 2]);
        const mpr_stats *st = &stm[m];
        printf("%s %d %u %s OK %.2f %.2f %ld %ld", model, dim, size, modes[m].name, med, ms[0], ndm[m], farm[m]);
        for (int l = 0; l < 4; l++) printf(" %llu", l < (int)st->levels ? (unsigned long long)st->tiles[l] : 0ULL);
        for (int l = 0; l < 4; l++)
            printf(" %.1f", l < (int)st->levels && st->tiles[l] ? st->tape_sum[l] / (double)st->tiles[l] : 0.0);
        printf(" %llu %.1f %ld ", (unsigned long long)st->points,
               st->points ? st->point_clauses / (double)st->points : 0.0, vsm[m]);
        if (vcm[m] >= 0) printf("%ld\n", vcm[m]);
        else printf("-\n");
        fflush(stdout);
    }
    free(times);
    free(ms);
    free(sound_img);
    free(ref);
    mpr_image_release(&img);
    mpr_image_release(&cimg);
    mpr_backend_free(be);
    mpr_backend_free(cpu);
    mpr_tape_free(tape);
    mpr_tree_unref(tree);
    return 0;
}
