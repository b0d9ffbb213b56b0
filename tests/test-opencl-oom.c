/*
 * test-opencl-oom.c - out of memory in the OpenCL backend.
 *
 * The test replaces malloc, calloc, realloc and free (forwarding to glibc's
 * __libc_* entry points) and fails the Nth allocation made directly by
 * libmpr (the caller's address lies in libmpr's mapping); the OpenCL
 * driver's own allocations always succeed, since what is tested is this
 * library's unwinding, not the driver's. For every N until a call no
 * longer reaches the Nth allocation, mpr_backend_new, mpr_render_2d and
 * mpr_render_3d must return MPR_OK or MPR_ERR_NOMEM, hand out nothing on
 * failure, leave no block of theirs allocated, and leave the backend
 * usable: a render after a failed one gives the same image as before.
 */
#define _GNU_SOURCE 1   /* dladdr, dl_iterate_phdr */
#include "config.h"
#include "mpr.h"
#include "tap.h"

#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#ifndef __has_feature
#define __has_feature(x) 0
#endif
#if defined(__GLIBC__) && !defined(__SANITIZE_ADDRESS__) && !__has_feature(address_sanitizer)
#define HAVE_HOOKS 1
#include <dlfcn.h>
#include <link.h>

extern void *__libc_malloc(size_t n);
extern void *__libc_calloc(size_t n, size_t m);
extern void *__libc_realloc(void *p, size_t n);
extern void __libc_free(void *p);

static volatile long fail_at = -1;     /* which libmpr allocation fails; -1 none */
static volatile long seen;             /* libmpr allocations since arming */
static uintptr_t lib_lo, lib_hi;       /* libmpr's mapped range */

/* libmpr's live blocks: a small open-addressing set of pointers. */
#define SET_CAP 4096
static void *set[SET_CAP];
static volatile long live;

static size_t set_slot(void *p) { return ((uintptr_t)p >> 4) * 2654435761u % SET_CAP; }
static void set_add(void *p) {
    size_t i = set_slot(p);
    while (set[i]) i = (i + 1) % SET_CAP;
    set[i] = p;
    live++;
}
static int set_del(void *p) {
    size_t i = set_slot(p);
    while (set[i]) {
        if (set[i] == p) {
            /* Re-insert the rest of the cluster. */
            set[i] = NULL;
            live--;
            for (size_t j = (i + 1) % SET_CAP; set[j]; j = (j + 1) % SET_CAP) {
                void *q = set[j];
                set[j] = NULL;
                live--;
                set_add(q);
            }
            return 1;
        }
        i = (i + 1) % SET_CAP;
    }
    return 0;
}

#define HOOK __attribute__((visibility("default"), noinline))
#define FROM_LIB() ((uintptr_t)__builtin_return_address(0) - lib_lo < lib_hi - lib_lo)

static int hook_fail(int from_lib) {
    if (!from_lib || fail_at < 0) return 0;
    return seen++ == fail_at;
}

HOOK void *malloc(size_t n) {
    int lib = FROM_LIB();
    if (hook_fail(lib)) return NULL;
    void *p = __libc_malloc(n);
    if (p && lib && live < SET_CAP / 2) set_add(p);
    return p;
}

HOOK void *calloc(size_t n, size_t m) {
    int lib = FROM_LIB();
    if (hook_fail(lib)) return NULL;
    void *p = __libc_calloc(n, m);
    if (p && lib && live < SET_CAP / 2) set_add(p);
    return p;
}

HOOK void *realloc(void *q, size_t n) {
    int lib = FROM_LIB();
    if (hook_fail(lib)) return NULL;
    void *p = __libc_realloc(q, n);
    if (p && q != p) {
        int was = q && set_del(q);
        if ((was || (lib && !q)) && live < SET_CAP / 2) set_add(p);
    }
    return p;
}

HOOK void free(void *p) {
    if (p) set_del(p);
    __libc_free(p);
}

static int find_lib(struct dl_phdr_info *info, size_t size, void *data) {
    (void)size;
    if ((uintptr_t)info->dlpi_addr != (uintptr_t)data) return 0;
    for (int i = 0; i < info->dlpi_phnum; i++) {
        const ElfW(Phdr) *ph = &info->dlpi_phdr[i];
        if (ph->p_type != PT_LOAD) continue;
        uintptr_t lo = info->dlpi_addr + ph->p_vaddr, hi = lo + ph->p_memsz;
        if (!lib_lo || lo < lib_lo) lib_lo = lo;
        if (hi > lib_hi) lib_hi = hi;
    }
    return 1;
}

static int locate_lib(void) {
    Dl_info di;
    if (!dladdr((void *)&mpr_version, &di) || !di.dli_fbase) return -1;
    dl_iterate_phdr(find_lib, di.dli_fbase);
    return lib_hi > lib_lo ? 0 : -1;
}
#endif

#ifdef HAVE_HOOKS
static void arm(long n) { seen = 0; fail_at = n; }
static void disarm(void) { fail_at = -1; }

static mpr_tape *sphere(void) {
    const char *s = "(min (- (sqrt (+ (square x) (+ (square y) (square z)))) 0.6) "
                    "(max (- (abs x) 0.9) (- (abs y) 0.2)))";
    mpr_tree *t = NULL;
    mpr_tape *tp = NULL;
    if (mpr_tree_parse(s, strlen(s), MPR_FORMAT_SEXP, 0, &t) == MPR_OK) mpr_tape_compile(t, &tp);
    mpr_tree_unref(t);
    return tp;
}

static void backend_new(void) {
    long n = 0, nomem = 0, other = 0, leaks = 0;
    for (; n < 1000; n++) {
        long before = live;
        mpr_backend *be = NULL;
        arm(n);
        mpr_status st = mpr_backend_new("opencl", -1, &be);
        disarm();
        int reached = seen > n;
        if (st == MPR_OK) mpr_backend_free(be);
        else if (st == MPR_ERR_NOMEM) { nomem++; if (be) other++; }
        else { other++; diag("allocation %ld: %s: %s", n, mpr_status_name(st), mpr_errmsg()); }
        if (live != before) leaks++;
        if (!reached) break;
    }
    ok(other == 0 && leaks == 0 && nomem == n,
       "mpr_backend_new: each of its %ld allocations fails cleanly (%ld NOMEM, %ld leaks)", n,
       nomem, leaks);
}

static void renders(mpr_backend *be, const mpr_tape *tape) {
    mpr_view v2, v3;
    mpr_view_init(&v2, 70, 50, 0);
    mpr_view_init(&v3, 40, 30, 35);
    mpr_view_perspective(&v3, 0.3);
    mpr_image m0 = {0}, m = {0}, d0 = {0}, d = {0}, n0 = {0}, n = {0}, s0 = {0}, s = {0};
    mpr_stats st0;
    mpr_render_params p;
    mpr_render_params_init(&p);
    p.stats = &st0;
    if (mpr_image_alloc(&m0, 70, 50, MPR_PIXEL_GRAY8) || mpr_image_alloc(&m, 70, 50, MPR_PIXEL_GRAY8) ||
        mpr_image_alloc(&d0, 40, 30, MPR_PIXEL_GRAY16) || mpr_image_alloc(&d, 40, 30, MPR_PIXEL_GRAY16) ||
        mpr_image_alloc(&n0, 40, 30, MPR_PIXEL_RGB8) || mpr_image_alloc(&n, 40, 30, MPR_PIXEL_RGB8) ||
        mpr_image_alloc(&s0, 40, 30, MPR_PIXEL_RGB8) || mpr_image_alloc(&s, 40, 30, MPR_PIXEL_RGB8) ||
        mpr_render_2d(be, tape, &v2, &p, &m0) != MPR_OK ||
        mpr_render_3d(be, tape, &v3, &p, &d0, &n0, &s0) != MPR_OK) {
        ok(0, "reference renders");
        goto done;
    }
    for (int dim = 2; dim <= 3; dim++) {
        long k = 0, nomem = 0, other = 0, leaks = 0, wrong = 0;
        for (; k < 1000; k++) {
            long before = live;
            arm(k);
            mpr_status st = dim == 2 ? mpr_render_2d(be, tape, &v2, &p, &m)
                                     : mpr_render_3d(be, tape, &v3, &p, &d, &n, &s);
            disarm();
            int reached = seen > k;
            if (st == MPR_ERR_NOMEM) nomem++;
            else if (st != MPR_OK) other++;
            if (live != before) leaks++;
            /* After a failure the next render must be whole again. */
            st = dim == 2 ? mpr_render_2d(be, tape, &v2, &p, &m)
                          : mpr_render_3d(be, tape, &v3, &p, &d, &n, &s);
            if (st != MPR_OK ||
                (dim == 2 ? memcmp(m.data, m0.data, m.stride * m.height)
                          : memcmp(d.data, d0.data, d.stride * d.height) ||
                                memcmp(n.data, n0.data, n.stride * n.height) ||
                                memcmp(s.data, s0.data, s.stride * s.height)))
                wrong++;
            if (!reached) break;
        }
        ok(other == 0 && leaks == 0 && wrong == 0 && nomem == k,
           "mpr_render_%dd: each of its %ld allocations fails cleanly (%ld NOMEM, %ld leaks, "
           "%ld wrong images after)", dim, k, nomem, leaks, wrong);
    }
done:
    mpr_image_release(&m0); mpr_image_release(&m);
    mpr_image_release(&d0); mpr_image_release(&d);
    mpr_image_release(&n0); mpr_image_release(&n);
    mpr_image_release(&s0); mpr_image_release(&s);
}
#endif

int main(void) {
#ifndef HAVE_HOOKS
    tap_skip_all("allocation hooks need glibc without sanitizers");
#else
    if (locate_lib() != 0) tap_skip_all("cannot find libmpr's mapping");
    mpr_backend *be = NULL;
    mpr_status st = mpr_backend_new("opencl", -1, &be);
    if (st == MPR_ERR_NOBACKEND || st == MPR_ERR_UNSUPPORTED) {
        char why[1200];
        snprintf(why, sizeof why, "no usable OpenCL device: %s", mpr_errmsg());
        tap_skip_all(why);
    }
    tap_plan(0);
    if (!ok(st == MPR_OK, "OpenCL backend created")) return tap_done();
    mpr_tape *tape = sphere();
    ok(tape != NULL, "tape compiled");
    backend_new();
    if (tape) renders(be, tape);
    mpr_backend_free(be);
    mpr_tape_free(tape);
    return tap_done();
#endif
}
