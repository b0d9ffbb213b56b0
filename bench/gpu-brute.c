/*
 * gpu-brute - the compiled brute force on a CUDA GPU: each model's tape as
 * straight-line CUDA (libmpr/core/codegen.h), compiled by NVRTC
 * (cuda/cuda-jit.h), one thread per pixel in 128-thread blocks; in 3D a
 * thread per pixel marches its column from the nearest voxel down to the
 * first filled one. The baseline every GPU renderer is judged against
 * (bench/RESULTS.md), run beside libmpr's CUDA backend in one process.
 *
 *   gpu-brute [options] {-2 MODEL | -3 MODEL}...
 *     -2 / -3 MODEL   a model rendered as a 2D slice / a 3D depth map
 *     --s2 LIST       2D sizes (default 256,512,1024,2048,4096)
 *     --s3 LIST       3D sizes (default 256,512,1024)
 *     -p P            perspective of the benchmark camera, w = 1 + P z (3D; default 0.3)
 *     -r R            timed frames per size (default 20; median reported)
 *     --cache DIR     disk cache of compiled modules (default: a fresh
 *                     temporary folder, so the first compile is cold)
 *     --no-check      skip the comparison with the CPU backend's image
 *     --no-libmpr     skip timing libmpr's CUDA backend
 *     --compile-only  no GPU: NVRTC times of each generated variant
 *                     (brute force, interval inline and outlined, derivative,
 *                     guided point, the tiled 2D module inline and outlined)
 *                     for sm_90
 *     --emit D FILE   write the generated module (D: c, cuda, opencl; C also
 *                     gets mpr_cg_eval / mpr_cg_clauses for `mpr-bench
 *                     compiled`) of the one model and exit
 *     --csv FILE      one line per model and size
 *     --tiled DIR     also the one-level compiled hierarchy (codegen's
 *                     k_tiles* + k_guided*: compiled intervals per T-tile,
 *                     then guided point code per sample), its modules from /
 *                     into the disk cache DIR (prebuilt to save device time)
 *     --tiled-outline the same with the interval rules outlined
 *     --prebuild-leaf DIR  no GPU: compile the CUDA backend's compiled-leaf
 *                     module of each 2D model (gpu/gp-host.h
 *                     mpr__gp_leaf_source, the text an upload with tuning
 *                     jit makes) for sm_90 into the disk cache DIR, and
 *                     print NVRTC's time (a device run then finds them
 *                     there: XDG_CACHE_HOME=PARENT with DIR = PARENT/mpr;
 *                     MPR_LEAF_DUMP=D also writes each source to D, and
 *                     MPR_NVRTC_OPT=OPT adds one NVRTC option: compile-time
 *                     experiments, bench/RESULTS.md "Compiled leaves";
 *                     MPR_LEAF_SUB=N the modules of tuning leaf_sub=N)
 *     --t2 LIST / --t3 LIST  tile edges (default 8,16,32 / 8,16)
 *     --l2 P,T,... / --l3 P,T,...  also two levels: P-tiles, then T-tiles
 *                     guided by their parent's choices (k_subtiles*), then
 *                     samples guided by the T-tile's (default none)
 *
 * Per model it prints the NVRTC compile time (cold), the time to get the
 * module from the disk cache in a fresh jit (what a second process pays),
 * the first frame (module load into the context + first launch, host
 * clock) and the steady frame (CUDA events around the kernel, median of R;
 * a copy back is not included), then libmpr's CUDA backend on the same
 * scene (wall median of R synchronous renders, and its device_ms), and
 * how many pixels differ from the CPU backend (2D mask / 3D depth).
 */
#include "config.h"
#include "mpr.h"
#include "backend/backend.h"
#include "core/codegen.h"
#include "core/tape.h"
#include "cuda/cuda-jit.h"
#include "gpu/gp-host.h"

#include <cuda_runtime_api.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

static double now_ms(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec * 1e-6;
}

static int cmp_d(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

static double median(double *v, int n) {
    if (n <= 0) return 0.0;
    qsort(v, (size_t)n, sizeof *v, cmp_d);
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

#define CK(call)                                                                        \
    do {                                                                                \
        cudaError_t e_ = (call);                                                        \
        if (e_ != cudaSuccess) {                                                        \
            fprintf(stderr, "gpu-brute: %s: %s\n", #call, cudaGetErrorString(e_));      \
            exit(1);                                                                    \
        }                                                                               \
    } while (0)

typedef struct model { const char *path, *name; int is3d; } model;

typedef struct opts {
    model m[32];
    int nm;
    uint32_t s2[16], s3[16];
    int n2, n3;
    double persp;
    int runs, check, libmpr, compile_only, tiled, tiled_outline, prebuild;
    uint32_t t2[8], t3[8], p2[8], p3[8];   /* tile edges; two-level pairs P,T,P,T,... */
    int nt2, nt3, np2, np3;
    const char *cache, *tiled_cache, *emit_dialect, *emit_file, *csv, *leaf_cache;
} opts;

static int parse_sizes(const char *s, uint32_t *out) {
    int n = 0;
    while (*s && n < 16) {
        out[n++] = (uint32_t)strtoul(s, (char **)&s, 10);
        if (*s == ',') s++;
    }
    return n;
}

static const char *base_name(const char *path) {
    const char *b = strrchr(path, '/');
    static char buf[32][128];
    static int k;
    char *o = buf[k++ % 32];
    snprintf(o, 128, "%s", b ? b + 1 : path);
    char *dot = strrchr(o, '.');
    if (dot) *dot = '\0';
    return o;
}

static mpr_tape *load(const char *path) {
    mpr_tree *t = NULL;
    mpr_tape *tape = NULL;
    if (mpr_tree_load(path, MPR_FORMAT_AUTO, 0, &t) != MPR_OK || mpr_tape_compile(t, &tape) != MPR_OK) {
        fprintf(stderr, "gpu-brute: %s: %s\n", path, mpr_errmsg());
        exit(1);
    }
    mpr_tree_unref(t);
    return tape;
}

/* ---- --emit ------------------------------------------------------------ */

static int emit(const opts *o) {
    if (o->nm != 1) { fprintf(stderr, "gpu-brute: --emit takes one model\n"); return 2; }
    mpr_tape *tape = load(o->m[0].path);
    const mpr__tape *t = mpr__tape_get(tape);
    mpr__cg_options co;
    memset(&co, 0, sizeof co);
    co.sound = 1;
    co.what = MPR__CG_PT | MPR__CG_BRUTE;
    if (!strcmp(o->emit_dialect, "c")) co.dialect = MPR__CG_C;
    else if (!strcmp(o->emit_dialect, "cuda")) co.dialect = MPR__CG_CUDA;
    else if (!strcmp(o->emit_dialect, "opencl")) co.dialect = MPR__CG_OPENCL;
    else { fprintf(stderr, "gpu-brute: unknown dialect %s\n", o->emit_dialect); return 2; }
    char extra[1024];
    if (co.dialect == MPR__CG_C) {
        /* The interface of `mpr-bench compiled` (bench/mpr-bench.c). */
        snprintf(extra, sizeof extra,
                 "void mpr_cg_eval(size_t n, const float *restrict xs, const float *restrict ys,\n"
                 "                 const float *restrict zs, float *restrict out);\n"
                 "void mpr_cg_eval(size_t n, const float *restrict xs, const float *restrict ys,\n"
                 "                 const float *restrict zs, float *restrict out) {\n"
                 "    for (size_t i = 0; i < n; i++) out[i] = mpr__cg_pt(xs[i], ys[i], zs[i]);\n"
                 "}\n"
                 "const unsigned long mpr_cg_clauses = %uul;\n", t->n_clauses);
        co.extra = extra;
        co.what = MPR__CG_PT;
    }
    mpr__cg_text txt;
    if (mpr__cg_generate(t, &co, &txt) != MPR_OK) { fprintf(stderr, "gpu-brute: %s\n", mpr_errmsg()); return 1; }
    FILE *f = fopen(o->emit_file, "w");
    if (!f || fwrite(txt.s, 1, txt.len, f) != txt.len || fclose(f) != 0) {
        fprintf(stderr, "gpu-brute: cannot write %s\n", o->emit_file);
        return 1;
    }
    printf("%s: %u clauses, %zu bytes of %s -> %s\n", o->m[0].path, t->n_clauses, txt.len, o->emit_dialect,
           o->emit_file);
    mpr__cg_text_free(&txt);
    mpr_tape_free(tape);
    return 0;
}

/* ---- --compile-only --------------------------------------------------------- */

typedef struct variant { const char *name; unsigned what, outline; } variant;

static const variant variants[] = {
    {"brute 2D (pt)", MPR__CG_PT | MPR__CG_BRUTE2D, 0},
    {"iv inline", MPR__CG_IV | MPR__CG_KERNELS, 0},
    {"iv outlined", MPR__CG_IV | MPR__CG_KERNELS, MPR__CG_IV},
    {"dv", MPR__CG_DV | MPR__CG_KERNELS, 0},
    {"pt_g", MPR__CG_PT | MPR__CG_GUIDED | MPR__CG_KERNELS, 0},
    {"tiled 2D", MPR__CG_PT | MPR__CG_IV | MPR__CG_GUIDED | MPR__CG_TILED2D, 0},
    {"tiled 2D outl.", MPR__CG_PT | MPR__CG_IV | MPR__CG_GUIDED | MPR__CG_TILED2D, MPR__CG_IV},
};

static int compile_only(const opts *o) {
    mpr__cuda_jit_config cfg;
    memset(&cfg, 0, sizeof cfg);
    cfg.arch = 90;
    cfg.cache_dir = "";
    mpr__cuda_jit *j = NULL;
    if (mpr__cuda_jit_new(&cfg, &j) != MPR_OK) { fprintf(stderr, "gpu-brute: %s\n", mpr_errmsg()); return 1; }
    int ver = 0;
    if (!mpr__cuda_jit_available(j, &ver)) { fprintf(stderr, "gpu-brute: no NVRTC\n"); return 1; }
    printf("NVRTC %d.%d, sm_90, no disk cache; ms of nvrtcCompileProgram (cubin bytes)\n", ver / 1000,
           (ver % 1000) / 10);
    printf("%-14s %7s", "model", "clauses");
    for (size_t v = 0; v < sizeof variants / sizeof variants[0]; v++) printf(" | %20s", variants[v].name);
    printf("\n");
    for (int i = 0; i < o->nm; i++) {
        mpr_tape *tape = load(o->m[i].path);
        const mpr__tape *t = mpr__tape_get(tape);
        printf("%-14s %7u", o->m[i].name, t->n_clauses);
        fflush(stdout);
        for (size_t v = 0; v < sizeof variants / sizeof variants[0]; v++) {
            mpr__cg_options co;
            memset(&co, 0, sizeof co);
            co.dialect = MPR__CG_CUDA;
            co.sound = 1;
            co.what = variants[v].what;
            co.outline = variants[v].outline;
            mpr__cuda_jit_mod *m = NULL;
            mpr_status st = mpr__cuda_jit_submit_tape(j, t, &co, &m);
            if (st == MPR_OK) st = mpr__cuda_jit_wait(m, -1);
            mpr__cuda_jit_info in;
            mpr__cuda_jit_get_info(m, &in);
            if (st == MPR_OK) printf(" | %9.0f (%8zu)", in.compile_ms, in.binary_bytes);
            else printf(" | %20s", "FAILED");
            if (st != MPR_OK) fprintf(stderr, "%s %s: %.400s\n", o->m[i].name, variants[v].name, mpr_errmsg());
            fflush(stdout);
            mpr__cuda_jit_release(m);
        }
        printf("\n");
        mpr_tape_free(tape);
    }
    mpr__cuda_jit_free(j);
    return 0;
}

/* ---- --prebuild: the brute-force modules (into --cache DIR) and the
 * tiled ones (into --tiled DIR) for sm_90, so that a device call loads
 * them from the disk cache instead of compiling ---- */

static void prebuild_one(mpr__cuda_jit *j, const char *name, const mpr__tape *t, const mpr__cg_options *co,
                         const char *what) {
    mpr__cuda_jit_mod *m = NULL;
    mpr_status st = mpr__cuda_jit_submit_tape(j, t, co, &m);
    if (st == MPR_OK) st = mpr__cuda_jit_wait(m, -1);
    mpr__cuda_jit_info in;
    memset(&in, 0, sizeof in);
    if (m) mpr__cuda_jit_get_info(m, &in);
    printf("%s %s: %s, %s %.0f ms, %zu bytes\n", name, what, st == MPR_OK ? "ok" : mpr_errmsg(),
           in.from_disk ? "cached" : "compiled", in.compile_ms, in.binary_bytes);
    fflush(stdout);
    mpr__cuda_jit_release(m);
}

static int prebuild(const opts *o) {
    if (!o->tiled && !o->cache) { fprintf(stderr, "gpu-brute: --prebuild needs --cache DIR or --tiled DIR\n"); return 2; }
    mpr__cuda_jit_config cfg;
    memset(&cfg, 0, sizeof cfg);
    cfg.arch = 90;
    cfg.cache_dir = o->tiled ? o->tiled_cache : o->cache;
    mpr__cuda_jit_config bcfg = cfg;
    bcfg.cache_dir = o->cache;
    mpr__cuda_jit *j = NULL, *jb = NULL;
    if (mpr__cuda_jit_new(&cfg, &j) != MPR_OK || !mpr__cuda_jit_available(j, NULL) ||
        (o->cache && mpr__cuda_jit_new(&bcfg, &jb) != MPR_OK)) {
        fprintf(stderr, "gpu-brute: no NVRTC\n");
        mpr__cuda_jit_free(j);
        return 1;
    }
    for (int i = 0; i < o->nm; i++) {
        mpr_tape *tape = load(o->m[i].path);
        mpr__cg_options to;
        memset(&to, 0, sizeof to);
        to.dialect = MPR__CG_CUDA;
        to.sound = 1;
        if (jb) {
            /* The brute force's text, as run_model generates it. */
            to.what = MPR__CG_PT | (o->m[i].is3d ? MPR__CG_BRUTE3D : MPR__CG_BRUTE2D);
            prebuild_one(jb, o->m[i].name, mpr__tape_get(tape), &to, "brute");
        }
        if (o->tiled) {
            to.what = MPR__CG_PT | MPR__CG_IV | MPR__CG_GUIDED | (o->m[i].is3d ? MPR__CG_TILED3D : MPR__CG_TILED2D);
            to.outline = o->tiled_outline ? MPR__CG_IV : 0;
            prebuild_one(j, o->m[i].name, mpr__tape_get(tape), &to, "tiled");
        }
        mpr_tape_free(tape);
    }
    mpr__cuda_jit_free(jb);
    mpr__cuda_jit_free(j);
    return 0;
}

/* ---- --prebuild-leaf: the CUDA backend's compiled-leaf modules ---- */

static int prebuild_leaf(const opts *o) {
    mpr__cuda_jit_config cfg;
    memset(&cfg, 0, sizeof cfg);
    cfg.arch = 90;
    cfg.cache_dir = o->leaf_cache;
    /* MPR_NVRTC_OPT: one extra NVRTC option (compile-time experiments) */
    const char *xo = getenv("MPR_NVRTC_OPT");
    if (xo && *xo) { cfg.options = &xo; cfg.n_options = 1; }
    mpr__cuda_jit *j = NULL;
    if (mpr__cuda_jit_new(&cfg, &j) != MPR_OK || !mpr__cuda_jit_available(j, NULL)) {
        fprintf(stderr, "gpu-brute: no NVRTC\n");
        mpr__cuda_jit_free(j);
        return 1;
    }
    int bad = 0;
    for (int i = 0; i < o->nm; i++) {
        if (o->m[i].is3d) continue;
        mpr_tape *tape = load(o->m[i].path);
        char *src = NULL;
        size_t len = 0;
        mpr__cuda_jit_mod *m = NULL;
        /* MPR_LEAF_SUB: the tuning leaf_sub the modules are for (default 0) */
        const char *ls = getenv("MPR_LEAF_SUB");
        mpr_status st = mpr__gp_leaf_source(tape, -1, ls && *ls ? atoi(ls) : 0, mpr__cuda_leaf_text, &src, &len);
        if (st == MPR_OK) st = mpr__cuda_jit_submit(j, src, len, &m);
        if (st == MPR_OK) st = mpr__cuda_jit_wait(m, -1);
        mpr__cuda_jit_info in;
        memset(&in, 0, sizeof in);
        if (m) mpr__cuda_jit_get_info(m, &in);
        const char *dump = getenv("MPR_LEAF_DUMP");      /* (a folder: each model's source, for nvcc experiments) */
        if (dump && src) {
            char fn[1024];
            snprintf(fn, sizeof fn, "%s/%s-leaf.cu", dump, o->m[i].name);
            FILE *fp = fopen(fn, "w");
            if (fp) { fwrite(src, 1, len, fp); fclose(fp); }
        }
        printf("%s leaf: %s, %s %.0f ms, source %zu bytes, binary %zu bytes\n", o->m[i].name,
               st == MPR_OK ? "ok" : mpr_errmsg(), in.from_disk ? "cached" : "compiled", in.compile_ms, len,
               in.binary_bytes);
        if (st != MPR_OK && m) fprintf(stderr, "%.2000s\n", mpr__cuda_jit_log(m));
        fflush(stdout);
        bad |= st != MPR_OK;
        mpr__cuda_jit_release(m);
        free(src);
        mpr_tape_free(tape);
    }
    mpr__cuda_jit_free(j);
    return bad;
}

/* ---- the brute force on the GPU ------------------------------------------------ */

static size_t count_diff(const mpr_image *ref, const void *dev, uint32_t w, uint32_t h, int is3d) {
    size_t d = 0;
    for (uint32_t r = 0; r < h; r++) {
        const uint8_t *row = (const uint8_t *)ref->data + r * ref->stride;
        for (uint32_t i = 0; i < w; i++) {
            if (is3d) d += ((const uint16_t *)row)[i] != ((const uint16_t *)dev)[(size_t)r * w + i];
            else d += row[i] != ((const uint8_t *)dev)[(size_t)r * w + i];
        }
    }
    return d;
}

/* The one-level compiled hierarchy at one size, for each tile edge:
 * level-1 and total times (CUDA events, medians) and pixels that differ
 * from the brute force's image `ref`. */
/* Two levels, for each pair (P, T). */
static void run_tiled2(const opts *o, const model *md, mpr__cuda_jit_mod *mt, uint32_t words, const mpr__xform *xf,
                       uint32_t n, const void *ref, FILE *csv) {
    const uint32_t *ps = md->is3d ? o->p3 : o->p2;
    int nps = md->is3d ? o->np3 : o->np2;
    cudaKernel_t kt = NULL, ks = NULL, kg = NULL;
    if (!nps) return;
    if (mpr__cuda_jit_kernel(mt, md->is3d ? "mpr__cg_k_tiles3d" : "mpr__cg_k_tiles2d", &kt) != MPR_OK ||
        mpr__cuda_jit_kernel(mt, md->is3d ? "mpr__cg_k_subtiles3d" : "mpr__cg_k_subtiles2d", &ks) != MPR_OK ||
        mpr__cuda_jit_kernel(mt, md->is3d ? "mpr__cg_k_guided3d" : "mpr__cg_k_guided2d", &kg) != MPR_OK) {
        fprintf(stderr, "gpu-brute: two levels: %s\n", mpr_errmsg());
        return;
    }
    for (int q = 0; q + 1 < nps; q += 2) {
        uint32_t P = ps[q], T = ps[q + 1], w = n, h = n, d = n;
        if (!T || !P || P % T) continue;
        uint32_t pw = (n + P - 1) / P, tw = (n + T - 1) / T;
        uint32_t np = pw * pw * (md->is3d ? pw : 1), nt = tw * tw * (md->is3d ? tw : 1);
        size_t wb = 4u * (words ? words : 1);
        void *piv = NULL, *pch = NULL, *iv = NULL, *ch = NULL, *img = NULL;
        if (cudaMalloc(&piv, (size_t)np * 8) != cudaSuccess || cudaMalloc(&pch, (size_t)np * wb) != cudaSuccess ||
            cudaMalloc(&iv, (size_t)nt * 8) != cudaSuccess || cudaMalloc(&ch, (size_t)nt * wb) != cudaSuccess ||
            cudaMalloc(&img, (size_t)n * n * (md->is3d ? 2 : 1)) != cudaSuccess) {
            cudaFree(piv); cudaFree(pch); cudaFree(iv); cudaFree(ch); cudaFree(img); cudaGetLastError();
            printf("%-13s %s %5u | two levels %u,%u: no memory\n", md->name, md->is3d ? "3d" : "2d", n, P, T);
            continue;
        }
        mpr__xform x = *xf;
        void *at2[] = {&x, &w, &h, &P, &piv, &pch};
        void *as2[] = {&x, &w, &h, &P, &T, &piv, &pch, &iv, &ch};
        void *ag2[] = {&x, &w, &h, &T, &iv, &ch, &img};
        void *at3[] = {&x, &w, &h, &d, &P, &piv, &pch};
        void *as3[] = {&x, &w, &h, &d, &P, &T, &piv, &pch, &iv, &ch};
        void *ag3[] = {&x, &w, &h, &d, &T, &iv, &ch, &img};
        dim3 block = {128, 1, 1}, g1 = {(np + 127) / 128, 1, 1}, g2 = {(nt + 127) / 128, 1, 1};
        dim3 g3 = {(unsigned)(((size_t)n * n + 127) / 128), 1, 1};
        cudaEvent_t e[4];
        for (int i = 0; i < 4; i++) CK(cudaEventCreate(&e[i]));
        double *l1 = calloc((size_t)o->runs + 1, sizeof *l1), *l2 = calloc((size_t)o->runs + 1, sizeof *l2);
        double *tot = calloc((size_t)o->runs + 1, sizeof *tot);
        for (int r = 0; r <= o->runs; r++) {
            CK(cudaEventRecord(e[0], 0));
            CK(cudaLaunchKernel((const void *)kt, g1, block, md->is3d ? at3 : at2, 0, 0));
            CK(cudaEventRecord(e[1], 0));
            CK(cudaLaunchKernel((const void *)ks, g2, block, md->is3d ? as3 : as2, 0, 0));
            CK(cudaEventRecord(e[2], 0));
            CK(cudaLaunchKernel((const void *)kg, g3, block, md->is3d ? ag3 : ag2, 0, 0));
            CK(cudaEventRecord(e[3], 0));
            CK(cudaEventSynchronize(e[3]));
            float a = 0, b = 0, c = 0;
            CK(cudaEventElapsedTime(&a, e[0], e[1]));
            CK(cudaEventElapsedTime(&b, e[1], e[2]));
            CK(cudaEventElapsedTime(&c, e[0], e[3]));
            if (r) { l1[r - 1] = a; l2[r - 1] = b; tot[r - 1] = c; }
        }
        size_t bytes = (size_t)n * n * (md->is3d ? 2 : 1), diff = (size_t)-1;
        void *h2 = malloc(bytes);
        if (h2 && cudaMemcpy(h2, img, bytes, cudaMemcpyDeviceToHost) == cudaSuccess) {
            diff = 0;
            for (size_t i = 0; i < bytes; i++) diff += ((const uint8_t *)h2)[i] != ((const uint8_t *)ref)[i];
        }
        double a = median(l1, o->runs), b = median(l2, o->runs), c = median(tot, o->runs);
        printf("%-13s %s %5u | two levels %u -> %u: level 1 %8.3f ms, level 2 %8.3f ms, total %8.3f ms"
               " | vs brute: %zu bytes differ\n", md->name, md->is3d ? "3d" : "2d", n, P, T, a, b, c, diff);
        fflush(stdout);
        if (csv) {
            fprintf(csv, "%s,%s,%u,two-levels,%u,%u,%.4f,%.4f,%.4f,%zu\n", md->name, md->is3d ? "3d" : "2d", n, P, T,
                    a, b, c, diff);
            fflush(csv);
        }
        free(h2); free(l1); free(l2); free(tot);
        for (int i = 0; i < 4; i++) cudaEventDestroy(e[i]);
        cudaFree(piv); cudaFree(pch); cudaFree(iv); cudaFree(ch); cudaFree(img);
    }
}

static void run_tiled(const opts *o, const model *md, mpr__cuda_jit_mod *mt, uint32_t words, const mpr__xform *xf,
                      uint32_t n, const void *ref, FILE *csv) {
    const uint32_t *ts = md->is3d ? o->t3 : o->t2;
    int nts = md->is3d ? o->nt3 : o->nt2;
    cudaKernel_t kt = NULL, kg = NULL;
    if (mpr__cuda_jit_kernel(mt, md->is3d ? "mpr__cg_k_tiles3d" : "mpr__cg_k_tiles2d", &kt) != MPR_OK ||
        mpr__cuda_jit_kernel(mt, md->is3d ? "mpr__cg_k_guided3d" : "mpr__cg_k_guided2d", &kg) != MPR_OK) {
        fprintf(stderr, "gpu-brute: tiled: %s\n", mpr_errmsg());
        return;
    }
    for (int q = 0; q < nts; q++) {
        uint32_t T = ts[q], w = n, h = n, d = n;
        uint32_t tw = (n + T - 1) / T, nt = tw * tw * (md->is3d ? tw : 1);
        void *iv = NULL, *ch = NULL, *img = NULL;
        if (cudaMalloc(&iv, (size_t)nt * 8) != cudaSuccess ||
            cudaMalloc(&ch, (size_t)nt * 4 * (words ? words : 1)) != cudaSuccess ||
            cudaMalloc(&img, (size_t)n * n * (md->is3d ? 2 : 1)) != cudaSuccess) {
            cudaFree(iv); cudaFree(ch); cudaFree(img); cudaGetLastError();
            printf("%-13s %s %5u | tiled T=%u: no memory for %u tiles\n", md->name, md->is3d ? "3d" : "2d", n, T, nt);
            continue;
        }
        mpr__xform x = *xf;
        void *at2[] = {&x, &w, &h, &T, &iv, &ch};
        void *ag2[] = {&x, &w, &h, &T, &iv, &ch, &img};
        void *at3[] = {&x, &w, &h, &d, &T, &iv, &ch};
        void *ag3[] = {&x, &w, &h, &d, &T, &iv, &ch, &img};
        dim3 block = {128, 1, 1}, gt = {(nt + 127) / 128, 1, 1}, gp = {(unsigned)(((size_t)n * n + 127) / 128), 1, 1};
        cudaEvent_t e0, e1, e2;
        CK(cudaEventCreate(&e0)); CK(cudaEventCreate(&e1)); CK(cudaEventCreate(&e2));
        double *l1 = calloc((size_t)o->runs + 1, sizeof *l1), *tot = calloc((size_t)o->runs + 1, sizeof *tot);
        for (int r = 0; r <= o->runs; r++) {      /* run 0 warms up */
            CK(cudaEventRecord(e0, 0));
            CK(cudaLaunchKernel((const void *)kt, gt, block, md->is3d ? at3 : at2, 0, 0));
            CK(cudaEventRecord(e1, 0));
            CK(cudaLaunchKernel((const void *)kg, gp, block, md->is3d ? ag3 : ag2, 0, 0));
            CK(cudaEventRecord(e2, 0));
            CK(cudaEventSynchronize(e2));
            float a = 0, b = 0;
            CK(cudaEventElapsedTime(&a, e0, e1));
            CK(cudaEventElapsedTime(&b, e0, e2));
            if (r) { l1[r - 1] = a; tot[r - 1] = b; }
        }
        size_t bytes = (size_t)n * n * (md->is3d ? 2 : 1);
        void *h2 = malloc(bytes);
        size_t diff = (size_t)-1;
        if (h2 && cudaMemcpy(h2, img, bytes, cudaMemcpyDeviceToHost) == cudaSuccess) {
            diff = 0;
            for (size_t i = 0; i < bytes; i++) diff += ((const uint8_t *)h2)[i] != ((const uint8_t *)ref)[i];
        }
        /* Decided tiles. */
        float *hiv = malloc((size_t)nt * 8);
        uint32_t dec = 0;
        if (hiv && cudaMemcpy(hiv, iv, (size_t)nt * 8, cudaMemcpyDeviceToHost) == cudaSuccess)
            for (uint32_t t = 0; t < nt; t++) dec += hiv[2 * t + 1] < 0.0f || hiv[2 * t] >= 0.0f;
        double ml1 = median(l1, o->runs), mtot = median(tot, o->runs);
        printf("%-13s %s %5u | tiled%s T=%-3u %7u tiles (%5.1f %% decided): level 1 %8.3f ms, total %8.3f ms"
               " | vs brute: %zu bytes differ\n", md->name, md->is3d ? "3d" : "2d", n, o->tiled_outline ? "(o)" : "",
               T, nt, 100.0 * dec / nt, ml1, mtot, diff);
        fflush(stdout);
        if (csv) {
            fprintf(csv, "%s,%s,%u,tiled%s,%u,%u,%.4f,%.4f,%zu\n", md->name, md->is3d ? "3d" : "2d", n,
                    o->tiled_outline ? "-outline" : "", T, nt, ml1, mtot, diff);
            fflush(csv);
        }
        free(hiv); free(h2); free(l1); free(tot);
        cudaEventDestroy(e0); cudaEventDestroy(e1); cudaEventDestroy(e2);
        cudaFree(iv); cudaFree(ch); cudaFree(img);
    }
}

static void run_model(const opts *o, const model *md, FILE *csv) {
    mpr_tape *tape = load(md->path);
    const mpr__tape *t = mpr__tape_get(tape);
    /* The tiled module compiles in the background (or comes from its
     * cache) while the brute force runs. */
    mpr__cuda_jit *jt = NULL;
    mpr__cuda_jit_mod *mt = NULL;
    double tiled_submit = now_ms();
    if (o->tiled) {
        mpr__cuda_jit_config tc;
        memset(&tc, 0, sizeof tc);
        tc.cache_dir = o->tiled_cache;
        mpr__cg_options to;
        memset(&to, 0, sizeof to);
        to.dialect = MPR__CG_CUDA;
        to.sound = 1;
        to.what = MPR__CG_PT | MPR__CG_IV | MPR__CG_GUIDED | (md->is3d ? MPR__CG_TILED3D : MPR__CG_TILED2D);
        to.outline = o->tiled_outline ? MPR__CG_IV : 0;
        if (mpr__cuda_jit_new(&tc, &jt) != MPR_OK || mpr__cuda_jit_submit_tape(jt, t, &to, &mt) != MPR_OK) {
            fprintf(stderr, "gpu-brute: tiled %s: %s\n", md->name, mpr_errmsg());
            mt = NULL;
        }
    }
    mpr__cg_options co;
    memset(&co, 0, sizeof co);
    co.dialect = MPR__CG_CUDA;
    co.sound = 1;
    co.what = MPR__CG_PT | (md->is3d ? MPR__CG_BRUTE3D : MPR__CG_BRUTE2D);
    mpr__cg_text txt;
    if (mpr__cg_generate(t, &co, &txt) != MPR_OK) { fprintf(stderr, "gpu-brute: %s\n", mpr_errmsg()); exit(1); }

    /* Cold compile, in a jit of its own, then the disk cache in a fresh one. */
    mpr__cuda_jit_config cfg;
    memset(&cfg, 0, sizeof cfg);
    cfg.cache_dir = o->cache;
    mpr__cuda_jit *j = NULL, *j2 = NULL;
    mpr__cuda_jit_mod *m = NULL, *m2 = NULL;
    if (mpr__cuda_jit_new(&cfg, &j) != MPR_OK || mpr__cuda_jit_submit(j, txt.s, txt.len, &m) != MPR_OK ||
        mpr__cuda_jit_wait(m, -1) != MPR_OK) {
        fprintf(stderr, "gpu-brute: %s: %s\n", md->name, mpr_errmsg());
        exit(1);
    }
    mpr__cuda_jit_info in, in2;
    mpr__cuda_jit_get_info(m, &in);
    double t0 = now_ms();
    if (mpr__cuda_jit_new(&cfg, &j2) != MPR_OK || mpr__cuda_jit_submit(j2, txt.s, txt.len, &m2) != MPR_OK ||
        mpr__cuda_jit_wait(m2, -1) != MPR_OK) {
        fprintf(stderr, "gpu-brute: %s: %s\n", md->name, mpr_errmsg());
        exit(1);
    }
    double disk_ms = now_ms() - t0;
    mpr__cuda_jit_get_info(m2, &in2);
    mpr__cuda_jit_release(m2);
    mpr__cuda_jit_free(j2);
    mpr__cg_text_free(&txt);
    if (mt) {
        mpr__jit_state ts = mpr__cuda_jit_poll(mt);
        if (mpr__cuda_jit_wait(mt, -1) != MPR_OK) {
            fprintf(stderr, "gpu-brute: tiled %s: %.2000s\n", md->name, mpr_errmsg());
            mpr__cuda_jit_release(mt);
            mt = NULL;
        } else {
            mpr__cuda_jit_info ti;
            mpr__cuda_jit_get_info(mt, &ti);
            printf("%-13s tiled module%s: %s, compile %.0f ms, ready %.0f ms after submit (%s when the brute force was ready)\n",
                   md->name, o->tiled_outline ? " (outlined intervals)" : "", ti.from_disk ? "from the disk cache" : "compiled",
                   ti.compile_ms, ti.queued_ms, ts == MPR__JIT_READY ? "ready" : ts == MPR__JIT_COMPILING ? "compiling" : "queued");
        }
    }
    (void)tiled_submit;

    /* The first frame: module load into the context, kernel lookup, launch. */
    const char *kn = md->is3d ? "mpr__cg_k_brute3d" : "mpr__cg_k_brute2d";
    const uint32_t *sizes = md->is3d ? o->s3 : o->s2;
    int nsz = md->is3d ? o->n3 : o->n2;
    uint32_t nmax = 0;
    for (int s = 0; s < nsz; s++) nmax = sizes[s] > nmax ? sizes[s] : nmax;
    void *dbuf = NULL;
    CK(cudaMalloc(&dbuf, (size_t)nmax * nmax * (md->is3d ? 2 : 1)));
    void *hbuf = malloc((size_t)nmax * nmax * 2);
    cudaEvent_t e0, e1;
    CK(cudaEventCreate(&e0));
    CK(cudaEventCreate(&e1));
    mpr_backend *cpu = NULL, *gpu = NULL;
    if (o->check && mpr_backend_new("cpu", 0, &cpu) != MPR_OK) cpu = NULL;
    if (o->libmpr && mpr_backend_new("cuda", -1, &gpu) != MPR_OK) {
        fprintf(stderr, "gpu-brute: libmpr cuda backend: %s\n", mpr_errmsg());
        gpu = NULL;
    }
    for (int s = 0; s < nsz; s++) {
        uint32_t n = sizes[s];
        mpr_view v;
        mpr_view_init(&v, n, n, md->is3d ? n : 0);
        if (md->is3d) mpr_view_perspective(&v, o->persp);
        mpr__xform xf;
        mpr__xform_from_view(&v, &xf);
        uint32_t w = n, h = n, d = n;
        void *args2[] = {&xf, &w, &h, &dbuf};
        void *args3[] = {&xf, &w, &h, &d, &dbuf};
        dim3 block = {128, 1, 1}, grid = {(unsigned)(((size_t)w * h + 127) / 128), 1, 1};
        double first = now_ms();
        cudaKernel_t k = NULL;
        if (mpr__cuda_jit_kernel(m, kn, &k) != MPR_OK) { fprintf(stderr, "gpu-brute: %s\n", mpr_errmsg()); exit(1); }
        CK(cudaLaunchKernel((const void *)k, grid, block, md->is3d ? args3 : args2, 0, 0));
        CK(cudaDeviceSynchronize());
        first = now_ms() - first;
        int regs = -1;
        struct cudaFuncAttributes fa;
        if (cudaFuncGetAttributes(&fa, (const void *)k) == cudaSuccess) regs = fa.numRegs;
        double *ms = calloc((size_t)o->runs, sizeof *ms);
        for (int r = 0; r < o->runs; r++) {
            CK(cudaEventRecord(e0, 0));
            CK(cudaLaunchKernel((const void *)k, grid, block, md->is3d ? args3 : args2, 0, 0));
            CK(cudaEventRecord(e1, 0));
            CK(cudaEventSynchronize(e1));
            float f = 0;
            CK(cudaEventElapsedTime(&f, e0, e1));
            ms[r] = f;
        }
        CK(cudaGetLastError());
        double med = median(ms, o->runs), mn = ms[0];
        CK(cudaMemcpy(hbuf, dbuf, (size_t)w * h * (md->is3d ? 2 : 1), cudaMemcpyDeviceToHost));
        if (mt) run_tiled(o, md, mt, (mpr__cg_choice_count(t) + 15) / 16, &xf, n, hbuf, csv);
        if (mt) run_tiled2(o, md, mt, (mpr__cg_choice_count(t) + 15) / 16, &xf, n, hbuf, csv);
        /* libmpr's CUDA backend on the same scene. */
        double lw = -1, ld = -1, lws = -1, lds = -1, lfirst = -1;
        mpr_image img, nimg;
        memset(&img, 0, sizeof img);
        memset(&nimg, 0, sizeof nimg);
        mpr_image_alloc(&img, w, h, md->is3d ? MPR_PIXEL_GRAY16 : MPR_PIXEL_GRAY8);
        if (md->is3d) mpr_image_alloc(&nimg, w, h, MPR_PIXEL_RGB8);
        if (gpu) {
            mpr_render_params p;
            mpr_render_params_init(&p);
            mpr_stats st;
            for (int pass = 0; pass < (md->is3d ? 2 : 1); pass++) {
                mpr_image *nrm = pass ? &nimg : NULL;
                mpr_status rs = MPR_OK;
                for (int r = 0; r < 3 && rs == MPR_OK; r++) {
                    double a = now_ms();
                    rs = md->is3d ? mpr_render_3d(gpu, tape, &v, NULL, &img, nrm, NULL) : mpr_render_2d(gpu, tape, &v, NULL, &img);
                    if (r == 0 && pass == 0) lfirst = now_ms() - a;
                }
                double *wv = calloc((size_t)o->runs, sizeof *wv), *dv = calloc((size_t)o->runs, sizeof *dv);
                p.stats = &st;
                for (int r = 0; r < o->runs && rs == MPR_OK; r++) {
                    double a = now_ms();
                    rs = md->is3d ? mpr_render_3d(gpu, tape, &v, &p, &img, nrm, NULL) : mpr_render_2d(gpu, tape, &v, &p, &img);
                    wv[r] = now_ms() - a;
                    dv[r] = st.device_ms;
                }
                if (rs != MPR_OK) fprintf(stderr, "gpu-brute: libmpr %s %u: %s\n", md->name, n, mpr_backend_errmsg(gpu));
                else if (pass == 0) { lw = median(wv, o->runs); ld = median(dv, o->runs); }
                else { lws = median(wv, o->runs); lds = median(dv, o->runs); }
                free(wv); free(dv);
            }
        }
        long diff = -1;
        if (cpu) {
            mpr_status rs = md->is3d ? mpr_render_3d(cpu, tape, &v, NULL, &img, NULL, NULL) : mpr_render_2d(cpu, tape, &v, NULL, &img);
            if (rs == MPR_OK) diff = (long)count_diff(&img, hbuf, w, h, md->is3d);
        }
        mpr_image_release(&img);
        mpr_image_release(&nimg);
        printf("%-13s %s %5u | brute: compile %7.0f ms, disk %5.1f ms, first %8.3f ms, steady %8.3f ms (min %.3f, %d regs)"
               " | libmpr: first %8.3f, %8.3f wall %8.3f dev", md->name, md->is3d ? "3d" : "2d", n, in.compile_ms,
               disk_ms, first, med, mn, regs, lfirst, lw, ld);
        if (md->is3d) printf(" | +normals %8.3f wall %8.3f dev", lws, lds);
        printf(" | vs cpu: %ld px differ\n", diff);
        fflush(stdout);
        if (csv) {
            fprintf(csv, "%s,%s,%u,%u,%.1f,%.2f,%.4f,%.4f,%.4f,%d,%.4f,%.4f,%.4f,%.4f,%.4f,%ld,%d\n", md->name,
                    md->is3d ? "3d" : "2d", n, t->n_clauses, in.compile_ms, disk_ms, first, med, mn, regs, lfirst, lw,
                    ld, lws, lds, diff, in2.from_disk);
            fflush(csv);
        }
        free(ms);
    }
    mpr_backend_free(cpu);
    mpr_backend_free(gpu);
    cudaEventDestroy(e0);
    cudaEventDestroy(e1);
    cudaFree(dbuf);
    free(hbuf);
    mpr__cuda_jit_release(m);
    mpr__cuda_jit_free(j);
    mpr__cuda_jit_release(mt);
    mpr__cuda_jit_free(jt);
    mpr_tape_free(tape);
}

int main(int argc, char **argv) {
    opts o;
    memset(&o, 0, sizeof o);
    o.n2 = parse_sizes("256,512,1024,2048,4096", o.s2);
    o.n3 = parse_sizes("256,512,1024", o.s3);
    o.nt2 = parse_sizes("8,16,32", o.t2);
    o.nt3 = parse_sizes("8,16", o.t3);
    o.persp = 0.3;
    o.runs = 20;
    o.check = o.libmpr = 1;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        int more = i + 1 < argc;
        if ((!strcmp(a, "-2") || !strcmp(a, "-3")) && more && o.nm < 32) {
            o.m[o.nm].path = argv[++i];
            o.m[o.nm].name = base_name(argv[i]);
            o.m[o.nm++].is3d = a[1] == '3';
        } else if (!strcmp(a, "--s2") && more) o.n2 = parse_sizes(argv[++i], o.s2);
        else if (!strcmp(a, "--s3") && more) o.n3 = parse_sizes(argv[++i], o.s3);
        else if (!strcmp(a, "-p") && more) o.persp = atof(argv[++i]);
        else if (!strcmp(a, "-r") && more) o.runs = atoi(argv[++i]) > 0 ? atoi(argv[i]) : 1;
        else if (!strcmp(a, "--cache") && more) o.cache = argv[++i];
        else if (!strcmp(a, "--csv") && more) o.csv = argv[++i];
        else if (!strcmp(a, "--no-check")) o.check = 0;
        else if (!strcmp(a, "--no-libmpr")) o.libmpr = 0;
        else if (!strcmp(a, "--compile-only")) o.compile_only = 1;
        else if (!strcmp(a, "--tiled") && more) { o.tiled = 1; o.tiled_cache = argv[++i]; }
        else if (!strcmp(a, "--tiled-outline")) o.tiled_outline = 1;
        else if (!strcmp(a, "--t2") && more) o.nt2 = parse_sizes(argv[++i], o.t2);
        else if (!strcmp(a, "--t3") && more) o.nt3 = parse_sizes(argv[++i], o.t3);
        else if (!strcmp(a, "--l2") && more) o.np2 = parse_sizes(argv[++i], o.p2) / 2 * 2;
        else if (!strcmp(a, "--l3") && more) o.np3 = parse_sizes(argv[++i], o.p3) / 2 * 2;
        else if (!strcmp(a, "--prebuild")) o.prebuild = 1;
        else if (!strcmp(a, "--prebuild-leaf") && more) o.leaf_cache = argv[++i];
        else if (!strcmp(a, "--emit") && i + 2 < argc) { o.emit_dialect = argv[++i]; o.emit_file = argv[++i]; }
        else { fprintf(stderr, "usage: %s [options] {-2 MODEL | -3 MODEL}... (see the source)\n", argv[0]); return 2; }
    }
    if (!o.nm) { fprintf(stderr, "gpu-brute: no model\n"); return 2; }
    if (o.emit_dialect) return emit(&o);
    if (o.compile_only) return compile_only(&o);
    if (o.prebuild) return prebuild(&o);
    if (o.leaf_cache) return prebuild_leaf(&o);
    char tmpl[] = "/tmp/mpr-jit-cache-XXXXXX";
    if (!o.cache) {
        if (!mkdtemp(tmpl)) { perror("mkdtemp"); return 1; }
        o.cache = tmpl;
    }
    struct cudaDeviceProp prop;
    CK(cudaGetDeviceProperties(&prop, 0));
    printf("device: %s, sm_%d%d, %d SMs; cache %s; %d runs per size (median of CUDA-event kernel times)\n",
           prop.name, prop.major, prop.minor, prop.multiProcessorCount, o.cache, o.runs);
    FILE *csv = o.csv ? fopen(o.csv, "w") : NULL;
    if (csv)
        fprintf(csv, "model,dim,size,clauses,compile_ms,disk_ms,first_ms,brute_ms,brute_min_ms,regs,libmpr_first_ms,libmpr_wall_ms,"
                     "libmpr_dev_ms,libmpr_normals_wall_ms,libmpr_normals_dev_ms,diff_px,disk_hit\n");
    for (int i = 0; i < o.nm; i++) run_model(&o, &o.m[i], csv);
    if (csv) fclose(csv);
    return 0;
}
