/*
 * test-cuda - what is particular to the backends of the shared GPU
 * pipeline (gpu/): its tape pool (a 4 KiB pool grows and gives the right
 * images; a fixed one fails with MPR_ERR_LIMIT and a message), its
 * statistics against the CPU's, the device time, and its tuning variants
 * (gpu/README.md): larger and smaller root tiles, slot arrays in
 * device memory, other root group sizes, rebalanced tapes, no graphs, the
 * group-per-child level 1 (coop) on, off and declining, the compiled
 * leaves (jit), the sign demand on and off, and a refused tuning string. Images are judged against
 * the CPU brute force by the rule of tests/render-check.h; every op,
 * size, view, model and precision is in the rows of tests/test-backends.c.
 *
 * Built for the backend "cuda" (tests/test-cuda) and, with
 * TEST_GP_BACKEND="opencl", for "opencl" (tests/test-opencl-gp).
 *
 * No CUDA build or no device: "1..0 # SKIP". MPR_CUDA_TEST_QUICK=1 runs a
 * few small renders only; MPR_CUDA_TEST_REPEAT=S repeats test_paths'
 * frames for S seconds instead (for intermittent faults);
 * MPR_CUDA_TEST_TUNINGS="a;b" narrows either walk to those tunings;
 * MPR_CUDA_TEST_SWITCH=N runs only the tape-switching check, N frames;
 * MPR_CUDA_TEST_PARTS="stats,paths,pool,switch,device,leaf,jit3d,demand" only those parts;
 * MPR_CUDA_TEST_LIST=1 prints the tuning walk and exits.
 */
#include "mpr.h"
#include "randcsg.h"
#include "render-check.h"
#include "tap.h"

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#if defined(TEST_CUDA_RT)
#  include <cuda_runtime_api.h>
#endif
#if defined(TEST_OPENCL_RT)
#  define CL_TARGET_OPENCL_VERSION 120
#  include <CL/cl.h>
#endif

#ifdef TEST_GP_BACKEND
#  define BE TEST_GP_BACKEND
#else
#  define BE "cuda"
#endif

static mpr_backend *cpu, *gpu;

/* The CPU brute-force references, each scene's computed once: the tuning
 * variants render the same few scenes again and again. */
#define N_REFS 16
static struct ref {
    const mpr_tape *tape;
    mpr_view view;
    int dims;
    mpr_status st;
    rc_images im;
} refs[N_REFS];
static int n_refs;

static const struct ref *reference(const rc_scene *sc) {
    for (int q = 0; q < n_refs; q++)
        if (refs[q].tape == sc->tape && refs[q].dims == sc->dims && !memcmp(&refs[q].view, &sc->view, sizeof sc->view))
            return &refs[q];
    struct ref *r = &refs[n_refs < N_REFS ? n_refs++ : N_REFS - 1];
    if (r->tape) rc_release(&r->im);         /* (full: the last entry is recycled) */
    r->tape = sc->tape;
    r->view = sc->view;
    r->dims = sc->dims;
    r->st = rc_reference(cpu, sc, MPR_PRECISION_SOUND, &r->im);
    return r;
}

static void release_refs(void) {
    for (int q = 0; q < n_refs; q++) rc_release(&refs[q].im);
    n_refs = 0;
}

/* Frees a tape and forgets its references first: they are keyed by the
 * tape's address, which the next tape loaded may get (a part that freed
 * hello-world and then drew gears-2d was judged against hello-world's
 * image). */
static void tape_done(mpr_tape *t) {
    int k = 0;
    for (int q = 0; q < n_refs; q++) {
        if (refs[q].tape == t) { rc_release(&refs[q].im); continue; }
        refs[k++] = refs[q];
    }
    for (int q = k; q < n_refs; q++) memset(&refs[q], 0, sizeof refs[q]);
    n_refs = k;
    mpr_tape_free(t);
}

/* Renders sc on `be` and judges it against the CPU reference into *r. */
static void judge(rc_result *r, mpr_backend *be, const rc_scene *sc, rc_images *got) {
    const struct ref *ref = reference(sc);
    mpr_status st = rc_render(be, sc, NULL, got);
    if (ref->st != MPR_OK || st != MPR_OK) {
        r->failed++;
        diag("  %s: renders: reference %s, %s %s: %s", sc->name, mpr_status_name(ref->st), mpr_backend_name(be),
             mpr_status_name(st), mpr_backend_errmsg(be));
    } else {
        rc_compare(r, sc, &ref->im, got);
    }
}

/* Renders on `be` and judges against the CPU brute force: one TAP line. */
static void check(mpr_backend *be, const char *name, const mpr_tape *t, const mpr_view *v, int dims) {
    rc_scene sc = {name, t, *v, dims, MPR_PIXEL_GRAY8};
    rc_result r;
    memset(&r, 0, sizeof r);
    rc_images got;
    judge(&r, be, &sc, &got);
    rc_release(&got);
    char what[160];
    snprintf(what, sizeof what, "%s %ux%ux%u", name, v->width, v->height, dims == 3 ? v->depth : 1);
    rc_ok(&r, what);
}

/* Statistics near the CPU's, and the device time. The CPU is pinned to
 * the paper's 2D hierarchy (64 -> 8, the GPU pipeline's choice at 1024^2), so that level
 * 1 means 8^2 tiles on both whatever size the CPU would choose it for. */
static void test_stats(void) {
    mpr_tape *text = rc_model("text.vm");
    if (!text) { tap_skip(1, "models missing"); return; }
    mpr_backend *paper = NULL;
    mpr_backend_options o;
    mpr_backend_options_init(&o);
    o.tuning = "tiles2d=64/8";
    if (mpr_backend_new_with("cpu", &o, &paper) != MPR_OK) {
        ok(0, "CPU backend with tiles2d=64/8: %s", mpr_errmsg());
        tape_done(text);
        return;
    }
    mpr_view vs;
    mpr_view_init(&vs, 1024, 1024, 0);
    mpr_stats sc, sg;
    mpr_render_params pc, pg;
    mpr_render_params_init(&pc);
    mpr_render_params_init(&pg);
    pc.stats = &sc;
    pg.stats = &sg;
    mpr_image m1;
    mpr_image_alloc(&m1, 1024, 1024, MPR_PIXEL_GRAY8);
    mpr_render_2d(paper, text, &vs, &pc, &m1);
    mpr_status st = mpr_render_2d(gpu, text, &vs, &pg, &m1);
    double r1 = sc.ambiguous[1] ? (double)sg.ambiguous[1] / sc.ambiguous[1] : 0;
    ok(st == MPR_OK && r1 > 0.9 && r1 < 1.1 && sg.tape_sum[1] > 0 && sg.device_ms > 0,
       "2D stats near the CPU's: ambiguous 8^2 %llu vs %llu, mean tape %.1f vs %.1f, device %.3f ms",
       (unsigned long long)sg.ambiguous[1], (unsigned long long)sc.ambiguous[1],
       sg.tiles[1] ? sg.tape_sum[1] / sg.tiles[1] : 0, sc.tiles[1] ? sc.tape_sum[1] / sc.tiles[1] : 0,
       sg.device_ms);
    mpr_image_release(&m1);
    mpr_backend_free(paper);
    tape_done(text);
}

/* Tapes switched on one backend frame after frame: each switch uploads
 * the new tape's root region (tape and wave schedules) into the arena the
 * last frame used, and the next frame's kernels must see all of it. (The
 * CUDA backend once copied it with cudaMemcpy, whose DMA from pageable
 * memory may still be in flight when it returns, onto the default stream,
 * while frames run on a non-blocking stream: a frame could read the
 * previous tape's schedule tail.) Every image is judged against the CPU. */
static void test_switch(int frames) {
    mpr_tape *t[3] = {rc_model("text.vm"), rc_model("prospero.vm"), rc_model("gears-2d.vm")};
    if (!t[0] || !t[1] || !t[2]) {
        tap_skip(1, "models missing");
        for (int q = 0; q < 3; q++) tape_done(t[q]);
        return;
    }
    const int is_cl = strncmp(BE, "opencl", 6) == 0;
    static const char *const names[3] = {"text", "prospero", "gears-2d"};
    rc_scene sc[3];
    for (int q = 0; q < 3; q++) {
        rc_scene s = {names[q], t[q], {0}, 2, MPR_PIXEL_GRAY8};
        mpr_view_init(&s.view, is_cl ? 96 : 320, is_cl ? 80 : 240, 0);
        sc[q] = s;
    }
    rc_result r;
    memset(&r, 0, sizeof r);
    if (frames <= 0) frames = is_cl ? 6 : 120;
    for (int f = 0; f < frames; f++) {
        rc_images got;
        judge(&r, gpu, &sc[(f * 7 + f / 3) % 3], &got);
        rc_release(&got);
    }
    char what[96];
    snprintf(what, sizeof what, "%d frames switching between three tapes on one backend", frames);
    rc_ok(&r, what);
    for (int q = 0; q < 3; q++) tape_done(t[q]);
}

/* Reads a kept frame's image from device memory through the device API
 * itself (not libmpr), as a viewer would. Returns 1 when read, 0 when
 * this build cannot (no runtime headers), -1 on an error. */
static int read_device_image(const mpr_device_image *d, uint8_t *dst) {
    const size_t row = (size_t)d->width * mpr_pixel_size(d->format);
#if defined(TEST_CUDA_RT)
    if (d->api == MPR_DEVICE_CUDA)
        return cudaMemcpy2D(dst, row, d->buffer, d->stride, row, d->height, cudaMemcpyDeviceToHost) == cudaSuccess ? 1 : -1;
#endif
#if defined(TEST_OPENCL_RT)
    if (d->api == MPR_DEVICE_OPENCL) {
        cl_mem m = (cl_mem)d->buffer;
        cl_context ctx = NULL;
        cl_device_id dev = NULL;
        if (clGetMemObjectInfo(m, CL_MEM_CONTEXT, sizeof ctx, &ctx, NULL) != CL_SUCCESS ||
            clGetContextInfo(ctx, CL_CONTEXT_DEVICES, sizeof dev, &dev, NULL) != CL_SUCCESS)
            return -1;
        cl_int e = CL_SUCCESS;
        cl_command_queue q = clCreateCommandQueue(ctx, dev, 0, &e);
        if (!q) return -1;
        for (uint32_t r = 0; r < d->height && e == CL_SUCCESS; r++)
            e = clEnqueueReadBuffer(q, m, CL_TRUE, d->offset + (size_t)r * d->stride, row, dst + (size_t)r * row, 0, NULL, NULL);
        clReleaseCommandQueue(q);
        return e == CL_SUCCESS ? 1 : -1;
    }
#endif
    (void)row; (void)dst;
    return 0;
}

/* Byte equality of two images' pixels (strides may differ). */
static int same_pixels(const mpr_image *a, const uint8_t *b, size_t bstride) {
    const size_t row = (size_t)a->width * mpr_pixel_size(a->format);
    for (uint32_t r = 0; r < a->height; r++)
        if (memcmp((const uint8_t *)a->data + (size_t)r * a->stride, b + (size_t)r * bstride, row)) return 0;
    return 1;
}

/* Frames kept on the device (params.on_device): the caller's images stay
 * untouched, a fetch gives the normal render's bytes, the device image
 * holds them too (read with the device's own API where this build has
 * it), and a later render or another dimension is refused. */
static void test_on_device(void) {
    mpr_tape *text = rc_model("text.vm"), *gears = rc_model("gears-3d.vm");
    if (!text || !gears) { tap_skip(1, "models missing"); tape_done(text); tape_done(gears); return; }
    mpr_view v2, v3;
    mpr_view_init(&v2, 301, 203, 0);
    mpr_view_init(&v3, 150, 130, 120);
    mpr_view_perspective(&v3, 0.3);
    mpr_render_params keep;
    mpr_render_params_init(&keep);
    keep.on_device = 1;
    mpr_image ref, got, back, d[3], k[3], f3[3];
    mpr_image_alloc(&ref, v2.width, v2.height, MPR_PIXEL_GRAY8);
    mpr_image_alloc(&got, v2.width, v2.height, MPR_PIXEL_GRAY8);
    mpr_image_alloc(&back, v2.width, v2.height, MPR_PIXEL_GRAY8);
    const mpr_pixel_format fm[3] = {MPR_PIXEL_GRAY16, MPR_PIXEL_RGB8, MPR_PIXEL_RGB8};
    for (int q = 0; q < 3; q++) {
        mpr_image_alloc(&d[q], v3.width, v3.height, fm[q]);
        mpr_image_alloc(&k[q], v3.width, v3.height, fm[q]);
        mpr_image_alloc(&f3[q], v3.width, v3.height, fm[q]);
    }
    memset(got.data, 0x5a, got.stride * got.height);
    mpr_status s1 = mpr_render_2d(gpu, text, &v2, NULL, &ref);
    mpr_status s2 = mpr_render_2d(gpu, text, &v2, &keep, &got);
    int untouched = 1;
    for (size_t b = 0; b < got.stride * got.height; b++) untouched &= ((uint8_t *)got.data)[b] == 0x5a;
    ok(s1 == MPR_OK && s2 == MPR_OK && untouched, "2D frame kept on the device: %s, %s; the caller's mask untouched: %d",
       mpr_status_name(s1), mpr_status_name(s2), untouched);
    mpr_status s3 = mpr_backend_fetch_2d(gpu, &back);
    ok(s3 == MPR_OK && same_pixels(&ref, back.data, back.stride), "fetched 2D frame equals the normal render: %s %s",
       mpr_status_name(s3), mpr_backend_errmsg(gpu));
    mpr_device_image di;
    mpr_status s4 = mpr_backend_device_image(gpu, MPR_FRAME_MASK, &di);
    ok(s4 == MPR_OK && di.buffer && di.width == v2.width && di.height == v2.height && di.format == MPR_PIXEL_GRAY8 &&
           di.stride >= v2.width && di.api == (strncmp(BE, "opencl", 6) ? MPR_DEVICE_CUDA : MPR_DEVICE_OPENCL),
       "device mask: %s, %ux%u, stride %zu", mpr_status_name(s4), di.width, di.height, di.stride);
    {
        uint8_t *buf = malloc((size_t)v2.width * v2.height);
        const int rd = s4 == MPR_OK && buf ? read_device_image(&di, buf) : -1;
        if (rd == 0) tap_skip(1, "this build reads no device memory itself");
        else ok(rd == 1 && same_pixels(&ref, buf, v2.width), "device mask read through the device's API equals the render");
        free(buf);
    }
    mpr_status s5 = mpr_backend_fetch_3d(gpu, &d[0], NULL, NULL);
    ok(s5 == MPR_ERR_INVALID, "a 3D fetch of a 2D frame is refused: %s", mpr_errmsg());
    /* 3D: depth, normals and shading */
    s1 = mpr_render_3d(gpu, gears, &v3, NULL, &d[0], &d[1], &d[2]);
    s2 = mpr_render_3d(gpu, gears, &v3, &keep, &k[0], &k[1], &k[2]);
    s3 = mpr_backend_fetch_3d(gpu, &f3[0], &f3[1], &f3[2]);
    int same = s3 == MPR_OK;
    for (int q = 0; q < 3; q++) same = same && same_pixels(&d[q], f3[q].data, f3[q].stride);
    ok(s1 == MPR_OK && s2 == MPR_OK && same, "fetched 3D frame (depth, normals, shaded) equals the normal render: %s %s %s",
       mpr_status_name(s1), mpr_status_name(s2), mpr_status_name(s3));
    {
        int all = 1, read = 0;
        for (int q = 0; q < 3 && all; q++) {
            mpr_device_image e;
            uint8_t *buf = malloc((size_t)v3.width * v3.height * 3);
            all = buf && mpr_backend_device_image(gpu, (mpr_frame_image)(MPR_FRAME_DEPTH + q), &e) == MPR_OK &&
                  e.format == fm[q];
            const int rd = all ? read_device_image(&e, buf) : -1;
            if (rd == 1) { read++; all = same_pixels(&d[q], buf, (size_t)v3.width * mpr_pixel_size(fm[q])); }
            else if (rd < 0) all = 0;
            free(buf);
        }
        ok(all, "device depth, normals and shaded images described%s", read ? " and equal to the render" : "");
    }
    /* a later render replaces the kept frame */
    mpr_render_2d(gpu, text, &v2, NULL, &got);
    s5 = mpr_backend_fetch_3d(gpu, &f3[0], NULL, NULL);
    ok(s5 == MPR_ERR_INVALID && strstr(mpr_errmsg(), "no frame"), "after another render nothing is kept: %s", mpr_errmsg());
    mpr_status s6 = mpr_render_3d(gpu, gears, &v3, &keep, &k[0], NULL, NULL);
    s5 = mpr_backend_fetch_3d(gpu, NULL, &f3[1], NULL);
    ok(s6 == MPR_OK && s5 == MPR_ERR_INVALID, "normals of a frame rendered without them are refused: %s", mpr_errmsg());
    mpr_image small;
    mpr_image_alloc(&small, 10, 10, MPR_PIXEL_GRAY16);
    s5 = mpr_backend_fetch_3d(gpu, &small, NULL, NULL);
    ok(s5 == MPR_ERR_INVALID, "a fetch into an image of another size is refused: %s", mpr_errmsg());
    mpr_image_release(&small);
    mpr_status s7 = mpr_render_2d(cpu, text, &v2, &keep, &got);
    ok(s7 == MPR_ERR_UNSUPPORTED, "the cpu backend refuses on_device: %s", mpr_errmsg());
    mpr_image_release(&ref); mpr_image_release(&got); mpr_image_release(&back);
    for (int q = 0; q < 3; q++) { mpr_image_release(&d[q]); mpr_image_release(&k[q]); mpr_image_release(&f3[q]); }
    tape_done(text);
    tape_done(gears);
}

/* MPR_CUDA_TEST_TUNINGS="a;b;...": the tunings test_paths and test_repeat
 * walk instead of their own lists (to narrow down an intermittent fault).
 * Returns the count; *list points into a static copy. */
static size_t env_tunings(const char *const *dflt, size_t n, const char *const **list) {
    static char buf[1024];
    static const char *items[32];
    const char *e = getenv("MPR_CUDA_TEST_TUNINGS");
    *list = dflt;
    if (!e || !*e || strlen(e) >= sizeof buf) return n;
    strcpy(buf, e);
    size_t k = 0;
    for (char *p = buf; k < sizeof items / sizeof *items;) {
        items[k++] = p;
        char *semi = strchr(p, ';');
        if (!semi) break;
        *semi = '\0';
        p = semi + 1;
    }
    *list = items;
    return k;
}

/* A tape pool far too small: it grows (right image) or, when growing is
 * forbidden, the render fails with a message. */
static void test_tiny_pool(void) {
    mpr_tape *text = rc_model("text.vm"), *bear = rc_model("bear.vm");
    if (!text || !bear) { tap_skip(1, "models missing"); tape_done(text); tape_done(bear); return; }
    mpr_backend *small = NULL;
    mpr_backend_options opts;
    mpr_backend_options_init(&opts);
    opts.pool_bytes = 4096;
    mpr_status st = mpr_backend_new_with(BE, &opts, &small);
    if (ok(st == MPR_OK, "backend with a 4 KiB pool")) {
        mpr_view v2, v3;
        mpr_view_init(&v2, 640, 480, 0);
        mpr_view_init(&v3, 128, 128, 128);
        mpr_view_perspective(&v3, 0.3);
        check(small, "text, tiny pool", text, &v2, 2);
        check(small, "bear, tiny pool", bear, &v3, 3);
        mpr_backend_free(small);
    }
    opts.pool_fixed = 1;
    small = NULL;
    st = mpr_backend_new_with(BE, &opts, &small);
    if (ok(st == MPR_OK, "backend with a fixed 4 KiB pool")) {
        mpr_view v2;
        mpr_view_init(&v2, 640, 480, 0);
        mpr_image img;
        mpr_image_alloc(&img, 640, 480, MPR_PIXEL_GRAY8);
        st = mpr_render_2d(small, text, &v2, NULL, &img);
        ok(st == MPR_ERR_LIMIT && strstr(mpr_backend_errmsg(small), "pool"), "fixed tiny pool: %s (%s)",
           mpr_status_name(st), mpr_backend_errmsg(small));
        mpr_image_release(&img);
        mpr_backend_free(small);
    }
    tape_done(text);
    tape_done(bear);
}

/* The tuning walk of test_paths (MPR_CUDA_TEST_LIST=1 prints it). */
static const char *const walk_tunings[] = {"root2d=256,root3d=256", "root2d=512", "space=1",
                                           "threads2d=96,threads3d=32", "rebalance=1", "graph=0,keep=2",
                                           "coop=0", "coop=1", "coop=1,coop_min=1,space=1",
                                           "coop=1,root2d=256,root3d=256,coop_threads=128", "coop=1,keep=2,coop_min=300",
                                           "coop=1,coop_max=1", "params=1,sync=1", "root2d=32,root3d=32",
                                           "coop=1,root2d=32,root3d=32", "coop=1,coop_fmt=1",
                                           "coop=1,coop_fmt=1,root2d=256,root3d=256,coop_threads=128",
                                           "coop=1,coop_fmt=1,coop_c=1,coop_threads=64", "coop=1,coop_fmt=1,coop_c=8,root2d=512",
                                           "coop=1,coop_fmt=1,coop_c=2,coop_threads=32,coop_k=200",
                                           "coop=1,coop_fmt=1,coop_pf=0,coop_k=4096", "coop=1,coop_fmt=1,coop_vw=1",
                                           "coop=1,coop_fmt=1,coop_vw=0,coop_c=8,coop_threads=64",
                                           "narrow2d=1,threads3d=32,coop=1", "readk=0",
                                           "readk=1,graph=0", "opt=0"};

/* The pipeline's other shapes (gpu/README.md "tuning"), each frame twice
 * (the second adapts its buffers); prospero (a deep tape) at the larger
 * size. */
static void test_paths(void) {
    mpr_tape *text = rc_model("text.vm"), *gears = rc_model("gears-3d.vm"), *pros = rc_model("prospero.vm");
    if (!text || !gears) {
        tap_skip(1, "models missing");
        tape_done(text); tape_done(gears); tape_done(pros);
        return;
    }

    const char *const *tunings;
    const size_t nt = env_tunings(walk_tunings, sizeof walk_tunings / sizeof *walk_tunings, &tunings);
    /* OpenCL runs in CI on a CPU (PoCL): smaller frames there. */
    static const uint32_t sizes[][3] = {{256, 200, 120}, {700, 513, 130}};
    static const uint32_t small[][3] = {{128, 100, 60}, {300, 257, 66}};
    const int is_cl = strncmp(BE, "opencl", 6) == 0;
    for (size_t k = 0; k < nt; k++) {
        mpr_backend_options o;
        mpr_backend_options_init(&o);
        o.tuning = tunings[k];
        mpr_backend *be = NULL;
        const mpr_status st = mpr_backend_new_with(BE, &o, &be);
        if (st == MPR_ERR_UNSUPPORTED && is_cl && strstr(tunings[k], "opt=0") != NULL) {
            /* (opt=0 is for CPU devices; a GPU refuses it at creation) */
            tap_skip(1, mpr_errmsg());
            continue;
        }
        if (!ok(st == MPR_OK, "backend with tuning %s", tunings[k])) continue;
        for (int m = 0; m < 2; m++) {
            mpr_view v2, v3;
            const uint32_t *sz = is_cl ? small[m] : sizes[m];
            mpr_view_init(&v2, sz[0], sz[1], 0);
            mpr_view_init(&v3, sz[1], sz[1], sz[2]);
            mpr_view_perspective(&v3, 0.3);
            char n2[96], n3[96], np[96];
            snprintf(n2, sizeof n2, "%s: text", tunings[k]);
            snprintf(n3, sizeof n3, "%s: gears-3d", tunings[k]);
            snprintf(np, sizeof np, "%s: prospero", tunings[k]);
            for (int rep = 0; rep < (is_cl ? 1 : 2); rep++) {
                check(be, n2, text, &v2, 2);
                check(be, n3, gears, &v3, 3);
            }
            if (pros && m == 1 && !is_cl) check(be, np, pros, &v2, 2);
        }
        mpr_backend_free(be);
    }
    tape_done(text);
    tape_done(gears);
    tape_done(pros);
}

/* What the backend refuses at creation (no models needed): bad tuning
 * strings, and on OpenCL kernels whose parameter layout is not the host's. */
static void test_refusals(void) {
    const int is_cl = strncmp(BE, "opencl", 6) == 0;
    mpr_backend_options o;
    mpr_backend_options_init(&o);
    o.tuning = "root2d=100";
    mpr_backend *be = NULL;
    mpr_status st = mpr_backend_new_with(BE, &o, &be);
    ok(st == MPR_ERR_INVALID && be == NULL, "a bad tuning string is refused: %s", mpr_errmsg());
    o.tuning = "opt=2";
    st = mpr_backend_new_with(BE, &o, &be);
    ok(st == MPR_ERR_INVALID && be == NULL && strstr(mpr_errmsg(), "opt") != NULL,
       "opt=2 is refused: %s", mpr_errmsg());
    if (is_cl) {
        /* The layout check: kernels built with a parameter block laid out
         * unlike the host's are refused at creation, not run. */
        mpr_backend_options_init(&o);
        o.compiler_options = "-DMPR__GP_TEST_SKEW=1";
        st = mpr_backend_new_with(BE, &o, &be);
        ok(st == MPR_ERR_DEVICE && be == NULL && strstr(mpr_errmsg(), "layout") != NULL,
           "kernels that lay out the parameters unlike the host are refused: %s", mpr_errmsg());
        mpr_backend_free(be);
        be = NULL;
    }
}

static double now_s(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* Byte equality of two renders' images. */
static int same_images(const rc_images *a, const rc_images *b) {
    const mpr_image *x[4] = {&a->mask, &a->depth, &a->normals, &a->shaded};
    const mpr_image *y[4] = {&b->mask, &b->depth, &b->normals, &b->shaded};
    for (int q = 0; q < 4; q++) {
        if (!x[q]->data != !y[q]->data) return 0;
        if (x[q]->data && memcmp(x[q]->data, y[q]->data, x[q]->stride * x[q]->height)) return 0;
    }
    return 1;
}

/* MPR_CUDA_TEST_REPEAT=S: the frames of test_paths again and again for S
 * seconds, each round with fresh backends, every image byte-equal to the
 * first round's (which is judged against the CPU). For intermittent
 * device faults (bench/RESULTS.md, issue 16): a fault, a failed render or
 * an image that changes between rounds fails its tuning's line. */
static void test_repeat(double seconds) {
    mpr_tape *text = rc_model("text.vm"), *gears = rc_model("gears-3d.vm"), *pros = rc_model("prospero.vm");
    if (!text || !gears || !pros) {
        tap_skip(1, "models missing");
        tape_done(text); tape_done(gears); tape_done(pros);
        return;
    }
    static const char *const all_tunings[] = {"", "root2d=512", "root2d=256,root3d=256", "root2d=32,root3d=32", "space=1",
                                              "coop=0", "coop=1", "coop=1,coop_min=1,space=1", "graph=0,keep=2",
                                              "coop=1,coop_fmt=1", "coop=1,coop_fmt=1,coop_c=8"};
    enum { MAXT = 32, NS = 5 };
    const char *const *tunings;
    const int NT = (int)env_tunings(all_tunings, sizeof all_tunings / sizeof *all_tunings, &tunings);
    static const uint32_t sizes[][3] = {{256, 200, 120}, {700, 513, 130}};
    rc_scene sc[NS];
    for (int m = 0; m < 2; m++) {
        rc_scene t2 = {"text", text, {0}, 2, MPR_PIXEL_GRAY8}, t3 = {"gears-3d", gears, {0}, 3, MPR_PIXEL_GRAY8};
        mpr_view_init(&t2.view, sizes[m][0], sizes[m][1], 0);
        mpr_view_init(&t3.view, sizes[m][1], sizes[m][1], sizes[m][2]);
        mpr_view_perspective(&t3.view, 0.3);
        sc[2 * m] = t2;
        sc[2 * m + 1] = t3;
    }
    rc_scene tp = {"prospero", pros, sc[2].view, 2, MPR_PIXEL_GRAY8};
    sc[4] = tp;
    /* the order of test_paths: per size text, gears-3d, text, gears-3d; then prospero */
    static const int order[] = {0, 1, 0, 1, 2, 3, 2, 3, 4};
    rc_images *first = calloc((size_t)NT * NS, sizeof *first);
    uint64_t frames[MAXT] = {0}, bad[MAXT] = {0}, rounds = 0;
    char why[MAXT][200];
    memset(why, 0, sizeof why);
    if (!first) { ok(0, "repeat: out of memory"); return; }
    rc_result judged;
    memset(&judged, 0, sizeof judged);
    const double t0 = now_s();
    while (rounds == 0 || now_s() - t0 < seconds) {
        for (int k = 0; k < NT; k++) {
            mpr_backend_options o;
            mpr_backend_options_init(&o);
            o.tuning = tunings[k];
            mpr_backend *be = NULL;
            if (mpr_backend_new_with(BE, &o, &be) != MPR_OK) {
                if (!bad[k]++) snprintf(why[k], sizeof why[k], "backend: %s", mpr_errmsg());
                continue;
            }
            for (size_t q = 0; q < sizeof order / sizeof *order; q++) {
                const int s = order[q];
                rc_images got;
                rc_images *f = &first[k * NS + s];
                frames[k]++;
                if (!f->mask.data && !f->depth.data) {
                    const uint64_t failed = judged.failed;
                    judge(&judged, be, &sc[s], &got);
                    if (judged.failed != failed) {
                        if (!bad[k]++) snprintf(why[k], sizeof why[k], "round 0, %s %ux%u: %s", sc[s].name, sc[s].view.width,
                                                sc[s].view.height, mpr_backend_errmsg(be));
                        rc_release(&got);
                    } else {
                        *f = got;
                    }
                    continue;
                }
                mpr_status st = rc_render(be, &sc[s], NULL, &got);
                if (st != MPR_OK) {
                    if (!bad[k]++) snprintf(why[k], sizeof why[k], "round %llu, %s %ux%u: %s: %s", (unsigned long long)rounds,
                                            sc[s].name, sc[s].view.width, sc[s].view.height, mpr_status_name(st), mpr_backend_errmsg(be));
                    rc_release(&got);
                } else {
                    if (!same_images(f, &got) && !bad[k]++)
                        snprintf(why[k], sizeof why[k], "round %llu, %s %ux%u: the image changed", (unsigned long long)rounds,
                                 sc[s].name, sc[s].view.width, sc[s].view.height);
                    rc_release(&got);
                }
            }
            mpr_backend_free(be);
        }
        rounds++;
    }
    rc_ok(&judged, "repeat: the first round's images against the CPU");
    for (int k = 0; k < NT; k++)
        ok(bad[k] == 0, "repeat \"%s\": %llu rounds, %llu frames, %llu failed%s%s", tunings[k], (unsigned long long)rounds,
           (unsigned long long)frames[k], (unsigned long long)bad[k], bad[k] ? "; first: " : "", why[k]);
    for (int q = 0; q < NT * NS; q++) rc_release(&first[q]);
    free(first);
    tape_done(text);
    tape_done(gears);
    tape_done(pros);
}

/* Compiled leaves (tuning jit, CUDA): the root level writes each
 * ambiguous root tile's choices, and the tape's guided point code,
 * compiled by NVRTC, draws those tiles' pixels. Judged against the CPU
 * like every other path, and the statistics must show the compiled frame
 * (the root level only, its ambiguous tiles' pixels as points). Small
 * models: NVRTC takes about a minute for text's module. Without NVRTC a
 * jit=1 render fails with MPR_ERR_UNSUPPORTED, and the part is skipped. */
static void test_leaf(void) {
    if (strncmp(BE, "cuda", 4) != 0) return;
    {
        /* NVRTC there? */
        mpr_tape *t = rc_model("hello-world.vm");
        mpr_backend_options o;
        mpr_backend_options_init(&o);
        o.tuning = "jit=1,jit_wait=-1";
        mpr_backend *be = NULL;
        mpr_status st = t ? mpr_backend_new_with(BE, &o, &be) : MPR_ERR_INVALID;
        mpr_view v;
        mpr_view_init(&v, 64, 64, 0);
        mpr_image im;
        if (st == MPR_OK && (st = mpr_image_alloc(&im, 64, 64, MPR_PIXEL_GRAY8)) == MPR_OK) {
            st = mpr_render_2d(be, t, &v, NULL, &im);
            mpr_image_release(&im);
        }
        if (st == MPR_ERR_UNSUPPORTED) diag("  %s", mpr_backend_errmsg(be));
        mpr_backend_free(be);
        tape_done(t);
        if (st == MPR_ERR_UNSUPPORTED || !t) {
            tap_skip(1, t ? "compiled leaves: no NVRTC" : "models missing");
            return;
        }
    }
    static const char *const models[] = {"hello-world.vm", "gears-2d.vm", "colonnade.vm"};
    static const char *const tun[] = {"jit=1,jit_wait=-1", "jit=1,jit_wait=-1,root2d=32", "jit=-1,jit_wait=-1",
                                      "jit=1,jit_wait=-1,graph=0", "jit=1,jit_wait=-1,leaf_root=16",
                                      "jit=1,jit_wait=-1,leaf_root=64", "jit=1,jit_wait=-1,leaf_root=16,leaf_threads=64",
                                      "jit=1,jit_wait=-1,leaf_threads=128", "jit=1,jit_wait=-1,narrow2d=1",
                                      "jit=1,jit_wait=-1,jroot=1", "jit=1,jit_wait=-1,jroot=2",
                                      "jit=1,jit_wait=-1,jroot=1,leaf_root=64", "jit=1,jit_wait=-1,jroot=2,leaf_root=16",
                                      "jit=1,jit_wait=-1,jroot=2,leaf_root=64,graph=0", "jit=1,jit_wait=-1,jroot=3",
                                      "jit=1,jit_wait=-1,jroot=3,leaf_root=16,leaf_threads=64",
                                      "jit=1,jit_wait=-1,leaf_sub=1", "jit=1,jit_wait=-1,leaf_sub=1,leaf_root=64",
                                      "jit=1,jit_wait=-1,leaf_sub=1,jroot=1,leaf_root=32", "jit=1,jit_wait=-1,leaf_sub=1,graph=0"};
    static const uint32_t sizes[][2] = {{256, 200}, {700, 513}};
    for (size_t k = 0; k < sizeof tun / sizeof *tun; k++) {
        mpr_backend_options o;
        mpr_backend_options_init(&o);
        o.tuning = tun[k];
        mpr_backend *be = NULL;
        if (!ok(mpr_backend_new_with(BE, &o, &be) == MPR_OK, "backend with tuning %s", tun[k])) continue;
        for (size_t m = 0; m < sizeof models / sizeof *models; m++) {
            mpr_tape *t = rc_model(models[m]);
            if (!t) { tap_skip(1, "a model is missing"); continue; }
            for (int z = 0; z < 2; z++) {
                mpr_view v;
                mpr_view_init(&v, sizes[z][0], sizes[z][1], 0);
                if (z) {
                    /* off-centre and zoomed: root tiles past the view's edge */
                    v.lower[0] = -0.35; v.upper[0] = 0.9; v.lower[1] = -0.8; v.upper[1] = 0.1;
                }
                char name[128];
                snprintf(name, sizeof name, "%s: %s", tun[k], models[m]);
                /* (auto measures both paths over its first frames) */
                for (int rep = 0; rep < (k == 2 ? 4 : 1); rep++) check(be, name, t, &v, 2);
            }
            const int sub = strstr(tun[k], "leaf_sub=1") != NULL;
            if (k == 0 || (sub && !strchr(strstr(tun[k], "leaf_sub=1"), ','))) {
                mpr_view v;
                mpr_view_init(&v, 512, 512, 0);
                mpr_stats s;
                mpr_render_params p;
                mpr_render_params_init(&p);
                p.stats = &s;
                mpr_image im;
                mpr_image_alloc(&im, 512, 512, MPR_PIXEL_GRAY8);
                mpr_status st = mpr_render_2d(be, t, &v, &p, &im);
                /* (32^2 roots: the leaves' choice up to 1024^2 pixels; 16^2
                 * for a tape of at most 1024 clauses, whose root is
                 * compiled too: tuning jroot auto. With leaf_sub=1 on 32^2
                 * roots the sub-tile leaves draw: only the pixels of
                 * ambiguous sub-tiles are points, fewer than the
                 * ambiguous root tiles hold.) */
                const uint32_t want = s.root_clauses <= 1024 ? 16u : 32u;
                const unsigned long long all = (unsigned long long)s.ambiguous[0] * want * want;
                ok(st == MPR_OK && s.levels == 1 && s.tile_size[0] == want && s.points > 0 &&
                       (want == 16u || !sub ? s.points == all : s.points < all),
                   "%s: %s 512^2 drawn by the compiled leaves: %u level(s), %llu ambiguous root tiles of %u^2, "
                   "%llu points (%s)", tun[k], models[m], s.levels, (unsigned long long)s.ambiguous[0], s.tile_size[0],
                   (unsigned long long)s.points, want == 16u || !sub ? "every pixel of them" : "sub-tiles: fewer than theirs");
                mpr_image_release(&im);
            }
            tape_done(t);
        }
        mpr_backend_free(be);
    }

    /* The compiled root (tuning jroot; hello-world's 328 clauses are
     * under MPR__GP_JROOT_MAX): its boxes and sound rules are the
     * interpreter's, so each root tile must be classified as the
     * interpreted root classifies it, in a centred and an off-centre
     * view with tiles past the edge. (The images are judged above.) */
    static const char *const jt[] = {"jit=1,jit_wait=-1,jroot=0", "jit=1,jit_wait=-1,jroot=1", "jit=1,jit_wait=-1,jroot=2",
                                     "jit=1,jit_wait=-1,jroot=0,leaf_root=16", "jit=1,jit_wait=-1"};
    mpr_tape *t = rc_model("hello-world.vm");
    for (int z = 0; z < 2 && t; z++) {
        mpr_view v;
        mpr_view_init(&v, z ? 700 : 512, z ? 513 : 512, 0);
        if (z) { v.lower[0] = -0.35; v.upper[0] = 0.9; v.lower[1] = -0.8; v.upper[1] = 0.1; }
        unsigned long long ref[4] = {0, 0, 0, 0};
        for (int k = 0; k < 5; k++) {
            mpr_backend_options o;
            mpr_backend_options_init(&o);
            o.tuning = jt[k];
            mpr_backend *be = NULL;
            mpr_stats s;
            memset(&s, 0, sizeof s);
            mpr_render_params p;
            mpr_render_params_init(&p);
            p.stats = &s;
            mpr_image im;
            mpr_status st = mpr_backend_new_with(BE, &o, &be);
            if (st == MPR_OK && (st = mpr_image_alloc(&im, v.width, v.height, MPR_PIXEL_GRAY8)) == MPR_OK) {
                st = mpr_render_2d(be, t, &v, &p, &im);
                mpr_image_release(&im);
            }
            mpr_backend_free(be);
            const unsigned long long got[4] = {(unsigned long long)s.tiles[0], (unsigned long long)s.filled[0],
                                               (unsigned long long)s.empty[0], (unsigned long long)s.ambiguous[0]};
            /* jt[0] the reference of jt[1], jt[2]; jt[3] that of jt[4] (auto:
             * the compiled root on 16^2 tiles) */
            if (k == 0 || k == 3) {
                memcpy(ref, got, sizeof ref);
                ok(st == MPR_OK && got[0] > 0 && got[0] == got[1] + got[2] + got[3], "%s: hello-world %ux%u, "
                   "%llu root tiles (%llu filled, %llu empty, %llu ambiguous)", jt[k], v.width, v.height,
                   got[0], got[1], got[2], got[3]);
            } else {
                ok(st == MPR_OK && !memcmp(got, ref, sizeof ref) && s.levels == 1,
                   "%s: hello-world %ux%u, root tiles %llu / %llu / %llu / %llu as the interpreted root's", jt[k],
                   v.width, v.height, got[0], got[1], got[2], got[3]);
            }
        }
    }
    /* jroot auto's paths (cuda-backend.cu, mpr__cu_leaf_pick): on a fresh
     * backend the first frames are interpreted (no module yet), then the
     * three paths take turns (the compiled leaves on the compiled root,
     * with no root level (jroot=3), interpreted), each timed, then the
     * fastest. Frames in pairs, one with statistics (which path: levels 2
     * or more, 1, 0), one judged against the CPU. */
    if (t) {
        mpr_backend_options o;
        mpr_backend_options_init(&o);
        o.tuning = "jit=-1,jit_wait=-1";
        mpr_backend *be = NULL;
        int seen[3] = {0, 0, 0}, failed = 0;
        if (mpr_backend_new_with(BE, &o, &be) == MPR_OK) {
            mpr_view v;
            mpr_view_init(&v, 512, 512, 0);
            mpr_image im;
            mpr_image_alloc(&im, 512, 512, MPR_PIXEL_GRAY8);
            for (int fr = 0; fr < 6; fr++) {
                mpr_stats s;
                mpr_render_params p;
                mpr_render_params_init(&p);
                p.stats = &s;
                if (mpr_render_2d(be, t, &v, &p, &im) != MPR_OK) { failed++; continue; }
                seen[s.levels >= 2 ? 0 : s.levels == 1 ? 1 : 2]++;
                check(be, "jit auto, jroot auto: hello-world 512^2", t, &v, 2);
            }
            mpr_image_release(&im);
        }
        mpr_backend_free(be);
        ok(!failed && seen[0] && seen[1] && seen[2],
           "jit auto, jroot auto on hello-world 512^2: frames with statistics drawn interpreted %d, "
           "on the compiled root %d, with no root level %d (%d failed)", seen[0], seen[1], seen[2], failed);
    }
    if (!t) tap_skip(1, "hello-world.vm is missing");
    tape_done(t);
}

/* The sign demand (tuning demand, gpu/README.md): masks and depth-only
 * frames choose at min/max by it; the images must be those of the
 * intervals alone, byte for byte, and the CPU's, while the tapes below
 * the root get shorter. Frames with normals use it only with demand=2,
 * so 3D is drawn depth-only first (the other parts draw all three
 * images), then with normals under demand=2. */
static uint64_t depth_differ(rc_result *r, const rc_scene *sc, const mpr_image *ref, const mpr_image *got) {
    uint64_t d = 0;
    r->renders++;
    for (uint32_t row = 0; row < sc->view.height; row++)
        for (uint32_t i = 0; i < sc->view.width; i++) {
            uint16_t a, b;
            memcpy(&a, (const uint8_t *)ref->data + row * ref->stride + 2 * (size_t)i, 2);
            memcpy(&b, (const uint8_t *)got->data + row * got->stride + 2 * (size_t)i, 2);
            r->samples++;
            if (b > sc->view.depth) { r->malformed++; continue; }
            if (a != b) { d++; rc_differ(r, sc, i, sc->view.height - 1 - row, (a > b ? a : b) - 1); }
        }
    return d;
}

/* The clauses the levels below the root walked, intervals and points. */
static double below_root(const mpr_stats *s) { return s->interval_clauses + s->point_clauses - s->tape_sum[0]; }

/* Random CSG shapes (tests/randcsg.h: min / max through neg and added
 * constants, over balls, slabs, half-spaces and expressions of every op):
 * the same masks, depths and (demand=2) 3D images with and without the
 * demand. Needs no models, so CI's OpenCL device runs it too. */
static void demand_random(mpr_backend *const be[3]) {
    rx_rng r = {0xd3a4d5eedu};
    int n = 0, bad = 0;
    for (int s = 0; s < 16; s++) {
        mpr_tree *tr = rnd_csg(&r, 6);
        mpr_tape *tape = NULL;
        if (!tr || mpr_tape_compile(tr, &tape) != MPR_OK) { mpr_tree_unref(tr); continue; }
        mpr_tree_unref(tr);
        mpr_view v2, v3;
        mpr_view_init(&v2, 150, 110, 0);
        mpr_view_init(&v3, 70, 66, 72);
        if (s & 1) mpr_view_perspective(&v3, 0.3);
        mpr_image im[2][2];
        mpr_status st[2][2];
        for (int d = 0; d < 2; d++) {
            mpr_image_alloc(&im[d][0], v2.width, v2.height, MPR_PIXEL_GRAY8);
            mpr_image_alloc(&im[d][1], v3.width, v3.height, MPR_PIXEL_GRAY16);
            st[d][0] = mpr_render_2d(be[d], tape, &v2, NULL, &im[d][0]);
            st[d][1] = mpr_render_3d(be[d], tape, &v3, NULL, &im[d][1], NULL, NULL);
        }
        for (int k = 0; k < 2; k++, n++)
            if (st[0][k] != MPR_OK || st[1][k] != MPR_OK ||
                memcmp(im[0][k].data, im[1][k].data, im[0][k].stride * im[0][k].height)) {
                if (bad++ < 3) diag("  random CSG %d, %s: %s / %s or the images differ", s, k ? "depth" : "mask",
                                    mpr_status_name(st[0][k]), mpr_status_name(st[1][k]));
            }
        for (int d = 0; d < 2; d++) { mpr_image_release(&im[d][0]); mpr_image_release(&im[d][1]); }
        rc_scene sc = {"random CSG", tape, v3, 3, MPR_PIXEL_GRAY8};
        rc_images full[2];
        mpr_status fs0 = rc_render(be[0], &sc, NULL, &full[0]), fs2 = rc_render(be[2], &sc, NULL, &full[1]);
        if (fs0 != MPR_OK || fs2 != MPR_OK || !same_images(&full[0], &full[1])) {
            if (bad++ < 3) diag("  random CSG %d, shaded under demand=2: %s / %s or the images differ", s,
                                mpr_status_name(fs0), mpr_status_name(fs2));
        }
        n++;
        rc_release(&full[0]);
        rc_release(&full[1]);
        mpr_tape_free(tape);
    }
    ok(n >= 40 && bad == 0, "random CSG shapes: %d renders, %d differ with and without the demand", n, bad);
}

static void test_demand(void) {
    mpr_tape *t[3] = {rc_model("text.vm"), rc_model("prospero.vm"), rc_model("gears-3d.vm")};
    const char *names[3] = {"text", "prospero", "gears-3d"};
    const int is_cl = strncmp(BE, "opencl", 6) == 0;
    mpr_backend *be[3] = {NULL, NULL, NULL};
    const char *tun[3] = {"jit=0,demand=0", "jit=0", "jit=0,demand=2"};
    for (int d = 0; d < 3; d++) {
        mpr_backend_options o;
        mpr_backend_options_init(&o);
        o.tuning = tun[d];
        if (!ok(mpr_backend_new_with(BE, &o, &be[d]) == MPR_OK, "backend with tuning %s", tun[d])) goto done;
    }
    demand_random(be);
    if (!t[0] || !t[1] || !t[2]) {
        tap_skip(1, "models missing");
        goto done;
    }
    for (int m = 0; m < 3; m++) {
        const int dims = m == 2 ? 3 : 2;
        mpr_view v;
        if (dims == 2) mpr_view_init(&v, is_cl ? 300 : 700, is_cl ? 257 : 513, 0);
        else {
            mpr_view_init(&v, is_cl ? 96 : 256, is_cl ? 96 : 256, is_cl ? 96 : 256);
            mpr_view_perspective(&v, 0.3);
        }
        rc_scene sc = {names[m], t[m], v, dims, MPR_PIXEL_GRAY8};
        mpr_image img[2];
        mpr_stats stt[2];
        mpr_status st[2];
        for (int d = 0; d < 2; d++) {
            mpr_render_params p;
            mpr_render_params_init(&p);
            p.stats = &stt[d];
            mpr_image_alloc(&img[d], v.width, v.height, dims == 2 ? MPR_PIXEL_GRAY8 : MPR_PIXEL_GRAY16);
            st[d] = dims == 2 ? mpr_render_2d(be[d], t[m], &v, &p, &img[d])
                              : mpr_render_3d(be[d], t[m], &v, &p, &img[d], NULL, NULL);
        }
        if (ok(st[0] == MPR_OK && st[1] == MPR_OK, "%s %s: renders with and without the demand (%s)", names[m],
               dims == 2 ? "mask" : "depth", mpr_backend_errmsg(be[1]))) {
            ok(!memcmp(img[0].data, img[1].data, img[0].stride * img[0].height), "%s: the same image with and without",
               names[m]);
            /* against the CPU's brute force */
            const struct ref *ref = reference(&sc);
            rc_result r;
            memset(&r, 0, sizeof r);
            if (ref->st != MPR_OK) r.failed++;
            else if (dims == 3) depth_differ(&r, &sc, &ref->im.depth, &img[1]);
            else {
                rc_images got;
                memset(&got, 0, sizeof got);
                got.mask = img[1];
                rc_compare(&r, &sc, &ref->im, &got);
            }
            rc_ok(&r, names[m]);
            const double w0 = below_root(&stt[0]), w1 = below_root(&stt[1]);
            ok(w1 < 0.95 * w0 && stt[1].tiles[0] == stt[0].tiles[0],
               "%s: the demand prunes more below the root: %.0f clauses walked against %.0f", names[m], w1, w0);
        }
        mpr_image_release(&img[0]);
        mpr_image_release(&img[1]);
        if (dims != 3) continue;
        /* With normals and demand=2 the root level chooses by values alone
         * and the normals come from the root tiles' tapes: the same images
         * again. */
        rc_images full[2];
        for (int d = 0; d < 2; d++) {
            mpr_render_params p;
            mpr_render_params_init(&p);
            p.stats = &stt[d];
            st[d] = rc_render(be[d ? 2 : 0], &sc, &p, &full[d]);
        }
        if (ok(st[0] == MPR_OK && st[1] == MPR_OK, "%s shaded: renders with demand=0 and demand=2 (%s)", names[m],
               mpr_backend_errmsg(be[2]))) {
            ok(same_images(&full[0], &full[1]), "%s shaded: the same depth, normals and shading with and without",
               names[m]);
            const struct ref *ref = reference(&sc);
            rc_result r;
            memset(&r, 0, sizeof r);
            if (ref->st != MPR_OK) r.failed++;
            else rc_compare(&r, &sc, &ref->im, &full[1]);
            char what[64];
            snprintf(what, sizeof what, "%s shaded", names[m]);
            rc_ok(&r, what);
            const double w0 = below_root(&stt[0]), w1 = below_root(&stt[1]);
            ok(w1 < 0.95 * w0 && stt[1].tape_sum[0] == stt[0].tape_sum[0],
               "%s shaded: the demand prunes below the root: %.0f clauses walked against %.0f", names[m], w1, w0);
        }
        rc_release(&full[0]);
        rc_release(&full[1]);
    }
done:
    for (int d = 0; d < 3; d++) mpr_backend_free(be[d]);
    for (int q = 0; q < 3; q++) tape_done(t[q]);
}

static void test_quick(void) {
    mpr_tape *text = rc_model("text.vm"), *arch = rc_model("architecture.vm");
    if (text) {
        mpr_view v;
        mpr_view_init(&v, 300, 200, 0);
        check(gpu, "text (quick)", text, &v, 2);
    }
    if (arch) {
        mpr_view v;
        mpr_view_init(&v, 96, 80, 72);
        mpr_view_perspective(&v, 0.3);
        check(gpu, "architecture (quick)", arch, &v, 3);
    }
    if (!text && !arch) tap_skip(1, "models missing");
    tape_done(text);
    tape_done(arch);
}

/* Compiled 3D points and normals (tuning jit3d, CUDA): the root writes
 * each filled or ambiguous root tile's choices, the interpreted levels
 * below run as usual, and the module's guided point and derivative code
 * draws the voxels and the normals. Judged against the CPU (depth,
 * normals, shading) in a centred view, an off-centre one with tiles past
 * every edge and perspective, and under 32^3 and 256^3 roots; the
 * statistics must show the compiled points (counted, with no clauses:
 * the compiled code counts none). jit3d auto (the default) and the
 * interpreted levels (jit=0) go through the same views. Skipped without
 * NVRTC, like the 2D leaves. */
static void test_leaf3(void) {
    if (strncmp(BE, "cuda", 4) != 0) return;
    static const char *const models[] = {"colonnade.vm", "bear.vm", "architecture.vm"};
    static const char *const tun[] = {"jit=1,jit_wait=-1,jit3d=1", "jit=1,jit_wait=-1,jit3d=1,graph=0",
                                      "jit=1,jit_wait=-1,jit3d=1,root3d=32", "jit=1,jit_wait=-1,jit3d=1,root3d=256",
                                      "jit=-1,jit_wait=-1,jit3d=1", "jit=1,jit_wait=-1,jit3d=2",
                                      "jit=1,jit_wait=-1,jit3d=2,graph=0", "jit=1,jit_wait=-1,jit3d=2,root3d=32",
                                      "jit=1,jit_wait=-1,jit3d=2,root3d=256",
                                      /* the interpreted levels through the same views: a view with more
                                         root tiles than the last one, most of them long-taped (the coop
                                         list), once stopped with "buffers still overflow" */
                                      "jit=0", "jit=-1,jit_wait=-1"};
    for (size_t k = 0; k < sizeof tun / sizeof *tun; k++) {
        mpr_backend_options o;
        mpr_backend_options_init(&o);
        o.tuning = tun[k];
        mpr_backend *be = NULL;
        if (!ok(mpr_backend_new_with(BE, &o, &be) == MPR_OK, "backend with tuning %s", tun[k])) continue;
        for (size_t m = 0; m < sizeof models / sizeof *models; m++) {
            mpr_tape *t = rc_model(models[m]);
            if (!t) { tap_skip(1, "a model is missing"); continue; }
            if (k == 0) {
                /* NVRTC there? (jit=1 fails with MPR_ERR_UNSUPPORTED without it;
                 * a 64^3 view first, whose one root tile the views below outgrow) */
                mpr_view v;
                mpr_view_init(&v, 64, 64, 64);
                mpr_image im;
                mpr_status st = mpr_image_alloc(&im, 64, 64, MPR_PIXEL_GRAY16);
                if (st == MPR_OK) {
                    st = mpr_render_3d(be, t, &v, NULL, &im, NULL, NULL);
                    mpr_image_release(&im);
                }
                if (st == MPR_ERR_UNSUPPORTED) {
                    diag("  %s", mpr_backend_errmsg(be));
                    tap_skip(1, "compiled 3D: no NVRTC");
                    tape_done(t);
                    mpr_backend_free(be);
                    return;
                }
            }
            for (int z = 0; z < 2; z++) {
                mpr_view v;
                mpr_view_init(&v, z ? 257 : 160, z ? 190 : 160, z ? 201 : 160);
                if (z) {
                    v.lower[0] = -0.35; v.upper[0] = 0.9; v.lower[1] = -0.8; v.upper[1] = 0.1;
                    mpr_view_perspective(&v, 0.3);
                }
                char name[160];
                snprintf(name, sizeof name, "%s: %s", tun[k], models[m]);
                check(be, name, t, &v, 3);
            }
            if (k == 0 || k == 5) {
                /* depth only: the root's choices by the sign demand
                 * (mpr__gp_params.demand 1), the compiled code guided by
                 * them; the depth must still be the CPU's */
                mpr_view v;
                mpr_view_init(&v, 200, 180, 190);
                mpr_view_perspective(&v, 0.3);
                rc_scene sc = {models[m], t, v, 3, MPR_PIXEL_GRAY8};
                mpr_image d;
                mpr_status st = mpr_image_alloc(&d, v.width, v.height, MPR_PIXEL_GRAY16);
                if (st == MPR_OK) st = mpr_render_3d(be, t, &v, NULL, &d, NULL, NULL);
                const struct ref *ref = reference(&sc);
                rc_result r;
                memset(&r, 0, sizeof r);
                if (st != MPR_OK || ref->st != MPR_OK) r.failed++;
                else depth_differ(&r, &sc, &ref->im.depth, &d);
                mpr_image_release(&d);
                char what[160];
                snprintf(what, sizeof what, "%s: %s depth only", tun[k], models[m]);
                rc_ok(&r, what);
            }
            if (k == 0 || k == 5) {
                mpr_view v;
                mpr_view_init(&v, 256, 256, 256);
                mpr_stats s;
                mpr_render_params p;
                mpr_render_params_init(&p);
                p.stats = &s;
                mpr_image d, n;
                mpr_status st = mpr_image_alloc(&d, 256, 256, MPR_PIXEL_GRAY16);
                if (st == MPR_OK && (st = mpr_image_alloc(&n, 256, 256, MPR_PIXEL_RGB8)) == MPR_OK) {
                    st = mpr_render_3d(be, t, &v, &p, &d, &n, NULL);
                    mpr_image_release(&n);
                }
                mpr_image_release(&d);
                ok(st == MPR_OK && s.levels == 3 && s.points > 0 && s.point_clauses == 0,
                   "%s: %s 256^3 with normals: %u levels, %llu points by the compiled code (%.0f clauses counted)",
                   tun[k], models[m], s.levels, (unsigned long long)s.points, s.point_clauses);
            }
            tape_done(t);
        }
        mpr_backend_free(be);
    }
}

int main(void) {
    const char *list = getenv("MPR_CUDA_TEST_LIST");
    if (list && *list && *list != '0') {
        /* the tuning walk, one a line (bench/gpu-device.sh splits racecheck by it) */
        for (size_t k = 0; k < sizeof walk_tunings / sizeof *walk_tunings; k++) printf("%s\n", walk_tunings[k]);
        return 0;
    }
    gpu = rc_open(BE);
    cpu = rc_open("cpu");
    tap_plan(0);
    diag("device: %s", mpr_backend_device(gpu));
    const char *q = getenv("MPR_CUDA_TEST_QUICK");
    const char *rep = getenv("MPR_CUDA_TEST_REPEAT");
    const char *sw = getenv("MPR_CUDA_TEST_SWITCH");
    if (sw && *sw && atoi(sw) > 0) {
        test_switch(atoi(sw));
    } else if (rep && *rep && atof(rep) > 0) {
        test_repeat(atof(rep));
    } else if (q && *q && *q != '0') {
        test_quick();
    } else {
        /* MPR_CUDA_TEST_PARTS="paths,pool,...": only those parts (to
         * spread the suite over several sanitizer processes) */
        const char *parts = getenv("MPR_CUDA_TEST_PARTS");
#define WANT(p) (!parts || !*parts || strstr(parts, p) != NULL)
        if (WANT("stats")) test_stats();
        if (WANT("paths")) test_paths();
        if (WANT("refuse")) test_refusals();
        if (WANT("pool")) test_tiny_pool();
        if (WANT("switch")) test_switch(0);
        if (WANT("device")) test_on_device();
        if (WANT("leaf")) test_leaf();
        if (WANT("jit3d")) test_leaf3();
        if (WANT("demand")) test_demand();
#undef WANT
    }
    release_refs();
    mpr_backend_free(gpu);
    mpr_backend_free(cpu);
    return tap_done();
}
