/*
 * test-api.c - the backend registry, options and capabilities, the public
 * sample rule, and the allocator hook.
 */
#include "config.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "mpr.h"
#include "tap.h"

/* ---- a counting allocator that can fail the Nth call ------------------ */

static long live_blocks, calls, fail_at = -1;

static void *cnt_malloc(size_t n, void *user) {
    (void)user;
    if (fail_at >= 0 && calls++ == fail_at) return NULL;
    void *p = malloc(n);
    if (p) live_blocks++;
    return p;
}
static void *cnt_realloc(void *p, size_t n, void *user) {
    (void)user;
    if (fail_at >= 0 && calls++ == fail_at) return NULL;
    return realloc(p, n);
}
static void cnt_free(void *p, void *user) {
    (void)user;
    if (p) live_blocks--;
    free(p);
}

static void test_allocator(void) {
    mpr_allocator a = {cnt_malloc, cnt_realloc, cnt_free, NULL}, bad = a, got;
    bad.free = NULL;
    is_int(mpr_set_allocator(&bad), MPR_ERR_INVALID, "an allocator without free is refused");
    is_int(mpr_set_allocator(&a), MPR_OK, "a counting allocator is installed");
    mpr_get_allocator(&got);
    ok(got.malloc == cnt_malloc && got.free == cnt_free, "mpr_get_allocator returns it");
    live_blocks = 0;
    mpr_tree *t = mpr_tree_sub(mpr_tree_add(mpr_tree_square(mpr_tree_x()), mpr_tree_square(mpr_tree_y())),
                               mpr_tree_const(0.5f));
    mpr_tape *tape = NULL;
    ok(t && mpr_tape_compile(t, &tape) == MPR_OK, "compiling under the allocator");
    ok(live_blocks > 0, "  its allocations went through the hook (%ld live)", live_blocks);
    char *text = NULL;
    ok(mpr_tree_print(t, MPR_FORMAT_SEXP, &text, NULL) == MPR_OK && text, "printing: %s", text ? text : "");
    mpr_free(text);
    mpr_tape_free(tape);
    mpr_tree_unref(t);
    /* Trees are hash-consed in a table that outlives them; count again from
     * a second, identical build. */
    long before = live_blocks;
    t = mpr_tree_sub(mpr_tree_add(mpr_tree_square(mpr_tree_x()), mpr_tree_square(mpr_tree_y())),
                     mpr_tree_const(0.5f));
    mpr_tape_compile(t, &tape);
    mpr_tape_free(tape);
    mpr_tree_unref(t);
    is_int(live_blocks, before, "a build and release leaves no block behind");
    /* Every failure point of a compile returns an error and leaks nothing. */
    t = mpr_tree_max(mpr_tree_sin(mpr_tree_x()), mpr_tree_div(mpr_tree_y(), mpr_tree_const(3)));
    long points = 0, bad_status = 0, leaks = 0;
    for (long n = 0; n < 200; n++) {
        calls = 0; fail_at = n;
        before = live_blocks;
        tape = NULL;
        mpr_status st = mpr_tape_compile(t, &tape);
        fail_at = -1;
        if (st == MPR_OK) { mpr_tape_free(tape); break; }
        points++;
        if (st != MPR_ERR_NOMEM || tape) bad_status++;
        if (live_blocks != before) leaks++;
    }
    ok(points > 2 && bad_status == 0 && leaks == 0,
       "mpr_tape_compile: %ld failure points, %ld wrong statuses, %ld leaks", points, bad_status, leaks);
    mpr_tree_unref(t);
    is_int(mpr_set_allocator(NULL), MPR_OK, "the C library's allocator is back");
}

/* ---- registry, options, capabilities ---------------------------------- */

static void count_tile(const mpr_trace_tile *t, void *user) {
    (void)t;
    ++*(long *)user;      /* one thread: the renders below are 16x16 */
}

static void test_registry(void) {
    const char *const *names = mpr_backend_list();
    ok(names && names[0] && !strcmp(names[0], "cpu"), "the cpu backend is listed first");
    int n = 0;
    for (; names[n]; n++) ok(mpr_backend_available(names[n]), "%s is available", names[n]);
    ok(!mpr_backend_available("vulkan") && !mpr_backend_available(NULL), "unknown names are not");
    mpr_backend *be = NULL;
    is_int(mpr_backend_new("vulkan", -1, &be), MPR_ERR_NOBACKEND, "an unknown backend");
    ok(strstr(mpr_errmsg(), "known: cpu, cuda, opencl, opencl-gp") != NULL, "  lists the known ones: %s", mpr_errmsg());
    if (!mpr_backend_available("cuda")) {
        is_int(mpr_backend_new("cuda", -1, &be), MPR_ERR_NOBACKEND, "cuda, not compiled in");
        ok(strstr(mpr_errmsg(), "--with-cuda") != NULL, "  says how to get it");
    }
    mpr_backend_options o;
    mpr_backend_options_init(&o);
    ok(o.device == -1 && o.threads == 0 && o.pool_bytes == 0, "default options");
    o.threads = 3;
    is_int(mpr_backend_new_with("cpu", &o, &be), MPR_OK, "cpu with 3 threads");
    mpr_backend_caps caps;
    is_int(mpr_backend_capabilities(be, &caps), MPR_OK, "capabilities");
    ok(caps.parallelism == 3, "  parallelism follows the option (%u)", caps.parallelism);
    ok(caps.precisions == 7u, "  sound, fast and f64 (%#x)", caps.precisions);
    ok(caps.features == (MPR_CAP_2D | MPR_CAP_3D | MPR_CAP_TRACE), "  2D, 3D and the trace");
    ok(caps.max_size[0] == 65536 && caps.max_size[2] == 65535, "  view limits");
    is_int(mpr_backend_capabilities(be, NULL), MPR_ERR_INVALID, "caps NULL");
    mpr_backend_free(be);
    o.device = -5;
    is_int(mpr_backend_new_with("cpu", &o, &be), MPR_ERR_INVALID, "device -5 is refused");
    is_int(mpr_backend_capabilities(NULL, &caps), MPR_ERR_MISUSE, "capabilities of no backend");
    /* Each backend present refuses what it does not offer, through the
     * wrappers, before rendering. */
    for (int i = 0; names[i]; i++) {
        if (mpr_backend_new(names[i], -1, &be) != MPR_OK) { diag("%s: %s", names[i], mpr_errmsg()); continue; }
        mpr_backend_capabilities(be, &caps);
        mpr_tree *t = mpr_tree_sub(mpr_tree_x(), mpr_tree_const(0.1f));
        mpr_tape *tape = NULL;
        mpr_tape_compile(t, &tape);
        mpr_tree_unref(t);
        mpr_view v;
        mpr_view_init(&v, 16, 16, 0);
        mpr_image img;
        mpr_image_alloc(&img, 16, 16, MPR_PIXEL_GRAY8);
        for (int p = 0; p < 3; p++) {
            mpr_render_params prm;
            mpr_render_params_init(&prm);
            prm.precision = (mpr_precision)p;
            mpr_status st = mpr_render_2d(be, tape, &v, &prm, &img);
            if (caps.precisions & (1u << p)) ok(st == MPR_OK, "%s renders precision %d", names[i], p);
            else ok(st == MPR_ERR_UNSUPPORTED, "%s refuses precision %d: %s", names[i], p, mpr_backend_errmsg(be));
        }
        mpr_render_params prm;
        mpr_render_params_init(&prm);
        long calls = 0;
        prm.trace = count_tile;
        prm.trace_user = &calls;
        mpr_status st = mpr_render_2d(be, tape, &v, &prm, &img);
        if (caps.features & MPR_CAP_TRACE)
            ok(st == MPR_OK && calls > 0, "%s traces its tiles (%ld calls)", names[i], calls);
        else
            ok(st == MPR_ERR_UNSUPPORTED && calls == 0, "%s refuses a trace: %s", names[i], mpr_backend_errmsg(be));
        mpr_image_release(&img);
        mpr_tape_free(tape);
        mpr_backend_free(be);
    }
}

/* ---- the sample rule --------------------------------------------------- */

static void test_samples(void) {
    mpr_view v;
    mpr_view_init(&v, 4, 2, 0);
    float p[3];
    is_int(mpr_view_sample(&v, 2, 0, 0, 0, p), MPR_OK, "sample (0, 0) of a 4x2 slice");
    ok(p[0] == -0.75f && p[1] == -0.5f && p[2] == 0.0f, "  is (-0.75, -0.5, 0): (%g, %g, %g)",
       p[0], p[1], p[2]);
    is_int(mpr_view_sample(&v, 2, 4, 0, 0, p), MPR_ERR_INVALID, "i = width is outside");
    is_int(mpr_view_sample(&v, 4, 0, 0, 0, p), MPR_ERR_INVALID, "dims 4 is refused");
    is_int(mpr_view_sample(NULL, 2, 0, 0, 0, p), MPR_ERR_INVALID, "no view");
    /* Perspective: every sample lies in the box of a block holding it, and
     * the double sample rounds to the float one. */
    mpr_view_init(&v, 37, 29, 23);
    mpr_view_perspective(&v, 0.3);
    v.lower[0] = -2.5; v.upper[0] = 1.25;
    mpr_interval box[3];
    is_int(mpr_view_box(&v, 3, 3, 17, 2, 20, 5, 22, box), MPR_OK, "a box under perspective");
    int inside = 1, rounds = 1;
    for (uint32_t k = 5; k <= 22; k++)
        for (uint32_t j = 2; j <= 20; j++)
            for (uint32_t i = 3; i <= 17; i++) {
                double d[3];
                mpr_view_sample(&v, 3, i, j, k, p);
                mpr_view_sample_d(&v, 3, i, j, k, d);
                for (int a = 0; a < 3; a++) {
                    if (!(p[a] >= box[a].lower && p[a] <= box[a].upper)) inside = 0;
                    if ((float)d[a] != p[a]) rounds = 0;
                }
            }
    ok(inside, "  every sample of the block lies in its box");
    ok(rounds, "  the double samples round to the float ones");
    is_int(mpr_view_box(&v, 3, 5, 4, 0, 0, 0, 0, box), MPR_ERR_INVALID, "a reversed range");
    /* What the renderer samples: a half-plane x < x(i) fills columns 0..i-1. */
    mpr_view_init(&v, 9, 1, 0);
    mpr_view_sample(&v, 2, 5, 0, 0, p);
    mpr_tree *t = mpr_tree_sub(mpr_tree_x(), mpr_tree_const(p[0]));
    mpr_tape *tape = NULL;
    mpr_tape_compile(t, &tape);
    mpr_tree_unref(t);
    mpr_backend *be = NULL;
    mpr_backend_new("cpu", -1, &be);
    mpr_image img;
    mpr_image_alloc(&img, 9, 1, MPR_PIXEL_GRAY8);
    mpr_render_2d(be, tape, &v, NULL, &img);
    const uint8_t *row = img.data;
    int good = 1;
    for (int i = 0; i < 9; i++) good &= row[i] == (i < 5 ? 255 : 0);
    ok(good, "the renderer samples where mpr_view_sample says");
    mpr_image_release(&img);
    mpr_backend_free(be);
    mpr_tape_free(tape);
}

int main(void) {
    tap_plan(0);
    test_allocator();
    test_registry();
    test_samples();
    return tap_done();
}
