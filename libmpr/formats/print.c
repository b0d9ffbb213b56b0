/*
 * print.c - writes trees as S-expressions and as SSA (.vm) text.
 *
 * Both printers walk the DAG with explicit stacks, so depth costs heap, not
 * C stack. The SSA printer writes each distinct node once, children before
 * parents. The S-expression printer first measures the expanded text
 * exactly (a shared node counts once per occurrence), refuses what would be
 * too long, then writes into one allocation of the right size.
 *
 * Constants (doubles) are written in the shortest form that reads back to
 * the same bits. NaN has no token (the readers refuse NaN literals), so a
 * NaN constant is written as the expression inf - inf, negated when the
 * sign differs from the NaN that subtraction gives; the readers fold that
 * back into a NaN constant of the same sign. Free variables are written
 * as "var NAME VALUE" with names unique in the output (mpr__namer); a NaN
 * value cannot be written (MPR_ERR_INVALID).
 */
#include "config.h"
#include "core/errors.h"
#include "core/util.h"
#include "formats/formats.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* A growable stack of node pointers. */
typedef struct mpr__pstack {
    const mpr_tree **p;
    size_t n, cap;
} mpr__pstack;

static int mpr__ps_push(mpr__pstack *s, const mpr_tree *t) {
    if (s->n == s->cap) {
        size_t cap = s->cap ? s->cap * 2 : 256;
        const mpr_tree **np = mpr__realloc(s->p, cap * sizeof *np);
        if (!np) return -1;
        s->p = np;
        s->cap = cap;
    }
    s->p[s->n++] = t;
    return 0;
}

/* The S-expression name of an operation; negation is written as unary '-'
 * like the seed's notation. */
static const char *mpr__sx_name(int op) {
    return op == MPR_OP_NEG ? "-" : mpr_op_name(op);
}

/* Whether a NaN constant must be written negated: its sign differs from
 * that of inf - inf as the tree constructors fold it. *neg gets the answer;
 * returns -1 when memory ran out. */
static int mpr__nan_sign(double v, int *neg) {
    mpr_tree *t = mpr_tree_sub(mpr_tree_const(INFINITY), mpr_tree_const(INFINITY));
    if (!t) return -1;
    double d = mpr_tree_value_d(t);
    mpr_tree_unref(t);
    *neg = (signbit(v) != 0) != (signbit(d) != 0);
    return 0;
}

/* The text "NAME VALUE" of a variable (from mpr__malloc, *n bytes):
 * MPR_ERR_INVALID for a NaN value, MPR_ERR_NOMEM (the message is set). */
static mpr_status mpr__var_text(mpr__namer *nm, const mpr_tree *v, char **text, size_t *n) {
    double d = mpr_tree_value_d(v);
    char num[32];
    if (!mpr__format_double(d, num)) {
        const char *own = mpr_tree_var_name(v);
        return mpr__fail(MPR_ERR_INVALID, "variable '%s' has the value NaN, which the text formats "
                         "cannot write", own ? own : "(unnamed)");
    }
    const char *name = mpr__namer_get(nm, v);
    if (!name) return mpr__fail(MPR_ERR_NOMEM, "out of memory printing a tree");
    size_t len = strlen(name) + 1 + strlen(num);
    char *t = mpr__malloc(len + 1);
    if (!t) return mpr__fail(MPR_ERR_NOMEM, "out of memory printing a tree");
    snprintf(t, len + 1, "%s %s", name, num);
    *text = t;
    *n = len;
    return MPR_OK;
}

/* ---- SSA ----------------------------------------------------------- */

static mpr_status mpr__print_vm(const mpr_tree *root, mpr__sbuf *b, mpr__namer *nm) {
    mpr__pmap ids;
    mpr__pstack s = {NULL, 0, 0};
    mpr_status st = MPR_OK;
    uint32_t next = 0;
    if (mpr__pmap_init(&ids, 1024) != 0) return mpr__fail(MPR_ERR_NOMEM, "out of memory");
    if (mpr__ps_push(&s, root) != 0) st = MPR_ERR_NOMEM;
    while (st == MPR_OK && s.n) {
        const mpr_tree *t = s.p[s.n - 1];
        if (mpr__pmap_get(&ids, t)) { s.n--; continue; }
        const mpr_tree *l = mpr_tree_lhs(t), *r = mpr_tree_rhs(t);
        int pending = 0;
        /* The right operand goes below the left, so the left gets the
         * smaller id. */
        if (r && !mpr__pmap_get(&ids, r)) {
            if (mpr__ps_push(&s, r) != 0) { st = MPR_ERR_NOMEM; break; }
            pending = 1;
        }
        if (l && !mpr__pmap_get(&ids, l)) {
            if (mpr__ps_push(&s, l) != 0) { st = MPR_ERR_NOMEM; break; }
            pending = 1;
        }
        if (pending) continue;
        s.n--;
        if (next >= UINT32_MAX - 3) { st = MPR_ERR_LIMIT; break; }
        int op = mpr_tree_op(t);
        if (op == MPR_OP_VAR) {
            char *text = NULL;
            size_t n;
            mpr_status vs = mpr__var_text(nm, t, &text, &n);
            if (vs != MPR_OK) {
                mpr__free(s.p);
                mpr__pmap_free(&ids);
                return vs;
            }
            mpr__sbuf_printf(b, "_%x var ", next);
            mpr__sbuf_put(b, text, n);
            mpr__sbuf_put(b, "\n", 1);
            mpr__free(text);
        } else if (op == MPR_OP_CONST) {
            double v = mpr_tree_value_d(t);
            char num[32];
            if (isnan(v)) {
                int neg;
                if (mpr__nan_sign(v, &neg) != 0) { st = MPR_ERR_NOMEM; break; }
                mpr__sbuf_printf(b, "_%x const inf\n_%x sub _%x _%x\n", next, next + 1,
                                 next, next);
                next += 2;
                if (neg) {
                    mpr__sbuf_printf(b, "_%x neg _%x\n", next, next - 1);
                    next++;
                }
                next--;         /* the id of the last line written */
            } else {
                mpr__format_double(v, num);
                mpr__sbuf_printf(b, "_%x const %s\n", next, num);
            }
        } else if (!l) {
            mpr__sbuf_printf(b, "_%x %s\n", next, mpr_op_vm_name(op));
        } else if (!r) {
            mpr__sbuf_printf(b, "_%x %s _%x\n", next, mpr_op_vm_name(op),
                             *mpr__pmap_get(&ids, l));
        } else {
            mpr__sbuf_printf(b, "_%x %s _%x _%x\n", next, mpr_op_vm_name(op),
                             *mpr__pmap_get(&ids, l), *mpr__pmap_get(&ids, r));
        }
        if (b->failed || mpr__pmap_put(&ids, t, next) != 0) { st = MPR_ERR_NOMEM; break; }
        next++;
    }
    mpr__free(s.p);
    mpr__pmap_free(&ids);
    if (st == MPR_OK && b->failed) st = MPR_ERR_NOMEM;
    if (st == MPR_ERR_LIMIT) return mpr__fail(st, "too many nodes for the SSA printer");
    if (st != MPR_OK) return mpr__fail(st, "out of memory printing a tree");
    return MPR_OK;
}

/* ---- S-expression -------------------------------------------------- */

/* What the measuring pass learns about each distinct node. */
typedef struct mpr__sxinfo {
    size_t len;          /* length of its expanded text */
    uint32_t tok;        /* leaves: offset of the token in the pool */
    uint32_t tok_len;
} mpr__sxinfo;

/* One item of the writing pass: a node, or a single character to write. */
typedef struct mpr__sxitem {
    const mpr_tree *t;
    char c;
} mpr__sxitem;

static size_t mpr__sat_add(size_t a, size_t b) {
    return a > SIZE_MAX - b ? SIZE_MAX : a + b;
}

static mpr_status mpr__print_sexp(const mpr_tree *root, char **out, size_t *outlen, mpr__namer *nm) {
    mpr__pmap idx;
    mpr__pstack s = {NULL, 0, 0};
    mpr__sxinfo *info = NULL;
    size_t ninfo = 0, capinfo = 0;
    mpr__sbuf pool = {NULL, 0, 0, 0};
    mpr__sxitem *items = NULL;
    size_t nitems = 0, capitems = 0;
    char *text = NULL;
    mpr_status st = MPR_OK, vst = MPR_OK;
    if (mpr__pmap_init(&idx, 1024) != 0) return mpr__fail(MPR_ERR_NOMEM, "out of memory");

    /* Measure. */
    if (mpr__ps_push(&s, root) != 0) st = MPR_ERR_NOMEM;
    while (st == MPR_OK && s.n) {
        const mpr_tree *t = s.p[s.n - 1];
        if (mpr__pmap_get(&idx, t)) { s.n--; continue; }
        const mpr_tree *l = mpr_tree_lhs(t), *r = mpr_tree_rhs(t);
        int pending = 0;
        if (r && !mpr__pmap_get(&idx, r)) {
            if (mpr__ps_push(&s, r) != 0) { st = MPR_ERR_NOMEM; break; }
            pending = 1;
        }
        if (l && !mpr__pmap_get(&idx, l)) {
            if (mpr__ps_push(&s, l) != 0) { st = MPR_ERR_NOMEM; break; }
            pending = 1;
        }
        if (pending) continue;
        s.n--;
        if (ninfo == capinfo) {
            size_t cap = capinfo ? capinfo * 2 : 256;
            mpr__sxinfo *ni = cap > UINT32_MAX ? NULL : mpr__realloc(info, cap * sizeof *ni);
            if (!ni) { st = MPR_ERR_NOMEM; break; }
            info = ni;
            capinfo = cap;
        }
        mpr__sxinfo *in = &info[ninfo];
        int op = mpr_tree_op(t);
        if (!l) {
            char num[32];
            const char *tok = num;
            char *vtext = NULL;
            size_t n;
            if (op == MPR_OP_VAR) {
                char *body = NULL;
                size_t bn;
                if ((vst = mpr__var_text(nm, t, &body, &bn)) != MPR_OK) { st = vst; break; }
                vtext = mpr__malloc(bn + 8);
                if (!vtext) { mpr__free(body); st = MPR_ERR_NOMEM; break; }
                n = (size_t)snprintf(vtext, bn + 8, "(var %s)", body);
                mpr__free(body);
                tok = vtext;
            } else if (op == MPR_OP_CONST) {
                double v = mpr_tree_value_d(t);
                if (isnan(v)) {
                    int neg;
                    if (mpr__nan_sign(v, &neg) != 0) { st = MPR_ERR_NOMEM; break; }
                    tok = neg ? "(- (- inf inf))" : "(- inf inf)";
                    n = strlen(tok);
                } else {
                    n = mpr__format_double(v, num);
                }
            } else {
                tok = op == MPR_OP_VAR_X ? "x" : op == MPR_OP_VAR_Y ? "y" : "z";
                n = 1;
            }
            if (pool.n > UINT32_MAX - 64 - n) { mpr__free(vtext); st = MPR_ERR_LIMIT; break; }
            in->tok = (uint32_t)pool.n;
            in->tok_len = (uint32_t)n;
            mpr__sbuf_put(&pool, tok, n);
            mpr__free(vtext);
            if (pool.failed) { st = MPR_ERR_NOMEM; break; }
            in->len = n;
        } else {
            /* "(" name " " a [" " b] ")" */
            size_t n = 3 + strlen(mpr__sx_name(op));
            n = mpr__sat_add(n, info[*mpr__pmap_get(&idx, l)].len);
            if (r) n = mpr__sat_add(n + 1, info[*mpr__pmap_get(&idx, r)].len);
            in->len = n;
            in->tok = in->tok_len = 0;
        }
        if (mpr__pmap_put(&idx, t, (uint32_t)ninfo) != 0) { st = MPR_ERR_NOMEM; break; }
        ninfo++;
    }
    size_t total = 0;
    if (st == MPR_OK) {
        total = info[*mpr__pmap_get(&idx, root)].len;
        if (total > MPR__SEXP_MAX_TEXT) st = MPR_ERR_LIMIT;
    }
    if (st == MPR_OK && !(text = mpr__malloc(total + 2))) st = MPR_ERR_NOMEM;

    /* Write. */
    size_t w = 0;
    if (st == MPR_OK) {
        capitems = 256;
        items = mpr__malloc(capitems * sizeof *items);
        if (!items) st = MPR_ERR_NOMEM;
        else items[nitems++] = (mpr__sxitem){root, 0};
    }
    while (st == MPR_OK && nitems) {
        mpr__sxitem it = items[--nitems];
        if (!it.t) { text[w++] = it.c; continue; }
        const mpr_tree *l = mpr_tree_lhs(it.t), *r = mpr_tree_rhs(it.t);
        if (!l) {
            const mpr__sxinfo *in = &info[*mpr__pmap_get(&idx, it.t)];
            memcpy(text + w, pool.p + in->tok, in->tok_len);
            w += in->tok_len;
            continue;
        }
        const char *name = mpr__sx_name(mpr_tree_op(it.t));
        size_t nn = strlen(name);
        text[w++] = '(';
        memcpy(text + w, name, nn);
        w += nn;
        text[w++] = ' ';
        if (capitems - nitems < 4) {
            mpr__sxitem *ni = mpr__realloc(items, capitems * 2 * sizeof *ni);
            if (!ni) { st = MPR_ERR_NOMEM; break; }
            items = ni;
            capitems *= 2;
        }
        items[nitems++] = (mpr__sxitem){NULL, ')'};
        if (r) {
            items[nitems++] = (mpr__sxitem){r, 0};
            items[nitems++] = (mpr__sxitem){NULL, ' '};
        }
        items[nitems++] = (mpr__sxitem){l, 0};
    }
    if (st == MPR_OK) {
        text[w++] = '\n';
        text[w] = '\0';
        *out = text;
        *outlen = w;
        text = NULL;
    }
    mpr__free(text);
    mpr__free(items);
    mpr__free(pool.p);
    mpr__free(info);
    mpr__free(s.p);
    mpr__pmap_free(&idx);
    if (vst != MPR_OK) return vst;      /* its message is set */
    if (st == MPR_ERR_LIMIT)
        return mpr__fail(st, "the S-expression would be longer than %zu bytes "
                         "(shared subexpressions are repeated); write SSA instead",
                         MPR__SEXP_MAX_TEXT);
    if (st != MPR_OK) return mpr__fail(st, "out of memory printing a tree");
    return MPR_OK;
}

MPR_API mpr_status mpr_tree_print(const mpr_tree *t, mpr_format fmt, char **out,
                                  size_t *len) {
    if (len) *len = 0;
    if (!out) return mpr__fail(MPR_ERR_INVALID, "mpr_tree_print: out is NULL");
    *out = NULL;
    if (!t) return mpr__fail(MPR_ERR_INVALID, "mpr_tree_print: the tree is NULL");
    size_t n = 0;
    mpr_status st;
    if (fmt != MPR_FORMAT_SEXP && fmt != MPR_FORMAT_VM)
        return mpr__fail(MPR_ERR_INVALID,
                         "mpr_tree_print: format %d cannot be written (SEXP or VM only)",
                         (int)fmt);
    mpr__namer nm = {{NULL, 0, 0}, 0};
    if (mpr__namer_reserve(&nm, t) != 0) {
        mpr__namer_release(&nm);
        return mpr__fail(MPR_ERR_NOMEM, "out of memory printing a tree");
    }
    if (fmt == MPR_FORMAT_SEXP) {
        st = mpr__print_sexp(t, out, &n, &nm);
    } else {
        mpr__sbuf b = {NULL, 0, 0, 0};
        st = mpr__print_vm(t, &b, &nm);
        if (st == MPR_OK) { *out = b.p; n = b.n; }
        else mpr__free(b.p);
    }
    mpr__namer_release(&nm);
    if (st == MPR_OK && len) *len = n;
    return st;
}
