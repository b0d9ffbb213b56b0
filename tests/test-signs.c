/*
 * test-signs - sign-demand pruning keeps every image exact: CSG-like
 * random shapes (min / max of discs, balls, slabs and random expressions,
 * through neg and +- constants, the shapes sign demand prunes) rendered by
 * the CPU backend with its hierarchy must equal its brute force sample for
 * sample (2D masks, 3D depth), in the sound and fast precisions, with and
 * without perspective. Brute force evaluates the whole tape at every
 * sample; the hierarchy's tapes are shortened with sign choices, which
 * change values but, by construction, no comparison with 0.
 */
#include "mpr.h"
#include "randcsg.h"
#include "tap.h"

#include <string.h>

static int same_image(const mpr_image *a, const mpr_image *b, size_t row_bytes, long *ndiff) {
    *ndiff = 0;
    for (uint32_t y = 0; y < a->height; y++)
        for (size_t x = 0; x < row_bytes; x++)
            *ndiff += ((const uint8_t *)a->data)[y * a->stride + x] != ((const uint8_t *)b->data)[y * b->stride + x];
    return *ndiff == 0;
}

int main(void) {
    tap_plan(0);
    mpr_backend *cpu = NULL;
    if (mpr_backend_new("cpu", 0, &cpu) != MPR_OK) { tap_skip_all("no CPU backend"); return tap_done(); }
    rx_rng r = {0x5eed5eedu};
    int bad2 = 0, bad3 = 0, n = 0;
    long worst = 0;
    for (int s = 0; s < 40; s++) {
        mpr_tree *t = rnd_csg(&r, 6);
        mpr_tape *tape = NULL;
        if (!t || mpr_tape_compile(t, &tape) != MPR_OK) { mpr_tree_unref(t); continue; }
        mpr_tree_unref(t);
        for (int prec = 0; prec < 2; prec++) {
            mpr_view v;
            mpr_view_init(&v, 150, 110, 0);
            mpr_render_params p;
            mpr_image a, b;
            long d;
            mpr_image_alloc(&a, 150, 110, MPR_PIXEL_GRAY8);
            mpr_image_alloc(&b, 150, 110, MPR_PIXEL_GRAY8);
            mpr_render_params_init(&p);
            p.precision = prec ? MPR_PRECISION_FAST : MPR_PRECISION_SOUND;
            mpr_render_2d(cpu, tape, &v, &p, &a);
            p.brute = 1;
            mpr_render_2d(cpu, tape, &v, &p, &b);
            if (!same_image(&a, &b, 150, &d)) bad2++;
            worst = d > worst ? d : worst;
            mpr_image_release(&a); mpr_image_release(&b);

            mpr_view_init(&v, 70, 66, 72);
            if (s & 1) mpr_view_perspective(&v, 0.3);
            mpr_image_alloc(&a, 70, 66, MPR_PIXEL_GRAY16);
            mpr_image_alloc(&b, 70, 66, MPR_PIXEL_GRAY16);
            mpr_render_params_init(&p);
            p.precision = prec ? MPR_PRECISION_FAST : MPR_PRECISION_SOUND;
            mpr_render_3d(cpu, tape, &v, &p, &a, NULL, NULL);
            p.brute = 1;
            mpr_render_3d(cpu, tape, &v, &p, &b, NULL, NULL);
            if (!same_image(&a, &b, 70 * 2, &d)) bad3++;
            worst = d > worst ? d : worst;
            mpr_image_release(&a); mpr_image_release(&b);
            n++;
        }
        mpr_tape_free(tape);
    }
    ok(n > 40 && bad2 == 0, "2D masks of %d random CSG shapes equal brute force (%d differ)", n, bad2);
    ok(n > 40 && bad3 == 0, "3D depth of %d random CSG shapes equal brute force (%d differ, worst %ld samples)",
       n, bad3, worst);
    mpr_backend_free(cpu);
    return tap_done();
}
