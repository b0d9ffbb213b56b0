/*
 * fuzz-common.h - what the three libFuzzer targets share: after a
 * successful parse, the tree must print in both text formats and read back
 * as the very same node (hash-consing makes that pointer equality), or,
 * when it holds free variables (each read makes new ones), as the same
 * expression up to the identity of the variables (tree-equiv.h); and the
 * incremental reader (formats.h) fed the input in chunks, each time in a
 * fresh buffer of exactly the bytes that have arrived (so AddressSanitizer
 * catches any look past them), must give the same tree (the same names of
 * variables too), or the same status and message. Anything else - a
 * crash, a leak, a status other than OK, PARSE or NOMEM, a tree with an
 * error or an error with a tree - aborts.
 */
#ifndef MPR_FUZZ_COMMON_H
#define MPR_FUZZ_COMMON_H

#include "mpr.h"
#include "formats/formats.h"
#include "../tree-equiv.h"

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Expanded size of t (shared nodes counted per occurrence), saturating at
 * `cap`; small memo keyed by address. Inputs are at most a few KiB, so the
 * recursion is shallow. */
typedef struct fuzz_memo {
    const mpr_tree *key[1 << 14];
    uint64_t val[1 << 14];
} fuzz_memo;

static uint64_t fuzz_expanded(fuzz_memo *m, const mpr_tree *t, uint64_t cap, int depth) {
    if (!t) return 0;
    if (depth > 20000) return cap;
    size_t h = ((uintptr_t)t >> 4) & ((1 << 14) - 1);
    for (size_t i = 0; i < 64; i++) {
        size_t j = (h + i) & ((1 << 14) - 1);
        if (m->key[j] == t) return m->val[j];
        if (!m->key[j]) break;
    }
    uint64_t n = 1 + fuzz_expanded(m, mpr_tree_lhs(t), cap, depth + 1) +
                 fuzz_expanded(m, mpr_tree_rhs(t), cap, depth + 1);
    if (n > cap) n = cap;
    for (size_t i = 0; i < 64; i++) {
        size_t j = (h + i) & ((1 << 14) - 1);
        if (!m->key[j]) { m->key[j] = t; m->val[j] = n; return n; }
    }
    /* The memo is full here: give up rather than recount (which could
     * take exponential time). */
    return cap;
}

static void fuzz_round_trip(const mpr_tree *t, mpr_format fmt) {
    char *text = NULL;
    size_t len = 0;
    mpr_status st = mpr_tree_print(t, fmt, &text, &len);
    if (st == MPR_ERR_NOMEM || st == MPR_ERR_LIMIT) return;
    if (st != MPR_OK || !text || strlen(text) != len) {
        fprintf(stderr, "print failed: %s\n", mpr_errmsg());
        abort();
    }
    mpr_tree *back = NULL;
    st = mpr_tree_parse(text, len, fmt, 0, &back);
    if (st != MPR_OK || !tree_equiv(t, back)) {
        fprintf(stderr, "round trip (%s) failed: %s\n%.*s\n",
                fmt == MPR_FORMAT_SEXP ? "sexp" : "vm", mpr_errmsg(),
                len > 2000 ? 2000 : (int)len, text);
        abort();
    }
    mpr_tree_unref(back);
    free(text);
}

/* Feeds (data, size) to the incremental reader in chunks of 1 to 64 bytes
 * (the sizes follow from the data) and compares with the whole parse. */
static void fuzz_chunked(const uint8_t *data, size_t size, mpr_format fmt, unsigned flags,
                         mpr_status want, const mpr_tree *want_tree, const char *want_msg) {
    if (fmt == MPR_FORMAT_AUTO) fmt = mpr__sniff((const char *)data, size);
    mpr__reader r = {fmt, flags, NULL, 0, 0, 0, NULL};
    uint32_t h = 2166136261u;
    for (size_t i = 0; i < size && i < 16; i++) h = (h ^ data[i]) * 16777619u;
    size_t len = 0;
    mpr_tree *t = NULL;
    mpr_status st;
    for (;;) {
        size_t step = 1 + (h >> 26);            /* 1..64 */
        h = h * 1103515245u + 12345u;
        len = size - len < step ? size : len + step;
        char *copy = malloc(len ? len : 1);
        if (!copy) abort();
        if (len) memcpy(copy, data, len);
        r.data = copy;
        r.len = len;
        r.eof = len == size;
        st = mpr__reader_feed(&r, &t);
        free(copy);
        if (st != MPR_OK || t) break;
        if (r.eof || r.resume > len) {
            fprintf(stderr, "the reader wants more after the end (resume %zu of %zu)\n",
                    r.resume, len);
            abort();
        }
    }
    if (st == MPR_ERR_NOMEM) return;       /* under libFuzzer's malloc limit */
    int same = st == want && (st != MPR_OK || tree_equiv_named(t, want_tree));
    if (!same || (st != MPR_OK && strcmp(mpr_errmsg(), want_msg) != 0)) {
        fprintf(stderr, "chunked read differs: %s \"%s\" vs whole %s \"%s\"\n",
                mpr_status_name(st), st == MPR_OK ? "" : mpr_errmsg(), mpr_status_name(want),
                want_msg);
        abort();
    }
    mpr_tree_unref(t);
}

/* Parses (data, size) as fmt with flags and checks everything above. */
static void fuzz_one(const uint8_t *data, size_t size, mpr_format fmt, unsigned flags) {
    static fuzz_memo memo;
    static char msg[1100];
    mpr_tree *t = (mpr_tree *)(uintptr_t)1;
    mpr_status st = mpr_tree_parse((const char *)data, size, fmt, flags, &t);
    snprintf(msg, sizeof msg, "%s", st == MPR_OK ? "" : mpr_errmsg());
    if (st != MPR_ERR_NOMEM) fuzz_chunked(data, size, fmt, flags, st, st == MPR_OK ? t : NULL, msg);
    if (st != MPR_OK) {
        if (t != NULL || (st != MPR_ERR_PARSE && st != MPR_ERR_NOMEM)) {
            fprintf(stderr, "bad failure: %s %s\n", mpr_status_name(st), mpr_errmsg());
            abort();
        }
        if (mpr_errmsg()[0] == '\0') abort();
        return;
    }
    if (!t) abort();
    fuzz_round_trip(t, MPR_FORMAT_VM);
    memset(&memo, 0, sizeof memo);
    if (fuzz_expanded(&memo, t, 1u << 20, 0) < (1u << 20))
        fuzz_round_trip(t, MPR_FORMAT_SEXP);
    mpr_tree_unref(t);
}

#endif /* MPR_FUZZ_COMMON_H */
