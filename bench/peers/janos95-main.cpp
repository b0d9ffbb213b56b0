/*
 * janos95-main.cpp - our timing driver for Janos95/prospero_vm (vm.cpp).
 *
 * build-janos95 compiles this file once per image size against a copy of
 * the peer's vm.cpp in which `IMAGE_SIZE` (a constexpr there) is set to
 * PEER_IMAGE_SIZE; the peer's own main() is renamed away. Nothing of the
 * peer is in this file: it calls the peer's load_instructions(),
 * evaluate_recursive() and write_image().
 *
 *   janos95-N MODEL.vm REPEAT [OUT.pgm]
 *
 * Threads: OMP_NUM_THREADS. One warm-up frame, then REPEAT timed frames,
 * each the wall clock around one evaluate_recursive() call (the peer's
 * own timed region: per-thread scratch and the image are allocated once,
 * outside). Prints "... R runs, min A ms, median B ms, max C ms", the line
 * format of mpr-render --repeat. With -DPEER_STATS the peer was built
 * with counters (see build-janos95) and they are printed too.
 */
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <vector>

#ifdef PEER_STATS
/* Counters, by tile size (a power of two up to 4096): calls, instructions,
 * and instructions other than const / var-x / var-y (the clauses that a
 * libmpr tape would hold: it keeps constants in a table). */
static std::atomic<long long> peer_iv_calls[13], peer_iv_len[13], peer_iv_ops[13], peer_leaf_calls,
    peer_leaf_len, peer_leaf_ops;
static int peer_log2(int s) { int l = 0; while ((1 << l) < s) l++; return l; }
#define PEER_OPS(prog)                                                                \
    [](const auto &p_) {                                                              \
        long long n_ = 0;                                                             \
        for (const auto &i_ : p_)                                                     \
            n_ += i_.op != decltype(i_.op)::Const && i_.op != decltype(i_.op)::VarX && \
                  i_.op != decltype(i_.op)::VarY;                                     \
        return n_;                                                                    \
    }(prog)
#define PEER_COUNT_IV(size, prog)                                                     \
    (peer_iv_calls[peer_log2(size)]++, peer_iv_len[peer_log2(size)] += (long long)(prog).size(), \
     peer_iv_ops[peer_log2(size)] += PEER_OPS(prog))
#define PEER_COUNT_LEAF(prog) \
    (peer_leaf_calls++, peer_leaf_len += (long long)(prog).size(), peer_leaf_ops += PEER_OPS(prog))
#else
#define PEER_COUNT_IV(size, prog) ((void)0)
#define PEER_COUNT_LEAF(prog) ((void)0)
#endif

#define main janos95_original_main
#include "vm-patched.cpp"
#undef main

int main(int argc, char **argv) {
    if (argc < 3) {
        std::fprintf(stderr, "usage: %s MODEL.vm REPEAT [OUT.pgm]\n", argv[0]);
        return 2;
    }
    int repeat = std::atoi(argv[2]);
    if (repeat < 1) repeat = 1;
    std::vector<Instruction> instructions;
    load_instructions(argv[1], instructions);
    if (instructions.empty()) {
        std::fprintf(stderr, "%s: no instructions in %s\n", argv[0], argv[1]);
        return 1;
    }
    int nthreads = 0;
#pragma omp parallel
    {
        thread_batch_vars.resize(instructions.size());
        thread_interval4_vars.resize(instructions.size());
        thread_remap4.resize(instructions.size());
#pragma omp atomic
        nthreads++;
    }
    std::vector<float> image(IMAGE_SIZE * IMAGE_SIZE, 0.0f);
    evaluate_recursive(instructions, image); /* warm-up */
#ifdef PEER_STATS
    for (int l = 0; l < 13; l++) peer_iv_calls[l] = peer_iv_len[l] = peer_iv_ops[l] = 0;
    peer_leaf_calls = peer_leaf_len = peer_leaf_ops = 0;
#endif
    std::vector<double> ms;
    for (int r = 0; r < repeat; r++) {
        auto t0 = std::chrono::steady_clock::now();
        evaluate_recursive(instructions, image);
        auto t1 = std::chrono::steady_clock::now();
        ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
    }
    std::sort(ms.begin(), ms.end());
    std::printf("janos95 %s 2d %dx%d: %d runs, min %.3f ms, median %.3f ms, max %.3f ms (%d threads)\n",
                argv[1], IMAGE_SIZE, IMAGE_SIZE, repeat, ms[0], ms[ms.size() / 2], ms.back(), nthreads);
#ifdef PEER_STATS
    double px = (double)IMAGE_SIZE * IMAGE_SIZE * repeat, tot = 0, totops = 0;
    std::printf("stats: %zu instructions in the full program (%lld not const/var), per frame:\n",
                instructions.size(), (long long)PEER_OPS(instructions));
    for (int l = 12; l >= 0; l--) {
        long long n = peer_iv_calls[l];
        if (!n) continue;
        /* one call evaluates its program on the 4 child boxes */
        tot += 4.0 * peer_iv_len[l];
        totops += 4.0 * peer_iv_ops[l];
        std::printf("  tiles of %4d: %7.1f interval calls on 4 boxes of %4d, mean program %7.1f (%7.1f ops), "
                    "%.2f (%.2f) clause-boxes per pixel\n", 1 << l, (double)n / repeat, (1 << l) / 2,
                    (double)peer_iv_len[l] / n, (double)peer_iv_ops[l] / n, 4.0 * peer_iv_len[l] / px,
                    4.0 * peer_iv_ops[l] / px);
    }
    const double lanes = TARGET_TILE_SIZE * TARGET_TILE_SIZE;
    double leaf = lanes * peer_leaf_len, leafops = lanes * peer_leaf_ops;
    double nl = peer_leaf_calls ? (double)peer_leaf_calls : 1.0;
    std::printf("  leaves %dx%d: %.1f batches, mean program %.1f (%.1f ops), %.2f (%.2f) clause-pixels per pixel\n",
                TARGET_TILE_SIZE, TARGET_TILE_SIZE, (double)peer_leaf_calls / repeat, peer_leaf_len / nl,
                peer_leaf_ops / nl, leaf / px, leafops / px);
    std::printf("  total clauses per pixel: %.2f (interval %.2f + leaf %.2f); ops only %.2f (%.2f + %.2f)\n",
                (tot + leaf) / px, tot / px, leaf / px, (totops + leafops) / px, totops / px, leafops / px);
#endif
    if (argc > 3) write_image(image, argv[3]);
    return 0;
}
