/*
 * read-sexp.c - the S-expression reader.
 *
 *   expr   := number | x | y | z | X | Y | Z | '(' op expr... ')'
 *           | '(' var name [number] ')'
 *   number := [+-]? (digits ['.' digits?] | '.' digits) ([eE] [+-]? digits)?
 *             | [+-]? inf
 *
 * Numbers are read to the nearest double. A name of a free variable stands
 * for the same variable wherever it appears in the input.
 *
 * The reader is a loop over tokens with its own stack of open lists on the
 * heap, so nesting depth costs memory, never C stack. Each open list keeps
 * one partial result: n-ary operators fold their operands left as they
 * arrive, so a list of any length holds one tree reference.
 *
 * It is incremental (formats.h): a token is acted on only once the byte
 * after it has arrived (or the input has ended), and a step that finds the
 * end of what has arrived changes nothing and asks for more, to be redone
 * from the token's start. Checks that need only what came before a token
 * (an operand too many, text after the expression) are made before the
 * token is complete, so such input fails however long the token runs; so
 * does an atom longer than MPR__NUM_MAX, which can only be an error (a
 * variable's name is never a bare atom: it comes inside '(var ...)', and
 * the value there too fails as soon as it is that long).
 */
#include "config.h"
#include "core/errors.h"
#include "formats/formats.h"

#include <stdlib.h>
#include <string.h>

/* How an operator takes its operands. */
enum {
    MPR__K_UNARY,      /* exactly 1 */
    MPR__K_BINARY,     /* exactly 2 */
    MPR__K_NARY,       /* 2 or more, folded left */
    MPR__K_MINUS,      /* 1 (neg) or 2 (sub) */
    MPR__K_ATAN        /* 1 (atan) or 2 (atan2) */
};

typedef struct mpr__frame {
    mpr_tree *acc;     /* the operand, or the fold of the operands so far */
    size_t open;       /* offset of the '(' (for messages) */
    uint8_t op;        /* the opcode a second operand combines with */
    uint8_t kind;      /* MPR__K_* */
    uint8_t count;     /* operands so far, saturating at 2 */
} mpr__frame;

typedef struct mpr__sx {
    const char *data;
    size_t len;
    int eof;           /* len is the whole input */
    int more;          /* set by a step that ran into the end before eof */
    size_t pos;        /* where the next feed goes on from */
    mpr__frame *stack;
    size_t depth, cap;
    mpr_tree *result;
    mpr__vars vars;    /* the free variables by name */
} mpr__sx;

static int mpr__sx_blank(char c) {
    return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\v' || c == '\f';
}

static int mpr__sx_control(unsigned char c) {
    return (c < 0x20 && !mpr__sx_blank((char)c)) || c == 0x7f;
}

static int mpr__sx_delim(unsigned char c) {
    return mpr__sx_blank((char)c) || c == '(' || c == ')' || c == ';' || mpr__sx_control(c);
}

/* Whether offset i is the end of what has arrived but not of the input:
 * then the step must wait for more. */
static int mpr__sx_cut(mpr__sx *s, size_t i) {
    if (i < s->len || s->eof) return 0;
    s->more = 1;
    return 1;
}

/* Skips blank space and comments; returns the new offset. A comment whose
 * end has not arrived is not skipped (its ';' is returned, with more set). */
static size_t mpr__sx_skip(mpr__sx *s, size_t i) {
    while (i < s->len) {
        char c = s->data[i];
        if (mpr__sx_blank(c)) {
            i++;
        } else if (c == ';') {
            const char *nl = memchr(s->data + i, '\n', s->len - i);
            if (!nl && mpr__sx_cut(s, s->len)) return i;
            i = nl ? (size_t)(nl - s->data) + 1 : s->len;
        } else {
            break;
        }
    }
    mpr__sx_cut(s, i);
    return i;
}

/* The end of the atom starting at i. */
static size_t mpr__sx_atom_end(const mpr__sx *s, size_t i) {
    while (i < s->len && !mpr__sx_delim((unsigned char)s->data[i])) i++;
    return i;
}

static void mpr__sx_release(mpr__sx *s) {
    for (size_t k = 0; k < s->depth; k++) mpr_tree_unref(s->stack[k].acc);
    mpr__free(s->stack);
    s->stack = NULL;
    s->depth = 0;
    mpr_tree_unref(s->result);
    s->result = NULL;
    mpr__vars_release(&s->vars);
}

/* Whether the innermost open list (or the top level) takes one more
 * operand; if not, records the failure at `at`. */
static mpr_status mpr__sx_can_take(const mpr__sx *s, size_t at) {
    if (s->depth == 0) {
        if (s->result)
            return mpr__text_fail(s->data, s->len, at, MPR_ERR_PARSE,
                                  "unexpected text after the expression");
        return MPR_OK;
    }
    const mpr__frame *f = &s->stack[s->depth - 1];
    int full = (f->kind == MPR__K_UNARY && f->count >= 1) ||
               (f->kind != MPR__K_UNARY && f->kind != MPR__K_NARY && f->count >= 2);
    if (full) {
        const char *name = f->kind == MPR__K_MINUS ? "-" :
                           f->kind == MPR__K_ATAN ? "atan" : mpr_op_name(f->op);
        return mpr__text_fail(s->data, s->len, at, MPR_ERR_PARSE,
                              "too many operands for '%s' (it takes %s)", name,
                              f->kind == MPR__K_UNARY ? "1" :
                              f->kind == MPR__K_BINARY ? "2" : "1 or 2");
    }
    return MPR_OK;
}

/* Hands a finished operand (a reference, consumed) to the innermost open
 * list or the top level; mpr__sx_can_take has said yes. */
static mpr_status mpr__sx_deliver(mpr__sx *s, mpr_tree *v, size_t at) {
    if (!v) return mpr__text_fail(s->data, s->len, at, MPR_ERR_NOMEM, "out of memory");
    if (s->depth == 0) {
        s->result = v;
        return MPR_OK;
    }
    mpr__frame *f = &s->stack[s->depth - 1];
    if (f->count == 0) {
        f->acc = v;
        f->count = 1;
        return MPR_OK;
    }
    f->acc = mpr_tree_binary(f->op, f->acc, v);
    f->count = 2;
    if (!f->acc) return mpr__text_fail(s->data, s->len, at, MPR_ERR_NOMEM, "out of memory");
    return MPR_OK;
}

/* Checks the value of a variable, the token data[at .. e). */
static mpr_status mpr__sx_value(const mpr__sx *s, size_t at, size_t e, double *value) {
    char q[4 * 40 + 8];
    switch (mpr__scan_number(s->data + at, e - at, value)) {
    case MPR__NUM_OK: return MPR_OK;
    case MPR__NUM_NAN:
        return mpr__text_fail(s->data, s->len, at, MPR_ERR_PARSE,
                              "NaN is not allowed as a number");
    case MPR__NUM_LONG:
        return mpr__text_fail(s->data, s->len, at, MPR_ERR_PARSE,
                              "number longer than %d characters", MPR__NUM_MAX);
    default:
        return mpr__text_fail(s->data, s->len, at, MPR_ERR_PARSE,
                              "expected the value of the variable, not '%s'",
                              mpr__quote(q, s->data + at, e - at, 40));
    }
}

/* Reads the rest of "(var NAME [VALUE])" from i, just after "var"; *next
 * gets the offset after the ')'. Like every step it changes nothing until
 * the ')' has arrived; a value longer than MPR__NUM_MAX fails at once. */
static mpr_status mpr__sx_var(mpr__sx *s, size_t at, size_t i, size_t *next) {
    size_t tok[2] = {0, 0}, end[2] = {0, 0};
    int k = 0;
    double value = 0.0;
    for (;;) {
        i = mpr__sx_skip(s, i);
        if (s->more) return MPR_OK;
        if (i >= s->len)
            return mpr__text_fail(s->data, s->len, i, MPR_ERR_PARSE,
                                  "unexpected end of input: missing ')' for the '(' of 'var'");
        unsigned char c = (unsigned char)s->data[i];
        if (c == ')') break;
        if (c == '(' || mpr__sx_control(c) || k == 2)
            return mpr__text_fail(s->data, s->len, i, MPR_ERR_PARSE,
                                  "'var' takes a name and an optional number");
        size_t e = mpr__sx_atom_end(s, i);
        if (k == 1 && e - i > MPR__NUM_MAX) {
            mpr_status st = mpr__sx_value(s, i, e, &value);
            if (st != MPR_OK) return st;
        }
        if (mpr__sx_cut(s, e)) return MPR_OK;
        tok[k] = i;
        end[k] = i = e;
        k++;
    }
    if (k == 0)
        return mpr__text_fail(s->data, s->len, i, MPR_ERR_PARSE, "'var' needs a name");
    mpr_status st;
    if (k == 2 && (st = mpr__sx_value(s, tok[1], end[1], &value)) != MPR_OK) return st;
    mpr_tree *v;
    st = mpr__text_var(s->data, s->len, &s->vars, tok[0], end[0] - tok[0], k == 2, value,
                       tok[1], &v);
    if (st != MPR_OK) return st;
    *next = i + 1;
    return mpr__sx_deliver(s, v, at);
}

/* Opens a list at s->data[at] == '('; *next gets the offset after the
 * operator name (after the whole list for 'var'). */
static mpr_status mpr__sx_open(mpr__sx *s, size_t at, size_t *next) {
    mpr_status st = mpr__sx_can_take(s, at);
    if (st != MPR_OK) return st;
    if (s->depth >= MPR__SEXP_MAX_DEPTH)
        return mpr__text_fail(s->data, s->len, at, MPR_ERR_PARSE,
                              "nesting deeper than %u levels", MPR__SEXP_MAX_DEPTH);
    size_t h = mpr__sx_skip(s, at + 1);
    if (s->more) return MPR_OK;
    if (h >= s->len)
        return mpr__text_fail(s->data, s->len, h, MPR_ERR_PARSE,
                              "unexpected end of input: expected an operator after '('");
    unsigned char c = (unsigned char)s->data[h];
    if (c == ')')
        return mpr__text_fail(s->data, s->len, h, MPR_ERR_PARSE, "empty list '()'");
    if (c == '(')
        return mpr__text_fail(s->data, s->len, h, MPR_ERR_PARSE,
                              "expected an operator name, not '('");
    if (mpr__sx_control(c))
        return mpr__text_fail(s->data, s->len, h, MPR_ERR_PARSE, "unexpected byte 0x%02x", c);
    size_t e = mpr__sx_atom_end(s, h);
    if (mpr__sx_cut(s, e)) return MPR_OK;
    const char *tok = s->data + h;
    size_t n = e - h;
    int op = mpr__op_lookup(tok, n, 0);
    char q[4 * 40 + 8];
    if (op == MPR_OP_INVALID)
        return mpr__text_fail(s->data, s->len, h, MPR_ERR_PARSE, "unknown operator '%s'",
                              mpr__quote(q, tok, n, 40));
    int arity = mpr_op_arity(op);
    if (op == MPR_OP_VAR) return mpr__sx_var(s, at, e, next);
    if (arity == 0)
        return mpr__text_fail(s->data, s->len, h, MPR_ERR_PARSE, "'%s' is not an operator",
                              mpr__quote(q, tok, n, 40));
    uint8_t kind;
    if (op == MPR_OP_SUB) kind = MPR__K_MINUS;
    else if (op == MPR_OP_ATAN) { kind = MPR__K_ATAN; op = MPR_OP_ATAN2; }
    else if (arity == 1) kind = MPR__K_UNARY;
    else if (op == MPR_OP_ADD || op == MPR_OP_MUL || op == MPR_OP_MIN || op == MPR_OP_MAX ||
             op == MPR_OP_AND || op == MPR_OP_OR)
        kind = MPR__K_NARY;
    else kind = MPR__K_BINARY;

    if (s->depth == s->cap) {
        size_t cap = s->cap ? s->cap * 2 : 64;
        mpr__frame *ns = mpr__realloc(s->stack, cap * sizeof *ns);
        if (!ns) return mpr__text_fail(s->data, s->len, at, MPR_ERR_NOMEM, "out of memory");
        s->stack = ns;
        s->cap = cap;
    }
    mpr__frame *f = &s->stack[s->depth++];
    f->acc = NULL;
    f->open = at;
    f->op = (uint8_t)op;
    f->kind = kind;
    f->count = 0;
    *next = e;
    return MPR_OK;
}

/* Closes the innermost list at s->data[at] == ')'. */
static mpr_status mpr__sx_close(mpr__sx *s, size_t at) {
    if (s->depth == 0)
        return mpr__text_fail(s->data, s->len, at, MPR_ERR_PARSE,
                              "unexpected ')' with no list open");
    mpr__frame *f = &s->stack[s->depth - 1];
    mpr_tree *v = NULL;
    int ok = 1;
    switch (f->kind) {
    case MPR__K_UNARY:
        if (f->count == 1) v = mpr_tree_unary(f->op, f->acc);
        else ok = 0;
        break;
    case MPR__K_MINUS:
    case MPR__K_ATAN:
        if (f->count == 1)
            v = mpr_tree_unary(f->kind == MPR__K_MINUS ? MPR_OP_NEG : MPR_OP_ATAN, f->acc);
        else if (f->count == 2) v = f->acc;
        else ok = 0;
        break;
    default:
        if (f->count == 2) v = f->acc;
        else ok = 0;
        break;
    }
    if (!ok) {
        const char *name = f->kind == MPR__K_MINUS ? "-" :
                           f->kind == MPR__K_ATAN ? "atan" : mpr_op_name(f->op);
        const char *want = f->kind == MPR__K_UNARY ? "1 operand" :
                           f->kind == MPR__K_BINARY ? "2 operands" :
                           f->kind == MPR__K_NARY ? "at least 2 operands" : "1 or 2 operands";
        return mpr__text_fail(s->data, s->len, at, MPR_ERR_PARSE,
                              "too few operands for '%s' (it takes %s, got %u)", name,
                              want, (unsigned)f->count);
    }
    /* The frame's reference now lives in v (or was consumed making it). */
    f->acc = NULL;
    s->depth--;
    return mpr__sx_deliver(s, v, at);
}

/* Reads the atom at [at, e). */
static mpr_status mpr__sx_atom(mpr__sx *s, size_t at, size_t e) {
    mpr_status st = mpr__sx_can_take(s, at);
    if (st != MPR_OK) return st;
    const char *tok = s->data + at;
    size_t n = e - at;
    mpr_tree *v = NULL;
    if (n == 1 && (tok[0] == 'x' || tok[0] == 'X')) v = mpr_tree_x();
    else if (n == 1 && (tok[0] == 'y' || tok[0] == 'Y')) v = mpr_tree_y();
    else if (n == 1 && (tok[0] == 'z' || tok[0] == 'Z')) v = mpr_tree_z();
    else {
        double f;
        char q[4 * 40 + 8];
        switch (mpr__scan_number(tok, n, &f)) {
        case MPR__NUM_OK:
            v = mpr_tree_const_d(f);
            break;
        case MPR__NUM_NAN:
            return mpr__text_fail(s->data, s->len, at, MPR_ERR_PARSE,
                                  "NaN is not allowed as a number");
        case MPR__NUM_LONG:
            return mpr__text_fail(s->data, s->len, at, MPR_ERR_PARSE,
                                  "number longer than %d characters", MPR__NUM_MAX);
        default:
            if (mpr__op_lookup(tok, n, 0) != MPR_OP_INVALID)
                return mpr__text_fail(s->data, s->len, at, MPR_ERR_PARSE,
                                      "operator '%s' outside parentheses",
                                      mpr__quote(q, tok, n, 40));
            return mpr__text_fail(s->data, s->len, at, MPR_ERR_PARSE,
                                  "unknown symbol '%s'", mpr__quote(q, tok, n, 40));
        }
    }
    return mpr__sx_deliver(s, v, at);
}

/* Reads from s->pos as far as the input that has arrived allows. */
static mpr_status mpr__sx_run(mpr__sx *s) {
    size_t i = s->pos;
    mpr_status st = MPR_OK;
    for (;;) {
        s->pos = i;
        i = mpr__sx_skip(s, i);
        if (s->more) { s->pos = i; return MPR_OK; }
        if (i >= s->len) break;
        s->pos = i;
        unsigned char c = (unsigned char)s->data[i];
        if (c == '(') {
            st = mpr__sx_open(s, i, &i);
        } else if (c == ')') {
            st = mpr__sx_close(s, i);
            i++;
        } else if (mpr__sx_control(c)) {
            st = mpr__text_fail(s->data, s->len, i, MPR_ERR_PARSE,
                                "unexpected byte 0x%02x", c);
        } else {
            /* Whether an operand may come here depends only on what came
             * before; the atom itself must be whole. */
            if ((st = mpr__sx_can_take(s, i)) != MPR_OK) return st;
            size_t e = mpr__sx_atom_end(s, i);
            /* An atom longer than any number or name is an error whatever
             * its end (mpr__scan_number), which need not be waited for. */
            if (e - i <= MPR__NUM_MAX && mpr__sx_cut(s, e)) return MPR_OK;
            st = mpr__sx_atom(s, i, e);
            i = e;
        }
        if (st != MPR_OK) return st;
        if (s->more) return MPR_OK;     /* redo from s->pos */
    }
    if (s->depth > 0) {
        size_t line, col;
        mpr__text_pos(s->data, s->len, s->stack[s->depth - 1].open, &line, &col);
        return mpr__text_fail(s->data, s->len, s->len, MPR_ERR_PARSE,
                              "unexpected end of input: missing ')' for the '(' at %zu:%zu",
                              line, col);
    }
    if (!s->result)
        return mpr__text_fail(s->data, s->len, s->len, MPR_ERR_PARSE,
                              "empty input: expected an expression");
    return MPR_OK;
}

void mpr__drop_sexp(mpr__reader *r) {
    mpr__sx *s = r->state;
    if (!s) return;
    mpr__sx_release(s);
    mpr__free(s);
    r->state = NULL;
}

mpr_status mpr__feed_sexp(mpr__reader *r, mpr_tree **out) {
    *out = NULL;
    mpr__sx *s = r->state;
    if (!s) {
        s = mpr__calloc(1, sizeof *s);
        if (!s) return mpr__fail(MPR_ERR_NOMEM, "1:1: out of memory");
        r->state = s;
    }
    s->data = r->data;
    s->len = r->len;
    s->eof = r->eof;
    s->more = 0;
    mpr_status st = mpr__sx_run(s);
    if (st == MPR_OK && s->more) {
        r->resume = s->pos;
        return MPR_OK;
    }
    if (st == MPR_OK) {
        *out = s->result;
        s->result = NULL;
    }
    mpr__drop_sexp(r);
    return st;
}
