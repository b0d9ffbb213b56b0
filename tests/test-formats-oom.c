/*
 * test-formats-oom.c - out of memory in the readers and printers.
 *
 * The test replaces malloc, calloc, realloc and free (tests/alloc-hook.h)
 * to make the Nth allocation fail. For every
 * N until a call no longer reaches the Nth allocation, each reader and
 * printer must return MPR_OK or MPR_ERR_NOMEM, hand out nothing on failure,
 * and leave exactly as many blocks allocated as before the call (the tree
 * table itself is grown beforehand so that it does not count).
 */
#include "mpr.h"
#include "tap.h"

#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "alloc-hook.h"

#if ALLOC_HOOKS
/* Runs parse or print with allocation N failing, for N = 0, 1, ...;
 * returns the number of failure points tried, or -1 on a wrong result. */
static long sweep_parse(const char *data, size_t len, mpr_format fmt) {
    /* The expected tree is kept only as text: while it is alive, parsing
     * would find every node already made and allocate none. */
    mpr_tree *want = NULL;
    char *want_text = NULL, *got_text = NULL;
    if (mpr_tree_parse(data, len, fmt, 0, &want) != MPR_OK) return -1;
    mpr_tree_print(want, MPR_FORMAT_VM, &want_text, NULL);
    mpr_tree_unref(want);
    if (!want_text) return -1;
    for (long n = 0;; n++) {
        long before = alloc_live;
        mpr_tree *t = (mpr_tree *)(uintptr_t)1;
        alloc_seen = 0;
        alloc_fail_at = n;
        mpr_status st = mpr_tree_parse(data, len, fmt, 0, &t);
        alloc_fail_at = -1;
        int hit = alloc_seen > n;
        if (st == MPR_OK) {
            mpr_tree_print(t, MPR_FORMAT_VM, &got_text, NULL);
            mpr_tree_unref(t);
            int same = got_text && strcmp(got_text, want_text) == 0;
            free(got_text);
            got_text = NULL;
            if (!same) {
                diag("allocation %ld: a different tree", n);
                free(want_text);
                return -1;
            }
        } else if (st != MPR_ERR_NOMEM || t != NULL) {
            diag("allocation %ld: %s (%s)", n, mpr_status_name(st), mpr_errmsg());
            free(want_text);
            return -1;
        }
        if (alloc_live != before) {
            diag("allocation %ld: %ld blocks leaked", n, alloc_live - before);
            free(want_text);
            return -1;
        }
        if (!hit) {
            free(want_text);
            return n;
        }
    }
}

static long sweep_print(const mpr_tree *t, mpr_format fmt) {
    for (long n = 0;; n++) {
        long before = alloc_live;
        char *s = (char *)1;
        size_t len = 7;
        alloc_seen = 0;
        alloc_fail_at = n;
        mpr_status st = mpr_tree_print(t, fmt, &s, &len);
        alloc_fail_at = -1;
        int hit = alloc_seen > n;
        if (st == MPR_OK) {
            free(s);
        } else if (st != MPR_ERR_NOMEM || s != NULL || len != 0) {
            return -1;
        }
        if (alloc_live != before) {
            diag("allocation %ld: %ld blocks leaked", n, alloc_live - before);
            return -1;
        }
        if (!hit) return n;
    }
}
#endif

int main(void) {
#if !ALLOC_HOOKS
    tap_skip_all("allocation hooks need glibc without AddressSanitizer");
#else
    tap_plan(0);
    static const char sexp[] =
        "(min (+ x y z) (* x 2 -3.5e-2) (- x) (- x y) (/ x .5)\n"
        " (max (abs x) (neg y) (sin z) (cos x) (tan y) (asin z))\n"
        " (acos x) (atan y) (atan y x) (atan2 x y) (exp z) (log x) (pow x 2)\n"
        " (mod y 1.5) (sqrt x) (square y) z inf)";
    static const char vm[] =
        "# comment\na var-x\nb var-y\nc var-z\nd const -2.5\ne add a b\nf sub e c\n"
        "g mul f d\nh div g d\ni min h a\nj max i b\nk neg j\nl square k\nm sqrt l\n"
        "n abs m\no sin n\np cos o\nq tan p\nr asin q\ns acos r\nt atan s\nu exp t\n"
        "v ln u\nw atan2 v a\nx pow w d\ny mod x d\n";
    static const unsigned char frep[] = {
        'T', '"', '"', '"', '"',
        2, 3, 7, 0, 0, 0, 0, 7, 1, 0, 0, 0,            /* x y x^2 y^2 */
        20, 3, 0, 0, 0, 2, 0, 0, 0, 8, 4, 0, 0, 0,    /* add, sqrt */
        1, 0, 0, 0x80, 0x3f, 24, 6, 0, 0, 0, 5, 0, 0, 0,  /* 1, sub */
        19, 7, 0, 0, 0, 0xff, 0xff};                   /* recip */

    /* Grow the tree table now, so that growth inside a sweep does not look
     * like a leak. */
    mpr_tree *keep[3] = {NULL, NULL, NULL};
    mpr_tree_parse(sexp, strlen(sexp), MPR_FORMAT_SEXP, 0, &keep[0]);
    mpr_tree_parse(vm, strlen(vm), MPR_FORMAT_VM, 0, &keep[1]);
    mpr_tree_parse((const char *)frep, sizeof frep, MPR_FORMAT_FREP, 0, &keep[2]);
    ok(keep[0] && keep[1] && keep[2], "inputs parse");
    for (int i = 0; i < 3; i++) mpr_tree_unref(keep[i]);

    long n = sweep_parse(sexp, strlen(sexp), MPR_FORMAT_SEXP);
    ok(n > 10, "S-expression reader: every allocation failure is MPR_ERR_NOMEM, no leak (%ld)", n);
    n = sweep_parse(vm, strlen(vm), MPR_FORMAT_VM);
    ok(n > 10, "SSA reader: every allocation failure is MPR_ERR_NOMEM, no leak (%ld)", n);
    n = sweep_parse((const char *)frep, sizeof frep, MPR_FORMAT_FREP);
    ok(n > 5, ".frep reader: every allocation failure is MPR_ERR_NOMEM, no leak (%ld)", n);

    mpr_tree *t = NULL;
    mpr_tree_parse(sexp, strlen(sexp), MPR_FORMAT_SEXP, 0, &t);
    mpr_tree *nan = mpr_tree_add(mpr_tree_ref(t), mpr_tree_sqrt(mpr_tree_const(-1)));
    n = sweep_print(nan, MPR_FORMAT_SEXP);
    ok(n > 3, "S-expression printer: allocation failures are MPR_ERR_NOMEM, no leak (%ld)", n);
    n = sweep_print(nan, MPR_FORMAT_VM);
    ok(n > 3, "SSA printer: allocation failures are MPR_ERR_NOMEM, no leak (%ld)", n);
    mpr_tree_unref(nan);
    mpr_tree_unref(t);
    return tap_done();
#endif
}
