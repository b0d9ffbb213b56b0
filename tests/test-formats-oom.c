/*
 * test-formats-oom.c - out of memory in the readers and printers, through
 * the allocator hook (tests/alloc-hook.h): for every N until a call no
 * longer reaches the Nth allocation, each reader and printer returns MPR_OK
 * or MPR_ERR_NOMEM, hands out nothing on failure (a reader that succeeds
 * gives the right tree), and leaves exactly as many blocks allocated as
 * before the call (the tree table itself is grown beforehand so that it
 * does not count).
 */
#include "mpr.h"
#include "alloc-hook.h"
#include "tap.h"

#include <stdint.h>
#include <string.h>

/* A reader's input and the tree it must give, as text: while the expected
 * tree is alive, parsing would find every node already made and allocate
 * none. */
typedef struct parse_case {
    const char *data;
    size_t len;
    mpr_format fmt;
    char *want;
} parse_case;

static mpr_status do_parse(void *ctx) {
    parse_case *c = ctx;
    mpr_tree *t = (mpr_tree *)(uintptr_t)1;
    mpr_status st = mpr_tree_parse(c->data, c->len, c->fmt, 0, &t);
    if (st != MPR_OK) return t == NULL ? st : MPR_ERR_INTERNAL;
    char *got = NULL;
    alloc_pause();
    mpr_tree_print(t, MPR_FORMAT_VM, &got, NULL);
    mpr_tree_unref(t);
    int same = got && strcmp(got, c->want) == 0;
    mpr_free(got);
    alloc_resume();
    if (!same) diag("a different tree");
    return same ? MPR_OK : MPR_ERR_INTERNAL;
}

static long sweep_parse(const char *data, size_t len, mpr_format fmt) {
    parse_case c = {data, len, fmt, NULL};
    mpr_tree *want = NULL;
    if (mpr_tree_parse(data, len, fmt, 0, &want) != MPR_OK) return -1;
    mpr_tree_print(want, MPR_FORMAT_VM, &c.want, NULL);
    mpr_tree_unref(want);
    if (!c.want) return -1;
    long n = alloc_sweep("reader", do_parse, NULL, &c);
    mpr_free(c.want);
    return n;
}

typedef struct print_case { const mpr_tree *t; mpr_format fmt; } print_case;

static mpr_status do_print(void *ctx) {
    print_case *c = ctx;
    char *s = (char *)1;
    size_t len = 7;
    mpr_status st = mpr_tree_print(c->t, c->fmt, &s, &len);
    if (st == MPR_OK) mpr_free(s);
    else if (s != NULL || len != 0) return MPR_ERR_INTERNAL;
    return st;
}

static long sweep_print(const mpr_tree *t, mpr_format fmt) {
    print_case c = {t, fmt};
    return alloc_sweep("printer", do_print, NULL, &c);
}

int main(void) {
    alloc_hook_install();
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
}
