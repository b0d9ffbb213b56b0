/*
 * mpr.h - the public interface of libmpr.
 *
 * libmpr renders closed-form implicit surfaces f(x, y, z) (f < 0 inside,
 * f > 0 outside) with the hierarchical interval-arithmetic algorithm of
 * Keeter, "Massively Parallel Rendering of Complex Closed-Form Implicit
 * Surfaces" (SIGGRAPH 2020).
 *
 * The flow is  tree -> tape -> backend -> image:
 *
 *     mpr_tree *t = mpr_tree_sub(mpr_tree_sqrt(mpr_tree_add(
 *                       mpr_tree_square(mpr_tree_x()),
 *                       mpr_tree_square(mpr_tree_y()))),
 *                   mpr_tree_const(1.0f));        // a unit circle
 *     mpr_tape *tape = NULL;
 *     if (mpr_tape_compile(t, &tape) != MPR_OK) { ... mpr_errmsg() ... }
 *     mpr_tree_unref(t);                         // the tape is independent
 *     mpr_backend *be = NULL;
 *     mpr_backend_new("cpu", 0, &be);
 *     mpr_view v;  mpr_view_init(&v, 512, 512, 0);
 *     mpr_image img;  mpr_image_alloc(&img, 512, 512, MPR_PIXEL_GRAY8);
 *     mpr_render_2d(be, tape, &v, NULL, &img);
 *     mpr_image_write_png(&img, "circle.png");
 *     mpr_image_release(&img); mpr_backend_free(be); mpr_tape_free(tape);
 *
 * Conventions used throughout:
 *  - Fallible calls return an mpr_status (MPR_OK == 0) and write results
 *    through OUT pointers, which are set to NULL (or zeroed) on failure.
 *  - Free functions accept NULL and then do nothing.
 *  - The library never prints and never exits; the detail of the most
 *    recent failure is available from mpr_errmsg() (per thread) and, for
 *    backend calls, from mpr_backend_errmsg() (per backend).
 *  - Plain C11; no CUDA, OpenCL or Guile types appear here.
 */
#ifndef MPR_H
#define MPR_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#if defined(__GNUC__) && !defined(MPR_STATIC_BUILD)
#define MPR_API __attribute__((visibility("default")))
#else
#define MPR_API
#endif

#define MPR_VERSION_MAJOR 0
#define MPR_VERSION_MINOR 1
#define MPR_VERSION_PATCH 0

/* The library's version as "MAJOR.MINOR.PATCH". */
MPR_API const char *mpr_version(void);

/* ------------------------------------------------------------------ */
/* Status codes                                                        */
/* ------------------------------------------------------------------ */

/* X(name, value, message). Values are fixed forever; new codes are
 * appended. */
#define MPR_STATUS_LIST(X)                                              \
    X(OK,           0, "success")                                       \
    X(ERR_NOMEM,    1, "out of memory")                                 \
    X(ERR_INVALID,  2, "invalid argument")                              \
    X(ERR_PARSE,    3, "malformed input")                               \
    X(ERR_IO,       4, "input/output error")                            \
    X(ERR_NOBACKEND,5, "backend not available")                         \
    X(ERR_UNSUPPORTED, 6, "operation not supported by this backend")    \
    X(ERR_LIMIT,    7, "resource limit exceeded")                       \
    X(ERR_DEVICE,   8, "device error")                                  \
    X(ERR_MISUSE,   9, "library misuse (freed or foreign handle)")      \
    X(ERR_INTERNAL, 10, "internal error")                               \
    X(ERR_CANCELLED, 11, "cancelled by the caller")

typedef enum mpr_status {
#define MPR__STATUS_ENUM(name, value, msg) MPR_##name = value,
    MPR_STATUS_LIST(MPR__STATUS_ENUM)
#undef MPR__STATUS_ENUM
    MPR__STATUS_COUNT
} mpr_status;

/* "MPR_OK", "MPR_ERR_NOMEM", ...; "MPR_UNKNOWN" for values out of range. */
MPR_API const char *mpr_status_name(mpr_status s);
/* A short English sentence describing the status. Never NULL. */
MPR_API const char *mpr_status_str(mpr_status s);
/* The detailed message of the last failed call made by this thread
 * (parsers put "LINE:COL: message" here). Valid until the next failing call
 * on the same thread. Never NULL; "" when nothing failed yet. */
MPR_API const char *mpr_errmsg(void);

/* ------------------------------------------------------------------ */
/* Memory                                                              */
/* ------------------------------------------------------------------ */

/*
 * Every allocation of host memory the library makes goes through one
 * allocator: the C library's malloc/realloc/free unless another is
 * installed. `user` is passed to each function. realloc is never called
 * with a NULL pointer and no function with a size of 0.
 *
 * THREADS: install it before any other call of the library, and never while
 * another thread uses the library; memory allocated under one allocator must
 * be freed under the same one. (Device memory of GPU backends is the
 * driver's and does not go through it.)
 */
typedef struct mpr_allocator {
    void *(*malloc)(size_t size, void *user);
    void *(*realloc)(void *p, size_t size, void *user);
    void (*free)(void *p, void *user);
    void *user;
} mpr_allocator;

/* Installs *a (copied); NULL restores the C library's allocator.
 * MPR_ERR_INVALID if a function is missing. */
MPR_API mpr_status mpr_set_allocator(const mpr_allocator *a);
/* The allocator in use. */
MPR_API void mpr_get_allocator(mpr_allocator *a);
/* Frees memory the library returned to the caller (mpr_tree_print's
 * text): the allocator's free. NULL is a no-op. */
MPR_API void mpr_free(void *p);

/* ------------------------------------------------------------------ */
/* Opcodes                                                             */
/* ------------------------------------------------------------------ */

/* The opcodes come from one table, libmpr/mpr-ops.def (installed beside
 * this header): X(NAME, name, number, arity, kind, sexp-name, vm-name).
 * Numbers are part of the tape format and of the C API: fixed forever, new
 * ops only appended. Arity 0 are leaves (CONST, VAR_X/Y/Z, VAR: a free
 * variable). COPY (kind TAPE) never appears in a tree: tape shortening uses
 * it for a choice op (min, max, and, or, nanfill) whose branch was
 * decided. */
#include "mpr-ops.def"

typedef enum mpr_op {
    MPR_OP_INVALID = 0,
#define MPR__OP_ENUM(NAME, name, num, arity, kind, sx, vm) MPR_OP_##NAME = num,
    MPR_OPCODES(MPR__OP_ENUM)
#undef MPR__OP_ENUM
    MPR_OP__MAX = MPR_OP_LIMIT     /* every opcode is below this */
} mpr_op;

/* Arity (0, 1, 2) of an opcode, or -1 if the number is not an opcode. */
MPR_API int mpr_op_arity(int op);
/* Name in the S-expression format ("+", "sqrt", ...), or NULL. */
MPR_API const char *mpr_op_name(int op);
/* Name in the SSA (.vm) format ("add", "ln", ...), or NULL. */
MPR_API const char *mpr_op_vm_name(int op);

/* ------------------------------------------------------------------ */
/* Trees                                                               */
/* ------------------------------------------------------------------ */

/*
 * An mpr_tree is an immutable, reference-counted node of an expression DAG.
 * Nodes are hash-consed: building the same expression twice yields the same
 * node (pointer-equal); free variables (mpr_tree_var) are the exception:
 * each is a node of its own. Construction folds constants and applies a few
 * exact identities (x+0, x-0, x*1, x/1, min(a,a), max(a,a), and/or/nanfill
 * of (a,a), -(-a), |(-a)|, (-a)^2, x*-1 -> -x, and/or/nanfill with a
 * constant first operand). Of these only x+0 -> x can be told apart from
 * the unfolded form, and only by the sign of a zero (-0 + 0 is +0).
 *
 * CONSTANTS AND PRECISION. A constant holds a double (mpr_tree_const_d, the
 * readers of the text formats) or a float (mpr_tree_const, widened
 * exactly). The f64 precision mode evaluates with the double, the f32 modes
 * (sound, fast) with the double rounded to float. Folding keeps that
 * exact in both: an operation on constants is folded only when its float
 * result equals its double result rounded to float (bit for bit); where
 * they differ (cancellation, e.g. (1e8 + 1) - 1e8 is 0 in float and 1 in
 * double) the operation stays in the tree and each precision evaluates it.
 * Hence a render in each precision equals a naive evaluation of the model
 * in that precision, with its constants rounded once to that precision.
 *
 * OWNERSHIP: constructors CONSUME one reference to each argument and return
 * a new reference. Nested expressions therefore need no temporaries:
 *     mpr_tree *t = mpr_tree_add(mpr_tree_x(), mpr_tree_const(1));
 * To use a tree twice, take another reference first with mpr_tree_ref().
 * Release the result with mpr_tree_unref().
 *
 * NULL: a constructor given a NULL argument releases its other arguments and
 * returns NULL, so a whole expression can be checked once at the end. A
 * constructor also returns NULL when memory runs out (mpr_errmsg() says so).
 *
 * THREADS: all tree functions may be called from any thread concurrently.
 */
typedef struct mpr_tree mpr_tree;

MPR_API mpr_tree *mpr_tree_x(void);
MPR_API mpr_tree *mpr_tree_y(void);
MPR_API mpr_tree *mpr_tree_z(void);
/* Any float, including +-Inf; NaN is accepted too (it propagates). The
 * constant is the double equal to it (so mpr_tree_const(0.1f) is
 * 0.100000001490116...). */
MPR_API mpr_tree *mpr_tree_const(float value);
/* Any double: the f64 mode uses it as is, the f32 modes rounded to float.
 * mpr_tree_const_d(v) and mpr_tree_const(v) are the same node when v is a
 * float. */
MPR_API mpr_tree *mpr_tree_const_d(double value);

/*
 * FREE VARIABLES. mpr_tree_var() makes a new variable, distinct from every
 * other (never merged by hash-consing, even with one of the same name),
 * with the default value 0 and no name; mpr_tree_var_named(name, value) one
 * with a name (copied; NULL for none; only a label, never used to find or
 * merge variables) and a default value. In every evaluator a variable is a
 * number that does not depend on x, y, z: a point value, a point interval
 * in interval evaluation, a constant (zero derivatives) in differentiation,
 * but it is never folded. A compiled tape keeps its variables' values in
 * its constant table (mpr_tape_var_*): they start at the defaults and
 * change with mpr_tape_bind, which makes a new tape sharing the compiled
 * code, without compiling again. Returns NULL when memory runs out.
 */
MPR_API mpr_tree *mpr_tree_var(void);
MPR_API mpr_tree *mpr_tree_var_named(const char *name, double value);

/* One constructor per op of the opcode table that trees hold (kinds PURE
 * and CHOICE), generated from it: mpr_tree_<stem>(a) for unary ops,
 * mpr_tree_<stem>(a, b) for binary ones, <stem> being the op's stem in
 * mpr-ops.def, or for and / or / not (whose rules' stems are land / lor /
 * lnot) the C API's name below (MPR__TREE_FN_*):
 *   mpr_tree_neg abs square sqrt sin cos tan asin acos atan exp log
 *            floor ceil round not                                  (a)
 *   mpr_tree_add sub mul div min max atan2 pow mod compare and or
 *            nanfill nth_root                                      (a, b)
 * The ops with a convention of their own:
 *   atan2(a, b)    the angle of the point (b, a), like C's atan2(y, x);
 *   pow(a, b)      as C's pow;
 *   mod(a, b)      a - b * floor(a / b): the result has the sign of b;
 *   round(a)       halfway cases away from zero, as C's round;
 *   compare(a, b)  -1, 0 or 1 as a < b, a == b, a > b; 0 where either is
 *                  NaN (libfive's compare); never NaN;
 *   not(a)         logic on numbers, 0 being false: 1 where a == 0, else 0
 *                  (NaN gives 0);
 *   and(a, b)      a where a == 0, else b; or(a, b): a where a != 0 (NaN
 *                  included), else b (fidget's and / or). Where interval
 *                  evaluation decides the condition, tape shortening keeps
 *                  only the chosen operand;
 *   nanfill(a, b)  b where a is NaN, else a (libfive's nanfill);
 *   nth_root(a, n) the real n-th root of a, for n an integer (not 0,
 *                  |n| < 2^24; else NaN): pow(|a|, 1/n) for a >= 0 (-0
 *                  too); for a < 0, -pow(-a, 1/n) when n is odd and NaN
 *                  when n is even (libfive's nth-root, which its Scheme
 *                  (expt a p/q) becomes). */
#define MPR__SECOND(a, b, ...) b
#define MPR__SECOND_X(...) MPR__SECOND(__VA_ARGS__)
/* The constructor of the op with stem `name`: mpr_tree_<name>, unless
 * MPR__TREE_FN_<name> is defined as "~, <function name>". */
#define MPR__TREE_FN(name) MPR__SECOND_X(MPR__TREE_FN_##name, mpr_tree_##name, ~)
#define MPR__TREE_FN_land ~, mpr_tree_and
#define MPR__TREE_FN_lor ~, mpr_tree_or
#define MPR__TREE_FN_lnot ~, mpr_tree_not
#define MPR__TREE_CTOR(NAME, name, num, arity, kind, sx, vm) MPR__TREE_CTOR_##kind##_##arity(MPR__TREE_FN(name))
#define MPR__TREE_CTOR_LEAF_0(fn)
#define MPR__TREE_CTOR_TAPE_1(fn)
#define MPR__TREE_CTOR_PURE_1(fn) MPR_API mpr_tree *fn(mpr_tree *a);
#define MPR__TREE_CTOR_PURE_2(fn) MPR_API mpr_tree *fn(mpr_tree *a, mpr_tree *b);
#define MPR__TREE_CTOR_CHOICE_2 MPR__TREE_CTOR_PURE_2
MPR_OPCODES(MPR__TREE_CTOR)
#undef MPR__TREE_CTOR
#undef MPR__TREE_CTOR_LEAF_0
#undef MPR__TREE_CTOR_TAPE_1
#undef MPR__TREE_CTOR_PURE_1
#undef MPR__TREE_CTOR_PURE_2
#undef MPR__TREE_CTOR_CHOICE_2

/* Generic constructors by opcode (CONST, VAR_*, VAR and COPY are refused
 * with NULL). Same ownership rules as above. */
MPR_API mpr_tree *mpr_tree_unary(int op, mpr_tree *a);
MPR_API mpr_tree *mpr_tree_binary(int op, mpr_tree *a, mpr_tree *b);

/* Takes another reference; returns t. NULL is returned unchanged. */
MPR_API mpr_tree *mpr_tree_ref(mpr_tree *t);
/* Drops one reference; the node (and, iteratively, its children) is freed
 * when the last one goes. NULL is a no-op. */
MPR_API void mpr_tree_unref(mpr_tree *t);

/* Inspection (borrowed pointers, valid while t is). */
MPR_API int       mpr_tree_op(const mpr_tree *t);
/* CONST: the value (mpr_tree_value: rounded to float, what the f32 modes
 * use); VAR: its default value; anything else: NaN. */
MPR_API float     mpr_tree_value(const mpr_tree *t);
MPR_API double    mpr_tree_value_d(const mpr_tree *t);
/* VAR: its id (unique in the process, never 0; increasing in creation
 * order) and name (NULL if none). Other nodes: 0 and NULL. */
MPR_API uint64_t  mpr_tree_var_id(const mpr_tree *t);
MPR_API const char *mpr_tree_var_name(const mpr_tree *t);
MPR_API const mpr_tree *mpr_tree_lhs(const mpr_tree *t); /* NULL for leaves */
MPR_API const mpr_tree *mpr_tree_rhs(const mpr_tree *t); /* NULL unless binary */
/* Number of distinct nodes reachable from t (constants and variables
 * included). */
MPR_API size_t    mpr_tree_size(const mpr_tree *t);

/* ------------------------------------------------------------------ */
/* Text formats                                                        */
/* ------------------------------------------------------------------ */

/*
 * Three formats are read, two written (see README "Formats"):
 *  MPR_FORMAT_SEXP  (max (- 0.5 (sqrt (+ (square x) (square y)))) ...)
 *  MPR_FORMAT_VM    SSA text, one clause a line: "_id opcode operands..."
 *  MPR_FORMAT_FREP  libfive's binary archive (read only); both its packed
 *                   and its default opcode numbering are read, told apart
 *                   by MPR_FREP_PACKED / MPR_FREP_DEFAULT in flags, or
 *                   guessed (MPR_FREP_AUTO, the default; see README).
 * MPR_FORMAT_AUTO sniffs the content.
 */
typedef enum mpr_format {
    MPR_FORMAT_AUTO = 0,
    MPR_FORMAT_SEXP = 1,
    MPR_FORMAT_VM   = 2,
    MPR_FORMAT_FREP = 3
} mpr_format;

#define MPR_FREP_AUTO    0u
#define MPR_FREP_PACKED  1u
#define MPR_FREP_DEFAULT 2u

/* Parses `len` bytes of `data` (need not be NUL-terminated). On success
 * *out holds a new reference. On failure *out is NULL, the status is
 * MPR_ERR_PARSE (or MPR_ERR_NOMEM) and mpr_errmsg() reads
 * "LINE:COL: message" (byte offset instead of line for .frep). Never
 * returns a partial tree. `flags` takes MPR_FREP_*. */
MPR_API mpr_status mpr_tree_parse(const char *data, size_t len,
                                  mpr_format fmt, unsigned flags,
                                  mpr_tree **out);
/* The most input mpr_tree_load reads (and mpr_tree_read_fd unless told
 * otherwise): 1 GiB, some 40 million SSA clauses. */
#define MPR_LOAD_MAX_BYTES ((size_t)1 << 30)

/* Reads a file ("-": standard input) in the format its extension names
 * (.sexp/.vm/.frep), else the one sniffed from its first 4096 bytes,
 * unless fmt says otherwise. The file is read in chunks and parsed as it
 * arrives: reading stops at the first error (a file of garbage, or
 * /dev/zero, fails after its first chunk), and a file larger than
 * MPR_LOAD_MAX_BYTES fails with MPR_ERR_LIMIT once that much has been
 * read. Errors read "PATH:LINE:COL: message" ("<stdin>:..." for "-"); the
 * same input gives the same result and message as mpr_tree_parse.
 * MPR_ERR_IO for a file that cannot be opened or read (with the system's
 * reason). */
MPR_API mpr_status mpr_tree_load(const char *path, mpr_format fmt,
                                 unsigned flags, mpr_tree **out);
/* The same from an open descriptor (borrowed: read to its end or the
 * first error, never closed), e.g. 0 or a pipe from another program. name
 * (may be NULL: "<input>") goes in front of messages; fmt MPR_FORMAT_AUTO
 * sniffs; max_bytes 0 means MPR_LOAD_MAX_BYTES. */
MPR_API mpr_status mpr_tree_read_fd(int fd, const char *name, mpr_format fmt,
                                    unsigned flags, size_t max_bytes,
                                    mpr_tree **out);
/* Writes t (borrowed) to the file `path` as the text mpr_tree_print
 * gives, ending in a newline, in fmt (SEXP or VM; MPR_FORMAT_AUTO: as the
 * extension .sexp or .vm says). Atomic like mpr_image_write_png: a failed
 * write leaves the previous file as it was. */
MPR_API mpr_status mpr_tree_save(const mpr_tree *t, const char *path,
                                 mpr_format fmt);
/* Writes t as text in fmt (SEXP or VM). *out is a NUL-terminated string
 * from the library's allocator: free it with mpr_free() (or free()
 * while the default allocator is in use). *len (may be NULL) gets the
 * length. The S-expression form writes shared subexpressions out again each
 * time (use VM for large DAGs). Reading the text back gives the same DAG. */
MPR_API mpr_status mpr_tree_print(const mpr_tree *t, mpr_format fmt,
                                  char **out, size_t *len);

/* ------------------------------------------------------------------ */
/* Tapes                                                               */
/* ------------------------------------------------------------------ */

/*
 * A tape is the compiled form of a tree: a straight-line list of clauses
 * over numbered slots (see libmpr/tape.h for the exact layout). It is plain
 * data, independent of the tree once compiled, and immutable; it may be
 * shared by threads.
 */
typedef struct mpr_tape mpr_tape;

typedef struct mpr_interval {
    float lower, upper;
} mpr_interval;

/* Compiles t (borrowed). *out is owned by the caller: mpr_tape_free(). */
MPR_API mpr_status mpr_tape_compile(const mpr_tree *t, mpr_tape **out);
MPR_API void       mpr_tape_free(mpr_tape *t);

/* Number of clauses (operations; constants, variables and x, y, z are not
 * clauses) and of slots (including the three reserved for x, y, z). */
MPR_API size_t mpr_tape_clause_count(const mpr_tape *t);
MPR_API size_t mpr_tape_slot_count(const mpr_tape *t);

/*
 * Free variables of a tape (see mpr_tree_var). A tape numbers the
 * variables of its tree 0 .. mpr_tape_var_count() - 1 in increasing order
 * of their ids (creation order). Each has a value, the variable's default
 * until bound; every evaluation and render of the tape uses these values
 * (the f32 modes rounded to float). The tape itself never changes:
 *
 *   mpr_tape_bind(tape, values, n, &bound)
 *       makes `bound`, a new tape equal to `tape` but for the values of its
 *       variables: values[i] for variable i, n == mpr_tape_var_count(tape)
 *       (values may be NULL when n is 0). The compiled clauses are shared,
 *       not copied or compiled again, so binding costs a copy of the
 *       constant table; a backend re-sends only that table to a device.
 *       `bound` is independent of `tape` (free both, in any order, with
 *       mpr_tape_free) and may itself be bound again. MPR_ERR_INVALID for
 *       a wrong n or a non-tape, MPR_ERR_NOMEM; *out is NULL on failure.
 *
 * mpr_tape_var_find sets *index to the tape's number for the variable
 * `var` (MPR_ERR_INVALID if var is not a variable or not in the tape);
 * mpr_tape_var_id and mpr_tape_var_value give the id and the current value
 * of variable i (0 and NaN when out of range). THREADS: like every tape
 * call, these may run concurrently on one tape.
 */
MPR_API size_t     mpr_tape_var_count(const mpr_tape *t);
MPR_API mpr_status mpr_tape_var_find(const mpr_tape *t, const mpr_tree *var, size_t *index);
MPR_API uint64_t   mpr_tape_var_id(const mpr_tape *t, size_t i);
MPR_API double     mpr_tape_var_value(const mpr_tape *t, size_t i);
MPR_API mpr_status mpr_tape_bind(const mpr_tape *t, const double *values, size_t n,
                                 mpr_tape **out);

/* Evaluates the tape at one point. Thread-safe. Returns NaN for a NULL
 * tape (or if scratch memory cannot be had for a huge tape). */
MPR_API float mpr_tape_eval(const mpr_tape *t, float x, float y, float z);

/* The same in double precision, as the f64 render mode evaluates a
 * sample: the tape's double constants and variable values, the double
 * rules. A reference for tests that judge float results (see
 * tests/test-backends.c). Thread-safe; NaN for a NULL tape. */
MPR_API double mpr_tape_eval_d(const mpr_tape *t, double x, double y, double z);

/* Evaluates n points: out[i] = f(xs[i], ys[i], zs[i]). */
MPR_API mpr_status mpr_tape_eval_batch(const mpr_tape *t, size_t n,
                                       const float *xs, const float *ys,
                                       const float *zs, float *out);

/* Interval evaluation over the box x * y * z, in the default sound mode.
 * The result contains f(p) for every p in the box where f(p) is a number;
 * the whole line [-Inf, +Inf] is returned whenever f may be NaN somewhere
 * in the box (it is the "unknown" interval). */
MPR_API mpr_interval mpr_tape_eval_interval(const mpr_tape *t, mpr_interval x,
                                            mpr_interval y, mpr_interval z);

/* Value and gradient at a point, by forward-mode differentiation:
 * out[0] = f, out[1..3] = df/dx, df/dy, df/dz. */
MPR_API mpr_status mpr_tape_eval_deriv(const mpr_tape *t, float x, float y,
                                       float z, float out[4]);

/* Evaluates t over the box with intervals and builds the shortened tape
 * that is valid everywhere in it: choice ops (min, max, and, or, nanfill)
 * whose branch is decided become copies, dead clauses are dropped and slots
 * are reallocated. *out is a new tape (free it with mpr_tape_free) with
 * t's variables and values; *iv (may be NULL) gets the interval. */
MPR_API mpr_status mpr_tape_shorten(const mpr_tape *t, mpr_interval x,
                                    mpr_interval y, mpr_interval z,
                                    mpr_interval *iv, mpr_tape **out);

/* ------------------------------------------------------------------ */
/* Images                                                              */
/* ------------------------------------------------------------------ */

typedef enum mpr_pixel_format {
    MPR_PIXEL_GRAY8  = 1,   /* one byte per pixel */
    MPR_PIXEL_GRAY16 = 2,   /* uint16_t per pixel, host byte order */
    MPR_PIXEL_RGB8   = 3,   /* three bytes per pixel, R G B */
    MPR_PIXEL_BIT1   = 4    /* one bit per pixel, 2D masks only: pixel x of
                               a row is bit (x & 7) of byte x / 8 (least
                               significant bit first), 1 inside; a row
                               needs (width + 7) / 8 bytes, and its last
                               byte's bits past the width are written 0 */
} mpr_pixel_format;

/* A caller-owned pixel buffer. Row 0 is the top of the picture (largest y).
 * stride is the distance between rows in bytes. */
typedef struct mpr_image {
    uint32_t width, height;
    size_t stride;
    mpr_pixel_format format;
    void *data;
} mpr_image;

/* Bytes per pixel of a format, or 0 for an unknown one (and for
 * MPR_PIXEL_BIT1, less than a byte: see mpr_image_row_bytes). */
MPR_API size_t mpr_pixel_size(mpr_pixel_format f);
/* Bytes a row of `width` pixels of format f needs (the smallest stride),
 * or 0 for an unknown format. */
MPR_API size_t mpr_image_row_bytes(mpr_pixel_format f, uint32_t width);
/* Allocates a zeroed buffer (stride = mpr_image_row_bytes). On failure img
 * is zeroed. Release with mpr_image_release(). */
MPR_API mpr_status mpr_image_alloc(mpr_image *img, uint32_t width,
                                   uint32_t height, mpr_pixel_format f);
/* Frees what mpr_image_alloc allocated and zeroes img. NULL is a no-op. */
MPR_API void mpr_image_release(mpr_image *img);
/* Writes img as PNG (8-bit gray, 16-bit gray, 8-bit RGB, or 1-bit gray for
 * MPR_PIXEL_BIT1: white inside, as a GRAY8 mask draws it) to the file
 * `path`, atomically: the PNG goes to a temporary file in the same
 * directory, which is synced and renamed onto `path`; on any failure (a
 * full disk, a write error, a signal that kills the process) `path` keeps
 * its previous contents, or stays absent, and no truncated PNG appears. A
 * replaced file keeps its permissions; a symbolic link is followed; the
 * directory must be writable (for the temporary). A path that names an
 * existing device or FIFO (/dev/stdout, /dev/null) is written in place. Errors: MPR_ERR_IO with "PATH: what: reason" (the
 * system's reason, e.g. "No space left on device") or libpng's message in
 * mpr_errmsg(); MPR_ERR_NOMEM; MPR_ERR_INVALID for a bad image. A process
 * killed mid-write leaves the temporary ".NAME.tmp-PID-N" behind. */
MPR_API mpr_status mpr_image_write_png(const mpr_image *img, const char *path);
/* The same PNG written to the open file descriptor fd (borrowed: not
 * closed, not synced), e.g. 1 for standard output. Errors as above, named
 * "<stdout>" or "<fd N>". Nothing is atomic about a descriptor: on failure
 * part of the PNG may have been written. */
MPR_API mpr_status mpr_image_write_png_fd(const mpr_image *img, int fd);

/* ------------------------------------------------------------------ */
/* Files                                                               */
/* ------------------------------------------------------------------ */

/* Writes len bytes of data as the whole new contents of the file `path`,
 * atomically, as every writer of the library does (mpr_image_write_png,
 * mpr_tree_save): through a temporary file beside it, synced and renamed
 * onto it, so that on any failure `path` keeps its previous contents (or
 * stays absent) and nothing truncated appears; a device or FIFO is written
 * in place. For other writers of files (bindings, programs): MPR_ERR_IO
 * with "PATH: what: reason", MPR_ERR_NOMEM, MPR_ERR_INVALID. */
MPR_API mpr_status mpr_file_write(const char *path, const void *data, size_t len);

/* ------------------------------------------------------------------ */
/* Views                                                               */
/* ------------------------------------------------------------------ */

/*
 * Which points are sampled. For pixel (i, j) of a width x height image and
 * depth layer k of `depth` layers:
 *   1. normalized u = ((i + 0.5) / width - 0.5) * 2, likewise v from the
 *      row counted from the BOTTOM (row 0 of the image is the top), and
 *      w from k (k = depth - 1 is nearest the viewer);
 *   2. world s = lower + (u + 1) / 2 * (upper - lower) per axis;
 *      in 2D the z coordinate is (lower[2] + upper[2]) / 2;
 *   3. the model point is (M (s, 1)) with its x, y, z divided by its w.
 * Coordinates are computed in double and rounded to float once, the same
 * way by every backend, so every backend samples exactly the same points.
 * M defaults to the identity; the paper's benchmark camera sets M[3][2].
 */
typedef struct mpr_view {
    uint32_t width, height, depth;
    double lower[3], upper[3];
    double matrix[4][4];        /* row-major: q = matrix * (x y z 1)^T */
} mpr_view;

/* Identity matrix, bounds [-1, 1] on every axis, the given size. */
MPR_API void mpr_view_init(mpr_view *v, uint32_t width, uint32_t height,
                           uint32_t depth);
/* Sets the benchmark camera: M[3][2] = p, i.e. w = 1 + p * z. */
MPR_API void mpr_view_perspective(mpr_view *v, double p);

/* The model point of sample (i, j, k) of a view, exactly as every backend
 * samples it: `dims` is 2 (a slice: k is ignored, z is the middle of the
 * bounds) or 3. Sample index j counts rows from the BOTTOM: image row r is
 * j = height - 1 - r. Coordinates are computed in double and rounded to
 * float once (mpr_view_sample), or kept in double as the f64 precision
 * mode samples them (mpr_view_sample_d). MPR_ERR_INVALID for a bad view or
 * an index outside it. */
MPR_API mpr_status mpr_view_sample(const mpr_view *v, int dims, uint32_t i, uint32_t j,
                                   uint32_t k, float p[3]);
MPR_API mpr_status mpr_view_sample_d(const mpr_view *v, int dims, uint32_t i, uint32_t j,
                                     uint32_t k, double p[3]);
/* Intervals holding the model points of every sample with indices in
 * [i0, i1] x [j0, j1] x [k0, k1] (inclusive; k ignored when dims is 2), as
 * the renderers bound a tile: exact for an affine view, the corners' hull
 * widened for rounding under perspective, [-Inf, Inf] where w may be <= 0. */
MPR_API mpr_status mpr_view_box(const mpr_view *v, int dims, uint32_t i0, uint32_t i1,
                                uint32_t j0, uint32_t j1, uint32_t k0, uint32_t k1,
                                mpr_interval box[3]);

/* ------------------------------------------------------------------ */
/* Rendering                                                           */
/* ------------------------------------------------------------------ */

typedef enum mpr_precision {
    MPR_PRECISION_SOUND = 0,   /* f32, intervals rounded outward (default) */
    MPR_PRECISION_FAST  = 1,   /* f32, round-to-nearest intervals */
    MPR_PRECISION_F64   = 2    /* double intervals and points */
} mpr_precision;

#define MPR_STATS_LEVELS 4

/* Counters a render fills in when asked (params.stats). Level 0 is the
 * root tile level, then smaller tiles level by level, tile_size giving
 * each level's edge: in 3D 64^3, 16^3, 4^3; in 2D the paper's 64^2, 8^2
 * on the GPU backends and, on the CPU, below 512^2 pixels, and deeper
 * hierarchies for larger views on the CPU (backend option tuning,
 * "tiles2d", which also tells the default). */
typedef struct mpr_stats {
    unsigned levels;                        /* levels used by this render */
    uint32_t tile_size[MPR_STATS_LEVELS];   /* edge of a tile at each level */
    uint64_t tiles[MPR_STATS_LEVELS];       /* evaluated with intervals */
    uint64_t filled[MPR_STATS_LEVELS];
    uint64_t empty[MPR_STATS_LEVELS];
    uint64_t ambiguous[MPR_STATS_LEVELS];
    uint64_t culled[MPR_STATS_LEVELS];      /* skipped by depth culling */
    double   tape_sum[MPR_STATS_LEVELS];    /* sum of tape lengths used */
    uint64_t points;                        /* per-point evaluations */
    double   point_clauses;                 /* clauses walked per point, summed */
    double   interval_clauses;              /* clauses walked by intervals */
    uint64_t root_clauses;                  /* length of the full tape */
    uint64_t samples;                       /* pixels (2D) or voxels (3D) */
    double   device_ms;                     /* GPU backends: device time of the
                                               render (first launch to last
                                               copy back); 0 on the CPU */
} mpr_stats;

/*
 * Per-tile trace: what a render did with each tile, for benchmarks and
 * tools that study the hierarchy (bench/mpr-bench.c) without redoing it.
 *
 * A render whose params set `trace` calls it once for every tile it
 * evaluates with intervals and, in 3D, for every tile it culls, at every
 * level (mpr_stats' levels: 0 is the root tiles; the last level is
 * mpr_stats.levels - 1). Summed over the calls, the results and tape
 * lengths are exactly mpr_stats' tiles, filled, empty, ambiguous, culled
 * and tape_sum. An ambiguous tile of the last level has every sample of
 * its box evaluated with its shortened tape (tape_out clauses each); one of
 * another level has its subtiles evaluated with that tape. Brute-force
 * renders (params.brute) evaluate no tiles and make no calls.
 *
 * THREADS: the callback runs on the render's worker threads, concurrently,
 * and must be thread-safe. `worker` (below the render's thread count:
 * params.threads, else the backend's default, and below 256) tells which
 * worker calls, so a callback can keep one accumulator per worker and need
 * no lock; the calls of one worker come one after another. The tile's
 * memory is valid during the call only. The callback must not call the
 * render's backend. Calls come in the renderer's order within each worker
 * (in 3D, nearest tiles first within a column); between workers, in any
 * order.
 *
 * Backends without MPR_CAP_TRACE (the GPU backends today) refuse a render
 * with a trace with MPR_ERR_UNSUPPORTED.
 */
typedef enum mpr_tile_result {
    MPR_TILE_FILLED    = 1,     /* f < 0 everywhere in the tile's box */
    MPR_TILE_EMPTY     = 2,     /* f >= 0 (or NaN) everywhere */
    MPR_TILE_AMBIGUOUS = 3,     /* undecided: subdivided or sampled */
    MPR_TILE_CULLED    = 4      /* 3D: not evaluated, every pixel under it
                                   already holds a nearer depth */
} mpr_tile_result;

typedef struct mpr_trace_tile {
    unsigned level;             /* 0 = root tiles */
    unsigned worker;            /* the calling worker, 0 .. threads - 1 */
    /* The tile's samples: [i0, i1) x [j0, j1) x [k0, k1), the indices of
     * mpr_view_sample (j from the bottom); 2D: k0 = 0, k1 = 1. */
    uint32_t i0, i1, j0, j1, k0, k1;
    mpr_tile_result result;
    uint32_t tape_in;           /* clauses of the tape evaluated over the
                                   tile (culled: the tape it would have
                                   been evaluated with) */
    uint32_t tape_out;          /* clauses of the tape shortened for it:
                                   always for an ambiguous tile; for a filled
                                   one in 3D when normals or shading are
                                   wanted (they use it); else 0 */
} mpr_trace_tile;

typedef void (*mpr_trace_fn)(const mpr_trace_tile *tile, void *user);

/* Optional parameters of a render; NULL means all defaults. Zero-fill it
 * (or use mpr_render_params_init) and set what you need. */
typedef struct mpr_render_params {
    unsigned threads;          /* CPU: worker threads, 0 = all cores */
    mpr_precision precision;
    int brute;                 /* 1: every sample runs the whole tape */
    mpr_stats *stats;          /* filled in if not NULL */
    float light[3];            /* shading: direction towards the light;
                                  all zero = default (-0.4, 0.5, 0.75) */
    mpr_trace_fn trace;        /* per-tile trace (above), or NULL */
    void *trace_user;          /* passed to trace */
    int on_device;             /* 1: keep the frame in device memory and
                                  leave the caller's images untouched (GPU
                                  backends; "Frames kept on the device"
                                  below) */
} mpr_render_params;

MPR_API void mpr_render_params_init(mpr_render_params *p);

typedef struct mpr_backend mpr_backend;

/* Options of a backend, given when it is created. Zero-fill it with
 * mpr_backend_options_init (new fields are appended, and their zero means
 * "the default") and set what you need. Fields a backend does not use are
 * ignored. */
typedef struct mpr_backend_options {
    int device;                 /* GPU / OpenCL device index over all
                                   platforms; -1 (the default): the first GPU,
                                   else the first device */
    unsigned threads;           /* cpu: worker threads when a render does not
                                   say; 0 = all cores */
    size_t pool_bytes;          /* cuda, opencl: first size of the pool that
                                   holds shortened tapes; 0 = the backend's
                                   default */
    int pool_fixed;             /* cuda, opencl: 1 = never grow the pool; a
                                   render that overflows it fails with
                                   MPR_ERR_LIMIT instead */
    const char *compiler_options; /* opencl: appended to the kernels' build
                                   options (borrowed during mpr_backend_new) */
    const char *tuning;         /* settings for benchmarks and tests,
                                   "key=value,..."; NULL or "" = defaults; an
                                   unknown key or a bad value is
                                   MPR_ERR_INVALID (borrowed during
                                   mpr_backend_new). cpu: tiles2d=E0/E1/...
                                   the 2D tile edges, root first (1 to 4,
                                   each dividing the one before, at most 8
                                   times smaller, the last at most 8), or
                                   tiles2d=auto (the default: 512/128/32/8
                                   from 1024^2 pixels when the view holds
                                   two 512^2 tiles a thread, else 128/32/8
                                   from 512^2, else 64/8);
                                   keep=N: a tile whose parent's tape has
                                   fewer than N clauses uses that tape
                                   unshortened (default 16; 0: always
                                   shorten). cuda,
                                   opencl: the GPU pipeline's settings
                                   (gpu/README.md) */
} mpr_backend_options;

/* Defaults: device -1, everything else 0 / NULL. */
MPR_API void mpr_backend_options_init(mpr_backend_options *o);

/* Creates a backend: "cpu" (always there), "cuda", "opencl", with `opts`
 * (NULL: defaults). MPR_ERR_NOBACKEND when not compiled in or no device
 * exists; mpr_errmsg() says which and why. Free with mpr_backend_free. A
 * backend is used by one thread at a time. The cpu backend keeps its
 * worker threads' scratch between renders (up to 256 MiB; after a render
 * that failed, none), so that the next render of a tape of the same size
 * allocates nothing; mpr_backend_free releases it. */
MPR_API mpr_status mpr_backend_new_with(const char *name, const mpr_backend_options *opts,
                                        mpr_backend **out);
/* The same with default options but the device: `device` picks the GPU (or
 * OpenCL device; -1 = default). */
MPR_API mpr_status mpr_backend_new(const char *name, int device,
                                   mpr_backend **out);

/* What a backend offers (mpr_backend_capabilities). */
#define MPR_CAP_2D 1u            /* mpr_render_2d */
#define MPR_CAP_3D 2u            /* mpr_render_3d */
#define MPR_CAP_TRACE 4u         /* renders call params.trace per tile */
#define MPR_CAP_DEVICE_FRAMES 8u /* params.on_device, mpr_backend_fetch_*,
                                    mpr_backend_device_image */
typedef struct mpr_backend_caps {
    unsigned precisions;        /* bit (1u << p) for every mpr_precision p
                                   the backend renders in */
    unsigned features;          /* MPR_CAP_* */
    uint32_t max_size[3];       /* largest view per axis */
    uint64_t memory_bytes;      /* device memory; 0 for the CPU */
    uint64_t memory_free_bytes; /* device memory free when asked; 0 for the CPU */
    unsigned parallelism;       /* cpu: default worker threads; GPU:
                                   multiprocessors or compute units */
} mpr_backend_caps;

/* Fills *caps. Renders asking for a precision, dimension or trace the
 * backend lacks fail with MPR_ERR_UNSUPPORTED before any work is done. */
MPR_API mpr_status mpr_backend_capabilities(mpr_backend *be, mpr_backend_caps *caps);
MPR_API void       mpr_backend_free(mpr_backend *be);
/* The backend's name ("cpu", ...) and a description of its device. */
MPR_API const char *mpr_backend_name(const mpr_backend *be);
MPR_API const char *mpr_backend_device(const mpr_backend *be);
/* Message of the backend's last failure; "" if none. */
MPR_API const char *mpr_backend_errmsg(const mpr_backend *be);
/* 1 if the named backend was compiled into this library. */
MPR_API int mpr_backend_available(const char *name);
/* Names of compiled-in backends, NULL-terminated. */
MPR_API const char *const *mpr_backend_list(void);

/* Renders a 2D slice into `mask` (view->width x view->height): 255 where
 * f < 0 at the pixel centre, else 0 (MPR_PIXEL_GRAY8), or those pixels as
 * bits, 1 inside (MPR_PIXEL_BIT1: the same image in an eighth of the
 * memory; a GPU backend copies its bits back as they are, with no
 * widening to bytes). A frame kept on the device (params.on_device) is
 * GRAY8: an on_device render into a BIT1 mask is MPR_ERR_UNSUPPORTED. */
MPR_API mpr_status mpr_render_2d(mpr_backend *be, const mpr_tape *tape,
                                 const mpr_view *view,
                                 const mpr_render_params *params,
                                 mpr_image *mask);

/* Renders a view->width x height x depth volume seen along -z. Each output
 * may be NULL (not wanted). depth: MPR_PIXEL_GRAY16, 0 where no voxel is
 * filled else (z index + 1) of the nearest filled voxel. normals:
 * MPR_PIXEL_RGB8, (n + 1) / 2 * 255 of the unit screen-space normal (0 0 0
 * where empty). shaded: MPR_PIXEL_GRAY8 or MPR_PIXEL_RGB8, directional plus
 * ambient light. */
MPR_API mpr_status mpr_render_3d(mpr_backend *be, const mpr_tape *tape,
                                 const mpr_view *view,
                                 const mpr_render_params *params,
                                 mpr_image *depth, mpr_image *normals,
                                 mpr_image *shaded);

/*
 * Frames kept on the device (backends with MPR_CAP_DEVICE_FRAMES: cuda,
 * opencl). A render whose params set on_device = 1 leaves its images in
 * the backend's device memory and does not write the caller's: they are
 * still passed, for their shapes and formats, and checked as usual, but
 * their pixels stay as they were. The frame stays there until the
 * backend's next render (of any kind), its next tape upload or
 * mpr_backend_free. Until then an interactive viewer draws from device
 * memory (mpr_backend_device_image: CUDA-OpenGL interop, an OpenCL copy
 * into an image) and pays no copy to the host, and mpr_backend_fetch_2d /
 * _3d copy the frame into host images when they are wanted after all.
 * Backends without the capability (cpu) refuse on_device = 1 with
 * MPR_ERR_UNSUPPORTED before any work.
 */
typedef enum mpr_frame_image {
    MPR_FRAME_MASK    = 0,      /* 2D: GRAY8, 255 inside, 0 outside */
    MPR_FRAME_DEPTH   = 1,      /* 3D: GRAY16, as mpr_render_3d writes it */
    MPR_FRAME_NORMALS = 2,      /* 3D: RGB8 */
    MPR_FRAME_SHADED  = 3       /* 3D: GRAY8 or RGB8, the render's format */
} mpr_frame_image;

typedef enum mpr_device_api {
    MPR_DEVICE_CUDA   = 1,
    MPR_DEVICE_OPENCL = 2
} mpr_device_api;

/* Where a kept frame's image lies: rows top first, `stride` bytes apart,
 * pixels as in an mpr_image of `format`. Valid while the frame is kept;
 * read it only (after the render returned, it is complete). */
typedef struct mpr_device_image {
    mpr_device_api api;
    void *buffer;               /* CUDA: device pointer to row 0 (current
                                   device of the backend's index); OpenCL:
                                   the cl_mem that holds the image */
    size_t offset;              /* OpenCL: byte offset of row 0 in buffer;
                                   CUDA: 0 */
    size_t stride;              /* bytes from one row to the next */
    uint32_t width, height;
    mpr_pixel_format format;
} mpr_device_image;

/* Copies the kept 2D frame into `mask` (GRAY8, the frame's size), or the
 * kept 3D frame's images into depth / normals / shaded (each may be NULL;
 * each given must have been rendered into that frame, same size and
 * format). MPR_ERR_UNSUPPORTED without the capability; MPR_ERR_INVALID
 * when no frame is kept, for the other dimension, or for an image that
 * does not match; MPR_ERR_DEVICE on a device error. */
MPR_API mpr_status mpr_backend_fetch_2d(mpr_backend *be, mpr_image *mask);
MPR_API mpr_status mpr_backend_fetch_3d(mpr_backend *be, mpr_image *depth, mpr_image *normals,
                                        mpr_image *shaded);
/* Describes image `which` of the kept frame in *out. Errors as for the
 * fetches (MPR_ERR_INVALID also for an image the frame lacks). */
MPR_API mpr_status mpr_backend_device_image(mpr_backend *be, mpr_frame_image which,
                                            mpr_device_image *out);


/* ------------------------------------------------------------------ */
/* Meshes                                                              */
/* ------------------------------------------------------------------ */

/*
 * Triangle meshes of the surface f = 0 (README "Meshes"): dual contouring
 * on an interval-pruned octree. The region is cut into cubic-ish cells,
 * `resolution` along its longest side; empty and filled parts are dropped
 * by interval arithmetic with tapes shortened on the way down, as the
 * renderer does; each surface cell gets one vertex per connected piece of
 * its surface, placed by a quadric error function (QEF) of the tangent
 * planes at its edge crossings (values and forward-mode gradients), so
 * sharp edges and corners are kept. With `adapt_error` > 0, vertices of
 * octree nodes are merged where the QEF error allows and the mesh stays a
 * closed manifold (README "Meshes" lists the guarantees and limits).
 *
 * The result is the boundary of (shape ∩ region): closed (every edge in
 * exactly two triangles), consistently wound (counter-clockwise seen from
 * outside, so normals face out), no triangle repeats a vertex, vertices
 * are shared (indexed).
 */

/* The largest resolution accepted (cells along the longest side). */
#define MPR_MESH_MAX_RESOLUTION 32768u

/* An indexed triangle mesh, allocated by the library (mpr_mesh_build) and
 * owned by the caller: release with mpr_mesh_free. Plain arrays, so callers
 * may read (and change) them; mpr_mesh_append grows them. */
typedef struct mpr_mesh {
    size_t vertex_count;
    size_t triangle_count;
    float *vertices;            /* x y z of each vertex */
    uint32_t *triangles;        /* three vertex indices per triangle */
} mpr_mesh;

/* What to mesh: the box [lower, upper] (lower < upper on every axis) and
 * the number of cells along its longest side (1 .. MPR_MESH_MAX_RESOLUTION);
 * the other axes get as many cells as make the cells closest to cubes. */
typedef struct mpr_mesh_region {
    double lower[3], upper[3];
    uint32_t resolution;
} mpr_mesh_region;

/* Counters of one mesh (mpr_mesh_options.stats). */
typedef struct mpr_mesh_stats {
    uint32_t cells[3];          /* cells per axis */
    uint64_t leaf_blocks;       /* 4^3-cell blocks that were evaluated */
    uint64_t surface_cells;     /* cells the surface crosses */
    uint64_t crossings;         /* sign-changing edges (2 triangles each) */
    uint64_t leaf_vertices;     /* vertices before merging */
    uint64_t leaf_triangles;    /* triangles before merging */
    uint64_t split_faces;       /* faces whose decision was flipped to keep
                                   the mesh manifold */
    uint64_t escaped;           /* corner or crease vertices moved into an
                                   empty neighbour cell (a sharp tip there) */
    uint64_t merges;            /* vertex clusters merged */
    uint64_t merge_rejects;     /* clusters refused by the topology or shape
                                   checks (the QEF error allowed them) */
    double ms[5];               /* wall time of the stages: surface,
                                   topology, vertices, triangles, merging */
} mpr_mesh_stats;

/* Reports progress (done in [0, 1]); return nonzero to cancel the mesh,
 * which then fails with MPR_ERR_CANCELLED. Called on the thread that called
 * mpr_mesh_build, every few milliseconds at most. */
typedef int (*mpr_mesh_progress_fn)(void *user, double done);

/* Options of a mesh; zero-fill (or mpr_mesh_options_init) and set what you
 * need: a zero means "the default" for every field. */
typedef struct mpr_mesh_options {
    unsigned threads;           /* worker threads; 0: the backend's default
                                   (all cores for "cpu" and the GPU ones) */
    double feature_angle;       /* degrees, default 30: tangent planes
                                   closer than this are one smooth surface;
                                   sharper creases and corners are kept */
    double adapt_error;         /* 0 (default): no merging; else the
                                   largest error of a merged vertex, in
                                   cells: the root of its QEF (summed
                                   squared distances to its tangent planes) */
    mpr_backend *backend;       /* evaluates the points (borrowed); NULL:
                                   the CPU. "cuda" and "opencl" take
                                   the evaluation to the GPU (the leaf
                                   blocks' intervals, corner values,
                                   crossings; the octree's walk and the
                                   rest stay on the CPU's threads; the
                                   same mesh, README "Meshes"); a backend
                                   without a mesh evaluator gives
                                   MPR_ERR_UNSUPPORTED */
    uint64_t max_bytes;         /* memory the mesher may hold; 0: half the
                                   machine's memory. Exceeding it fails
                                   with MPR_ERR_LIMIT before memory runs out */
    mpr_mesh_progress_fn progress;  /* NULL: none */
    void *progress_user;
    mpr_mesh_stats *stats;      /* filled in if not NULL */
} mpr_mesh_options;

MPR_API void mpr_mesh_options_init(mpr_mesh_options *o);

/* Meshes the surface of `tape` in `region`. *out is a new mesh (an empty
 * one, no vertices and no triangles, when the region holds no surface);
 * NULL on failure: MPR_ERR_INVALID (bad region or options),
 * MPR_ERR_LIMIT (resolution or memory limit; mpr_errmsg says which),
 * MPR_ERR_NOMEM, MPR_ERR_CANCELLED, MPR_ERR_UNSUPPORTED. The same inputs
 * give the same mesh whatever the number of threads. THREADS: any number of
 * meshes may run at once, on different backends. */
MPR_API mpr_status mpr_mesh_build(const mpr_tape *tape, const mpr_mesh_region *region,
                                  const mpr_mesh_options *opts, mpr_mesh **out);
/* Frees a mesh. NULL is a no-op. */
MPR_API void mpr_mesh_free(mpr_mesh *m);
/* Appends a copy of src's vertices and triangles to dst (both stay
 * separate pieces of one mesh: what libfive writes for several shapes). */
MPR_API mpr_status mpr_mesh_append(mpr_mesh *dst, const mpr_mesh *src);

typedef enum mpr_mesh_format {
    MPR_MESH_AUTO = 0,          /* by the path's extension */
    MPR_MESH_STL = 1,           /* binary STL */
    MPR_MESH_OBJ = 2,           /* Wavefront OBJ (text) */
    MPR_MESH_PLY = 3            /* binary little-endian PLY */
} mpr_mesh_format;

/* Writes m to path: into a temporary file beside it, flushed to disk and
 * renamed over path, so path is never left half-written (the temporary is
 * removed on failure). MPR_ERR_INVALID for an unknown extension with
 * MPR_MESH_AUTO, MPR_ERR_LIMIT for STL beyond 2^32 - 1 triangles,
 * MPR_ERR_IO with the system's message. */
MPR_API mpr_status mpr_mesh_write(const mpr_mesh *m, const char *path, mpr_mesh_format fmt);

#ifdef __cplusplus
}
#endif
#endif /* MPR_H */
