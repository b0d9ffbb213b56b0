/*
 * formats.h - internal interface of the text and archive readers and the
 * printers (doc/FORMATS.md describes the formats themselves).
 *
 * Every reader is incremental (mpr__reader below): it is fed the input
 * as it arrives, parses every complete token, line or record, and stops at
 * the first error it can tell from them, however much input may follow.
 * mpr_tree_parse feeds the whole input at once; mpr_tree_load and
 * mpr_tree_read_fd feed it chunk by chunk as read() delivers it. Either
 * way the result and the message are the same. On failure no tree comes
 * back, every node built so far has been released and the thread's
 * message reads "LINE:COL: message" (text formats) or "OFFSET: message"
 * (.frep). Positions are found from byte offsets only when a failure is
 * reported, so the readers keep no line counters, and they keep offsets
 * into the input, never pointers, since the buffer may move between
 * calls.
 */
#ifndef MPR_FORMATS_H
#define MPR_FORMATS_H

#include "mpr.h"

#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

/* Deepest nesting of parentheses the S-expression reader accepts. The reader
 * keeps its own stack on the heap (24 bytes a level), so this only bounds
 * memory; deeper input is a parse error. */
#define MPR__SEXP_MAX_DEPTH (1u << 21)

/* Longest S-expression mpr_tree_print writes (shared subexpressions are
 * repeated, so a small DAG can expand without bound); longer is
 * MPR_ERR_LIMIT. */
#define MPR__SEXP_MAX_TEXT ((size_t)1 << 30)

/* Longest number token read; longer ones are an error (no double needs
 * more than a few dozen digits to be written exactly enough). */
#define MPR__NUM_MAX 128

/* Records a failure at byte `off` of a text input: the message becomes
 * "LINE:COL: <fmt...>" (1-based; COL counts bytes). Returns st. */
mpr_status mpr__text_fail(const char *data, size_t len, size_t off,
                          mpr_status st, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 5, 6)))
#endif
    ;

/* The 1-based line and column (in bytes) of byte `off` of data. */
void mpr__text_pos(const char *data, size_t len, size_t off, size_t *line,
                   size_t *col);

/* Writes at most `max` bytes of tok[0..n) into buf (size >= 4 * max + 8) as
 * printable ASCII: other bytes become \xNN, and "..." marks a cut. For
 * quoting input in messages. Returns buf. */
char *mpr__quote(char *buf, const char *tok, size_t n, size_t max);

/* Results of mpr__scan_number. */
enum {
    MPR__NUM_OK = 0,
    MPR__NUM_NOT = -1,       /* not a number token */
    MPR__NUM_NAN = -2,       /* "nan" in any spelling: refused */
    MPR__NUM_LONG = -3       /* longer than MPR__NUM_MAX */
};

/* Reads a whole token as a number: optional sign, then digits with at most
 * one '.' (at least one digit), then an optional exponent (e/E, optional
 * sign, digits); or inf / -inf / +inf. Decimal only (no hex floats), exact
 * to the nearest double, independent of the C locale. Returns MPR__NUM_*;
 * MPR__NUM_LONG for any token longer than MPR__NUM_MAX that starts like a
 * number (a sign, then a digit or '.'), whatever follows, so that the
 * verdict on a long token never waits for its end. */
int mpr__scan_number(const char *tok, size_t n, double *out);

/* Formats a finite or infinite double in the shortest "%.Ng" form (N <= 17)
 * that reads back to the same bits, with '.' whatever the locale; infinities
 * are "inf" and "-inf". Returns the length (< 32) or 0 for NaN, which has no
 * token (printers write it as an expression). */
size_t mpr__format_double(double v, char buf[32]);

/* The opcode whose S-expression (vm = 0) or SSA (vm = 1) name is tok[0..n),
 * or MPR_OP_INVALID. COPY is never found (it is tape-only). */
int mpr__op_lookup(const char *tok, size_t n, int vm);

/* How much of the input format sniffing looks at: the guess is made from
 * the first MPR__SNIFF_MAX bytes (or all of a shorter input), so that a
 * reader fed chunk by chunk can start as soon as that much has come. */
#define MPR__SNIFF_MAX 4096

/* The format of `data` guessed from its first MPR__SNIFF_MAX bytes (never
 * MPR_FORMAT_AUTO): 'T' or 't' and then '"' is .frep; otherwise the first
 * thing after blank space decides: '#' is VM, '(' or ';' is SEXP, and a
 * first line whose second token is an SSA opcode is VM; everything else is
 * SEXP. */
mpr_format mpr__sniff(const char *data, size_t len);

/* ---- free variables in the text formats --------------------------- */

/* Variables by name while one input is read or one tree printed: name ->
 * variable (a reference) and the offset where the name was first seen. */
typedef struct mpr__var_ent {
    char *name;         /* a NUL-terminated copy; NULL: empty slot */
    size_t n, off;
    uint64_t hash;
    mpr_tree *var;
} mpr__var_ent;

typedef struct mpr__vars {
    mpr__var_ent *tab;
    size_t cap, count;  /* cap is 0 or a power of two */
} mpr__vars;

/* The entry of `name` (n bytes), or NULL. */
const mpr__var_ent *mpr__vars_find(const mpr__vars *v, const char *name, size_t n);
/* Adds name -> var (consumes the reference to var; name must be absent).
 * Returns 0, or -1 when memory runs out (var is released then). */
int mpr__vars_add(mpr__vars *v, const char *name, size_t n, mpr_tree *var, size_t off);
void mpr__vars_release(mpr__vars *v);

/* Whether name[0..n) can be written as a variable's name in both text
 * formats: not empty, no blank space, control byte, ( ) ; # or ", and not
 * a number token (nor inf or nan, nor a token longer than MPR__NUM_MAX
 * that starts like a number: the readers call that a number too long). */
int mpr__var_name_ok(const char *name, size_t n);

/* The variable named data[at .. at + n) of a text input: the one of that
 * name read before (whose value must then equal `value` when has_value),
 * or a new one with `value` (0 without). *out gets a new reference. Parse
 * errors point at the name (or at value_at for a value in conflict). */
mpr_status mpr__text_var(const char *data, size_t len, mpr__vars *vars, size_t at, size_t n,
                         int has_value, double value, size_t value_at, mpr_tree **out);

/* The names a printer gives variables: a variable's own name when it is
 * valid (mpr__var_name_ok) and no variable met earlier in a walk of the
 * tree has it (mpr__namer_reserve), else "vN" with the smallest N >= 1
 * that no variable of the output has. Zero-fill to start. */
typedef struct mpr__namer {
    mpr__vars used;             /* names given -> their variables */
    unsigned long next;         /* the next N of "vN" to try */
} mpr__namer;

/* Reserves the own names of the variables of `root`. Returns 0, or -1 when
 * memory runs out. */
int mpr__namer_reserve(mpr__namer *nm, const mpr_tree *root);
/* The name of `var`, a variable of the reserved tree, in this output;
 * call it once per variable (printers visit each distinct node once).
 * Returns the name (owned by nm), or NULL when memory runs out. */
const char *mpr__namer_get(mpr__namer *nm, const mpr_tree *var);
void mpr__namer_release(mpr__namer *nm);

/* An incremental reader. Zero it, set fmt (not AUTO) and flags, then call
 * mpr__reader_feed with data/len describing ALL the input so far (the
 * buffer may be a different one each call; its first len bytes must not
 * change) and eof set once nothing more will come:
 *   MPR_OK, *out NULL: wants more input; it will go on from `resume`
 *     (every byte before that has been dealt with).
 *   MPR_OK, *out set: done (only once eof is set); *out is a new reference.
 *   anything else: the failure, recorded with mpr__fail.
 * The state is released by either of the last two; mpr__reader_drop
 * releases it when the caller gives up first (a read error, a limit). */
typedef struct mpr__reader {
    mpr_format fmt;         /* SEXP, VM or FREP */
    unsigned flags;         /* MPR_FREP_* */
    const char *data;
    size_t len;
    int eof;
    size_t resume;          /* out: where the next feed goes on from */
    void *state;            /* the format's own; NULL before the first feed */
} mpr__reader;

mpr_status mpr__reader_feed(mpr__reader *r, mpr_tree **out);
void mpr__reader_drop(mpr__reader *r);

/* The readers behind it (read-sexp.c, read-vm.c, read-frep.c), with the
 * same contract. */
mpr_status mpr__feed_sexp(mpr__reader *r, mpr_tree **out);
mpr_status mpr__feed_vm(mpr__reader *r, mpr_tree **out);
mpr_status mpr__feed_frep(mpr__reader *r, mpr_tree **out);
void mpr__drop_sexp(mpr__reader *r);
void mpr__drop_vm(mpr__reader *r);
void mpr__drop_frep(mpr__reader *r);

/* A growable byte buffer for the printers; on allocation failure it sets
 * `failed` and further appends do nothing. */
typedef struct mpr__sbuf {
    char *p;
    size_t n, cap;
    int failed;
} mpr__sbuf;

/* Makes room for `extra` more bytes (plus a NUL); returns 0 or -1. */
int mpr__sbuf_reserve(mpr__sbuf *b, size_t extra);
/* Appends n bytes. */
void mpr__sbuf_put(mpr__sbuf *b, const char *s, size_t n);
/* Appends a printf-formatted string. */
void mpr__sbuf_printf(mpr__sbuf *b, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

#endif /* MPR_FORMATS_H */
