/*
 * test-cpu-sample.c - the CPU's batched sample points and boxes
 * (cpu/cpu-sample.c, compiled into this test) against the one-at-a-time
 * rules of mpr-sample.h: under random projective views, some with the
 * camera plane crossing the view (w <= 0 at some corners), every box of
 * mpr__cpu_box_batch must have the bits of mpr__box, in 3D and 2D, every
 * point of mpr__cpu_sample_block those of mpr__point, and every seed of
 * mpr__cpu_seed_batch those of mpr__point and mpr__jacobian. The clone the
 * loader picks for this CPU is the one tested.
 */
#include "config.h"
#include "cpu-sample.h"
#include "tap.h"

#include <stdint.h>
#include <string.h>

static uint64_t rng = 0x2545f4914f6cdd1dull;
static double unit(void) {
    rng ^= rng << 13; rng ^= rng >> 7; rng ^= rng << 17;
    return (double)(rng >> 11) * (1.0 / 9007199254740992.0);
}
static uint32_t below(uint32_t n) { return (uint32_t)(unit() * n) % n; }

static int same(float a, float b) {
    uint32_t u, v;
    memcpy(&u, &a, 4); memcpy(&v, &b, 4);
    return u == v;
}

/* A perspective-like view of w x h x d samples: a random affine part and
 * a random last row, scaled so that w crosses 0 in the view when
 * `crossing`. */
static void rand_view(mpr__xform *xf, int crossing) {
    memset(xf, 0, sizeof *xf);
    for (int r = 0; r < 3; r++)
        for (int c = 0; c < 4; c++) xf->m[4 * r + c] = (r == c ? 1.0 : 0.0) + (unit() - 0.5) * 0.6;
    for (int c = 0; c < 3; c++) xf->m[12 + c] = (unit() - 0.5) * (crossing ? 1.5 : 0.3);
    xf->m[15] = crossing ? (unit() - 0.5) * 0.5 : 1.0 + unit();
    for (int a = 0; a < 3; a++) { xf->lo[a] = -1.0 + (unit() - 0.5) * 0.2; xf->step[a] = (2.0 + unit()) / 40.0; }
    xf->z2d = (unit() - 0.5) * 0.4;
    xf->identity = 0;
}

int main(void) {
    enum { W = 40, H = 30, D = 20 };
    tap_plan(0);
    unsigned bad_box = 0, boxes = 0, behind = 0, bad_pt = 0, pts = 0, bad_seed = 0, seeds = 0;
    for (int v = 0; v < 400; v++) {
        mpr__xform xf;
        rand_view(&xf, v % 3 == 0);
        mpr__cpu_proj pj, pj2;   /* the tables of a 3D and a 2D render */
        if (mpr__cpu_proj_init(&pj, &xf, 1, W, H, D) != 0) { ok(0, "projection tables"); return tap_done(); }
        if (mpr__cpu_proj_init(&pj2, &xf, 0, W, H, D) != 0) { ok(0, "projection tables"); return tap_done(); }
        for (int is2d = 0; is2d < 2; is2d++) {
            uint32_t n = 1 + below(16), blk[16][6];
            for (uint32_t q = 0; q < n; q++) {
                uint32_t lim[3] = {W, H, D};
                for (int a = 0; a < 3; a++) {
                    uint32_t e0 = below(lim[a]), e1 = below(lim[a]);
                    blk[q][2 * a] = e0 < e1 ? e0 : e1; blk[q][2 * a + 1] = e0 < e1 ? e1 : e0;
                }
            }
            mpr__iv bx[16], by[16], bz[16];
            mpr__cpu_box_batch(&xf, is2d ? &pj2 : &pj, is2d, n, (const uint32_t (*)[6])blk, bx, by, bz);
            for (uint32_t q = 0; q < n; q++, boxes++) {
                mpr__iv r[3];
                mpr__box(&xf, is2d, blk[q][0], blk[q][1], blk[q][2], blk[q][3], blk[q][4], blk[q][5], r);
                behind += mpr__iv_is_full(r[0]);
                if (!(same(bx[q].lo, r[0].lo) && same(bx[q].hi, r[0].hi) && same(by[q].lo, r[1].lo) &&
                      same(by[q].hi, r[1].hi) && same(bz[q].lo, r[2].lo) && same(bz[q].hi, r[2].hi)) &&
                    bad_box++ < 3)
                    diag("view %d %s block %u: [%a %a] [%a %a] [%a %a], rule [%a %a] [%a %a] [%a %a]", v,
                         is2d ? "2D" : "3D", q, bx[q].lo, bx[q].hi, by[q].lo, by[q].hi, bz[q].lo, bz[q].hi,
                         r[0].lo, r[0].hi, r[1].lo, r[1].hi, r[2].lo, r[2].hi);
            }
        }
        uint32_t i0 = below(W - 4), j0 = below(H - 4), k0 = below(D - 4);
        float x[MPR__SAMPLE_BLOCK], y[MPR__SAMPLE_BLOCK], z[MPR__SAMPLE_BLOCK];
        mpr__cpu_sample_block(&xf, &pj, 1, i0, 4, j0, 4, k0, 4, x, y, z);
        for (uint32_t k = 0, q = 0; k < 4; k++)
            for (uint32_t j = 0; j < 4; j++)
                for (uint32_t i = 0; i < 4; i++, q++, pts++) {
                    float p[3];
                    mpr__point(&xf, mpr__world(&xf, 0, i0 + i), mpr__world(&xf, 1, j0 + j),
                               mpr__world(&xf, 2, k0 + k), p);
                    if (!(same(x[q], p[0]) && same(y[q], p[1]) && same(z[q], p[2])) && bad_pt++ < 3)
                        diag("view %d sample %u: (%a %a %a), rule (%a %a %a)", v, q, x[q], y[q], z[q], p[0], p[1], p[2]);
                }
        uint32_t nh = 1 + below(16), hit[16][3];
        for (uint32_t q = 0; q < nh; q++) { hit[q][0] = below(W); hit[q][1] = below(H); hit[q][2] = below(D); }
        mpr__dv sx[16], sy[16], sz[16];
        mpr__cpu_seed_batch(&xf, &pj, nh, (const uint32_t (*)[3])hit, sx, sy, sz);
        for (uint32_t q = 0; q < nh; q++, seeds++) {
            double wx = mpr__world(&xf, 0, hit[q][0]), wy = mpr__world(&xf, 1, hit[q][1]);
            double wz = mpr__world(&xf, 2, hit[q][2]);
            float p[3], J[9];
            mpr__point(&xf, wx, wy, wz, p);
            mpr__jacobian(&xf, wx, wy, wz, J);
            const mpr__dv *g[3] = {&sx[q], &sy[q], &sz[q]};
            int eq = 1;
            for (int r = 0; r < 3; r++)
                eq = eq && same(g[r]->v, p[r]) && same(g[r]->dx, J[3 * r]) && same(g[r]->dy, J[3 * r + 1]) &&
                     same(g[r]->dz, J[3 * r + 2]);
            if (!eq && bad_seed++ < 3)
                diag("view %d seed %u: (%a %a %a %a), rule (%a %a %a %a)", v, q, sx[q].v, sx[q].dx, sx[q].dy,
                     sx[q].dz, p[0], J[0], J[1], J[2]);
        }
        mpr__cpu_proj_release(&pj);
        mpr__cpu_proj_release(&pj2);
    }
    ok(bad_box == 0 && behind > 0 && behind < boxes,
       "%u boxes of random blocks under projective views (%u behind the camera plane): %u differ from mpr__box",
       boxes, behind, bad_box);
    ok(bad_pt == 0, "%u sample points: %u differ from mpr__point", pts, bad_pt);
    ok(bad_seed == 0, "%u derivative seeds: %u differ from mpr__point and mpr__jacobian", seeds, bad_seed);
    return tap_done();
}
