/*
 * read-frep.c - the reader of libfive's binary archives (.frep).
 *
 *   'T' string(name) string(doc) record* 0xFF var* 0xFF
 *   string := '"' (byte other than '"' and '\' | '\' byte)* '"'
 *   record := u8 opcode [f32 value | u32 rhs u32 lhs | u32 lhs]
 *   var    := string(name) u32 index            (names of free variables)
 *
 * Records are numbered from 0 in order and refer only to earlier ones; the
 * last record is the tree. A VAR_FREE record is a new free variable (value
 * 0) named by the var entry that gives its index; since the names follow
 * the records, an archive with free variables and names is decoded twice,
 * the second time (over the whole input, which has arrived by then) with
 * the names known. Numbers are little-endian. libfive numbers its
 * opcodes one of two ways depending on a build flag (the tables below);
 * MPR_FREP_AUTO decodes with the packed numbering first and falls back to
 * the default one (doc/FORMATS.md explains why that order).
 *
 * It is incremental (formats.h): the header, each record and each
 * variable is read whole or not at all; one that runs into the end of what
 * has arrived before the end of the input is read again from its start
 * once more has come. The fallback decoding starts over from the first
 * byte (the input so far is all there) when the first one fails.
 */
#include "config.h"
#include "core/errors.h"
#include "formats/formats.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* What a libfive opcode becomes. */
enum {
    MPR__F_BAD = 0,     /* not an opcode of this numbering */
    MPR__F_CONST,
    MPR__F_LEAF,        /* x, y, z */
    MPR__F_UNARY,
    MPR__F_BINARY,
    MPR__F_RECIP,       /* 1 / a */
    MPR__F_IDENT,       /* CONST_VAR: a, marked constant for derivatives */
    MPR__F_FREE,        /* VAR_FREE: a free variable */
    MPR__F_UNSUP        /* a libfive op libmpr cannot express */
};

typedef struct mpr__fop {
    uint8_t kind;
    uint8_t op;         /* MPR_OP_* for CONST, LEAF, UNARY, BINARY */
    const char *name;   /* libfive's name, for messages */
} mpr__fop;

/* libfive/include/libfive/tree/opcode.hpp, without LIBFIVE_PACKED_OPCODES. */
static const mpr__fop mpr__frep_default[33] = {
    [1]  = {MPR__F_CONST, MPR_OP_CONST, "CONSTANT"},
    [2]  = {MPR__F_LEAF, MPR_OP_VAR_X, "VAR_X"},
    [3]  = {MPR__F_LEAF, MPR_OP_VAR_Y, "VAR_Y"},
    [4]  = {MPR__F_LEAF, MPR_OP_VAR_Z, "VAR_Z"},
    [5]  = {MPR__F_FREE, MPR_OP_VAR, "VAR_FREE"},
    [6]  = {MPR__F_IDENT, 0, "CONST_VAR"},
    [7]  = {MPR__F_UNARY, MPR_OP_SQUARE, "OP_SQUARE"},
    [8]  = {MPR__F_UNARY, MPR_OP_SQRT, "OP_SQRT"},
    [9]  = {MPR__F_UNARY, MPR_OP_NEG, "OP_NEG"},
    [10] = {MPR__F_UNARY, MPR_OP_SIN, "OP_SIN"},
    [11] = {MPR__F_UNARY, MPR_OP_COS, "OP_COS"},
    [12] = {MPR__F_UNARY, MPR_OP_TAN, "OP_TAN"},
    [13] = {MPR__F_UNARY, MPR_OP_ASIN, "OP_ASIN"},
    [14] = {MPR__F_UNARY, MPR_OP_ACOS, "OP_ACOS"},
    [15] = {MPR__F_UNARY, MPR_OP_ATAN, "OP_ATAN"},
    [16] = {MPR__F_UNARY, MPR_OP_EXP, "OP_EXP"},
    [17] = {MPR__F_BINARY, MPR_OP_ADD, "OP_ADD"},
    [18] = {MPR__F_BINARY, MPR_OP_MUL, "OP_MUL"},
    [19] = {MPR__F_BINARY, MPR_OP_MIN, "OP_MIN"},
    [20] = {MPR__F_BINARY, MPR_OP_MAX, "OP_MAX"},
    [21] = {MPR__F_BINARY, MPR_OP_SUB, "OP_SUB"},
    [22] = {MPR__F_BINARY, MPR_OP_DIV, "OP_DIV"},
    [23] = {MPR__F_BINARY, MPR_OP_ATAN2, "OP_ATAN2"},
    [24] = {MPR__F_BINARY, MPR_OP_POW, "OP_POW"},
    [25] = {MPR__F_BINARY, MPR_OP_NTH_ROOT, "OP_NTH_ROOT"},
    [26] = {MPR__F_BINARY, MPR_OP_MOD, "OP_MOD"},
    [27] = {MPR__F_BINARY, MPR_OP_NANFILL, "OP_NANFILL"},
    [28] = {MPR__F_UNARY, MPR_OP_ABS, "OP_ABS"},
    [29] = {MPR__F_RECIP, 0, "OP_RECIP"},
    [30] = {MPR__F_UNARY, MPR_OP_LOG, "OP_LOG"},
    [31] = {MPR__F_BINARY, MPR_OP_COMPARE, "OP_COMPARE"},
    [32] = {MPR__F_UNSUP, 0, "ORACLE"},
};

/* The same with LIBFIVE_PACKED_OPCODES (the shared benchmark models). */
static const mpr__fop mpr__frep_packed[33] = {
    [1]  = {MPR__F_CONST, MPR_OP_CONST, "CONSTANT"},
    [2]  = {MPR__F_LEAF, MPR_OP_VAR_X, "VAR_X"},
    [3]  = {MPR__F_LEAF, MPR_OP_VAR_Y, "VAR_Y"},
    [4]  = {MPR__F_LEAF, MPR_OP_VAR_Z, "VAR_Z"},
    [5]  = {MPR__F_FREE, MPR_OP_VAR, "VAR_FREE"},
    [6]  = {MPR__F_IDENT, 0, "CONST_VAR"},
    [7]  = {MPR__F_UNARY, MPR_OP_SQUARE, "OP_SQUARE"},
    [8]  = {MPR__F_UNARY, MPR_OP_SQRT, "OP_SQRT"},
    [9]  = {MPR__F_UNARY, MPR_OP_NEG, "OP_NEG"},
    [10] = {MPR__F_UNARY, MPR_OP_SIN, "OP_SIN"},
    [11] = {MPR__F_UNARY, MPR_OP_COS, "OP_COS"},
    [12] = {MPR__F_UNARY, MPR_OP_TAN, "OP_TAN"},
    [13] = {MPR__F_UNARY, MPR_OP_ASIN, "OP_ASIN"},
    [14] = {MPR__F_UNARY, MPR_OP_ACOS, "OP_ACOS"},
    [15] = {MPR__F_UNARY, MPR_OP_ATAN, "OP_ATAN"},
    [16] = {MPR__F_UNARY, MPR_OP_EXP, "OP_EXP"},
    [17] = {MPR__F_UNARY, MPR_OP_ABS, "OP_ABS"},
    [18] = {MPR__F_UNARY, MPR_OP_LOG, "OP_LOG"},
    [19] = {MPR__F_RECIP, 0, "OP_RECIP"},
    [20] = {MPR__F_BINARY, MPR_OP_ADD, "OP_ADD"},
    [21] = {MPR__F_BINARY, MPR_OP_MUL, "OP_MUL"},
    [22] = {MPR__F_BINARY, MPR_OP_MIN, "OP_MIN"},
    [23] = {MPR__F_BINARY, MPR_OP_MAX, "OP_MAX"},
    [24] = {MPR__F_BINARY, MPR_OP_SUB, "OP_SUB"},
    [25] = {MPR__F_BINARY, MPR_OP_DIV, "OP_DIV"},
    [26] = {MPR__F_BINARY, MPR_OP_ATAN2, "OP_ATAN2"},
    [27] = {MPR__F_BINARY, MPR_OP_POW, "OP_POW"},
    [28] = {MPR__F_BINARY, MPR_OP_NTH_ROOT, "OP_NTH_ROOT"},
    [29] = {MPR__F_BINARY, MPR_OP_MOD, "OP_MOD"},
    [30] = {MPR__F_BINARY, MPR_OP_NANFILL, "OP_NANFILL"},
    [31] = {MPR__F_BINARY, MPR_OP_COMPARE, "OP_COMPARE"},
    [32] = {MPR__F_UNSUP, 0, "ORACLE"},
};

/* A name of the var section: the record it names, where its string is. */
typedef struct mpr__frname {
    uint32_t index;
    size_t at;
} mpr__frname;

typedef struct mpr__fr {
    const unsigned char *data;
    size_t len, pos;
    int eof;            /* len is the whole input */
    int more;           /* a read ran into the end before eof */
    int phase;          /* 0 header, 1 records, 2 variables, 3 the end */
    const mpr__fop *ops;
    mpr_tree **nodes;
    size_t n, cap;
    size_t n_free;              /* VAR_FREE records read */
    mpr__frname *names;         /* the var section, as read */
    size_t n_names, cap_names;
    size_t *name_of;            /* second decoding: record -> 1 + offset of its name, or 0 */
    /* The failure, kept here so AUTO can choose between two attempts. */
    mpr_status st;
    size_t err_at;
    char err[512];
} mpr__fr;

static mpr_status mpr__fr_fail(mpr__fr *r, size_t at, mpr_status st, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;
static mpr_status mpr__fr_fail(mpr__fr *r, size_t at, mpr_status st, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(r->err, sizeof r->err, fmt, ap);
    va_end(ap);
    r->st = st;
    r->err_at = at;
    return st;
}

/* Asking for more input unwinds like a failure (the callers return any
 * status but MPR_OK), without recording one. */
static mpr_status mpr__fr_more(mpr__fr *r) {
    r->more = 1;
    return MPR_ERR_PARSE;
}

static mpr_status mpr__fr_need(mpr__fr *r, size_t n, const char *what) {
    if (r->len - r->pos < n) {
        if (!r->eof) return mpr__fr_more(r);
        return mpr__fr_fail(r, r->len, MPR_ERR_PARSE, "truncated archive: expected %s", what);
    }
    return MPR_OK;
}

static uint32_t mpr__fr_u32(mpr__fr *r) {
    const unsigned char *p = r->data + r->pos;
    r->pos += 4;
    return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

static mpr_status mpr__fr_string(mpr__fr *r, const char *what) {
    mpr_status st = mpr__fr_need(r, 1, what);
    if (st != MPR_OK) return st;
    if (r->data[r->pos] != '"')
        return mpr__fr_fail(r, r->pos, MPR_ERR_PARSE, "expected '\"' to start %s, got 0x%02x",
                            what, r->data[r->pos]);
    r->pos++;
    while (r->pos < r->len) {
        unsigned char c = r->data[r->pos++];
        if (c == '"') return MPR_OK;
        if (c == '\\') {
            if (r->pos == r->len) break;
            r->pos++;
        }
    }
    if (!r->eof) return mpr__fr_more(r);
    return mpr__fr_fail(r, r->len, MPR_ERR_PARSE, "truncated archive: unterminated %s", what);
}

/* The string starting at data[at] (a '"'; already checked) unescaped into
 * a new NUL-terminated buffer, or NULL when memory runs out. */
static char *mpr__fr_unescape(const mpr__fr *r, size_t at) {
    size_t i = at + 1, n = 0, e = i;
    while (e < r->len && r->data[e] != '"') e += r->data[e] == '\\' ? 2 : 1;
    char *s = mpr__malloc(e - at);
    if (!s) return NULL;
    while (i < e) {
        if (r->data[i] == '\\') i++;
        s[n++] = (char)r->data[i++];
    }
    s[n] = '\0';
    return s;
}

/* Reads an operand index and checks it names an earlier record. */
static mpr_status mpr__fr_index(mpr__fr *r, mpr_tree **t) {
    size_t at = r->pos;
    uint32_t k = mpr__fr_u32(r);
    if (k >= r->n)
        return mpr__fr_fail(r, at, MPR_ERR_PARSE,
                            "record %zu refers to record %u, which is not before it", r->n,
                            (unsigned)k);
    *t = r->nodes[k];
    return MPR_OK;
}

static mpr_status mpr__fr_record(mpr__fr *r, unsigned code, size_t at) {
    const mpr__fop *f = code < 33 ? &r->ops[code] : NULL;
    if (!f || f->kind == MPR__F_BAD)
        return mpr__fr_fail(r, at, MPR_ERR_PARSE, "unknown opcode %u", code);
    if (f->kind == MPR__F_UNSUP)
        return mpr__fr_fail(r, at, MPR_ERR_PARSE, "libfive opcode %u (%s) is not supported",
                            code, f->name);
    mpr_status st;
    mpr_tree *t = NULL, *a = NULL, *b = NULL;
    switch (f->kind) {
    case MPR__F_CONST: {
        if ((st = mpr__fr_need(r, 4, "a constant's value")) != MPR_OK) return st;
        size_t vat = r->pos;
        uint32_t u = mpr__fr_u32(r);
        float v;
        memcpy(&v, &u, 4);
        if (isnan(v))
            return mpr__fr_fail(r, vat, MPR_ERR_PARSE, "NaN constant (0x%08x)", (unsigned)u);
        t = mpr_tree_const(v);
        break;
    }
    case MPR__F_LEAF:
        t = f->op == MPR_OP_VAR_X ? mpr_tree_x() : f->op == MPR_OP_VAR_Y ? mpr_tree_y()
                                                                          : mpr_tree_z();
        break;
    case MPR__F_FREE: {
        char *name = NULL;
        r->n_free++;
        if (r->name_of && r->name_of[r->n] &&
            !(name = mpr__fr_unescape(r, r->name_of[r->n] - 1)))
            return mpr__fr_fail(r, at, MPR_ERR_NOMEM, "out of memory");
        t = mpr_tree_var_named(name, 0.0);
        mpr__free(name);
        break;
    }
    case MPR__F_BINARY:
        if ((st = mpr__fr_need(r, 8, "two operand indices")) != MPR_OK) return st;
        if ((st = mpr__fr_index(r, &b)) != MPR_OK) return st;     /* rhs comes first */
        if ((st = mpr__fr_index(r, &a)) != MPR_OK) return st;
        t = mpr_tree_binary(f->op, mpr_tree_ref(a), mpr_tree_ref(b));
        break;
    default:        /* UNARY, RECIP, IDENT */
        if ((st = mpr__fr_need(r, 4, "an operand index")) != MPR_OK) return st;
        if ((st = mpr__fr_index(r, &a)) != MPR_OK) return st;
        if (f->kind == MPR__F_UNARY) t = mpr_tree_unary(f->op, mpr_tree_ref(a));
        else if (f->kind == MPR__F_RECIP) t = mpr_tree_div(mpr_tree_const(1.0f), mpr_tree_ref(a));
        else t = mpr_tree_ref(a);
        break;
    }
    if (!t) return mpr__fr_fail(r, at, MPR_ERR_NOMEM, "out of memory");
    if (r->n == r->cap) {
        size_t cap = r->cap ? r->cap * 2 : 256;
        mpr_tree **nn = mpr__realloc(r->nodes, cap * sizeof *nn);
        if (!nn) {
            mpr_tree_unref(t);
            return mpr__fr_fail(r, at, MPR_ERR_NOMEM, "out of memory");
        }
        r->nodes = nn;
        r->cap = cap;
    }
    r->nodes[r->n++] = t;
    return MPR_OK;
}

/* Reads from r->pos as far as the input that has arrived allows; with
 * r->more set on return, r->pos is where the unit it could not finish
 * began. */
static mpr_status mpr__fr_run(mpr__fr *r) {
    mpr_status st;
    size_t start = r->pos;
    if (r->phase == 0) {
        r->pos = 0;
        if ((st = mpr__fr_need(r, 1, "the tag 'T'")) != MPR_OK) goto out;
        unsigned char tag = r->data[0];
        if (tag == 't')
            return mpr__fr_fail(r, 0, MPR_ERR_PARSE,
                                "the shape refers to an earlier tree, but there is none");
        if (tag != 'T')
            return mpr__fr_fail(r, 0, MPR_ERR_PARSE,
                                "not a libfive archive: expected 'T', got 0x%02x", tag);
        r->pos = 1;
        if ((st = mpr__fr_string(r, "the shape's name")) != MPR_OK) goto out;
        if ((st = mpr__fr_string(r, "the shape's doc string")) != MPR_OK) goto out;
        r->phase = 1;
    }
    while (r->phase == 1) {
        start = r->pos;
        if ((st = mpr__fr_need(r, 1, "an opcode or 0xFF")) != MPR_OK) goto out;
        size_t at = r->pos;
        unsigned code = r->data[r->pos++];
        if (code == 0xFF) {
            if (r->n == 0)
                return mpr__fr_fail(r, r->pos - 1, MPR_ERR_PARSE, "the tree has no records");
            r->phase = 2;
            break;
        }
        if ((st = mpr__fr_record(r, code, at)) != MPR_OK) goto out;
    }
    /* Names of free variables (kept for the second decoding). */
    while (r->phase == 2) {
        start = r->pos;
        if ((st = mpr__fr_need(r, 1, "0xFF at the end of the shape")) != MPR_OK) goto out;
        if (r->data[r->pos] == 0xFF) { r->pos++; r->phase = 3; break; }
        size_t name_at = r->pos;
        if ((st = mpr__fr_string(r, "a variable name")) != MPR_OK) goto out;
        if ((st = mpr__fr_need(r, 4, "a variable's index")) != MPR_OK) goto out;
        mpr_tree *unused;
        size_t index_at = r->pos;
        if ((st = mpr__fr_index(r, &unused)) != MPR_OK) goto out;
        if (r->name_of) continue;           /* the second decoding has them */
        if (r->n_names == r->cap_names) {
            size_t cap = r->cap_names ? r->cap_names * 2 : 16;
            mpr__frname *nn = mpr__realloc(r->names, cap * sizeof *nn);
            if (!nn) return mpr__fr_fail(r, name_at, MPR_ERR_NOMEM, "out of memory");
            r->names = nn;
            r->cap_names = cap;
        }
        const unsigned char *p = r->data + index_at;
        r->names[r->n_names].at = name_at;
        r->names[r->n_names].index = (uint32_t)p[0] | (uint32_t)p[1] << 8 |
                                     (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
        r->n_names++;
    }
    if (r->pos < r->len) {
        unsigned char c = r->data[r->pos];
        return mpr__fr_fail(r, r->pos, MPR_ERR_PARSE, (c == 'T' || c == 't')
                            ? "the archive holds more than one shape (only one is supported)"
                            : "trailing bytes after the end of the shape");
    }
    if (!r->eof) { r->more = 1; start = r->pos; st = MPR_ERR_PARSE; goto out; }
    return MPR_OK;
out:
    if (r->more) r->pos = r->phase == 0 ? 0 : start;
    return st;
}

/* Releases the records read (not the names). */
static void mpr__fr_release(mpr__fr *r) {
    for (size_t k = 0; k < r->n; k++) mpr_tree_unref(r->nodes[k]);
    mpr__free(r->nodes);
    r->nodes = NULL;
    r->n = r->cap = 0;
}

/* Releases everything. */
static void mpr__fr_clear(mpr__fr *r) {
    mpr__fr_release(r);
    mpr__free(r->names);
    mpr__free(r->name_of);
    r->names = NULL;
    r->name_of = NULL;
    r->n_names = r->cap_names = 0;
}

/* After a first decoding that met free variables and names: decodes the
 * whole input (all of it is there) again with the names. */
static mpr_status mpr__fr_rename(mpr__fr *r) {
    size_t n = r->n;
    r->name_of = mpr__calloc(n, sizeof *r->name_of);
    if (!r->name_of) return mpr__fr_fail(r, 0, MPR_ERR_NOMEM, "out of memory");
    /* The first name given to a record wins. */
    for (size_t k = 0; k < r->n_names; k++)
        if (!r->name_of[r->names[k].index]) r->name_of[r->names[k].index] = r->names[k].at + 1;
    mpr__fr_release(r);
    r->pos = 0;
    r->phase = 0;
    r->n_free = 0;
    return mpr__fr_run(r);
}

/* The state of one load: the attempt with the packed numbering (or the one
 * the flags name), then, under MPR_FREP_AUTO, the default one. */
typedef struct mpr__frs {
    mpr__fr a, b;
    int stage;          /* 0: a runs; 1: a failed, b runs */
} mpr__frs;

static void mpr__fr_start(mpr__fr *r, const mpr__fop *ops) {
    memset(r, 0, sizeof *r);
    r->ops = ops;
}

/* Runs one attempt over the input so far: MPR_OK and *more when it wants
 * more, MPR_OK with *out when done, else its failure (kept in r). */
static mpr_status mpr__fr_step(mpr__fr *r, const mpr__reader *in, int *more, mpr_tree **out) {
    r->data = (const unsigned char *)in->data;
    r->len = in->len;
    r->eof = in->eof;
    r->more = 0;
    *more = 0;
    mpr_status st = mpr__fr_run(r);
    if (r->more) { *more = 1; return MPR_OK; }
    if (st == MPR_OK && r->n_free && r->n_names) st = mpr__fr_rename(r);
    if (st == MPR_OK) *out = mpr_tree_ref(r->nodes[r->n - 1]);
    mpr__fr_clear(r);
    return st;
}

void mpr__drop_frep(mpr__reader *in) {
    mpr__frs *s = in->state;
    if (!s) return;
    mpr__fr_clear(&s->a);
    mpr__fr_clear(&s->b);
    mpr__free(s);
    in->state = NULL;
}

mpr_status mpr__feed_frep(mpr__reader *in, mpr_tree **out) {
    *out = NULL;
    unsigned flags = in->flags;
    int fixed = flags == MPR_FREP_PACKED || flags == MPR_FREP_DEFAULT;
    mpr__frs *s = in->state;
    if (!s) {
        s = mpr__calloc(1, sizeof *s);
        if (!s) return mpr__fail(MPR_ERR_NOMEM, "0: out of memory");
        in->state = s;
        mpr__fr_start(&s->a, flags == MPR_FREP_DEFAULT ? mpr__frep_default : mpr__frep_packed);
    }
    int more;
    mpr_status st;
    if (s->stage == 0) {
        st = mpr__fr_step(&s->a, in, &more, out);
        if (st == MPR_OK && more) { in->resume = s->a.pos; return MPR_OK; }
        if (st == MPR_OK || fixed || st == MPR_ERR_NOMEM) {
            if (st != MPR_OK) mpr__fail(st, "%zu: %s", s->a.err_at, s->a.err);
            mpr__drop_frep(in);
            return st;
        }
        s->stage = 1;
        mpr__fr_start(&s->b, mpr__frep_default);
    }
    st = mpr__fr_step(&s->b, in, &more, out);
    if (st == MPR_OK && more) { in->resume = s->b.pos; return MPR_OK; }
    mpr__fr *a = &s->a, *b = &s->b;
    if (st == MPR_OK) {
        /* done */
    } else if (st == MPR_ERR_NOMEM) {
        mpr__fail(st, "%zu: %s", b->err_at, b->err);
    } else if (a->err_at == b->err_at && strcmp(a->err, b->err) == 0) {
        /* Neither numbering fits: report the attempt that got further. */
        mpr__fail(MPR_ERR_PARSE, "%zu: %s", a->err_at, a->err);
    } else if (b->err_at > a->err_at) {
        mpr__fail(MPR_ERR_PARSE, "%zu: %s (with libfive's default opcode numbering)",
                  b->err_at, b->err);
    } else {
        mpr__fail(MPR_ERR_PARSE, "%zu: %s (with libfive's packed opcode numbering)",
                  a->err_at, a->err);
    }
    mpr__drop_frep(in);
    return st;
}
