/*
 * test-tree - trees and tapes: hash-consing, folding and identities, NULL
 * propagation, deep chains without recursion, concurrent construction,
 * deterministic tapes, greedy slot allocation, wide slot counts, misuse.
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

int main(void) {
    tap_plan(0);
    consing();
    tapes();
    deep_chain();
    wide();
    threads();
    return tap_done();
}
