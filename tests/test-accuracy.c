/*
 * test-accuracy - soundness of interval evaluation against an exact
 * reference: random expressions (every op, depth up to 8, constants
 * including 0, +-tiny, +-huge, Inf and NaN) over random boxes (degenerate,
 * huge, tiny, infinite, straddling 0 and the domain edges); at every node
 * of every expression the interval of mpr_tape_eval_interval must contain
 * the range computed with MPFR/MPFI at 128 bits, and must be [-inf, +inf]
 * wherever the op may be NaN in the box. See bench/accuracy/acc-ref.h for
 * the reference and its rules; bench/accuracy/soundness runs the same
 * check 100 times longer.
 *
 * Also: the op rules of mpr-math.h walked over the same DAG give the
 * public API's intervals bit for bit; the double rules (f64 mode) are
 * sound too; the FAST rules' violation rate is reported (not asserted:
 * FAST is documented as unsound).
 */
#include "acc-ref.h"
#include "tap.h"

int main(int argc, char **argv) {
    long want = argc > 1 ? atol(argv[1]) : 100000;
    tap_plan(0);
    acc_stats st;
    memset(&st, 0, sizeof st);
    st.report = 5;
    acc_run(0x5eed0facc0ffeeULL, want, 8, 1, &st);
    ok(st.boxes >= want && st.trees > want / 20, "%ld random trees x boxes checked (%ld trees, %ld node checks)",
       st.boxes, st.trees, st.node_checks);
    ok(st.self_bad == 0, "reference self-check: %ld MPFR point evaluations lie in the reference (%ld outside)",
       st.self_points, st.self_bad);
    ok(st.api_bad == 0, "sound mode: %ld node checks, %ld violations (%ld at the root)", st.node_checks,
       st.api_bad, st.api_out_bad);
    ok(st.api_mismatch == 0, "mpr_tape_eval_interval = the sound rules of mpr-math.h bit for bit (%ld differ)",
       st.api_mismatch);
    /* Not vacuous: most intervals are informative. */
    ok(st.lib_full < st.node_checks / 2 && st.ref_full <= st.lib_full,
       "unknown intervals: library %.1f%%, reference %.1f%% of node checks",
       100.0 * st.lib_full / st.node_checks, 100.0 * st.ref_full / st.node_checks);
    if (st.have_f64)
        ok(st.f64_bad == 0, "f64 rules (double, sound): %ld violations (%ld at the root)", st.f64_bad, st.f64_out_bad);
    else
        tap_skip(1, "no double rules in mpr-math.h");
    /* An op of the table without an exact reference is not checked here:
     * it shows as a SKIP, not as a failure (its interval rules are still
     * checked against the double rules by test-interval). */
    if (st.no_ref_trees) {
        char missing[512], why[600];
        snprintf(why, sizeof why, "no exact reference (bench/accuracy/acc-ref.h) for: %s; %ld random trees skipped",
                 acc_missing_ops(&st, missing, sizeof missing), st.no_ref_trees);
        tap_skip(1, why);
    }
    diag("FAST rules: %ld of %ld node checks miss the exact range (%.3g%%; %ld where the op may be NaN; "
         "%ld a wrong sign decision), %ld of %ld roots", st.fast_bad, st.node_checks,
         100.0 * st.fast_bad / st.node_checks, st.fast_nan_bad, st.fast_flip, st.fast_out_bad, st.boxes);
    return tap_done();
}
