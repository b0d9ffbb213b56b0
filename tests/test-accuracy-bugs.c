/*
 * test-accuracy-bugs - focused reproductions of library bugs found by the
 * accuracy tests (tests/test-accuracy, bench/accuracy/soundness), kept as
 * regression tests. Each case names the rule, the box and the value the
 * interval missed.
 *
 * 1. pow with a base interval whose lower bound is -0 (found by
 *    bench/accuracy/acc-ref.h on (pow (* (mod y y) (/ x y)) ...), where
 *    mod(y, y) gives [b.lo, 0] and the product's lower corner is -0).
 *    mpr__iv_pow sees a.lo = -0, takes "a.lo < 0" as false and bounds the
 *    result by the corners; the corner pow(-0, -1) is -Inf (odd negative
 *    exponent), which becomes the (clamped) lower bound, and the +Inf at
 *    base +0 -- and every large value of pow near base 0 -- is lost:
 *        pow([-0, 1], [-1, 0.5]) = [0, 1],  but pow(0.001, -1) = 1000
 *    and pow(+0, -1) = +Inf lie in the box. Same in the double rules.
 *    ([+0, 1] gave the correct [0, inf].) Fixed in 1a945de (a base
 *    touching 0 with a negative exponent is unknown).
 */
#include "mpr.h"
#include "math/mpr-math.h"
#include "tap.h"

#include <math.h>

static int contains(mpr_interval r, float v) { return r.lower <= v && v <= r.upper; }

static void pow_negative_zero(void) {
    mpr_tree *t = mpr_tree_pow(mpr_tree_x(), mpr_tree_y());
    mpr_tape *tape = NULL;
    mpr_tape_compile(t, &tape);
    mpr_tree_unref(t);
    mpr_interval x = {-0.0f, 1.0f}, y = {-1.0f, 0.5f}, z = {0, 0};
    mpr_interval r = mpr_tape_eval_interval(tape, x, y, z);
    float v1 = mpr_tape_eval(tape, 0.001f, -1.0f, 0), v2 = mpr_tape_eval(tape, 0.0f, -1.0f, 0);
    ok(contains(r, v1) && contains(r, v2),
       "pow([-0, 1], [-1, 0.5]) = [%g, %g] contains pow(0.001, -1) = %g and pow(+0, -1) = %g", r.lower,
       r.upper, v1, v2);
    mpr_interval x0 = {0.0f, 1.0f};
    r = mpr_tape_eval_interval(tape, x0, y, z);
    ok(contains(r, v1) && contains(r, v2), "pow([+0, 1], [-1, 0.5]) = [%g, %g] (the same box spelled with +0)",
       r.lower, r.upper);
    mpr_tape_free(tape);
#ifdef MPR__HAVE_F64_RULES
    mpr__ivd d = mpr__d_iv_pow(mpr__d_iv_make(-0.0, 1.0), mpr__d_iv_make(-1.0, 0.5), 1);
    ok(d.lo <= 1000.0 && d.hi == INFINITY, "double rule: pow([-0, 1], [-1, 0.5]) = [%g, %g] contains 1000 and inf",
       d.lo, d.hi);
#else
    tap_skip(1, "no double rules");
#endif
}

int main(void) {
    tap_plan(0);
    pow_negative_zero();
    return tap_done();
}
