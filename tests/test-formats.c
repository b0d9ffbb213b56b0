/*
 * test-formats.c - the S-expression, SSA and .frep readers and the printers:
 * round trips of every op and of floats, the grammar's corners, malformed
 * input (status, exact LINE:COL or offset), the shared models in all three
 * forms, deep chains, mpr_tree_load, and the fuzzers' regression inputs.
 */
#include "mpr.h"
#include "tap.h"
#include "stream-feed.h"
#include "tree-equiv.h"

#include <dirent.h>
#include <float.h>
#include <locale.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

/* ---- helpers ------------------------------------------------------- */

static mpr_tree *parse(const char *s, mpr_format fmt) {
    mpr_tree *t = NULL;
    mpr_status st = mpr_tree_parse(s, strlen(s), fmt, 0, &t);
    if (st != MPR_OK) diag("parse failed (%s): %s", mpr_status_name(st), mpr_errmsg());
    return t;
}

/* Prints t in fmt and reads it back; 1 if the result is t itself (up to
 * the identity of free variables, which every read makes anew). */
static int round_trip(const mpr_tree *t, mpr_format fmt) {
    char *text = NULL;
    size_t len = 0;
    mpr_status st = mpr_tree_print(t, fmt, &text, &len);
    if (st != MPR_OK) {
        diag("print failed: %s", mpr_errmsg());
        return 0;
    }
    int good = strlen(text) == len;
    mpr_tree *back = NULL;
    st = mpr_tree_parse(text, len, fmt, 0, &back);
    if (st != MPR_OK) {
        diag("reparse failed: %s", mpr_errmsg());
        if (len < 300) diag("text: %s", text);
        good = 0;
    }
    good = good && tree_equiv(t, back);
    if (!good && back && len < 300) diag("text: %s", text);
    mpr_tree_unref(back);
    free(text);
    return good;
}

/* Parsing data must fail with MPR_ERR_PARSE, no tree, and a message that
 * starts with `pos` (e.g. "2:7: ") and contains `what`. */
static void bad_len(mpr_format fmt, unsigned flags, const char *data, size_t len,
                    const char *pos, const char *what, const char *name) {
    mpr_tree *t = (mpr_tree *)(uintptr_t)1;
    mpr_status st = mpr_tree_parse(data, len, fmt, flags, &t);
    char m[1100];
    snprintf(m, sizeof m, "%s", mpr_errmsg());
    int good = st == MPR_ERR_PARSE && t == NULL && strncmp(m, pos, strlen(pos)) == 0 &&
               strstr(m, what) != NULL;
    /* The same input arriving a byte at a time (mpr_tree_read_fd) fails
     * with the same message. */
    char ms[1200] = "", want[1200];
    mpr_tree *ts = NULL;
    feed_spec f = {data, len, len <= 65536 ? 1 : 65536, NULL, 0, 0, -1};
    mpr_status sts = st;
    snprintf(want, sizeof want, "<feed>:%s", m);
    if (len <= ((size_t)64 << 20)) sts = feed_read(&f, fmt, flags, 0, &ts, ms, sizeof ms);
    else snprintf(ms, sizeof ms, "%s", want);     /* too large to stream here */
    int streamed = sts == st && strcmp(ms, want) == 0;
    if (!ok(good && streamed, "malformed: %s", name)) {
        diag("  status %s, message \"%s\"; want \"%s...%s\"", mpr_status_name(st), m, pos, what);
        if (!streamed) diag("  streamed: %s \"%s\"", mpr_status_name(sts), ms);
    }
    if (st == MPR_OK) mpr_tree_unref(t);
    mpr_tree_unref(ts);
}

static void bad(mpr_format fmt, const char *data, const char *pos, const char *what,
                const char *name) {
    bad_len(fmt, 0, data, strlen(data), pos, what, name);
}

static mpr_tree *chain(int n) {
    mpr_tree *t = mpr_tree_x();
    for (int i = 0; i < n; i++) t = (i & 1) ? mpr_tree_cos(t) : mpr_tree_sin(t);
    return t;
}

/* ---- every op ------------------------------------------------------ */

static void test_ops(void) {
    mpr_tree *all = mpr_tree_z();
    int n = 0, good_sx = 1, good_vm = 1, good_hand = 1;
#define TRY_OP(NAME, name, num, arity, kind, sx, vm)                            \
    if (arity > 0 && MPR_OP_##NAME != MPR_OP_COPY) {                              \
        mpr_tree *a = mpr_tree_add(mpr_tree_x(), mpr_tree_const(0.25f));          \
        mpr_tree *t = arity == 1 ? mpr_tree_unary(num, a)                         \
                                 : mpr_tree_binary(num, a, mpr_tree_sin(mpr_tree_y())); \
        if (!round_trip(t, MPR_FORMAT_SEXP)) { good_sx = 0; diag("sexp: %s", sx); } \
        if (!round_trip(t, MPR_FORMAT_VM)) { good_vm = 0; diag("vm: %s", vm); }   \
        char src[128];                                                             \
        snprintf(src, sizeof src, arity == 1 ? "(%s (+ x 0.25))"                   \
                 : "(%s (+ x 0.25) (sin y))", sx);                                 \
        mpr_tree *h = parse(src, MPR_FORMAT_SEXP);                                 \
        snprintf(src, sizeof src, arity == 1                                       \
                 ? "_a var-x\n_b const 0.25\n_c add _a _b\n_d %s _c\n"            \
                 : "_a var-x\n_b const 0.25\n_c add _a _b\n_y var-y\n_s sin _y\n_d %s _c _s\n", vm); \
        mpr_tree *hv = parse(src, MPR_FORMAT_VM);                                  \
        if (h != t || hv != t) { good_hand = 0; diag("hand-written: %s", sx); }   \
        mpr_tree_unref(h); mpr_tree_unref(hv);                                     \
        all = mpr_tree_max(all, mpr_tree_mul(t, mpr_tree_const((float)n + 2)));   \
        n++;                                                                        \
    }
    MPR_OPCODES(TRY_OP)
#undef TRY_OP
    int want = 0;
#define COUNT_OP(NAME, name, num, arity, kind, sx, vm) want += arity > 0 && MPR_OP_##NAME != MPR_OP_COPY;
    MPR_OPCODES(COUNT_OP)
#undef COUNT_OP
    ok(n == want && n >= 21, "all %d operations of the table tried (%d)", want, n);
    ok(good_sx, "every op round-trips through the S-expression printer");
    ok(good_vm, "every op round-trips through the SSA printer");
    ok(good_hand, "hand-written S-expression and SSA give the constructors' trees");
    ok(round_trip(all, MPR_FORMAT_SEXP), "a tree of all ops round-trips (sexp)");
    ok(round_trip(all, MPR_FORMAT_VM), "a tree of all ops round-trips (vm)");
    mpr_tree_unref(all);
}

/* ---- numbers ------------------------------------------------------- */

static uint32_t bits(float f) { uint32_t u; memcpy(&u, &f, 4); return u; }

static uint64_t dbits(double d) { uint64_t u; memcpy(&u, &d, 8); return u; }

static void test_numbers(void) {
    /* Numbers read to the nearest double; the f32 modes use that rounded
     * to float. */
    static const struct { const char *text; double want; float wantf; } nums[] = {
        {"1", 1.0, 1.0f}, {"-2.5", -2.5, -2.5f}, {".5", 0.5, 0.5f}, {"1e-3", 1e-3, 1e-3f},
        {"5.", 5.0, 5.0f}, {"+3", 3.0, 3.0f}, {"1E3", 1000.0, 1000.0f}, {"-0", -0.0, -0.0f},
        {"0.1", 0.1, 0.1f}, {"2.5e+2", 250.0, 250.0f}, {"inf", INFINITY, INFINITY},
        {"-inf", -INFINITY, -INFINITY}, {"+inf", INFINITY, INFINITY}, {"1e39", 1e39, INFINITY},
        {"1e-50", 1e-50, 0.0f}, {"3.40282347e38", 3.40282347e38, FLT_MAX},
        {"1.40129846e-45", 1.40129846e-45, 1.40129846e-45f},
        {"0.000000000000000000000000000001", 1e-30, 1e-30f}, {"1e400", INFINITY, INFINITY},
        {"1e-400", 0.0, 0.0f}, {"10000000.1", 10000000.1, 10000000.0f},
        {"0.30000000000000004", 0.30000000000000004, 0.3f},
        {"4.9406564584124654e-324", 4.9406564584124654e-324, 0.0f},
    };
    int good = 1;
    for (size_t i = 0; i < sizeof nums / sizeof nums[0]; i++) {
        mpr_tree *t = parse(nums[i].text, MPR_FORMAT_SEXP);
        char vm[160];
        snprintf(vm, sizeof vm, "_0 const %s\n", nums[i].text);
        mpr_tree *u = parse(vm, MPR_FORMAT_VM);
        mpr_tree *c = mpr_tree_const_d(nums[i].want);
        if (!t || mpr_tree_op(t) != MPR_OP_CONST || dbits(mpr_tree_value_d(t)) != dbits(nums[i].want) ||
            bits(mpr_tree_value(t)) != bits(nums[i].wantf) || u != t || c != t) {
            good = 0;
            diag("number %s", nums[i].text);
        }
        mpr_tree_unref(t);
        mpr_tree_unref(u);
        mpr_tree_unref(c);
    }
    ok(good, "decimal, exponent and infinite numbers read exactly to double (and round to float)");

    /* Random bit patterns, plus the awkward ones. */
    int good_sx = 1, good_vm = 1;
    uint32_t x = 12345;
    float special[] = {0.0f, -0.0f, FLT_MAX, -FLT_MAX, FLT_MIN, 1.40129846e-45f,
                       -1.40129846e-45f, 0.1f, 1.0f / 3.0f, 16777217.0f, INFINITY, -INFINITY};
    for (int i = 0; i < 20000 + (int)(sizeof special / sizeof special[0]); i++) {
        float v;
        if (i < (int)(sizeof special / sizeof special[0])) {
            v = special[i];
        } else {
            x = x * 1664525u + 1013904223u;
            uint32_t u = x ^ (x >> 7) << 11;
            memcpy(&v, &u, 4);
            if (isnan(v)) continue;
        }
        mpr_tree *t = mpr_tree_const(v);
        if (!round_trip(t, MPR_FORMAT_SEXP)) { good_sx = 0; diag("sexp %.9g", v); }
        if (!round_trip(t, MPR_FORMAT_VM)) { good_vm = 0; diag("vm %.9g", v); }
        mpr_tree_unref(t);
    }
    ok(good_sx && good_vm, "20000 random floats round-trip exactly (sexp %d, vm %d)",
       good_sx, good_vm);
    good_sx = good_vm = 1;
    uint64_t y = 987654321;
    double dspecial[] = {0.1, 1.0 / 3.0, 1e7 + 0.1, 4.9406564584124654e-324, DBL_MAX, -DBL_MIN,
                         9007199254740993.0, 123456.789e-300};
    for (int i = 0; i < 20000; i++) {
        double v;
        if (i < (int)(sizeof dspecial / sizeof dspecial[0])) {
            v = dspecial[i];
        } else {
            y ^= y << 13; y ^= y >> 7; y ^= y << 17;
            memcpy(&v, &y, 8);
            if (isnan(v)) continue;
        }
        mpr_tree *t = mpr_tree_const_d(v);
        if (!round_trip(t, MPR_FORMAT_SEXP)) { good_sx = 0; diag("sexp %.17g", v); }
        if (!round_trip(t, MPR_FORMAT_VM)) { good_vm = 0; diag("vm %.17g", v); }
        mpr_tree_unref(t);
    }
    ok(good_sx && good_vm, "20000 random doubles round-trip exactly (sexp %d, vm %d)",
       good_sx, good_vm);

    /* NaN constants have no token but still round-trip (sign kept). */
    mpr_tree *n1 = mpr_tree_sub(mpr_tree_const(INFINITY), mpr_tree_const(INFINITY));
    mpr_tree *n2 = mpr_tree_neg(mpr_tree_ref(n1));
    mpr_tree *n3 = mpr_tree_add(mpr_tree_x(), mpr_tree_ref(n2));
    ok(n1 && n2 && isnan(mpr_tree_value(n1)) && isnan(mpr_tree_value(n2)) && n1 != n2,
       "two NaN constants of opposite signs");
    ok(round_trip(n1, MPR_FORMAT_SEXP) && round_trip(n2, MPR_FORMAT_SEXP) &&
       round_trip(n3, MPR_FORMAT_SEXP), "NaN constants round-trip (sexp)");
    ok(round_trip(n1, MPR_FORMAT_VM) && round_trip(n2, MPR_FORMAT_VM) &&
       round_trip(n3, MPR_FORMAT_VM), "NaN constants round-trip (vm)");
    mpr_tree_unref(n1); mpr_tree_unref(n2); mpr_tree_unref(n3);

    /* Short forms are chosen: the shortest text that reads back to the
     * same double. */
    char *text = NULL;
    mpr_tree *t = mpr_tree_add(mpr_tree_x(), mpr_tree_const_d(0.1));
    mpr_tree_print(t, MPR_FORMAT_SEXP, &text, NULL);
    ok(text && strcmp(text, "(+ x 0.1)\n") == 0, "0.1 is printed as 0.1");
    free(text);
    mpr_tree_unref(t);
    t = mpr_tree_add(mpr_tree_x(), mpr_tree_const(0.1f));
    text = NULL;
    mpr_tree_print(t, MPR_FORMAT_VM, &text, NULL);
    ok(text && strstr(text, "const 0.10000000149011612\n"), "the float 0.1f is the double "
       "0.10000000149011612");
    free(text);
    mpr_tree_unref(t);
    t = mpr_tree_const_d(1e7 + 0.1);
    text = NULL;
    mpr_tree_print(t, MPR_FORMAT_SEXP, &text, NULL);
    ok(text && strcmp(text, "10000000.1\n") == 0 && mpr_tree_value(t) == 1e7f,
       "1e7 + 0.1 is printed as 10000000.1 and is 1e7 in float");
    free(text);
    mpr_tree_unref(t);

    /* A locale with a decimal comma changes nothing. */
    const char *loc = setlocale(LC_NUMERIC, "de_DE.UTF-8");
    if (!loc) loc = setlocale(LC_NUMERIC, "fr_FR.UTF-8");
    if (loc) {
        t = parse("(* x 2.5)", MPR_FORMAT_SEXP);
        mpr_tree *w = mpr_tree_mul(mpr_tree_x(), mpr_tree_const(2.5f));
        text = NULL;
        mpr_tree_print(w, MPR_FORMAT_SEXP, &text, NULL);
        ok(t == w && text && strcmp(text, "(* x 2.5)\n") == 0, "numbers ignore LC_NUMERIC (%s)", loc);
        free(text);
        mpr_tree_unref(t);
        mpr_tree_unref(w);
        setlocale(LC_NUMERIC, "C");
    } else {
        tap_skip(1, "no locale with a decimal comma installed");
    }
}

/* ---- free variables ------------------------------------------------ */

static char *print(const mpr_tree *t, mpr_format fmt) {
    char *text = NULL;
    if (mpr_tree_print(t, fmt, &text, NULL) != MPR_OK) diag("print: %s", mpr_errmsg());
    return text;
}

static void test_vars(void) {
    const mpr_format S = MPR_FORMAT_SEXP, V = MPR_FORMAT_VM;
    mpr_tree *t = parse("(+ (var a 0.5) (* (var a) (var b)))", S);
    const mpr_tree *a = t ? mpr_tree_lhs(t) : NULL, *m = t ? mpr_tree_rhs(t) : NULL;
    ok(t && mpr_tree_op(a) == MPR_OP_VAR && mpr_tree_lhs(m) == a && mpr_tree_op(mpr_tree_rhs(m)) == MPR_OP_VAR &&
       mpr_tree_rhs(m) != a && strcmp(mpr_tree_var_name(a), "a") == 0 && mpr_tree_value_d(a) == 0.5 &&
       mpr_tree_value_d(mpr_tree_rhs(m)) == 0.0, "sexp: (var NAME [VALUE]); one name, one variable");
    mpr_tree *u = parse("(+ (var a 0.5) (* (var a) (var b)))", S);
    ok(u && u != t && tree_equiv(t, u), "each read makes new variables (same expression)");
    mpr_tree_unref(u);
    u = parse("_0 var a 0.5\n_1 var b\n_2 var a 0.5\n_3 mul _2 _1\n_4 add _0 _3\n", V);
    ok(u && tree_equiv(t, u) && mpr_tree_lhs(u) == mpr_tree_lhs(mpr_tree_rhs(u)),
       "vm: ID var NAME [VALUE]; one name, one variable");
    mpr_tree_unref(u);
    char *text = print(t, S);
    ok(text && strcmp(text, "(+ (var a 0.5) (* (var a 0.5) (var b 0)))\n") == 0,
       "sexp printer writes (var NAME VALUE)");
    free(text);
    text = print(t, V);
    ok(text && strcmp(text, "_0 var a 0.5\n_1 var b 0\n_2 mul _0 _1\n_3 add _0 _2\n") == 0,
       "vm printer writes ID var NAME VALUE");
    free(text);
    ok(round_trip(t, S) && round_trip(t, V), "variables round-trip (sexp, vm)");
    u = parse("_0 var a\n_1 var-x\n_2 add _0 _1\n", MPR_FORMAT_AUTO);
    ok(u && mpr_tree_op(u) == MPR_OP_ADD, "a var line is sniffed as SSA");
    mpr_tree_unref(u);
    mpr_tree_unref(t);

    /* Names that cannot be written, unnamed and clashing variables. */
    mpr_tree *v1 = mpr_tree_var(), *v2 = mpr_tree_var_named("v1", 2), *v3 = mpr_tree_var_named("v1", 3);
    mpr_tree *v4 = mpr_tree_var_named("has space", -1e300), *v5 = mpr_tree_var_named("1.5", 0.25);
    t = mpr_tree_add(mpr_tree_add(mpr_tree_add(v1, v2), mpr_tree_add(v3, v4)), v5);
    text = print(t, S);
    ok(text && strcmp(text, "(+ (+ (+ (var v2 0) (var v1 2)) (+ (var v3 3) (var v4 -1e+300))) (var v5 0.25))\n") == 0,
       "printers keep valid unique names and rename the others");
    if (text && strcmp(text, "(+ (+ (+ (var v2 0) (var v1 2)) (+ (var v3 3) (var v4 -1e+300))) (var v5 0.25))\n"))
        diag("got %s", text);
    free(text);
    ok(round_trip(t, S) && round_trip(t, V), "... and five distinct variables read back as five");
    mpr_tree_unref(t);
    t = mpr_tree_mul(mpr_tree_x(), mpr_tree_var_named("n", NAN));
    text = (char *)1;
    mpr_status st = mpr_tree_print(t, S, &text, NULL);
    ok(st == MPR_ERR_INVALID && !text && strstr(mpr_errmsg(), "NaN"), "a NaN value cannot be written (%s)",
       mpr_errmsg());
    st = mpr_tree_print(t, V, &text, NULL);
    ok(st == MPR_ERR_INVALID && !text, "... in either format");
    mpr_tree_unref(t);

    bad(S, "(var)", "1:5: ", "'var' needs a name", "var without a name");
    bad(S, "(+ x (var 1))", "1:11: ", "'1' cannot name a variable", "var named by a number");
    bad(S, "(var inf)", "1:6: ", "cannot name a variable", "var named inf");
    bad(S, "(var a 1 2)", "1:10: ", "'var' takes a name and an optional number", "var: too many");
    bad(S, "(var a (+ x 1))", "1:8: ", "'var' takes a name and an optional number", "var: a list");
    bad(S, "(var a b)", "1:8: ", "expected the value of the variable, not 'b'", "var: bad value");
    bad(S, "(var a nan)", "1:8: ", "NaN", "var: NaN value");
    bad(S, "(+ (var a 1)\n (var a 2))", "2:9: ", "variable 'a' has the value 1 (given at 1:9)",
        "var: two values");
    bad(S, "(var a 1", "1:9: ", "missing ')'", "var: unclosed");
    bad(S, "var", "1:1: ", "operator 'var' outside parentheses", "bare var");
    bad(V, "_0 var\n", "1:7: ", "'var' takes a name and an optional number", "vm: var without a name");
    bad(V, "_0 var a 1 2\n", "1:12: ", "too many operands for 'var'", "vm: var, too many");
    bad(V, "_0 var 7\n", "1:8: ", "cannot name a variable", "vm: var named by a number");
    bad(V, "_0 var a x\n", "1:10: ", "expected a number", "vm: var, bad value");
    bad(V, "_0 var a 1\n_1 var a 1.5\n", "2:10: ", "variable 'a' has the value 1", "vm: var, two values");
}

/* ---- grammar ------------------------------------------------------- */

static void test_grammar(void) {
    mpr_tree *x = mpr_tree_x(), *y = mpr_tree_y(), *z = mpr_tree_z();
    mpr_tree *t, *u, *v;

    t = parse("(+ x y z 1)", MPR_FORMAT_SEXP);
    u = mpr_tree_add(mpr_tree_add(mpr_tree_add(mpr_tree_ref(x), mpr_tree_ref(y)),
                                  mpr_tree_ref(z)), mpr_tree_const(1));
    ok(t && t == u, "n-ary + folds left");
    mpr_tree_unref(t); mpr_tree_unref(u);

    t = parse("(max x y z)", MPR_FORMAT_SEXP);
    u = mpr_tree_max(mpr_tree_max(mpr_tree_ref(x), mpr_tree_ref(y)), mpr_tree_ref(z));
    ok(t && t == u, "n-ary max folds left");
    mpr_tree_unref(t); mpr_tree_unref(u);

    t = parse("(- X)", MPR_FORMAT_SEXP);
    u = parse("(neg x)", MPR_FORMAT_SEXP);
    ok(t && t == u && mpr_tree_op(t) == MPR_OP_NEG, "(- a) is neg; X is x");
    mpr_tree_unref(t); mpr_tree_unref(u);

    t = parse("(- Y Z)", MPR_FORMAT_SEXP);
    ok(t && mpr_tree_op(t) == MPR_OP_SUB && mpr_tree_lhs(t) == y && mpr_tree_rhs(t) == z,
       "(- a b) is sub; Y Z are y z");
    mpr_tree_unref(t);

    t = parse("(and x y z)", MPR_FORMAT_SEXP);
    u = mpr_tree_and(mpr_tree_and(mpr_tree_ref(x), mpr_tree_ref(y)), mpr_tree_ref(z));
    v = parse("(or x y z)", MPR_FORMAT_SEXP);
    mpr_tree *w = mpr_tree_or(mpr_tree_or(mpr_tree_ref(x), mpr_tree_ref(y)), mpr_tree_ref(z));
    ok(t && t == u && v && v == w, "n-ary and / or fold left");
    mpr_tree_unref(t); mpr_tree_unref(u); mpr_tree_unref(v); mpr_tree_unref(w);

    t = parse("(atan y x)", MPR_FORMAT_SEXP);
    u = parse("(atan2 y x)", MPR_FORMAT_SEXP);
    ok(t && t == u && mpr_tree_op(t) == MPR_OP_ATAN2, "(atan a b) is atan2");
    mpr_tree_unref(t); mpr_tree_unref(u);

    t = parse("; a comment\n(max ; inside\n  (- 0.5 (sqrt (+ (square x) (square y))))\t"
              "(- z 1)) ; after\n", MPR_FORMAT_SEXP);
    u = mpr_tree_max(mpr_tree_sub(mpr_tree_const(0.5f),
                                  mpr_tree_sqrt(mpr_tree_add(mpr_tree_square(mpr_tree_ref(x)),
                                                             mpr_tree_square(mpr_tree_ref(y))))),
                     mpr_tree_sub(mpr_tree_ref(z), mpr_tree_const(1)));
    ok(t && t == u, "comments and blank space");
    v = parse("# header\r\n\r\n  a1 var-x # x\r\n\tb.2   var-y\r\nc3 square a1\r\n"
                        "!d square b.2\n#\n_e add c3 !d\n_f sqrt _e\n_g const 0.5\n"
                        "_h sub _g _f\n_i var-z\n_j const 1\n_k sub _i _j\n_l max _h _k",
                        MPR_FORMAT_VM);
    ok(v && v == u, "SSA: comments, CRLF, blank lines, any id, no final newline");
    mpr_tree_unref(t); mpr_tree_unref(u); mpr_tree_unref(v);

    t = parse("x", MPR_FORMAT_SEXP);
    ok(t == x, "a bare atom is an expression");
    mpr_tree_unref(t);

    /* Sniffing. */
    t = parse("  (+ x 1)", MPR_FORMAT_AUTO);
    u = parse("_0 var-x\n_1 const 1\n_2 add _0 _1\n", MPR_FORMAT_AUTO);
    v = parse("# comment first\n_0 var-x\n_1 const 1\n_2 add _0 _1\n", MPR_FORMAT_AUTO);
    w = parse("; comment\n(+ x 1)", MPR_FORMAT_AUTO);
    ok(t && t == u && t == v && t == w, "MPR_FORMAT_AUTO tells S-expressions from SSA");
    mpr_tree_unref(t); mpr_tree_unref(u); mpr_tree_unref(v); mpr_tree_unref(w);

    mpr_tree_unref(x); mpr_tree_unref(y); mpr_tree_unref(z);
}

/* ---- malformed text ------------------------------------------------ */

static void test_bad_sexp(void) {
    const mpr_format S = MPR_FORMAT_SEXP;
    bad(S, "(foo x)", "1:2: ", "unknown operator 'foo'", "unknown operator");
    bad(S, "(+ x\n   (sqrt x y))", "2:12: ", "too many operands for 'sqrt'", "too many (unary)");
    bad(S, "(sqrt)", "1:6: ", "too few operands for 'sqrt'", "too few (unary)");
    bad(S, "(+ x)", "1:5: ", "too few operands for '+'", "too few (n-ary)");
    bad(S, "(/ x y z)", "1:8: ", "too many operands for '/'", "too many (binary)");
    bad(S, "(pow x)", "1:7: ", "too few operands for 'pow'", "too few (binary)");
    bad(S, "(- x y (+ z 1))", "1:8: ", "too many operands for '-'", "too many (-)");
    bad(S, "(-)", "1:3: ", "too few operands for '-'", "too few (-)");
    bad(S, "(atan x y z)", "1:11: ", "too many operands for 'atan'", "too many (atan)");
    bad(S, "(+ x (* y 2)", "1:13: ", "missing ')' for the '(' at 1:1", "unbalanced (");
    bad(S, "(+ x y))", "1:8: ", "unexpected ')'", "unbalanced )");
    bad(S, ")", "1:1: ", "unexpected ')'", "lone )");
    bad(S, "", "1:1: ", "empty input", "empty input");
    bad(S, "  ; only a comment\n", "2:1: ", "empty input", "only a comment");
    bad(S, "x y", "1:3: ", "unexpected text after the expression", "two expressions");
    bad(S, "(+ x 1)\n(+ y 2)", "2:1: ", "unexpected text after the expression", "two lists");
    bad(S, "(+ x nan)", "1:6: ", "NaN", "NaN literal");
    bad(S, "(+ x -NaN)", "1:6: ", "NaN", "NaN literal, signed");
    bad(S, "(+ x r)", "1:6: ", "unknown symbol 'r'", "unknown symbol");
    bad(S, "(+ x 1.2.3)", "1:6: ", "unknown symbol '1.2.3'", "bad number");
    bad(S, "(+ x 0x10)", "1:6: ", "unknown symbol", "hex is not a number here");
    bad(S, "(+ x\n  \x01)", "2:3: ", "unexpected byte 0x01", "control byte");
    bad_len(S, 0, "(+ x\0 y)", 8, "1:5: ", "unexpected byte 0x00", "NUL byte");
    bad(S, "\xff\xfe", "1:1: ", "unknown symbol '\\xff\\xfe'", "garbage bytes");
    bad(S, "()", "1:2: ", "empty list", "empty list");
    bad(S, "((+ x y) 1)", "1:2: ", "expected an operator name", "list as operator");
    bad(S, "(x 1)", "1:2: ", "'x' is not an operator", "variable as operator");
    bad(S, "(const 1)", "1:2: ", "'const' is not an operator", "const as operator");
    bad(S, "(copy x)", "1:2: ", "unknown operator 'copy'", "copy is tape-only");
    bad(S, "sqrt", "1:1: ", "operator 'sqrt' outside parentheses", "bare operator");
    bad(S, "(", "1:2: ", "expected an operator", "lone (");
    bad(S, "(+ x (", "1:7: ", "expected an operator", "truncated");
    char num[300] = "(+ x 1";
    memset(num + 6, '1', 200);
    strcpy(num + 206, ")");
    bad(S, num, "1:6: ", "number longer than", "very long number");
}

static void test_bad_vm(void) {
    const mpr_format V = MPR_FORMAT_VM;
    bad(V, "_0 var-x\n_1 foo _0\n", "2:4: ", "unknown opcode 'foo'", "vm: unknown opcode");
    bad(V, "_0 var-x\n_1 add _0 _2\n", "2:11: ", "undefined id '_2'", "vm: undefined id");
    bad(V, "_0 neg _0\n", "1:8: ", "undefined id '_0'", "vm: self reference");
    bad(V, "_0 var-x\n  _0 var-y\n", "2:3: ", "duplicate id '_0' (first defined at 1:1)",
        "vm: duplicate id");
    bad(V, "_0 var-x\n_1 add _0\n", "2:10: ", "'add' takes 2 operands, got 1", "vm: too few");
    bad(V, "_0 var-x _1\n", "1:10: ", "too many operands for 'var-x'", "vm: too many");
    bad(V, "_0 var-x\n_1 sqrt _0 _0 # c\n", "2:12: ", "too many operands for 'sqrt'",
        "vm: too many (unary)");
    bad(V, "_0 const\n", "1:9: ", "'const' takes 1 operand, got 0", "vm: const without value");
    bad(V, "_0 const nan\n", "1:10: ", "NaN", "vm: NaN literal");
    bad(V, "_0 const 1.5x\n", "1:10: ", "expected a number", "vm: bad number");
    bad(V, "_0\n", "1:3: ", "expected an opcode", "vm: id alone");
    bad(V, "_0#c\n", "1:3: ", "expected an opcode", "vm: id and comment");
    bad(V, "", "1:1: ", "no clauses", "vm: empty input");
    bad(V, "# only\n\n", "3:1: ", "no clauses", "vm: only comments");
    bad(V, "_0 var-x\n\x01", "2:1: ", "unexpected byte 0x01", "vm: control byte");
    bad(V, "_0 var-x\n_1 neg\x02_0\n", "2:7: ", "unexpected byte 0x02", "vm: control byte in line");
    bad(V, "_0 var-x\n_1 copy _0\n", "2:4: ", "unknown opcode 'copy'", "vm: copy is tape-only");
    bad(V, "_0 var-x\n_1 log _0\n", "2:4: ", "unknown opcode 'log'", "vm: the vm name is ln");
}

static void test_huge_line(void) {
    size_t n = (size_t)1 << 30;
    char *buf = malloc(n);
    if (!buf) {
        tap_skip(2, "cannot allocate 1 GiB");
        return;
    }
    memset(buf, '1', n);
    memcpy(buf, "(+ x ", 5);
    bad_len(MPR_FORMAT_SEXP, 0, buf, n, "1:6: ", "number longer than", "a 1 GiB line (sexp)");
    memcpy(buf, "_0 const ", 9);
    bad_len(MPR_FORMAT_VM, 0, buf, n, "1:10: ", "number longer than", "a 1 GiB line (vm)");
    free(buf);
}

/* ---- .frep --------------------------------------------------------- */

/* A little archive writer. */
typedef struct arc {
    unsigned char b[256];
    size_t n;
} arc;

static void a_byte(arc *a, unsigned v) { a->b[a->n++] = (unsigned char)v; }
static void a_u32(arc *a, uint32_t v) {
    for (int i = 0; i < 4; i++) a_byte(a, (v >> (8 * i)) & 0xff);
}
static void a_f32(arc *a, float f) { a_byte(a, 1); a_u32(a, bits(f)); }
static void a_head(arc *a) {
    a->n = 0;
    a_byte(a, 'T');
    const char *s = "\"na\\\"me\"\"\"";       /* "na\"me" and "" */
    while (*s) a_byte(a, (unsigned char)*s++);
}
static void a_bin(arc *a, unsigned op, uint32_t lhs, uint32_t rhs) {
    a_byte(a, op); a_u32(a, rhs); a_u32(a, lhs);
}
static void a_un(arc *a, unsigned op, uint32_t lhs) { a_byte(a, op); a_u32(a, lhs); }

static mpr_tree *frep(const arc *a, unsigned flags) {
    mpr_tree *t = NULL;
    mpr_status st = mpr_tree_parse((const char *)a->b, a->n, MPR_FORMAT_FREP, flags, &t);
    if (st != MPR_OK) diag("frep: %s", mpr_errmsg());
    return t;
}

static void test_frep(void) {
    arc a;
    /* packed: 0 const 2, 1 x, 2 y, 3 mul(x, 2), 4 sub(3, y), 5 recip(4), 6 abs 5 */
    a_head(&a);
    a_f32(&a, 2.0f);
    a_byte(&a, 2);
    a_byte(&a, 3);
    a_bin(&a, 21, 1, 0);
    a_bin(&a, 24, 3, 2);
    a_un(&a, 19, 4);
    a_un(&a, 17, 5);
    a_byte(&a, 0xff);
    a_byte(&a, 0xff);
    mpr_tree *want = mpr_tree_abs(mpr_tree_div(mpr_tree_const(1),
        mpr_tree_sub(mpr_tree_mul(mpr_tree_x(), mpr_tree_const(2)), mpr_tree_y())));
    mpr_tree *t = frep(&a, MPR_FREP_PACKED), *u = frep(&a, MPR_FREP_AUTO);
    ok(t && t == want && u == t, "packed archive: operand order, recip as 1/x, abs");
    mpr_tree_unref(t); mpr_tree_unref(u); mpr_tree_unref(want);

    /* Every proper prefix is an error, never a tree. */
    int good = 1;
    for (size_t k = 0; k < a.n; k++) {
        mpr_tree *p = (mpr_tree *)(uintptr_t)1;
        mpr_status st = mpr_tree_parse((const char *)a.b, k, MPR_FORMAT_FREP, 0, &p);
        if (st != MPR_ERR_PARSE || p) { good = 0; diag("prefix %zu: %s", k, mpr_status_name(st)); }
    }
    ok(good, "every truncation of an archive is MPR_ERR_PARSE");
    /* Every byte flipped: no crash, and a tree only when it parses. */
    good = 1;
    for (size_t k = 0; k < a.n; k++) {
        for (unsigned v = 0; v < 256; v += 17) {
            arc c = a;
            c.b[k] ^= (unsigned char)(v | 1);
            mpr_tree *p = NULL;
            mpr_status st = mpr_tree_parse((const char *)c.b, c.n, MPR_FORMAT_FREP, 0, &p);
            if ((st == MPR_OK) != (p != NULL) || (st != MPR_OK && st != MPR_ERR_PARSE)) good = 0;
            mpr_tree_unref(p);
        }
    }
    ok(good, "corrupted archives fail cleanly");

    /* default numbering: 0 x, 1 y, 2 add(x, y) (17), 3 abs (28), 4 log (30) */
    a_head(&a);
    a_byte(&a, 2);
    a_byte(&a, 3);
    a_bin(&a, 17, 0, 1);
    a_un(&a, 28, 2);
    a_un(&a, 30, 3);
    a_byte(&a, 0xff);
    a_byte(&a, 0xff);
    want = mpr_tree_log(mpr_tree_abs(mpr_tree_add(mpr_tree_x(), mpr_tree_y())));
    t = frep(&a, MPR_FREP_DEFAULT);
    u = frep(&a, MPR_FREP_AUTO);
    ok(t && t == want && u == t, "default numbering, read as such and detected by AUTO");
    mpr_tree *p = NULL;
    ok(mpr_tree_parse((const char *)a.b, a.n, MPR_FORMAT_FREP, MPR_FREP_PACKED, &p) ==
       MPR_ERR_PARSE && !p, "... and refused as packed");
    mpr_tree_unref(t); mpr_tree_unref(u);
    mpr_tree_unref(want);

    /* Codes both numberings read: AUTO prefers packed (20 = add, not max). */
    a_head(&a);
    a_byte(&a, 2);
    a_byte(&a, 3);
    a_bin(&a, 20, 0, 1);
    a_byte(&a, 0xff);
    a_byte(&a, 0xff);
    t = frep(&a, MPR_FREP_AUTO);
    u = frep(&a, MPR_FREP_DEFAULT);
    ok(t && mpr_tree_op(t) == MPR_OP_ADD && u && mpr_tree_op(u) == MPR_OP_MAX,
       "ambiguous archive: AUTO reads packed, DEFAULT reads default");
    mpr_tree_unref(t); mpr_tree_unref(u);

    /* nth-root, nanfill and compare in both numberings: 0 x, 1 const 3,
     * 2 nth-root(x, 3), 3 y, 4 nanfill(2, y), 5 compare(4, x). */
    for (int packed = 0; packed < 2; packed++) {
        a_head(&a);
        a_byte(&a, 2);
        a_f32(&a, 3.0f);
        a_bin(&a, packed ? 28 : 25, 0, 1);
        a_byte(&a, 3);
        a_bin(&a, packed ? 30 : 27, 2, 3);
        a_bin(&a, 31, 4, 0);
        a_byte(&a, 0xff);
        a_byte(&a, 0xff);
        want = mpr_tree_compare(mpr_tree_nanfill(mpr_tree_nth_root(mpr_tree_x(), mpr_tree_const(3)),
                                                 mpr_tree_y()), mpr_tree_x());
        t = frep(&a, packed ? MPR_FREP_PACKED : MPR_FREP_DEFAULT);
        ok(t && t == want, "%s numbering: nth-root, nanfill and compare",
           packed ? "packed" : "default");
        mpr_tree_unref(t);
        mpr_tree_unref(want);
    }

    /* Free variables: 0 var, 1 var, 2 x, 3 add(0, 2), 4 mul(3, 1); named
     * "r" (record 1) and "s\"q" (record 0) after the records. */
    a_head(&a);
    a_byte(&a, 5);
    a_byte(&a, 5);
    a_byte(&a, 2);
    a_bin(&a, 20, 0, 2);
    a_bin(&a, 21, 3, 1);
    a_byte(&a, 0xff);
    a_byte(&a, '"'); a_byte(&a, 'r'); a_byte(&a, '"'); a_u32(&a, 1);
    a_byte(&a, '"'); a_byte(&a, 's'); a_byte(&a, '\\'); a_byte(&a, '"'); a_byte(&a, 'q');
    a_byte(&a, '"'); a_u32(&a, 0);
    a_byte(&a, 0xff);
    t = frep(&a, MPR_FREP_AUTO);
    {
        const mpr_tree *sum = t ? mpr_tree_lhs(t) : NULL;
        const mpr_tree *v0 = sum ? mpr_tree_lhs(sum) : NULL, *v1 = t ? mpr_tree_rhs(t) : NULL;
        ok(t && mpr_tree_op(t) == MPR_OP_MUL && mpr_tree_op(v0) == MPR_OP_VAR &&
           mpr_tree_op(v1) == MPR_OP_VAR && v0 != v1 && mpr_tree_var_name(v0) &&
           strcmp(mpr_tree_var_name(v0), "s\"q") == 0 && mpr_tree_var_name(v1) &&
           strcmp(mpr_tree_var_name(v1), "r") == 0 && mpr_tree_value_d(v0) == 0.0,
           "VAR_FREE records are free variables named by the archive");
        ok(t && round_trip(t, MPR_FORMAT_SEXP) && round_trip(t, MPR_FORMAT_VM),
           "... and print as variables (sexp, vm)");
    }
    mpr_tree_unref(t);

    /* const-var is the identity; names of records other than variables
     * are skipped. */
    a_head(&a);
    a_byte(&a, 2);
    a_un(&a, 6, 0);
    a_byte(&a, 0xff);
    a_byte(&a, '"'); a_byte(&a, 'v'); a_byte(&a, '"'); a_u32(&a, 0);
    a_byte(&a, 0xff);
    t = frep(&a, MPR_FREP_AUTO);
    ok(t && mpr_tree_op(t) == MPR_OP_VAR_X, "CONST_VAR is the identity; names of non-variables skipped");
    mpr_tree_unref(t);

    /* Errors, with byte offsets. The header "T"na\"me""" is 11 bytes. */
    a_head(&a);
    a_byte(&a, 2);
    a_byte(&a, 40);
    bad_len(MPR_FORMAT_FREP, MPR_FREP_PACKED, (const char *)a.b, a.n, "12: ", "unknown opcode 40",
            "frep: unknown opcode");
    a_head(&a);
    a_byte(&a, 2);
    a_bin(&a, 20, 0, 1);
    a_byte(&a, 0xff); a_byte(&a, 0xff);
    bad_len(MPR_FORMAT_FREP, MPR_FREP_PACKED, (const char *)a.b, a.n, "13: ",
            "refers to record 1, which is not before it", "frep: forward reference");
    a_head(&a);
    a_f32(&a, NAN);
    a_byte(&a, 0xff); a_byte(&a, 0xff);
    bad_len(MPR_FORMAT_FREP, 0, (const char *)a.b, a.n, "12: ", "NaN constant", "frep: NaN");
    a_head(&a);
    a_byte(&a, 2);
    a_byte(&a, 0xff); a_byte(&a, 0xff); a_byte(&a, 0);
    bad_len(MPR_FORMAT_FREP, 0, (const char *)a.b, a.n, "14: ", "trailing bytes",
            "frep: trailing bytes");
    a_byte(&a, 0);
    a.b[14] = 'T';
    bad_len(MPR_FORMAT_FREP, 0, (const char *)a.b, a.n, "14: ", "more than one shape",
            "frep: two shapes");
    a_head(&a);
    a_byte(&a, 2);
    a_byte(&a, 32);
    bad_len(MPR_FORMAT_FREP, 0, (const char *)a.b, a.n, "12: ", "(ORACLE) is not supported",
            "frep: oracle");
    a_head(&a);
    a_byte(&a, 0xff); a_byte(&a, 0xff);
    bad_len(MPR_FORMAT_FREP, 0, (const char *)a.b, a.n, "11: ", "no records", "frep: empty tree");
    bad_len(MPR_FORMAT_FREP, 0, "t\"\"\"\"", 5, "0: ", "earlier tree", "frep: 't' first");
    bad_len(MPR_FORMAT_FREP, 0, "X", 1, "0: ", "not a libfive archive", "frep: wrong tag");
    bad_len(MPR_FORMAT_FREP, 0, "T\"abc", 5, "5: ", "unterminated the shape's name",
            "frep: unterminated string");
    bad_len(MPR_FORMAT_FREP, 0, "Tx", 2, "1: ", "expected '\"'", "frep: no string");
    bad_len(MPR_FORMAT_FREP, 0, "", 0, "0: ", "truncated", "frep: empty file");
}

/* ---- deep and wide ------------------------------------------------- */

static void test_deep(void) {
    const int n = 1000000;
    mpr_tree *t = chain(n);
    ok(mpr_tree_size(t) == (size_t)n + 1, "a chain of 10^6 nodes");
    ok(round_trip(t, MPR_FORMAT_SEXP), "10^6-deep chain round-trips as an S-expression");
    ok(round_trip(t, MPR_FORMAT_VM), "10^6-deep chain round-trips as SSA");

    /* Hand-made text of the same depth. */
    size_t len = (size_t)n * 6 + 2;
    char *s = malloc(len);
    size_t w = 0;
    for (int i = n - 1; i >= 0; i--) {
        memcpy(s + w, (i & 1) ? "(cos " : "(sin ", 5);
        w += 5;
    }
    s[w++] = 'x';
    memset(s + w, ')', (size_t)n);
    w += (size_t)n;
    mpr_tree *u = NULL;
    ok(mpr_tree_parse(s, w, MPR_FORMAT_SEXP, 0, &u) == MPR_OK && u == t,
       "10^6 nested parentheses parse");
    mpr_tree_unref(u);
    /* Unclosed: the error names the innermost '('. */
    char msg[64];
    snprintf(msg, sizeof msg, "for the '(' at 1:%d", (n - 1) * 5 + 1);
    char pos[32];
    snprintf(pos, sizeof pos, "1:%zu: ", (size_t)n * 5 + 2);
    bad_len(MPR_FORMAT_SEXP, 0, s, (size_t)n * 5 + 1, pos, msg, "10^6 unclosed parentheses");
    free(s);
    mpr_tree_unref(t);

    /* Past the nesting limit: an error, not a crash. */
    size_t deep = ((size_t)1 << 21) + 1;
    s = malloc(deep * 3 + 1);
    for (size_t i = 0; i < deep; i++) memcpy(s + 3 * i, "(- ", 3);
    snprintf(pos, sizeof pos, "1:%zu: ", (deep - 1) * 3 + 1);
    bad_len(MPR_FORMAT_SEXP, 0, s, deep * 3, pos, "nesting deeper than", "nesting limit");
    free(s);

    /* A DAG whose S-expression would be astronomically long. */
    mpr_tree *d = mpr_tree_x();
    for (int i = 0; i < 80; i++) d = mpr_tree_mul(mpr_tree_ref(d), d);
    char *text = NULL;
    mpr_status st = mpr_tree_print(d, MPR_FORMAT_SEXP, &text, NULL);
    ok(st == MPR_ERR_LIMIT && !text, "2^80-node expansion is refused (MPR_ERR_LIMIT): %s",
       mpr_errmsg());
    ok(round_trip(d, MPR_FORMAT_VM), "... and written as SSA in 81 lines");
    mpr_tree_unref(d);
}

/* ---- the shared models --------------------------------------------- */

static void test_models(void) {
    const char *dir = tap_models_dir();
    static const char *names[] = {"text", "gears-2d", "architecture", "gears-3d", "bear",
                                  "hello-world"};
    const int nn = (int)(sizeof names / sizeof names[0]);
    if (!dir) {
        tap_skip(nn * 5, "MPR_MODELS is not set");
        return;
    }
    for (int i = 0; i < nn; i++) {
        char path[3][1024];
        mpr_tree *t[3] = {NULL, NULL, NULL};
        static const char *ext[3] = {"sexp", "vm", "frep"};
        int loaded = 1;
        for (int k = 0; k < 3; k++) {
            snprintf(path[k], sizeof path[k], "%s/%s.%s", dir, names[i], ext[k]);
            mpr_status st = mpr_tree_load(path[k], MPR_FORMAT_AUTO, MPR_FREP_AUTO, &t[k]);
            if (st != MPR_OK) { loaded = 0; diag("%s", mpr_errmsg()); }
        }
        ok(loaded, "%s loads as .sexp, .vm and .frep", names[i]);
        /* The text forms read their decimals to double; the archive holds
         * the floats they round to: one tree in f32. */
        ok(loaded && t[0] == t[1] && tree_equiv_float(t[1], t[2]), "%s: .sexp and .vm give the same tree, "
           ".frep the same in float (%zu nodes)", names[i], mpr_tree_size(t[2]));
        ok(t[2] && round_trip(t[2], MPR_FORMAT_SEXP), "%s: S-expression round trip", names[i]);
        ok(t[2] && round_trip(t[2], MPR_FORMAT_VM), "%s: SSA round trip", names[i]);

        /* The same files sniffed from content, and the frep with each
         * numbering forced. */
        int sniffed = 1;
        for (int k = 0; k < 3; k++) {
            FILE *f = fopen(path[k], "rb");
            char *buf = NULL;
            size_t len = 0;
            if (f) {
                fseek(f, 0, SEEK_END);
                len = (size_t)ftell(f);
                fseek(f, 0, SEEK_SET);
                buf = malloc(len ? len : 1);
                if (fread(buf, 1, len, f) != len) sniffed = 0;
                fclose(f);
            }
            mpr_tree *s = NULL;
            if (!buf || mpr_tree_parse(buf, len, MPR_FORMAT_AUTO, 0, &s) != MPR_OK || s != t[k])
                sniffed = 0;
            mpr_tree_unref(s);
            if (k == 2 && buf) {
                s = NULL;
                if (mpr_tree_parse(buf, len, MPR_FORMAT_FREP, MPR_FREP_PACKED, &s) != MPR_OK ||
                    s != t[2])
                    sniffed = 0;
                mpr_tree_unref(s);
                s = NULL;
                if (mpr_tree_parse(buf, len, MPR_FORMAT_FREP, MPR_FREP_DEFAULT, &s) == MPR_OK &&
                    s == t[2])
                    sniffed = 0;
                mpr_tree_unref(s);
            }
            free(buf);
        }
        ok(sniffed, "%s: sniffed formats agree; forced packed agrees, default does not",
           names[i]);
        for (int k = 0; k < 3; k++) mpr_tree_unref(t[k]);
    }
}

/* ---- mpr_tree_load ------------------------------------------------- */

static void write_file(const char *path, const char *s, size_t n) {
    FILE *f = fopen(path, "wb");
    if (f) {
        fwrite(s, 1, n, f);
        fclose(f);
    }
}

static void test_load(void) {
    char dir[] = "/tmp/mpr-test-formats-XXXXXX";
    if (!mkdtemp(dir)) {
        tap_skip(7, "no temporary folder");
        return;
    }
    char p1[128], p2[128], p3[128], p4[128], p5[128];
    snprintf(p1, sizeof p1, "%s/a.sexp", dir);
    snprintf(p2, sizeof p2, "%s/a.vm", dir);
    snprintf(p3, sizeof p3, "%s/noext", dir);
    snprintf(p4, sizeof p4, "%s/bad.sexp", dir);
    snprintf(p5, sizeof p5, "%s/missing.vm", dir);
    const char *sx = "(+ x 1)";
    const char *vm = "_0 var-x\n_1 const 1\n_2 add _0 _1\n";
    write_file(p1, sx, strlen(sx));
    write_file(p2, vm, strlen(vm));
    write_file(p3, vm, strlen(vm));
    write_file(p4, "(+ x\n  y (", 10);
    mpr_tree *want = mpr_tree_add(mpr_tree_x(), mpr_tree_const(1));
    mpr_tree *a = NULL, *b = NULL, *c = NULL, *d = NULL;
    ok(mpr_tree_load(p1, MPR_FORMAT_AUTO, 0, &a) == MPR_OK && a == want, "load .sexp");
    ok(mpr_tree_load(p2, MPR_FORMAT_AUTO, 0, &b) == MPR_OK && b == want, "load .vm");
    ok(mpr_tree_load(p3, MPR_FORMAT_AUTO, 0, &c) == MPR_OK && c == want, "load, sniffed");
    mpr_tree_unref(a); mpr_tree_unref(b); mpr_tree_unref(c);

    char want_msg[256];
    snprintf(want_msg, sizeof want_msg, "%s:2:6: ", p4);
    mpr_status st = mpr_tree_load(p4, MPR_FORMAT_AUTO, 0, &d);
    ok(st == MPR_ERR_PARSE && !d && strncmp(mpr_errmsg(), want_msg, strlen(want_msg)) == 0,
       "load error reads PATH:LINE:COL: (%s)", mpr_errmsg());
    st = mpr_tree_load(p5, MPR_FORMAT_AUTO, 0, &d);
    ok(st == MPR_ERR_IO && !d && strstr(mpr_errmsg(), p5), "missing file is MPR_ERR_IO (%s)",
       mpr_errmsg());
    st = mpr_tree_load(p1, MPR_FORMAT_VM, 0, &d);
    ok(st == MPR_ERR_PARSE && !d, "an explicit format overrides the extension");

    /* "-" is standard input. */
    int saved = dup(0);
    if (saved >= 0 && freopen(p2, "rb", stdin)) {
        st = mpr_tree_load("-", MPR_FORMAT_AUTO, 0, &d);
        ok(st == MPR_OK && d == want, "\"-\" reads standard input");
        mpr_tree_unref(d);
        dup2(saved, 0);
        close(saved);
        clearerr(stdin);
    } else {
        tap_skip(1, "cannot redirect standard input");
    }
    mpr_tree_unref(want);
    unlink(p1); unlink(p2); unlink(p3); unlink(p4);
    rmdir(dir);
}

/* ---- misuse -------------------------------------------------------- */

static void test_misuse(void) {
    mpr_tree *t = (mpr_tree *)(uintptr_t)1;
    ok(mpr_tree_parse("x", 1, MPR_FORMAT_SEXP, 0, NULL) == MPR_ERR_INVALID, "parse: NULL out");
    ok(mpr_tree_parse(NULL, 3, MPR_FORMAT_SEXP, 0, &t) == MPR_ERR_INVALID && !t,
       "parse: NULL data");
    ok(mpr_tree_parse("x", 1, (mpr_format)9, 0, &t) == MPR_ERR_INVALID, "parse: bad format");
    ok(mpr_tree_parse("x", 1, MPR_FORMAT_FREP, 7, &t) == MPR_ERR_INVALID, "parse: bad flags");
    char *s = (char *)1;
    size_t n = 5;
    ok(mpr_tree_print(NULL, MPR_FORMAT_SEXP, &s, &n) == MPR_ERR_INVALID && !s && n == 0,
       "print: NULL tree");
    mpr_tree *x = mpr_tree_x();
    ok(mpr_tree_print(x, MPR_FORMAT_FREP, &s, NULL) == MPR_ERR_INVALID && !s,
       "print: .frep cannot be written");
    ok(mpr_tree_print(x, MPR_FORMAT_SEXP, NULL, NULL) == MPR_ERR_INVALID, "print: NULL out");
    ok(mpr_tree_load(NULL, MPR_FORMAT_AUTO, 0, &t) == MPR_ERR_INVALID, "load: NULL path");
    mpr_tree_unref(x);
}

/* ---- regression inputs of the fuzzers ------------------------------ */


/* Each file through every reader: never anything but a tree or a parse
 * error, and any tree round-trips through both printers. */
static int replay(const char *path) {
    size_t len = 0;
    char *buf = slurp(path, &len);
    if (!buf) return 0;
    int good = 1;
    static const mpr_format fmts[] = {MPR_FORMAT_AUTO, MPR_FORMAT_SEXP, MPR_FORMAT_VM,
                                      MPR_FORMAT_FREP};
    for (int k = 0; k < 4; k++) {
        mpr_tree *t = NULL;
        mpr_status st = mpr_tree_parse(buf, len, fmts[k], 0, &t);
        if (st != MPR_OK && st != MPR_ERR_PARSE) good = 0;
        if ((st == MPR_OK) != (t != NULL)) good = 0;
        if (t && mpr_tree_size(t) < 100000 &&
            (!round_trip(t, MPR_FORMAT_SEXP) || !round_trip(t, MPR_FORMAT_VM)))
            good = 0;
        if (t && mpr_tree_size(t) >= 100000 && !round_trip(t, MPR_FORMAT_VM)) good = 0;
        mpr_tree_unref(t);
    }
    free(buf);
    if (!good) diag("replay failed: %s", path);
    return good;
}

static void test_regress(void) {
    const char *src = getenv("top_srcdir");
    if (!src || !*src) src = ".";
    static const char *subdirs[] = {"regress", "corpus-sexp", "corpus-vm", "corpus-frep"};
    for (int i = 0; i < 4; i++) {
        char dpath[1024];
        snprintf(dpath, sizeof dpath, "%s/tests/fuzz/%s", src, subdirs[i]);
        DIR *d = opendir(dpath);
        if (!d) {
            tap_skip(1, "no tests/fuzz folder (set top_srcdir)");
            continue;
        }
        int count = 0, good = 1;
        struct dirent *e;
        while ((e = readdir(d))) {
            if (e->d_name[0] == '.') continue;
            char path[2048];
            snprintf(path, sizeof path, "%s/%s", dpath, e->d_name);
            struct stat sb;
            if (stat(path, &sb) != 0 || !S_ISREG(sb.st_mode)) continue;
            if (!replay(path)) good = 0;
            count++;
        }
        closedir(d);
        ok(good && count > 0, "tests/fuzz/%s: %d inputs replayed", subdirs[i], count);
    }
}

int main(void) {
    tap_plan(0);
    test_ops();
    test_numbers();
    test_grammar();
    test_vars();
    test_bad_sexp();
    test_bad_vm();
    test_huge_line();
    test_frep();
    test_deep();
    test_models();
    test_load();
    test_misuse();
    test_regress();
    return tap_done();
}
