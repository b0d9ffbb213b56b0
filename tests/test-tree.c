/*
 * test-tree - trees and tapes: hash-consing, folding and identities, NULL
 * propagation, deep chains without recursion, concurrent construction,
 * deterministic tapes, greedy slot allocation, wide slot counts, misuse;
 * double constants and the folding rule that keeps both precisions exact;
 * free variables (never merged or folded, their tape table, binding).
 */
#include "mpr.h"
#include "tap.h"

#include <math.h>
#include <pthread.h>
#include <string.h>

static mpr_tree *circle(float r) {
    return mpr_tree_sub(mpr_tree_sqrt(mpr_tree_add(mpr_tree_square(mpr_tree_x()),
                                                   mpr_tree_square(mpr_tree_y()))),
                        mpr_tree_const(r));
}

static void consing(void) {
    mpr_tree *a = circle(0.5f), *b = circle(0.5f), *c = circle(0.25f);
    ok(a == b, "building the same expression twice gives the same node");
    ok(a != c, "different constants give different nodes");
    ok(mpr_tree_size(a) == 8, "circle has 8 distinct nodes (got %zu)", mpr_tree_size(a));
    mpr_tree_unref(a); mpr_tree_unref(b); mpr_tree_unref(c);

    mpr_tree *f = mpr_tree_add(mpr_tree_const(2), mpr_tree_mul(mpr_tree_const(3), mpr_tree_const(4)));
    ok(mpr_tree_op(f) == MPR_OP_CONST && mpr_tree_value(f) == 14.0f, "constants fold: 2 + 3*4 = 14");
    mpr_tree_unref(f);
    mpr_tree *x = mpr_tree_x();
    mpr_tree *e1 = mpr_tree_add(mpr_tree_ref(x), mpr_tree_const(0));
    mpr_tree *e2 = mpr_tree_mul(mpr_tree_const(1), mpr_tree_ref(x));
    mpr_tree *e3 = mpr_tree_max(mpr_tree_ref(x), mpr_tree_ref(x));
    mpr_tree *e4 = mpr_tree_neg(mpr_tree_neg(mpr_tree_ref(x)));
    mpr_tree *e5 = mpr_tree_div(mpr_tree_ref(x), mpr_tree_const(1));
    ok(e1 == x && e2 == x && e3 == x && e4 == x && e5 == x, "x+0, 1*x, max(x,x), -(-x), x/1 are x");
    mpr_tree *e6 = mpr_tree_mul(mpr_tree_ref(x), mpr_tree_const(0));
    ok(mpr_tree_op(e6) == MPR_OP_MUL, "x*0 is not folded (NaN and Inf would change)");
    mpr_tree *e7 = mpr_tree_sub(mpr_tree_ref(x), mpr_tree_ref(x));
    ok(mpr_tree_op(e7) == MPR_OP_SUB, "x-x is not folded (Inf - Inf is NaN)");
    mpr_tree *e8 = mpr_tree_mul(mpr_tree_ref(x), mpr_tree_const(-1));
    ok(mpr_tree_op(e8) == MPR_OP_NEG, "x*-1 becomes neg");
    mpr_tree *s1 = mpr_tree_square(mpr_tree_neg(mpr_tree_ref(x)));
    mpr_tree *s2 = mpr_tree_square(mpr_tree_ref(x));
    ok(s1 == s2, "(-x)^2 is x^2");
    mpr_tree *nanc = mpr_tree_sqrt(mpr_tree_const(-1));
    ok(mpr_tree_op(nanc) == MPR_OP_CONST && isnan(mpr_tree_value(nanc)), "sqrt(-1) folds to NaN");
    for (mpr_tree **p = (mpr_tree *[]){e1, e2, e3, e4, e5, e6, e7, e8, s1, s2, nanc, x, NULL}; *p; p++)
        mpr_tree_unref(*p);

    ok(mpr_tree_add(NULL, mpr_tree_x()) == NULL, "NULL argument gives NULL (and releases the other)");
    ok(mpr_tree_sqrt(NULL) == NULL, "unary with NULL gives NULL");
    ok(mpr_tree_sin(mpr_tree_add(mpr_tree_x(), NULL)) == NULL, "NULL propagates through a nest");
    ok(mpr_tree_unary(MPR_OP_ADD, mpr_tree_x()) == NULL, "unary constructor refuses a binary op");
    ok(mpr_tree_binary(MPR_OP_COPY, mpr_tree_x(), mpr_tree_y()) == NULL, "binary constructor refuses COPY");
    mpr_tree_unref(NULL);
    ok(1, "mpr_tree_unref(NULL) is a no-op");
}

static void deep_chain(void) {
    const int n = 1000000;
    mpr_tree *t = mpr_tree_x();
    for (int i = 0; i < n && t; i++) t = mpr_tree_add(t, mpr_tree_const((float)(i % 7 + 1)));
    ok(t != NULL, "a chain of %d additions builds", n);
    mpr_tape *tape = NULL;
    ok(mpr_tape_compile(t, &tape) == MPR_OK, "it compiles without recursion");
    ok(mpr_tape_clause_count(tape) == (size_t)n, "one clause per addition (%zu)", mpr_tape_clause_count(tape));
    ok(mpr_tape_slot_count(tape) == 4, "a chain needs one slot beyond x, y, z (%zu)", mpr_tape_slot_count(tape));
    double want = 0.5;
    for (int i = 0; i < n; i++) want = (float)(want + (float)(i % 7 + 1));
    ok(mpr_tape_eval(tape, 0.5f, 0, 0) == (float)want, "and evaluates right");
    mpr_tape_free(tape);
    mpr_tree_unref(t);
    ok(1, "and frees without recursion");
}

/* Many live values: t = sum(v_i) + prod(v_i), v_i = x * c_i, compiled as
 * DFS (sum first) keeps every v_i alive until the product. */
static void wide(void) {
    const int n = 70000;
    mpr_tree **v = malloc(n * sizeof *v);
    for (int i = 0; i < n; i++) v[i] = mpr_tree_mul(mpr_tree_x(), mpr_tree_const(1.0f + i * 1e-6f));
    mpr_tree *s = mpr_tree_ref(v[0]), *p = mpr_tree_ref(v[0]);
    for (int i = 1; i < n; i++) s = mpr_tree_add(s, mpr_tree_ref(v[i]));
    for (int i = 1; i < n; i++) p = mpr_tree_max(p, mpr_tree_ref(v[i]));
    mpr_tree *t = mpr_tree_sub(s, p);
    mpr_tape *tape = NULL;
    ok(mpr_tape_compile(t, &tape) == MPR_OK, "a tree with %d live values compiles", n);
    ok(mpr_tape_slot_count(tape) > 65536, "it needs %zu slots (more than a 16-bit encoding holds)",
       mpr_tape_slot_count(tape));
    double sum = 0;
    float x = 0.25f, mx = -INFINITY, fs = 0;
    for (int i = 0; i < n; i++) {
        float vi = x * (1.0f + i * 1e-6f);
        fs = (i == 0) ? vi : fs + vi;
        mx = fmaxf(mx, vi);
    }
    sum = fs - mx;
    ok(mpr_tape_eval(tape, x, 0, 0) == (float)sum, "and evaluates exactly like the float reference");
    mpr_tape_free(tape);
    mpr_tree_unref(t);
    for (int i = 0; i < n; i++) mpr_tree_unref(v[i]);
    free(v);
}

static void *builder(void *arg) {
    (void)arg;
    for (int k = 0; k < 2000; k++) {
        mpr_tree *a = circle((float)(k % 50) * 0.01f);
        mpr_tree *b = mpr_tree_min(a, circle((float)(k % 37) * 0.02f));
        mpr_tree_unref(b);
    }
    return NULL;
}

static void threads(void) {
    pthread_t th[4];
    for (int i = 0; i < 4; i++) pthread_create(&th[i], NULL, builder, NULL);
    for (int i = 0; i < 4; i++) pthread_join(th[i], NULL);
    mpr_tree *a = circle(0.3f), *b = circle(0.3f);
    ok(a == b, "hash-consing still holds after 4 threads built and freed 16000 trees");
    mpr_tree_unref(a); mpr_tree_unref(b);
}

static void tapes(void) {
    mpr_tree *t = mpr_tree_min(circle(0.5f), mpr_tree_max(mpr_tree_sub(mpr_tree_abs(mpr_tree_x()), mpr_tree_const(0.3f)),
                                                           mpr_tree_sub(mpr_tree_abs(mpr_tree_y()), mpr_tree_const(0.8f))));
    mpr_tape *a = NULL, *b = NULL;
    mpr_tape_compile(t, &a);
    mpr_tape_compile(t, &b);
    ok(mpr_tape_clause_count(a) == 11, "min(circle, box) has 11 clauses (%zu)", mpr_tape_clause_count(a));
    ok(mpr_tape_slot_count(a) == 6, "greedy allocation needs 3 slots beyond x,y,z (%zu)", mpr_tape_slot_count(a));
    int same = 1;
    for (float x = -1; x <= 1; x += 0.125f)
        for (float y = -1; y <= 1; y += 0.125f)
            same &= mpr_tape_eval(a, x, y, 0) == mpr_tape_eval(b, x, y, 0);
    ok(same, "two compilations of one tree evaluate identically");
    mpr_tape *k = NULL;
    mpr_tree *c = mpr_tree_const(3.5f);
    ok(mpr_tape_compile(c, &k) == MPR_OK && mpr_tape_clause_count(k) == 0 &&
       mpr_tape_eval(k, 1, 2, 3) == 3.5f, "a constant tree compiles to an empty tape");
    mpr_tape_free(k);
    mpr_tree *y = mpr_tree_y();
    ok(mpr_tape_compile(y, &k) == MPR_OK && mpr_tape_eval(k, 1, 2, 3) == 2.0f, "the tree y evaluates to y");
    mpr_tape_free(k);
    mpr_tree_unref(c); mpr_tree_unref(y);

    /* misuse */
    ok(mpr_tape_compile(NULL, &k) == MPR_ERR_INVALID && k == NULL, "compiling NULL is MPR_ERR_INVALID");
    ok(mpr_tape_compile(t, NULL) == MPR_ERR_INVALID, "a NULL out pointer is MPR_ERR_INVALID");
    mpr_tape_free(NULL);
    mpr_tape_free(b);
    ok(isnan(mpr_tape_eval(NULL, 0, 0, 0)), "evaluating NULL gives NaN");
    float d[4];
    ok(mpr_tape_eval_deriv(NULL, 0, 0, 0, d) == MPR_ERR_INVALID, "deriv of NULL is MPR_ERR_INVALID");
    ok(strcmp(mpr_status_name(MPR_ERR_NOMEM), "MPR_ERR_NOMEM") == 0, "status names");
    ok(strcmp(mpr_status_name((mpr_status)999), "MPR_UNKNOWN") == 0, "unknown status name");
    ok(mpr_status_str(MPR_OK)[0] != 0, "status messages");
    mpr_tape_free(a);
    mpr_tree_unref(t);
}

static uint64_t dbits(double d) { uint64_t u; memcpy(&u, &d, 8); return u; }

static void doubles(void) {
    mpr_tree *a = mpr_tree_const_d(0.5), *b = mpr_tree_const(0.5f);
    ok(a == b, "const_d(0.5) and const(0.5f) are one node");
    mpr_tree_unref(b);
    b = mpr_tree_const_d(0.1);
    mpr_tree *c = mpr_tree_const(0.1f);
    ok(b != c && mpr_tree_value_d(b) == 0.1 && mpr_tree_value(b) == 0.1f &&
       mpr_tree_value_d(c) == (double)0.1f, "const_d(0.1) keeps the double; const(0.1f) is the float's double");
    mpr_tree_unref(a); mpr_tree_unref(b); mpr_tree_unref(c);

    /* Folds that agree in both precisions fold... */
    a = mpr_tree_mul(mpr_tree_const_d(0.1), mpr_tree_const_d(3));
    ok(mpr_tree_op(a) == MPR_OP_CONST && dbits(mpr_tree_value_d(a)) == dbits(0.1 * 3) &&
       mpr_tree_value(a) == (float)(0.1 * 3), "0.1 * 3 folds to the double product");
    mpr_tree_unref(a);
    /* ... those that differ stay, and each precision evaluates them. */
    a = mpr_tree_sub(mpr_tree_add(mpr_tree_const_d(1e8), mpr_tree_const_d(1)), mpr_tree_const_d(1e8));
    ok(mpr_tree_op(a) == MPR_OP_SUB && mpr_tree_op(mpr_tree_lhs(a)) == MPR_OP_CONST &&
       mpr_tree_value_d(mpr_tree_lhs(a)) == 100000001.0,
       "(1e8 + 1) - 1e8 keeps the subtraction (0 in float, 1 in double); 1e8 + 1 folds");
    mpr_tape *t = NULL;
    ok(mpr_tape_compile(a, &t) == MPR_OK && mpr_tape_clause_count(t) == 1 && mpr_tape_eval(t, 0, 0, 0) == 0.0f,
       "its tape is one clause of two constants: 0 in f32");
    mpr_interval one = {0, 0}, r = mpr_tape_eval_interval(t, one, one, one);
    ok(r.lower <= 0 && r.upper >= 0 && r.upper - r.lower < 1e-30f, "... and its f32 interval holds 0 (%g, %g)",
       r.lower, r.upper);
    float xs[3] = {0, 1, 2}, out[3] = {1, 1, 1};
    ok(mpr_tape_eval_batch(t, 3, xs, xs, xs, out) == MPR_OK && out[0] == 0 && out[1] == 0 && out[2] == 0,
       "the batch evaluator runs a clause of two constants");
    mpr_tape_free(t);
    mpr_tree_unref(a);
    a = mpr_tree_sqrt(mpr_tree_const_d(2));
    ok(mpr_tree_op(a) == MPR_OP_CONST && mpr_tree_value_d(a) == sqrt(2.0), "sqrt 2 folds (correctly rounded in both)");
    mpr_tree_unref(a);
    /* Identities judge the double: x * (1 + 1e-10) is not x. */
    mpr_tree *x = mpr_tree_x();
    a = mpr_tree_mul(mpr_tree_ref(x), mpr_tree_const_d(1.0 + 1e-10));
    b = mpr_tree_add(mpr_tree_ref(x), mpr_tree_const_d(1e-50));
    ok(mpr_tree_op(a) == MPR_OP_MUL && mpr_tree_op(b) == MPR_OP_ADD,
       "x * (1 + 1e-10) and x + 1e-50 are not folded (their floats are 1 and 0)");
    mpr_tree_unref(a); mpr_tree_unref(b);

    /* The new ops fold and simplify. */
    a = mpr_tree_compare(mpr_tree_const(1), mpr_tree_const(2));
    b = mpr_tree_floor(mpr_tree_const_d(-2.5));
    c = mpr_tree_nth_root(mpr_tree_const(-8), mpr_tree_const(3));
    ok(mpr_tree_value(a) == -1 && mpr_tree_value(b) == -3 && mpr_tree_op(c) == MPR_OP_CONST &&
       fabs(mpr_tree_value_d(c) + 2) < 1e-15, "compare(1, 2) = -1, floor -2.5 = -3, nth-root(-8, 3) = -2 fold");
    mpr_tree_unref(a); mpr_tree_unref(b); mpr_tree_unref(c);
    mpr_tree *y = mpr_tree_y();
    a = mpr_tree_and(mpr_tree_const(0), mpr_tree_ref(y));
    b = mpr_tree_and(mpr_tree_const(2), mpr_tree_ref(y));
    c = mpr_tree_or(mpr_tree_const(0), mpr_tree_ref(y));
    mpr_tree *d = mpr_tree_or(mpr_tree_const(NAN), mpr_tree_ref(y));
    mpr_tree *e = mpr_tree_nanfill(mpr_tree_const(NAN), mpr_tree_ref(y));
    mpr_tree *f = mpr_tree_nanfill(mpr_tree_const(3), mpr_tree_ref(y));
    mpr_tree *g = mpr_tree_and(mpr_tree_ref(x), mpr_tree_ref(x));
    mpr_tree *h = mpr_tree_and(mpr_tree_const_d(1e-50), mpr_tree_ref(y));
    ok(mpr_tree_op(a) == MPR_OP_CONST && mpr_tree_value(a) == 0 && b == y && c == y &&
       mpr_tree_op(d) == MPR_OP_CONST && isnan(mpr_tree_value(d)) && e == y && mpr_tree_value(f) == 3 && g == x,
       "and/or/nanfill with a constant first operand, and of (a, a), simplify");
    ok(mpr_tree_op(h) == MPR_OP_AND, "and(1e-50, y) stays: the constant is 0 in float only");
    for (mpr_tree **p = (mpr_tree *[]){a, b, c, d, e, f, g, h, x, y, NULL}; *p; p++) mpr_tree_unref(*p);
}

static void variables(void) {
    mpr_tree *a = mpr_tree_var(), *b = mpr_tree_var(), *n = mpr_tree_var_named("speed", 2.5);
    ok(a && b && n && a != b && mpr_tree_op(a) == MPR_OP_VAR && mpr_tree_var_id(a) != 0 &&
       mpr_tree_var_id(b) > mpr_tree_var_id(a) && mpr_tree_var_id(n) > mpr_tree_var_id(b),
       "mpr_tree_var: a new variable each call, ids increasing");
    ok(!mpr_tree_var_name(a) && mpr_tree_value_d(a) == 0 && strcmp(mpr_tree_var_name(n), "speed") == 0 &&
       mpr_tree_value_d(n) == 2.5 && mpr_tree_value(n) == 2.5f && mpr_tree_var_id(NULL) == 0,
       "names and default values");
    mpr_tree *n2 = mpr_tree_var_named("speed", 2.5);
    ok(n2 != n, "two variables of the same name and value are distinct");
    mpr_tree *x = mpr_tree_x();
    mpr_tree *s = mpr_tree_add(mpr_tree_ref(a), mpr_tree_const(1)), *s2 = mpr_tree_add(mpr_tree_ref(a), mpr_tree_const(1));
    ok(s == s2 && mpr_tree_op(s) == MPR_OP_ADD, "expressions over one variable are hash-consed, never folded");
    mpr_tree *z = mpr_tree_mul(mpr_tree_ref(a), mpr_tree_const(0));
    ok(mpr_tree_op(z) == MPR_OP_MUL, "v * 0 is kept");
    mpr_tree_unref(s2); mpr_tree_unref(z); mpr_tree_unref(n2);

    /* f = (x - a)^2 + b * y + speed: the tape numbers a, b, speed 0, 1, 2. */
    mpr_tree *f = mpr_tree_add(mpr_tree_add(mpr_tree_square(mpr_tree_sub(mpr_tree_ref(x), mpr_tree_ref(n))),
                                            mpr_tree_mul(mpr_tree_ref(b), mpr_tree_y())),
                               mpr_tree_ref(a));
    mpr_tape *t = NULL;
    ok(mpr_tape_compile(f, &t) == MPR_OK && mpr_tape_var_count(t) == 3, "a tape of three variables (%zu)",
       mpr_tape_var_count(t));
    size_t ia = 9, ib = 9, in = 9, bad = 9;
    mpr_tree *other = mpr_tree_var();
    ok(mpr_tape_var_find(t, a, &ia) == MPR_OK && mpr_tape_var_find(t, b, &ib) == MPR_OK &&
       mpr_tape_var_find(t, n, &in) == MPR_OK && ia == 0 && ib == 1 && in == 2 &&
       mpr_tape_var_id(t, 1) == mpr_tree_var_id(b) && mpr_tape_var_id(t, 3) == 0,
       "variables are numbered by id");
    ok(mpr_tape_var_find(t, other, &bad) == MPR_ERR_INVALID && bad == 0 &&
       mpr_tape_var_find(t, x, &bad) == MPR_ERR_INVALID, "a variable not in the tape, and x, are not found");
    ok(mpr_tape_var_value(t, 0) == 0 && mpr_tape_var_value(t, 2) == 2.5 && isnan(mpr_tape_var_value(t, 3)),
       "values start at the defaults");
    ok(mpr_tape_eval(t, 1, 2, 0) == (1 - 2.5f) * (1 - 2.5f), "evaluation uses the defaults");
    double vals[3] = {0.5, -1, 1.0 / 3.0};
    mpr_tape *u = NULL, *w = NULL;
    ok(mpr_tape_bind(t, vals, 3, &u) == MPR_OK && u != t && mpr_tape_var_value(u, 2) == 1.0 / 3.0 &&
       mpr_tape_var_value(t, 2) == 2.5 && mpr_tape_clause_count(u) == mpr_tape_clause_count(t),
       "mpr_tape_bind: a new tape with the new values; the old one is unchanged");
    float want = (1 - (float)(1.0 / 3.0)) * (1 - (float)(1.0 / 3.0)) + -1.0f * 2 + 0.5f;
    ok(mpr_tape_eval(u, 1, 2, 0) == want && mpr_tape_eval(t, 1, 2, 0) == (1 - 2.5f) * (1 - 2.5f),
       "each evaluates with its own values (%g)", mpr_tape_eval(u, 1, 2, 0));
    float d[4];
    ok(mpr_tape_eval_deriv(u, 1, 2, 0, d) == MPR_OK && d[0] == want && d[1] == 2 * (1 - (float)(1.0 / 3.0)) &&
       d[2] == -1 && d[3] == 0, "derivatives treat variables as constants");
    mpr_interval X = {0, 1}, Y = {2, 2}, Z = {0, 0}, r = mpr_tape_eval_interval(u, X, Y, Z);
    ok(r.lower <= -1.5f && r.lower > -1.5001f && r.upper >= -1.0555556f && r.upper < -1.0555f,
       "intervals treat variables as points (%.9g, %.9g)", r.lower, r.upper);
    mpr_tape *sh = NULL;
    ok(mpr_tape_shorten(u, X, Y, Z, NULL, &sh) == MPR_OK && mpr_tape_var_count(sh) == 3 &&
       mpr_tape_eval(sh, 0.5f, 2, 0) == mpr_tape_eval(u, 0.5f, 2, 0), "shortened tapes keep the values");
    mpr_tape_free(sh);
    ok(mpr_tape_bind(u, vals, 3, &w) == MPR_OK && mpr_tape_eval(w, 1, 2, 0) == want, "a bound tape binds again");
    mpr_tape *k = (mpr_tape *)1;
    ok(mpr_tape_bind(t, vals, 2, &k) == MPR_ERR_INVALID && !k && mpr_tape_bind(t, NULL, 3, &k) == MPR_ERR_INVALID &&
       mpr_tape_bind(NULL, vals, 3, &k) == MPR_ERR_INVALID, "binding refuses a wrong count, NULL values, NULL tape");
    mpr_tape_free(t);             /* the bindings outlive the tape */
    ok(mpr_tape_eval(u, 1, 2, 0) == want && mpr_tape_eval(w, 1, 2, 0) == want, "bindings outlive the tape");
    mpr_tape_free(u); mpr_tape_free(w);
    mpr_tree_unref(f);

    /* A tree that is a variable: the tape's result is its value. */
    ok(mpr_tape_compile(n, &t) == MPR_OK && mpr_tape_clause_count(t) == 0 && mpr_tape_eval(t, 0, 0, 0) == 2.5f,
       "a variable alone compiles to an empty tape of its value");
    double v7 = 7;
    ok(mpr_tape_bind(t, &v7, 1, &u) == MPR_OK && mpr_tape_eval(u, 0, 0, 0) == 7, "... which binding changes");
    mpr_tape_free(t); mpr_tape_free(u);
    /* No variables: binding nothing is a copy. */
    ok(mpr_tape_compile(x, &t) == MPR_OK && mpr_tape_var_count(t) == 0 && mpr_tape_bind(t, NULL, 0, &u) == MPR_OK &&
       mpr_tape_eval(u, 3, 0, 0) == 3, "a tape without variables binds with n = 0");
    mpr_tape_free(t); mpr_tape_free(u);
    for (mpr_tree **p = (mpr_tree *[]){a, b, n, s, x, other, NULL}; *p; p++) mpr_tree_unref(*p);
}

int main(void) {
    tap_plan(0);
    consing();
    doubles();
    variables();
    tapes();
    deep_chain();
    wide();
    threads();
    return tap_done();
}
