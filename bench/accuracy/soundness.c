/*
 * soundness - the long run of tests/test-accuracy: N (tree, box) pairs
 * (default 10^6, i.e. about 10^7 node checks) checked against the
 * MPFR/MPFI reference (bench/accuracy/acc-ref.h). Prints a summary; exit
 * status 1 if sound mode (API or double rules) or the reference
 * self-check failed.
 *
 *   nice -n 15 bench/accuracy/soundness [N [SEED]]
 */
#include "acc-ref.h"

#include <time.h>

int main(int argc, char **argv) {
    long want = argc > 1 ? atol(argv[1]) : 1000000;
    uint64_t seed = argc > 2 ? strtoull(argv[2], NULL, 0) : 0x0ddba11cafeULL;
    acc_stats st;
    memset(&st, 0, sizeof st);
    st.report = 20;
    clock_t t0 = clock();
    acc_run(seed, want, 8, 1, &st);
    double secs = (double)(clock() - t0) / CLOCKS_PER_SEC;
    printf("soundness: seed %#llx, %ld trees, %ld (tree, box) pairs, %ld node checks, %.0f s CPU\n",
           (unsigned long long)seed, st.trees, st.boxes, st.node_checks, secs);
    printf("reference self-check: %ld points, %ld outside\n", st.self_points, st.self_bad);
    if (st.no_ref_trees) {
        char missing[512];
        printf("not checked: %ld trees with ops the exact reference lacks (%s)\n", st.no_ref_trees,
               acc_missing_ops(&st, missing, sizeof missing));
    }
    printf("unknown [-inf, inf]: reference %.2f%%, library %.2f%% of node checks\n",
           100.0 * st.ref_full / st.node_checks, 100.0 * st.lib_full / st.node_checks);
    printf("sound f32 (mpr_tape_eval_interval): %ld violations (%ld at roots); API vs rules mismatches %ld\n",
           st.api_bad, st.api_out_bad, st.api_mismatch);
    if (st.have_f64)
        printf("sound f64 rules: %ld violations (%ld at roots)\n", st.f64_bad, st.f64_out_bad);
    printf("fast f32 rules: %ld violations = %.4f%% of node checks (%ld where the op may be NaN); "
           "%ld roots = %.4f%% of pairs\n", st.fast_bad, 100.0 * st.fast_bad / st.node_checks,
           st.fast_nan_bad, st.fast_out_bad, 100.0 * st.fast_out_bad / st.boxes);
    printf("fast f32 wrong sign decisions (hi < 0 or lo >= 0 not implied by the exact range): %ld nodes = "
           "%.4f%%, %ld roots = %.4f%%\n", st.fast_flip, 100.0 * st.fast_flip / st.node_checks,
           st.fast_flip_out, 100.0 * st.fast_flip_out / st.boxes);
    return (st.api_bad || st.api_mismatch || st.self_bad || st.f64_bad) ? 1 : 0;
}
