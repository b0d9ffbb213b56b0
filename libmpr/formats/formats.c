/*
 * formats.c - what the readers and printers share: positions in messages,
 * numbers, opcode names, format sniffing, the incremental reader's
 * dispatch, and the public entry points mpr_tree_parse, mpr_tree_read_fd,
 * mpr_tree_load and mpr_tree_save.
 */
#include "config.h"
#include "core/atomic-file.h"
#include "core/errors.h"
#include "core/util.h"
#include "formats/formats.h"

#include <errno.h>
#include <fcntl.h>
#include <locale.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#ifndef O_CLOEXEC
#define O_CLOEXEC 0
#endif

/* ---- messages ------------------------------------------------------ */

void mpr__text_pos(const char *data, size_t len, size_t off, size_t *line,
                   size_t *col) {
    if (off > len) off = len;
    size_t n = 1, bol = 0;
    const char *p = data, *end = data + off;
    while (p && p < end) {
        const char *nl = memchr(p, '\n', (size_t)(end - p));
        if (!nl) break;
        n++;
        p = nl + 1;
        bol = (size_t)(p - data);
    }
    *line = n;
    *col = off - bol + 1;
}

mpr_status mpr__text_fail(const char *data, size_t len, size_t off,
                          mpr_status st, const char *fmt, ...) {
    size_t line, col;
    mpr__text_pos(data, len, off, &line, &col);
    char msg[768];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    return mpr__fail(st, "%zu:%zu: %s", line, col, msg);
}

char *mpr__quote(char *buf, const char *tok, size_t n, size_t max) {
    static const char hex[] = "0123456789abcdef";
    char *o = buf;
    for (size_t i = 0; i < n && i < max; i++) {
        unsigned char c = (unsigned char)tok[i];
        if (c >= 0x20 && c < 0x7f && c != '\\') {
            *o++ = (char)c;
        } else {
            *o++ = '\\'; *o++ = 'x';
            *o++ = hex[c >> 4]; *o++ = hex[c & 15];
        }
    }
    if (n > max) { memcpy(o, "...", 3); o += 3; }
    *o = '\0';
    return buf;
}

/* ---- numbers ------------------------------------------------------- */

static int mpr__ci_eq(const char *s, size_t n, const char *lit) {
    size_t m = strlen(lit);
    if (n != m) return 0;
    for (size_t i = 0; i < n; i++) {
        char c = s[i];
        if (c >= 'A' && c <= 'Z') c = (char)(c - 'A' + 'a');
        if (c != lit[i]) return 0;
    }
    return 1;
}

static int mpr__is_digit(char c) { return c >= '0' && c <= '9'; }

int mpr__scan_number(const char *tok, size_t n, double *out) {
    size_t i = 0;
    int neg = 0;
    /* A long token that starts like a number is a number too long, however
     * it goes on: so a reader fed bit by bit can say so once it has seen
     * MPR__NUM_MAX + 1 bytes of it. */
    if (n > MPR__NUM_MAX) {
        size_t j = tok[0] == '+' || tok[0] == '-';
        if (mpr__is_digit(tok[j]) || tok[j] == '.') return MPR__NUM_LONG;
    }
    if (n > 0 && (tok[0] == '+' || tok[0] == '-')) { neg = tok[0] == '-'; i = 1; }
    if (mpr__ci_eq(tok + i, n - i, "inf") || mpr__ci_eq(tok + i, n - i, "infinity")) {
        *out = neg ? -INFINITY : INFINITY;
        return MPR__NUM_OK;
    }
    if (n - i >= 3 && mpr__ci_eq(tok + i, 3, "nan")) return MPR__NUM_NAN;
    size_t digits = 0;
    while (i < n && mpr__is_digit(tok[i])) { i++; digits++; }
    size_t dot = (size_t)-1;
    if (i < n && tok[i] == '.') {
        dot = i++;
        while (i < n && mpr__is_digit(tok[i])) { i++; digits++; }
    }
    if (digits == 0) return MPR__NUM_NOT;
    if (i < n && (tok[i] == 'e' || tok[i] == 'E')) {
        i++;
        if (i < n && (tok[i] == '+' || tok[i] == '-')) i++;
        size_t ed = 0;
        while (i < n && mpr__is_digit(tok[i])) { i++; ed++; }
        if (ed == 0) return MPR__NUM_NOT;
    }
    if (i != n) return MPR__NUM_NOT;
    if (n > MPR__NUM_MAX) return MPR__NUM_LONG;

    /* strtod follows LC_NUMERIC, so the '.' becomes the locale's decimal
     * point (the grammar above was checked without the locale). */
    char buf[MPR__NUM_MAX + 16];
    const char *dp = localeconv()->decimal_point;
    size_t dpn = dp ? strlen(dp) : 0;
    if (dot == (size_t)-1 || dpn == 0 || dpn > 8 || (dpn == 1 && dp[0] == '.')) {
        memcpy(buf, tok, n);
        buf[n] = '\0';
    } else {
        memcpy(buf, tok, dot);
        memcpy(buf + dot, dp, dpn);
        memcpy(buf + dot + dpn, tok + dot + 1, n - dot - 1);
        buf[n - 1 + dpn] = '\0';
    }
    char *end = NULL;
    double v = strtod(buf, &end);
    if (!end || *end != '\0') return MPR__NUM_NOT;
    *out = v;
    return MPR__NUM_OK;
}

size_t mpr__format_double(double v, char buf[32]) {
    if (isnan(v)) { buf[0] = '\0'; return 0; }
    if (isinf(v)) {
        strcpy(buf, v < 0 ? "-inf" : "inf");
        return strlen(buf);
    }
    uint64_t want;
    memcpy(&want, &v, 8);
    const char *dp = localeconv()->decimal_point;
    size_t dpn = dp ? strlen(dp) : 0;
    int fix = !(dpn == 0 || (dpn == 1 && dp[0] == '.'));
    size_t n = 0;
    for (int prec = 1; prec <= 17; prec++) {
        char tmp[64];
        int k = snprintf(tmp, sizeof tmp, "%.*g", prec, v);
        if (k <= 0 || (size_t)k >= sizeof tmp) continue;
        n = (size_t)k;
        if (fix) {
            char *at = strstr(tmp, dp);
            if (at) {
                *at = '.';
                memmove(at + 1, at + dpn, strlen(at + dpn) + 1);
                n = strlen(tmp);
            }
        }
        if (n >= 32) continue;
        memcpy(buf, tmp, n + 1);
        double back;
        uint64_t got;
        if (mpr__scan_number(buf, n, &back) != MPR__NUM_OK) continue;
        memcpy(&got, &back, 8);
        if (got == want) return n;
    }
    /* %.17g always reads back exactly (DBL_DECIMAL_DIG is 17). */
    return n;
}

/* ---- opcode names -------------------------------------------------- */

int mpr__op_lookup(const char *tok, size_t n, int vm) {
#define MPR__LOOK(NAME, name, num, arity, kind, sx, vmn)                              \
    if (MPR_OP_##NAME != MPR_OP_COPY) {                                  \
        const char *s = vm ? vmn : sx;                                   \
        if (strlen(s) == n && memcmp(s, tok, n) == 0) return num;        \
    }
    MPR_OPCODES(MPR__LOOK)
#undef MPR__LOOK
    return MPR_OP_INVALID;
}

/* ---- free variables -------------------------------------------------- */

static uint64_t mpr__name_hash(const char *s, size_t n) {
    uint64_t h = 0xcbf29ce484222325ULL;
    for (size_t i = 0; i < n; i++) {
        h ^= (unsigned char)s[i];
        h *= 0x100000001b3ULL;
    }
    return h ^ (h >> 31);
}

static mpr__var_ent *mpr__vars_slot(const mpr__vars *v, const char *name, size_t n, uint64_t h) {
    size_t i = (size_t)h & (v->cap - 1);
    while (v->tab[i].name) {
        mpr__var_ent *e = &v->tab[i];
        if (e->hash == h && e->n == n && memcmp(e->name, name, n) == 0) return e;
        i = (i + 1) & (v->cap - 1);
    }
    return &v->tab[i];
}

const mpr__var_ent *mpr__vars_find(const mpr__vars *v, const char *name, size_t n) {
    if (!v->cap) return NULL;
    const mpr__var_ent *e = mpr__vars_slot(v, name, n, mpr__name_hash(name, n));
    return e->name ? e : NULL;
}

int mpr__vars_add(mpr__vars *v, const char *name, size_t n, mpr_tree *var, size_t off) {
    if ((v->count + 1) * 2 > v->cap) {
        size_t cap = v->cap ? v->cap * 2 : 16;
        mpr__var_ent *t = mpr__calloc(cap, sizeof *t);
        if (!t) { mpr_tree_unref(var); return -1; }
        for (size_t i = 0; i < v->cap; i++) {
            if (!v->tab[i].name) continue;
            size_t j = (size_t)v->tab[i].hash & (cap - 1);
            while (t[j].name) j = (j + 1) & (cap - 1);
            t[j] = v->tab[i];
        }
        mpr__free(v->tab);
        v->tab = t;
        v->cap = cap;
    }
    char *copy = mpr__malloc(n + 1);
    if (!copy) { mpr_tree_unref(var); return -1; }
    memcpy(copy, name, n);
    copy[n] = '\0';
    uint64_t h = mpr__name_hash(name, n);
    mpr__var_ent *e = mpr__vars_slot(v, name, n, h);
    e->name = copy;
    e->n = n;
    e->off = off;
    e->hash = h;
    e->var = var;
    v->count++;
    return 0;
}

void mpr__vars_release(mpr__vars *v) {
    for (size_t i = 0; i < v->cap; i++) {
        if (!v->tab[i].name) continue;
        mpr__free(v->tab[i].name);
        mpr_tree_unref(v->tab[i].var);
    }
    mpr__free(v->tab);
    memset(v, 0, sizeof *v);
}

int mpr__var_name_ok(const char *name, size_t n) {
    if (n == 0) return 0;
    for (size_t i = 0; i < n; i++) {
        unsigned char c = (unsigned char)name[i];
        if (c <= 0x20 || c == 0x7f || c == '(' || c == ')' || c == ';' || c == '#' || c == '"')
            return 0;
    }
    double d;
    return mpr__scan_number(name, n, &d) == MPR__NUM_NOT;
}

mpr_status mpr__text_var(const char *data, size_t len, mpr__vars *vars, size_t at, size_t n,
                         int has_value, double value, size_t value_at, mpr_tree **out) {
    char q[4 * 40 + 8];
    *out = NULL;
    if (!mpr__var_name_ok(data + at, n))
        return mpr__text_fail(data, len, at, MPR_ERR_PARSE,
                              "'%s' cannot name a variable (a number, or a byte out of place)",
                              mpr__quote(q, data + at, n, 40));
    const mpr__var_ent *e = mpr__vars_find(vars, data + at, n);
    if (e) {
        double d = mpr_tree_value_d(e->var);
        if (has_value && memcmp(&d, &value, sizeof d) != 0) {
            size_t line, col;
            char num[32];
            mpr__text_pos(data, len, e->off, &line, &col);
            if (!mpr__format_double(d, num)) strcpy(num, "NaN");
            return mpr__text_fail(data, len, value_at, MPR_ERR_PARSE,
                                  "variable '%s' has the value %s (given at %zu:%zu)",
                                  mpr__quote(q, data + at, n, 40), num, line, col);
        }
        *out = mpr_tree_ref(e->var);
        return MPR_OK;
    }
    char *name = mpr__malloc(n + 1);
    mpr_tree *v = NULL;
    if (name) {
        memcpy(name, data + at, n);
        name[n] = '\0';
        v = mpr_tree_var_named(name, has_value ? value : 0.0);
        mpr__free(name);
    }
    if (!v || mpr__vars_add(vars, data + at, n, mpr_tree_ref(v), at) != 0) {
        mpr_tree_unref(v);
        return mpr__text_fail(data, len, at, MPR_ERR_NOMEM, "out of memory");
    }
    *out = v;
    return MPR_OK;
}

int mpr__namer_reserve(mpr__namer *nm, const mpr_tree *root) {
    mpr__pmap seen;
    if (mpr__pmap_init(&seen, 256) != 0) return -1;
    size_t cap = 256, n = 0;
    const mpr_tree **stack = mpr__malloc(cap * sizeof *stack);
    int rc = stack ? 0 : -1;
    if (stack) stack[n++] = root;
    while (rc == 0 && n) {
        const mpr_tree *t = stack[--n];
        if (mpr__pmap_get(&seen, t)) continue;
        if (mpr__pmap_put(&seen, t, 0) != 0) { rc = -1; break; }
        if (mpr_tree_op(t) == MPR_OP_VAR) {
            const char *own = mpr_tree_var_name(t);
            size_t len = own ? strlen(own) : 0;
            if (own && mpr__var_name_ok(own, len) && !mpr__vars_find(&nm->used, own, len) &&
                mpr__vars_add(&nm->used, own, len, mpr_tree_ref((mpr_tree *)t), 0) != 0)
                rc = -1;
            continue;
        }
        if (n + 2 > cap) {
            const mpr_tree **ns = mpr__realloc(stack, 2 * cap * sizeof *stack);
            if (!ns) { rc = -1; break; }
            stack = ns;
            cap *= 2;
        }
        if (mpr_tree_rhs(t)) stack[n++] = mpr_tree_rhs(t);
        if (mpr_tree_lhs(t)) stack[n++] = mpr_tree_lhs(t);
    }
    mpr__free(stack);
    mpr__pmap_free(&seen);
    return rc;
}

const char *mpr__namer_get(mpr__namer *nm, const mpr_tree *var) {
    const char *own = mpr_tree_var_name(var);
    char gen[32];
    const char *name = own;
    size_t n = own ? strlen(own) : 0;
    const mpr__var_ent *e = own ? mpr__vars_find(&nm->used, own, n) : NULL;
    if (e && e->var == var) return e->name;        /* reserved for it */
    if (!own || !mpr__var_name_ok(own, n) || e) {
        do {
            n = (size_t)snprintf(gen, sizeof gen, "v%lu", ++nm->next);
        } while (mpr__vars_find(&nm->used, gen, n));
        name = gen;
    }
    if (mpr__vars_add(&nm->used, name, n, mpr_tree_ref((mpr_tree *)var), 0) != 0) return NULL;
    return mpr__vars_find(&nm->used, name, n)->name;
}

void mpr__namer_release(mpr__namer *nm) {
    mpr__vars_release(&nm->used);
    memset(nm, 0, sizeof *nm);
}

/* ---- sniffing ------------------------------------------------------ */

static int mpr__is_blank(char c) {
    return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\v' || c == '\f';
}

mpr_format mpr__sniff(const char *data, size_t len) {
    if (len > MPR__SNIFF_MAX) len = MPR__SNIFF_MAX;
    if (len >= 2 && (data[0] == 'T' || data[0] == 't') && data[1] == '"')
        return MPR_FORMAT_FREP;
    size_t i = 0;
    while (i < len && mpr__is_blank(data[i])) i++;
    if (i == len) return MPR_FORMAT_SEXP;
    if (data[i] == '#') return MPR_FORMAT_VM;
    if (data[i] == '(' || data[i] == ';') return MPR_FORMAT_SEXP;
    /* First token, then the second on the same line. */
    while (i < len && !mpr__is_blank(data[i])) i++;
    while (i < len && (data[i] == ' ' || data[i] == '\t')) i++;
    size_t s = i;
    while (i < len && !mpr__is_blank(data[i]) && data[i] != '#') i++;
    if (i > s && mpr__op_lookup(data + s, i - s, 1) != MPR_OP_INVALID)
        return MPR_FORMAT_VM;
    return MPR_FORMAT_SEXP;
}

/* ---- string buffer ------------------------------------------------- */

int mpr__sbuf_reserve(mpr__sbuf *b, size_t extra) {
    if (b->failed) return -1;
    if (extra >= SIZE_MAX / 2 - b->n) { b->failed = 1; return -1; }
    if (b->n + extra + 1 <= b->cap) return 0;
    size_t cap = b->cap ? b->cap : 256;
    while (cap < b->n + extra + 1) cap *= 2;
    char *p = mpr__realloc(b->p, cap);
    if (!p) { b->failed = 1; return -1; }
    b->p = p;
    b->cap = cap;
    return 0;
}

void mpr__sbuf_put(mpr__sbuf *b, const char *s, size_t n) {
    if (mpr__sbuf_reserve(b, n) != 0) return;
    memcpy(b->p + b->n, s, n);
    b->n += n;
    b->p[b->n] = '\0';
}

void mpr__sbuf_printf(mpr__sbuf *b, const char *fmt, ...) {
    char tmp[256];
    va_list ap;
    va_start(ap, fmt);
    int k = vsnprintf(tmp, sizeof tmp, fmt, ap);
    va_end(ap);
    if (k < 0 || (size_t)k >= sizeof tmp) { b->failed = 1; return; }
    mpr__sbuf_put(b, tmp, (size_t)k);
}

/* ---- the incremental reader --------------------------------------- */

mpr_status mpr__reader_feed(mpr__reader *r, mpr_tree **out) {
    *out = NULL;
    switch (r->fmt) {
    case MPR_FORMAT_SEXP: return mpr__feed_sexp(r, out);
    case MPR_FORMAT_VM:   return mpr__feed_vm(r, out);
    case MPR_FORMAT_FREP: return mpr__feed_frep(r, out);
    default:
        return mpr__fail(MPR_ERR_INVALID, "unknown format %d", (int)r->fmt);
    }
}

void mpr__reader_drop(mpr__reader *r) {
    switch (r->fmt) {
    case MPR_FORMAT_SEXP: mpr__drop_sexp(r); break;
    case MPR_FORMAT_VM:   mpr__drop_vm(r); break;
    case MPR_FORMAT_FREP: mpr__drop_frep(r); break;
    default: break;
    }
}

/* ---- entry points -------------------------------------------------- */

static mpr_status mpr__check_args(mpr_format fmt, unsigned flags, const char *who) {
    if (flags > MPR_FREP_DEFAULT)
        return mpr__fail(MPR_ERR_INVALID, "%s: unknown flags 0x%x", who, flags);
    if (fmt != MPR_FORMAT_AUTO && fmt != MPR_FORMAT_SEXP && fmt != MPR_FORMAT_VM &&
        fmt != MPR_FORMAT_FREP)
        return mpr__fail(MPR_ERR_INVALID, "%s: unknown format %d", who, (int)fmt);
    return MPR_OK;
}

MPR_API mpr_status mpr_tree_parse(const char *data, size_t len, mpr_format fmt,
                                  unsigned flags, mpr_tree **out) {
    if (!out) return mpr__fail(MPR_ERR_INVALID, "mpr_tree_parse: out is NULL");
    *out = NULL;
    if (!data && len > 0)
        return mpr__fail(MPR_ERR_INVALID, "mpr_tree_parse: data is NULL");
    if (!data) data = "";
    mpr_status st = mpr__check_args(fmt, flags, "mpr_tree_parse");
    if (st != MPR_OK) return st;
    if (fmt == MPR_FORMAT_AUTO) fmt = mpr__sniff(data, len);
    mpr__reader r = {fmt, flags, data, len, 1, 0, NULL};
    st = mpr__reader_feed(&r, out);
    if (st == MPR_OK && !*out) {
        mpr__reader_drop(&r);
        return mpr__fail(MPR_ERR_INTERNAL, "mpr_tree_parse: the reader wants more after the end");
    }
    return st;
}

/* Grows *buf to hold at least want bytes (at most cap_max). */
static int mpr__grow(char **buf, size_t *cap, size_t want, size_t cap_max) {
    if (want <= *cap) return 0;
    size_t c = *cap ? *cap : 1 << 16;
    while (c < want) c = c > SIZE_MAX / 2 ? SIZE_MAX : c * 2;
    if (c > cap_max) c = cap_max;
    char *p = mpr__realloc(*buf, c);
    if (!p) return -1;
    *buf = p;
    *cap = c;
    return 0;
}

MPR_API mpr_status mpr_tree_read_fd(int fd, const char *name, mpr_format fmt,
                                    unsigned flags, size_t max_bytes, mpr_tree **out) {
    if (!out) return mpr__fail(MPR_ERR_INVALID, "mpr_tree_read_fd: out is NULL");
    *out = NULL;
    if (fd < 0) return mpr__fail(MPR_ERR_INVALID, "mpr_tree_read_fd: bad descriptor %d", fd);
    mpr_status st = mpr__check_args(fmt, flags, "mpr_tree_read_fd");
    if (st != MPR_OK) return st;
    const char *shown = name ? name : "<input>";
    size_t max = max_bytes ? max_bytes : MPR_LOAD_MAX_BYTES;
    if (max > SIZE_MAX - 2) max = SIZE_MAX - 2;
    /* One byte past the limit tells a file of exactly max bytes from a
     * longer one. */
    size_t cap_max = max + 1;
    char *buf = NULL;
    size_t cap = 0, n = 0, fed = 0;
    int eof = 0, from_reader = 0;
    mpr__reader r = {fmt, flags, NULL, 0, 0, 0, NULL};
    mpr_tree *t = NULL;
    for (;;) {
        if (n == cap && mpr__grow(&buf, &cap, n + 1, cap_max) != 0) {
            st = mpr__fail(MPR_ERR_NOMEM, "%s: out of memory reading the input", shown);
            break;
        }
        ssize_t k = read(fd, buf + n, cap - n);
        if (k < 0) {
            if (errno == EINTR) continue;
            st = mpr__fail(MPR_ERR_IO, "%s: read error: %s", shown, strerror(errno));
            break;
        }
        if (k == 0) eof = 1;
        n += (size_t)k;
        if (n > max) {
            st = mpr__fail(MPR_ERR_LIMIT, "%s: the input is larger than the limit of %zu bytes",
                           shown, max);
            break;
        }
        if (r.fmt == MPR_FORMAT_AUTO) {
            if (!eof && n < MPR__SNIFF_MAX) continue;
            r.fmt = mpr__sniff(buf, n);
        }
        /* Feed once the part not yet dealt with has doubled since the last
         * feed (or at the end), so that a unit arriving in many small reads
         * is scanned a bounded number of times. */
        if (!eof && fed > r.resume && n - r.resume < 2 * (fed - r.resume)) continue;
        r.data = buf;
        r.len = n;
        r.eof = eof;
        st = mpr__reader_feed(&r, &t);
        fed = n;
        from_reader = st != MPR_OK;
        if (st != MPR_OK || t) break;
        if (eof) {
            st = mpr__fail(MPR_ERR_INTERNAL, "%s: the reader wants more after the end", shown);
            break;
        }
    }
    if (st != MPR_OK) {
        mpr__reader_drop(&r);
        mpr__free(buf);
        if (from_reader) {
            /* "PATH:LINE:COL: message" */
            char msg[1024];
            snprintf(msg, sizeof msg, "%s", mpr_errmsg());
            mpr__fail(st, "%s:%s", shown, msg);
        }
        return st;
    }
    mpr__free(buf);
    *out = t;
    return MPR_OK;
}

/* The format named by the extension of path, or MPR_FORMAT_AUTO. */
static mpr_format mpr__by_extension(const char *path) {
    const char *dot = strrchr(path, '.');
    const char *slash = strrchr(path, '/');
    if (!dot || (slash && slash > dot)) return MPR_FORMAT_AUTO;
    if (strcmp(dot, ".sexp") == 0) return MPR_FORMAT_SEXP;
    if (strcmp(dot, ".vm") == 0) return MPR_FORMAT_VM;
    if (strcmp(dot, ".frep") == 0) return MPR_FORMAT_FREP;
    return MPR_FORMAT_AUTO;
}

MPR_API mpr_status mpr_tree_load(const char *path, mpr_format fmt,
                                 unsigned flags, mpr_tree **out) {
    if (!out) return mpr__fail(MPR_ERR_INVALID, "mpr_tree_load: out is NULL");
    *out = NULL;
    if (!path) return mpr__fail(MPR_ERR_INVALID, "mpr_tree_load: path is NULL");
    mpr_status st = mpr__check_args(fmt, flags, "mpr_tree_load");
    if (st != MPR_OK) return st;
    int is_stdin = strcmp(path, "-") == 0;
    const char *shown = is_stdin ? "<stdin>" : path;
    int fd = 0;
    if (!is_stdin) {
        do fd = open(path, O_RDONLY | O_CLOEXEC | O_NOCTTY);
        while (fd < 0 && errno == EINTR);
        if (fd < 0)
            return mpr__fail(MPR_ERR_IO, "%s: cannot open: %s", shown, strerror(errno));
        if (fmt == MPR_FORMAT_AUTO) fmt = mpr__by_extension(path);
    }
    st = mpr_tree_read_fd(fd, shown, fmt, flags, 0, out);
    if (!is_stdin) close(fd);
    return st;
}

MPR_API mpr_status mpr_tree_save(const mpr_tree *t, const char *path, mpr_format fmt) {
    if (!t) return mpr__fail(MPR_ERR_INVALID, "mpr_tree_save: tree is NULL");
    if (!path) return mpr__fail(MPR_ERR_INVALID, "mpr_tree_save: path is NULL");
    if (fmt == MPR_FORMAT_AUTO) {
        fmt = mpr__by_extension(path);
        if (fmt != MPR_FORMAT_SEXP && fmt != MPR_FORMAT_VM)
            return mpr__fail(MPR_ERR_INVALID, "%s: name a format, or end the name in .sexp "
                             "or .vm", path);
    }
    if (fmt != MPR_FORMAT_SEXP && fmt != MPR_FORMAT_VM)
        return mpr__fail(MPR_ERR_INVALID, "mpr_tree_save: can write only SEXP or VM");
    char *text = NULL;
    size_t len = 0;
    mpr_status st = mpr_tree_print(t, fmt, &text, &len);
    if (st != MPR_OK) return st;
    mpr__afile a;
    if ((st = mpr__afile_open(&a, path)) == MPR_OK) {
        mpr__afile_put(&a, text, len);
        if (len == 0 || text[len - 1] != '\n') mpr__afile_put(&a, "\n", 1);
        st = mpr__afile_commit(&a);
    }
    mpr__free(text);
    return st;
}
