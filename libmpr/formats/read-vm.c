/*
 * read-vm.c - the SSA (.vm) reader.
 *
 *   line   := blank* [id blank+ opcode (blank+ operand)*] blank* ['#' text] '\n'
 *
 * An id is any run of bytes other than blank space, '#' and control bytes;
 * it names the clause's value and must not be defined twice. Operands are
 * ids defined on earlier lines, one number for `const` (read to the
 * nearest double), or a name and an optional number for `var` (a free
 * variable: one name is one variable throughout the input). The last
 * clause is the result. Ids are kept in a hash table as offsets into the
 * input, together with the tree of each clause, so nothing is copied.
 *
 * It is incremental (formats.h): a line changes nothing until all of it
 * has been checked, and a check that finds the end of what has arrived
 * before the end of the input asks for more; the line is then read again
 * from its start. So a line fails at its first bad token even when the
 * rest of the line has not come yet, and a number (of const or var) fails
 * once it is longer than MPR__NUM_MAX, before its end has come.
 */
#include "config.h"
#include "core/errors.h"
#include "formats/formats.h"

#include <stdlib.h>
#include <string.h>

typedef struct mpr__vm_ent {
    size_t n;           /* length of the id; 0: empty slot */
    size_t off;         /* where it is (and was defined) in the input */
    uint64_t hash;
    mpr_tree *tree;     /* a reference */
} mpr__vm_ent;

typedef struct mpr__vm {
    const char *data;
    size_t len;
    int eof;            /* len is the whole input */
    int more;           /* set by a check that ran into the end before eof */
    size_t pos;         /* the start of the next line to read */
    mpr_tree *last;     /* the last clause (borrowed from the table) */
    mpr__vm_ent *tab;
    size_t cap, count;  /* cap is a power of two */
    mpr__vars vars;     /* the free variables by name */
} mpr__vm;

static uint64_t mpr__vm_hash(const char *s, size_t n) {
    uint64_t h = 0xcbf29ce484222325ULL;
    for (size_t i = 0; i < n; i++) {
        h ^= (unsigned char)s[i];
        h *= 0x100000001b3ULL;
    }
    return h ^ (h >> 31);
}

static mpr__vm_ent *mpr__vm_find(const mpr__vm *v, const char *id, size_t n, uint64_t h) {
    size_t i = (size_t)h & (v->cap - 1);
    while (v->tab[i].n) {
        const mpr__vm_ent *e = &v->tab[i];
        if (e->hash == h && e->n == n && memcmp(v->data + e->off, id, n) == 0)
            return &v->tab[i];
        i = (i + 1) & (v->cap - 1);
    }
    return &v->tab[i];      /* the empty slot where it would go */
}

static int mpr__vm_grow(mpr__vm *v) {
    size_t cap = v->cap ? v->cap * 2 : 1024;
    mpr__vm_ent *t = mpr__calloc(cap, sizeof *t);
    if (!t) return -1;
    for (size_t i = 0; i < v->cap; i++) {
        if (!v->tab[i].n) continue;
        size_t j = (size_t)v->tab[i].hash & (cap - 1);
        while (t[j].n) j = (j + 1) & (cap - 1);
        t[j] = v->tab[i];
    }
    mpr__free(v->tab);
    v->tab = t;
    v->cap = cap;
    return 0;
}

static void mpr__vm_release(mpr__vm *v) {
    for (size_t i = 0; i < v->cap; i++)
        if (v->tab[i].n) mpr_tree_unref(v->tab[i].tree);
    mpr__free(v->tab);
    v->tab = NULL;
    v->cap = v->count = 0;
    mpr__vars_release(&v->vars);
}

static int mpr__vm_space(char c) {
    return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f';
}

static int mpr__vm_control(unsigned char c) {
    return (c < 0x20 && c != '\n' && !mpr__vm_space((char)c)) || c == 0x7f;
}

/* Whether offset i is the end of what has arrived but not of the input:
 * then the line must wait for more. */
static int mpr__vm_cut(mpr__vm *v, size_t i) {
    if (i < v->len || v->eof) return 0;
    v->more = 1;
    return 1;
}

/* Skips spaces on the line; returns the new offset. */
static size_t mpr__vm_skip(const mpr__vm *v, size_t i) {
    while (i < v->len && mpr__vm_space(v->data[i])) i++;
    return i;
}

/* Whether a token starts at i (not the end of the line or a comment); a
 * control byte there is an error. */
static mpr_status mpr__vm_at_token(const mpr__vm *v, size_t i, int *yes) {
    *yes = 0;
    if (i >= v->len) return MPR_OK;
    unsigned char c = (unsigned char)v->data[i];
    if (c == '\n' || c == '#') return MPR_OK;
    if (mpr__vm_control(c))
        return mpr__text_fail(v->data, v->len, i, MPR_ERR_PARSE, "unexpected byte 0x%02x", c);
    *yes = 1;
    return MPR_OK;
}

static size_t mpr__vm_token_end(const mpr__vm *v, size_t i) {
    while (i < v->len) {
        unsigned char c = (unsigned char)v->data[i];
        if (c == '\n' || c == '#' || mpr__vm_space((char)c) || mpr__vm_control(c)) break;
        i++;
    }
    return i;
}

/* Reads the operand id at i (a token must be there) into *t (borrowed). */
static mpr_status mpr__vm_operand(const mpr__vm *v, size_t i, size_t e, mpr_tree **t) {
    const char *id = v->data + i;
    mpr__vm_ent *ent = mpr__vm_find(v, id, e - i, mpr__vm_hash(id, e - i));
    if (!ent->n) {
        char q[4 * 40 + 8];
        return mpr__text_fail(v->data, v->len, i, MPR_ERR_PARSE, "undefined id '%s'",
                              mpr__quote(q, id, e - i, 40));
    }
    *t = ent->tree;
    return MPR_OK;
}

/* Reads the number token data[at .. e) into *f. */
static mpr_status mpr__vm_number(const mpr__vm *v, size_t at, size_t e, double *f) {
    char q[4 * 40 + 8];
    switch (mpr__scan_number(v->data + at, e - at, f)) {
    case MPR__NUM_OK: return MPR_OK;
    case MPR__NUM_NAN:
        return mpr__text_fail(v->data, v->len, at, MPR_ERR_PARSE,
                              "NaN is not allowed as a number");
    case MPR__NUM_LONG:
        return mpr__text_fail(v->data, v->len, at, MPR_ERR_PARSE,
                              "number longer than %d characters", MPR__NUM_MAX);
    default:
        return mpr__text_fail(v->data, v->len, at, MPR_ERR_PARSE, "expected a number, not '%s'",
                              mpr__quote(q, v->data + at, e - at, 40));
    }
}

/* Parses the line at *pos; on success *pos is the start of the next line
 * and *last the clause's tree (borrowed), unless the line is blank. When
 * v->more comes back set, nothing has changed. */
static mpr_status mpr__vm_line(mpr__vm *v, size_t *pos, mpr_tree **last) {
    char q[4 * 40 + 8];
    size_t i = mpr__vm_skip(v, *pos);
    if (mpr__vm_cut(v, i)) return MPR_OK;
    int tok;
    mpr_status st = mpr__vm_at_token(v, i, &tok);
    if (st != MPR_OK) return st;
    if (tok) {
        /* The id. */
        size_t id_at = i, id_end = mpr__vm_token_end(v, i);
        if (mpr__vm_cut(v, id_end)) return MPR_OK;
        const char *id = v->data + id_at;
        size_t idn = id_end - id_at;
        uint64_t h = mpr__vm_hash(id, idn);
        mpr__vm_ent *ent = mpr__vm_find(v, id, idn, h);
        if (ent->n) {
            size_t line, col;
            mpr__text_pos(v->data, v->len, ent->off, &line, &col);
            return mpr__text_fail(v->data, v->len, id_at, MPR_ERR_PARSE,
                                  "duplicate id '%s' (first defined at %zu:%zu)",
                                  mpr__quote(q, id, idn, 40), line, col);
        }
        /* The opcode. */
        i = mpr__vm_skip(v, id_end);
        if (mpr__vm_cut(v, i)) return MPR_OK;
        if ((st = mpr__vm_at_token(v, i, &tok)) != MPR_OK) return st;
        if (!tok || i == id_end)
            return mpr__text_fail(v->data, v->len, i, MPR_ERR_PARSE,
                                  "expected an opcode after the id");
        size_t op_at = i, op_end = mpr__vm_token_end(v, i);
        if (mpr__vm_cut(v, op_end)) return MPR_OK;
        int op = mpr__op_lookup(v->data + op_at, op_end - op_at, 1);
        if (op == MPR_OP_INVALID)
            return mpr__text_fail(v->data, v->len, op_at, MPR_ERR_PARSE, "unknown opcode '%s'",
                                  mpr__quote(q, v->data + op_at, op_end - op_at, 40));
        i = op_end;
        /* The operands. */
        int arity = mpr_op_arity(op);
        int want = op == MPR_OP_CONST ? 1 : op == MPR_OP_VAR ? 2 : arity;
        size_t at[2] = {0, 0}, end[2] = {0, 0};
        for (int k = 0; k < want; k++) {
            size_t j = mpr__vm_skip(v, i);
            if (mpr__vm_cut(v, j)) return MPR_OK;
            if ((st = mpr__vm_at_token(v, j, &tok)) != MPR_OK) return st;
            if (op == MPR_OP_VAR && k == 1 && (!tok || j == i)) {
                want = 1;           /* the value is optional */
                break;
            }
            if ((!tok || j == i) && op == MPR_OP_VAR)
                return mpr__text_fail(v->data, v->len, j, MPR_ERR_PARSE,
                                      "'var' takes a name and an optional number");
            if (!tok || j == i)
                return mpr__text_fail(v->data, v->len, j, MPR_ERR_PARSE,
                                      "'%s' takes %d operand%s, got %d", mpr_op_vm_name(op),
                                      want, want == 1 ? "" : "s", k);
            at[k] = j;
            end[k] = i = mpr__vm_token_end(v, j);
            /* A number (const's operand, var's value) that long is an
             * error however it ends: no need to wait for the end. */
            double unused;
            if (((op == MPR_OP_CONST && k == 0) || (op == MPR_OP_VAR && k == 1)) &&
                end[k] - at[k] > MPR__NUM_MAX &&
                (st = mpr__vm_number(v, at[k], end[k], &unused)) != MPR_OK)
                return st;
            if (mpr__vm_cut(v, i)) return MPR_OK;
        }
        size_t j = mpr__vm_skip(v, i);
        if (mpr__vm_cut(v, j)) return MPR_OK;
        if ((st = mpr__vm_at_token(v, j, &tok)) != MPR_OK) return st;
        if (tok && op == MPR_OP_VAR)
            return mpr__text_fail(v->data, v->len, j, MPR_ERR_PARSE,
                                  "too many operands for 'var' (it takes a name and an "
                                  "optional number)");
        if (tok)
            return mpr__text_fail(v->data, v->len, j, MPR_ERR_PARSE,
                                  "too many operands for '%s' (it takes %d)",
                                  mpr_op_vm_name(op), want);
        i = j;
        /* The line's comment must have arrived whole before anything
         * changes. */
        if (i < v->len && v->data[i] == '#' && !memchr(v->data + i, '\n', v->len - i) &&
            mpr__vm_cut(v, v->len))
            return MPR_OK;
        /* Build the clause. */
        mpr_tree *t = NULL;
        if (op == MPR_OP_CONST || (op == MPR_OP_VAR && want == 2)) {
            double f;
            int kk = op == MPR_OP_VAR;
            if ((st = mpr__vm_number(v, at[kk], end[kk], &f)) != MPR_OK) return st;
            if (op == MPR_OP_CONST) t = mpr_tree_const_d(f);
            else if ((st = mpr__text_var(v->data, v->len, &v->vars, at[0], end[0] - at[0], 1, f,
                                         at[1], &t)) != MPR_OK)
                return st;
        } else if (op == MPR_OP_VAR) {
            if ((st = mpr__text_var(v->data, v->len, &v->vars, at[0], end[0] - at[0], 0, 0.0, 0,
                                    &t)) != MPR_OK)
                return st;
        } else if (op == MPR_OP_VAR_X) {
            t = mpr_tree_x();
        } else if (op == MPR_OP_VAR_Y) {
            t = mpr_tree_y();
        } else if (op == MPR_OP_VAR_Z) {
            t = mpr_tree_z();
        } else {
            mpr_tree *a = NULL, *b = NULL;
            if ((st = mpr__vm_operand(v, at[0], end[0], &a)) != MPR_OK) return st;
            if (arity == 2 && (st = mpr__vm_operand(v, at[1], end[1], &b)) != MPR_OK)
                return st;
            t = arity == 1 ? mpr_tree_unary(op, mpr_tree_ref(a))
                           : mpr_tree_binary(op, mpr_tree_ref(a), mpr_tree_ref(b));
        }
        if (!t) return mpr__text_fail(v->data, v->len, id_at, MPR_ERR_NOMEM, "out of memory");
        /* Insert (the table may have to grow, which moves entries). */
        if ((v->count + 1) * 2 > v->cap) {
            if (mpr__vm_grow(v) != 0) {
                mpr_tree_unref(t);
                return mpr__text_fail(v->data, v->len, id_at, MPR_ERR_NOMEM, "out of memory");
            }
            ent = mpr__vm_find(v, id, idn, h);
        }
        ent->n = idn;
        ent->off = id_at;
        ent->hash = h;
        ent->tree = t;
        v->count++;
        *last = t;
    }
    /* The rest of the line is a comment, or nothing. */
    if (i < v->len && v->data[i] == '#') {
        const char *nl = memchr(v->data + i, '\n', v->len - i);
        if (!nl && mpr__vm_cut(v, v->len)) return MPR_OK;
        i = nl ? (size_t)(nl - v->data) : v->len;
    }
    if (i < v->len) i++;     /* the '\n' */
    *pos = i;
    return MPR_OK;
}

void mpr__drop_vm(mpr__reader *r) {
    mpr__vm *v = r->state;
    if (!v) return;
    mpr__vm_release(v);
    mpr__free(v);
    r->state = NULL;
}

mpr_status mpr__feed_vm(mpr__reader *r, mpr_tree **out) {
    *out = NULL;
    mpr__vm *v = r->state;
    if (!v) {
        v = mpr__calloc(1, sizeof *v);
        if (!v) return mpr__fail(MPR_ERR_NOMEM, "1:1: out of memory");
        r->state = v;
        v->data = r->data;
        v->len = r->len;
        if (mpr__vm_grow(v) != 0) {
            mpr__drop_vm(r);
            return mpr__text_fail(r->data, r->len, 0, MPR_ERR_NOMEM, "out of memory");
        }
    }
    v->data = r->data;
    v->len = r->len;
    v->eof = r->eof;
    v->more = 0;
    mpr_status st = MPR_OK;
    while (v->pos < v->len) {
        st = mpr__vm_line(v, &v->pos, &v->last);
        if (st != MPR_OK || v->more) break;
    }
    if (st == MPR_OK && !v->eof) {
        r->resume = v->pos;
        return MPR_OK;
    }
    if (st == MPR_OK && !v->last)
        st = mpr__text_fail(v->data, v->len, v->len, MPR_ERR_PARSE,
                            "no clauses: expected 'ID OPCODE ...'");
    if (st == MPR_OK) *out = mpr_tree_ref(v->last);
    mpr__drop_vm(r);
    return st;
}
