/*
 * formats.c - what the readers and printers share: positions in messages,
 * numbers, opcode names, format sniffing, and the public entry points
 * mpr_tree_parse, mpr_tree_load and mpr_tree_save.
 */
#include "config.h"
#include "core/atomic-file.h"
#include "core/errors.h"
#include "formats/formats.h"

#include <errno.h>
#include <locale.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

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

int mpr__scan_number(const char *tok, size_t n, float *out) {
    size_t i = 0;
    int neg = 0;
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

    /* strtof follows LC_NUMERIC, so the '.' becomes the locale's decimal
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
    float v = strtof(buf, &end);
    if (!end || *end != '\0') return MPR__NUM_NOT;
    *out = v;
    return MPR__NUM_OK;
}

size_t mpr__format_float(float v, char buf[32]) {
    if (isnan(v)) { buf[0] = '\0'; return 0; }
    if (isinf(v)) {
        strcpy(buf, v < 0 ? "-inf" : "inf");
        return strlen(buf);
    }
    uint32_t want;
    memcpy(&want, &v, 4);
    const char *dp = localeconv()->decimal_point;
    size_t dpn = dp ? strlen(dp) : 0;
    int fix = !(dpn == 0 || (dpn == 1 && dp[0] == '.'));
    size_t n = 0;
    for (int prec = 1; prec <= 9; prec++) {
        char tmp[64];
        int k = snprintf(tmp, sizeof tmp, "%.*g", prec, (double)v);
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
        float back;
        uint32_t got;
        if (mpr__scan_number(buf, n, &back) != MPR__NUM_OK) continue;
        memcpy(&got, &back, 4);
        if (got == want) return n;
    }
    /* %.9g always reads back exactly (FLT_DECIMAL_DIG is 9). */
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

/* ---- sniffing ------------------------------------------------------ */

static int mpr__is_blank(char c) {
    return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\v' || c == '\f';
}

mpr_format mpr__sniff(const char *data, size_t len) {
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

/* ---- entry points -------------------------------------------------- */

MPR_API mpr_status mpr_tree_parse(const char *data, size_t len, mpr_format fmt,
                                  unsigned flags, mpr_tree **out) {
    if (!out) return mpr__fail(MPR_ERR_INVALID, "mpr_tree_parse: out is NULL");
    *out = NULL;
    if (!data && len > 0)
        return mpr__fail(MPR_ERR_INVALID, "mpr_tree_parse: data is NULL");
    if (!data) data = "";
    if (flags > MPR_FREP_DEFAULT)
        return mpr__fail(MPR_ERR_INVALID, "mpr_tree_parse: unknown flags 0x%x", flags);
    if (fmt == MPR_FORMAT_AUTO) fmt = mpr__sniff(data, len);
    switch (fmt) {
    case MPR_FORMAT_SEXP: return mpr__read_sexp(data, len, out);
    case MPR_FORMAT_VM:   return mpr__read_vm(data, len, out);
    case MPR_FORMAT_FREP: return mpr__read_frep(data, len, flags, out);
    default:
        return mpr__fail(MPR_ERR_INVALID, "mpr_tree_parse: unknown format %d", (int)fmt);
    }
}

/* Reads all of f into a malloc'ed buffer. Returns 0, or an errno value
 * (ENOMEM when memory ran out). */
static int mpr__slurp(FILE *f, char **data, size_t *len) {
    size_t cap = 1 << 16, n = 0;
    char *p = mpr__malloc(cap);
    if (!p) return ENOMEM;
    for (;;) {
        if (n == cap) {
            if (cap > SIZE_MAX / 2) { mpr__free(p); return ENOMEM; }
            char *q = mpr__realloc(p, cap * 2);
            if (!q) { mpr__free(p); return ENOMEM; }
            p = q;
            cap *= 2;
        }
        size_t k = fread(p + n, 1, cap - n, f);
        n += k;
        if (k == 0) {
            if (ferror(f)) {
                int e = errno ? errno : EIO;
                mpr__free(p);
                return e;
            }
            break;
        }
    }
    *data = p;
    *len = n;
    return 0;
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
    int is_stdin = strcmp(path, "-") == 0;
    const char *shown = is_stdin ? "<stdin>" : path;
    FILE *f = is_stdin ? stdin : fopen(path, "rb");
    if (!f)
        return mpr__fail(MPR_ERR_IO, "%s: cannot open: %s", shown, strerror(errno));
    char *data = NULL;
    size_t len = 0;
    errno = 0;
    int e = mpr__slurp(f, &data, &len);
    if (!is_stdin) fclose(f);
    if (e == ENOMEM)
        return mpr__fail(MPR_ERR_NOMEM, "%s: out of memory reading the file", shown);
    if (e)
        return mpr__fail(MPR_ERR_IO, "%s: read error: %s", shown, strerror(e));
    if (fmt == MPR_FORMAT_AUTO && !is_stdin) fmt = mpr__by_extension(path);
    mpr_status st = mpr_tree_parse(data, len, fmt, flags, out);
    mpr__free(data);
    if (st != MPR_OK) {
        char msg[1024];
        snprintf(msg, sizeof msg, "%s", mpr_errmsg());
        mpr__fail(st, "%s:%s", shown, msg);
    }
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
