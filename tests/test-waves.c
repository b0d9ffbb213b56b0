/*
 * test-waves - the host-side passes of the GPU pipeline, on the CPU
 * (libmpr/core/waves.c, rebalance.c):
 *
 *  - rebalancing keeps every point value bit for bit (zeros of either sign
 *    count as equal, NaN equals NaN) and every interval, on random
 *    expressions and the shared models, and makes no chain deeper; the
 *    CPU backend's images of the rebalanced tape equal the original's;
 *  - a wave schedule, simulated here as the GPU runs it (one snapshot of the
 *    wave slots per wave: entries of a wave run in any order, a barrier
 *    ends each wave), gives the tape's interval value and min/max choices,
 *    writes no slot that another entry of its wave reads, runs every
 *    clause once, and its backward pass marks exactly the clauses that a
 *    serial backward walk keeps.
 *
 * Linked statically (internal functions).
 */
#include "mpr.h"
#include "core/eval.h"
#include "core/tape.h"
#include "core/waves.h"
#include "tap.h"
#include "randexpr.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int same_float(float a, float b) {
    if (a != a) return b != b;
    return a == b;      /* -0 == +0 */
}

/* Compares point values and intervals of two tapes; returns mismatches. */
static int compare_tapes(const mpr_tape *a, const mpr_tape *b, rx_rng *r, int npts) {
    int bad = 0;
    for (int k = 0; k < npts; k++) {
        float x = (float)(rx_unit(r) * 4 - 2), y = (float)(rx_unit(r) * 4 - 2), z = (float)(rx_unit(r) * 4 - 2);
        float fa = mpr_tape_eval(a, x, y, z), fb = mpr_tape_eval(b, x, y, z);
        if (!same_float(fa, fb)) {
            if (bad < 3) diag("  point (%g, %g, %g): %a vs %a", x, y, z, fa, fb);
            bad++;
        }
        mpr_interval box[3];
        rx_box(r, box);
        mpr_interval ia = mpr_tape_eval_interval(a, box[0], box[1], box[2]);
        mpr_interval ib = mpr_tape_eval_interval(b, box[0], box[1], box[2]);
        if (!same_float(ia.lower, ib.lower) || !same_float(ia.upper, ib.upper)) {
            if (bad < 3) diag("  interval: [%a, %a] vs [%a, %a]", ia.lower, ia.upper, ib.lower, ib.upper);
            bad++;
        }
    }
    return bad;
}

/* Reference liveness: a serial backward walk over the root tape with the
 * choices of one interval evaluation (as shorten.c walks). live[i] = 1 if
 * clause i feeds the result. */
static void serial_live(const mpr__tape *t, const uint8_t *choices, uint8_t *live) {
    uint8_t *slot_live = calloc(t->n_slots + 1, 1);
    memset(live, 0, t->n_clauses);
    if (!t->out_is_const) slot_live[t->out] = 1;
    for (uint32_t i = t->n_clauses; i-- > 0;) {
        const mpr__clause *c = &t->clauses[i];
        if (!slot_live[c->out]) continue;
        slot_live[c->out] = 0;
        live[i] = 1;
        int ch = mpr__op_is_choice(c->op) ? choices[i] : 0;
        int ar = mpr_op_arity(c->op);
        if (ch != MPR__CHOICE_B && !(c->flags & MPR__ARG_A_CONST)) slot_live[c->a] = 1;
        if (ar == 2 && ch != MPR__CHOICE_A && !(c->flags & MPR__ARG_B_CONST)) slot_live[c->b] = 1;
    }
    free(slot_live);
}

static mpr__iv wref(uint32_t r, const mpr__iv *val, const mpr__iv *box, const mpr__tape *t) {
    if (r < 3) return box[r];
    if (r & MPR__REF_CONST) {
        float c = t->consts[r & ~MPR__REF_CONST];
        return mpr__iv_norm(mpr__iv_make(c, c));
    }
    return val[r - 3];
}

/* Simulates schedule w of tape t over a box; returns the number of
 * failures found (and diag lines for the first few). */
static int check_schedule(const mpr__tape *t, const mpr__waves *w, const mpr__iv *box) {
    int bad = 0;
    const uint32_t n = t->n_clauses, T = w->threads;
    mpr__iv *val = calloc(w->n_wslots + 1, sizeof *val), *snap = calloc(w->n_wslots + 1, sizeof *snap);
    uint8_t *ch = calloc(n + 1, 1), *ref_ch = calloc(n + 1, 1), *seen = calloc(n + 1, 1);
    uint8_t *live = calloc(n + 1, 1), *ref_live = calloc(n + 1, 1);
    int32_t *wrote = malloc((w->n_wslots + 1) * sizeof *wrote), *read = malloc((w->n_wslots + 1) * sizeof *read);
    mpr__iv *slots = calloc(t->n_slots + 1, sizeof *slots);
    for (uint32_t q = 0; q < w->n_wslots; q++) wrote[q] = read[q] = -1;
    /* Forward, wave by wave. */
    uint32_t s = 0;
    int wave = 0;
    while (s < w->n_steps) {
        uint32_t e = s;
        while (!w->barrier[e]) e++;          /* steps s..e form one wave */
        memcpy(snap, val, w->n_wslots * sizeof *val);
        for (uint32_t st = s; st <= e; st++)
            for (uint32_t th = 0; th < T; th++) {
                const uint32_t *f = w->fwd + ((size_t)st * T + th) * 4;
                if (f[3] == MPR__REF_NONE) continue;
                if (f[3] >= n || seen[f[3]]++) { bad++; continue; }
                const uint32_t op = f[0] & 0xffu, out = f[0] >> 16;
                const uint32_t refs[2] = {f[1], f[2]};
                for (int k = 0; k < 2; k++)
                    if (refs[k] != MPR__REF_NONE && MPR__REF_IS_CLAUSE(refs[k])) read[refs[k] - 3] = wave;
                if (wrote[out] == wave) { bad++; if (bad < 4) diag("  slot %u written twice in wave %d", out, wave); }
                wrote[out] = wave;
                mpr__iv a = wref(f[1], snap, box, t);
                mpr__iv b = f[2] == MPR__REF_NONE ? mpr__iv_make(0, 0) : wref(f[2], snap, box, t);
                int c = 0;
                val[out] = mpr__iv_op((int)op, a, b, 1, &c);
                ch[f[3]] = (uint8_t)c;
            }
        /* No slot both read and written in this wave. */
        for (uint32_t q = 0; q < w->n_wslots; q++)
            if (wrote[q] == wave && read[q] == wave) {
                bad++;
                if (bad < 4) diag("  wave %d reads and writes slot %u", wave, q);
            }
        s = e + 1;
        wave++;
    }
    for (uint32_t i = 0; i < n; i++)
        if (!seen[i]) { bad++; if (bad < 4) diag("  clause %u never scheduled", i); }
    /* The tape's own evaluation. */
    mpr__iv want = mpr__eval_interval(t, slots, box[0], box[1], box[2], ref_ch, 1);
    mpr__iv got = wref(w->result_w, val, box, t);
    if (!same_float(want.lo, got.lo) || !same_float(want.hi, got.hi)) {
        bad++;
        diag("  result [%a, %a], want [%a, %a]", got.lo, got.hi, want.lo, want.hi);
    }
    for (uint32_t i = 0; i < n; i++)
        if (mpr__op_is_choice(t->clauses[i].op) && ch[i] != ref_ch[i]) {
            bad++;
            if (bad < 4) diag("  clause %u: choice %d, want %d", i, ch[i], ref_ch[i]);
        }
    /* Backward, steps in reverse, as the device does, with live bits by
     * wave: no word may hold bits of the wave being run and of a wave it
     * marks. */
    {
        uint8_t *bit = calloc(w->n_livebits + 32, 1);
        uint32_t *pos = malloc((n + 1) * sizeof *pos), *bwave = malloc((w->n_livebits / 32 + 1) * sizeof *bwave);
        for (uint32_t k = 0; k <= w->n_livebits / 32; k++) bwave[k] = MPR__REF_NONE;
        uint32_t stw = 0;
        for (uint32_t st = 0; st < w->n_steps; st++) {
            for (uint32_t th = 0; th < T; th++) {
                const uint32_t *b = w->bwd + ((size_t)st * T + th) * 4;
                if (b[0] == MPR__REF_NONE) continue;
                pos[b[0]] = b[1];
                if (b[1] >= w->n_livebits) { bad++; continue; }
                if (bwave[b[1] / 32] != MPR__REF_NONE && bwave[b[1] / 32] != stw) {
                    bad++;
                    if (bad < 4) diag("  live word %u holds two waves", b[1] / 32);
                }
                bwave[b[1] / 32] = stw;
            }
            if (w->barrier[st]) stw++;
        }
        if (MPR__REF_IS_CLAUSE(w->result)) bit[pos[w->result - 3]] = 1;
        for (uint32_t st = w->n_steps; st-- > 0;)
            for (uint32_t th = 0; th < T; th++) {
                const uint32_t *b = w->bwd + ((size_t)st * T + th) * 4;
                if (b[0] == MPR__REF_NONE || !bit[b[1]]) continue;
                live[b[0]] = 1;
                const int c = ch[b[0]];
                for (int k = 2; k < 4; k++) {
                    if (b[k] == MPR__REF_NONE || c == (k == 2 ? MPR__CHOICE_B : MPR__CHOICE_A)) continue;
                    if (b[k] >= w->n_livebits || bwave[b[k] / 32] == bwave[b[1] / 32]) {
                        bad++;
                        if (bad < 4) diag("  a mark lands in the marking wave's word");
                        continue;
                    }
                    bit[b[k]] = 1;
                }
            }
        free(bit); free(pos); free(bwave);
    }
    serial_live(t, ref_ch, ref_live);
    for (uint32_t i = 0; i < n; i++)
        if (live[i] != ref_live[i]) {
            bad++;
            if (bad < 6) diag("  clause %u: live %d, want %d", i, live[i], ref_live[i]);
        }
    free(val); free(snap); free(ch); free(ref_ch); free(seen); free(live); free(ref_live);
    free(wrote); free(read); free(slots);
    return bad;
}

static void check_tape_waves(const char *name, const mpr_tape *tape, rx_rng *r, int nbox) {
    const mpr__tape *t = mpr__tape_get(tape);
    static const uint32_t threads[] = {1, 7, 64, 1024};
    for (size_t k = 0; k < sizeof threads / sizeof *threads; k++) {
        mpr__waves w;
        if (!ok(mpr__waves_build(t, threads[k], &w) == MPR_OK, "%s: schedule for %u threads", name,
                threads[k]))
            continue;
        int bad = 0;
        for (int b = 0; b < nbox; b++) {
            mpr_interval box[3];
            rx_box(r, box);
            if (b == 0)
                for (int a = 0; a < 3; a++) { box[a].lower = -1.0f; box[a].upper = 1.0f; }
            mpr__iv iv[3];
            for (int a = 0; a < 3; a++) iv[a] = mpr__iv_make(box[a].lower, box[a].upper);
            bad += check_schedule(t, &w, iv);
        }
        ok(bad == 0, "%s: %u threads: %u steps, %u waves, %u wave slots: values, choices and "
           "liveness as the tape's", name, threads[k], w.n_steps, w.n_waves, w.n_wslots);
        /* Within a wave the entries come by opcode and constant operands
         * (so a warp's threads mostly take one case of the device's
         * switch): the kind never decreases in thread-then-step order. */
        uint32_t unsorted = 0, prev = 0;
        for (uint32_t st = 0; st < w.n_steps; st++) {
            for (uint32_t th = 0; th < w.threads; th++) {
                const uint32_t *f = w.fwd + ((size_t)st * w.threads + th) * 4;
                if (f[3] == MPR__REF_NONE) continue;
                const uint32_t kind = (f[0] & 0xffu) << 2 | ((f[0] >> 8) & 3u);
                if (kind < prev) unsorted++;
                prev = kind;
            }
            if (w.barrier[st]) prev = 0;
        }
        ok(unsorted == 0, "%s: %u threads: each wave's entries sorted by opcode (%u out of order)", name,
           threads[k], unsorted);
        mpr__waves_release(&w);
    }
}

/* CPU renders of two tapes (2D mask, 3D depth and normals) compared. */
static void cmp_renders(const char *name, const mpr_tape *a, const mpr_tape *b, int is3d) {
    mpr_backend *cpu = NULL;
    if (mpr_backend_new("cpu", -1, &cpu) != MPR_OK) { ok(0, "cpu backend"); return; }
    mpr_view v;
    const uint32_t n = is3d ? 96 : 192;
    mpr_view_init(&v, n, n, is3d ? n : 0);
    if (is3d) mpr_view_perspective(&v, 0.3);
    mpr_image ia[2], ib[2];
    long diff = 0, ndiff = 0;
    if (!is3d) {
        mpr_image_alloc(&ia[0], n, n, MPR_PIXEL_GRAY8);
        mpr_image_alloc(&ib[0], n, n, MPR_PIXEL_GRAY8);
        mpr_render_2d(cpu, a, &v, NULL, &ia[0]);
        mpr_render_2d(cpu, b, &v, NULL, &ib[0]);
        diff = memcmp(ia[0].data, ib[0].data, (size_t)n * n) != 0;
        mpr_image_release(&ia[0]); mpr_image_release(&ib[0]);
    } else {
        mpr_image_alloc(&ia[0], n, n, MPR_PIXEL_GRAY16);
        mpr_image_alloc(&ib[0], n, n, MPR_PIXEL_GRAY16);
        mpr_image_alloc(&ia[1], n, n, MPR_PIXEL_RGB8);
        mpr_image_alloc(&ib[1], n, n, MPR_PIXEL_RGB8);
        mpr_render_3d(cpu, a, &v, NULL, &ia[0], &ia[1], NULL);
        mpr_render_3d(cpu, b, &v, NULL, &ib[0], &ib[1], NULL);
        diff = memcmp(ia[0].data, ib[0].data, (size_t)n * n * 2) != 0;
        const uint8_t *p = ia[1].data, *q = ib[1].data;
        for (size_t i = 0; i < (size_t)n * n; i++)
            if (memcmp(p + 3 * i, q + 3 * i, 3) != 0) ndiff++;
        for (int k = 0; k < 2; k++) { mpr_image_release(&ia[k]); mpr_image_release(&ib[k]); }
    }
    ok(diff == 0, "%s: CPU %s of the rebalanced tape equal the original's", name,
       is3d ? "depths" : "masks");
    if (is3d) {
        /* At an exact tie min/max take the second operand's gradient, and
         * regrouping changes which that is: count, do not demand zero. */
        diag("  %s: %ld of %u normals differ (ties of min/max operands)", name, ndiff, n * n);
    }
    mpr_backend_free(cpu);
}

int main(void) {
    tap_plan(0);
    rx_rng r = {0x5eed5eedULL};
    /* Random expressions. */
    {
        int bad = 0, deeper = 0, built = 0;
        for (int e = 0; e < 300; e++) {
            mpr_tree *tr = rx_tree(&r, 7, e % 3 == 0);
            if (!tr) continue;
            mpr_tape *t = NULL, *rb = NULL;
            uint32_t d0 = 0, d1 = 0;
            if (mpr_tape_compile(tr, &t) == MPR_OK &&
                mpr__tape_rebalance(t, &rb, &d0, &d1) == MPR_OK) {
                built++;
                bad += compare_tapes(t, rb, &r, 40);
                deeper += d1 > d0;
            }
            mpr_tape_free(t); mpr_tape_free(rb);
            mpr_tree_unref(tr);
        }
        ok(built == 300, "rebalanced 300 random expressions (%d)", built);
        ok(bad == 0, "random expressions: rebalanced points and intervals equal (%d differ)", bad);
        ok(deeper == 0, "random expressions: no tape got deeper (%d did)", deeper);
    }
    /* A long chain: depth drops to about log2. */
    {
        mpr_tree *u = mpr_tree_const(1e9f);
        for (int k = 0; k < 200; k++) {
            mpr_tree *c = mpr_tree_sub(mpr_tree_add(mpr_tree_square(mpr_tree_sub(mpr_tree_x(), mpr_tree_const((float)k / 100 - 1))),
                                                    mpr_tree_square(mpr_tree_y())), mpr_tree_const(0.0001f));
            u = mpr_tree_min(c, u);
        }
        mpr_tape *t = NULL, *rb = NULL;
        uint32_t d0 = 0, d1 = 0;
        mpr_tape_compile(u, &t);
        mpr_status rs = mpr__tape_rebalance(t, &rb, &d0, &d1);
        ok(rs == MPR_OK && d1 < 14 && d0 > 200,
           "a union of 200 circles: %u waves become %u", d0, d1);
        ok(compare_tapes(t, rb, &r, 200) == 0, "a union of 200 circles: same values");
        is_int(mpr_tape_clause_count(rb), mpr_tape_clause_count(t), "a union of 200 circles: same clause count");
        check_tape_waves("200 circles", rb, &r, 4);
        cmp_renders("200 circles", t, rb, 0);
        mpr_tape_free(t); mpr_tape_free(rb);
        mpr_tree_unref(u);
    }
    /* Degenerate tapes: a constant, a variable. */
    {
        mpr_tree *cs[2] = {mpr_tree_const(2.5f), mpr_tree_y()};
        for (int k = 0; k < 2; k++) {
            mpr_tape *t = NULL, *rb = NULL;
            mpr_tape_compile(cs[k], &t);
            ok(mpr__tape_rebalance(t, &rb, NULL, NULL) == MPR_OK && compare_tapes(t, rb, &r, 10) == 0,
               "a tape without clauses (%s) rebalances to itself", k ? "y" : "2.5");
            check_tape_waves(k ? "y" : "2.5", t, &r, 1);
            mpr_tape_free(t); mpr_tape_free(rb);
            mpr_tree_unref(cs[k]);
        }
    }
    /* Random expressions through the schedules. */
    for (int e = 0; e < 12; e++) {
        mpr_tree *tr = rx_tree(&r, 8, e % 2);
        mpr_tape *t = NULL;
        if (tr && mpr_tape_compile(tr, &t) == MPR_OK) {
            char name[32];
            snprintf(name, sizeof name, "random %d", e);
            check_tape_waves(name, t, &r, 6);
        }
        mpr_tape_free(t);
        mpr_tree_unref(tr);
    }
    /* The shared models. */
    const char *dir = tap_models_dir();
    static const char *const models[] = {"text", "prospero", "gears-2d", "architecture", "bear",
                                         "gears-3d", "colonnade", "hello-world"};
    for (size_t m = 0; m < sizeof models / sizeof *models; m++) {
        if (!dir) { tap_skip(1, "MPR_MODELS is not set"); break; }
        char path[1024];
        snprintf(path, sizeof path, "%s/%s.vm", dir, models[m]);
        mpr_tree *tr = NULL;
        if (mpr_tree_load(path, MPR_FORMAT_AUTO, 0, &tr) != MPR_OK) {
            tap_skip(1, "model missing");
            continue;
        }
        mpr_tape *t = NULL, *rb = NULL;
        uint32_t d0 = 0, d1 = 0;
        mpr_tape_compile(tr, &t);
        mpr_status rs = mpr__tape_rebalance(t, &rb, &d0, &d1);
        ok(rs == MPR_OK && d1 <= d0, "%s: %u waves -> %u (%zu clauses, "
           "%zu -> %zu slots)", models[m], d0, d1, mpr_tape_clause_count(t), mpr_tape_slot_count(t),
           mpr_tape_slot_count(rb));
        ok(compare_tapes(t, rb, &r, 300) == 0, "%s: rebalanced values equal", models[m]);
        const int is3d = m >= 3;
        cmp_renders(models[m], t, rb, is3d);
        check_tape_waves(models[m], rb, &r, 3);
        mpr_tape_free(t); mpr_tape_free(rb);
        mpr_tree_unref(tr);
    }
    return tap_done();
}
