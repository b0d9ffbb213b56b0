/*
 * mesh-refine.h - the refinement of an edge crossing (stage 1 of the
 * mesher), written once for the CPU's octree (mesh-octree.c) and the GPU
 * pipeline's mesh kernel (gpu/gp-pipeline.h): it compiles as C11, CUDA and
 * OpenCL C, after libmpr/math/mpr-math.h (MPR__HD, MPR__PRIVATE). Every
 * operation rounds exactly (no fused multiply-add in any build), so both
 * sides move a crossing through the same points.
 *
 * A crossing lies on a cell edge from p0 to p1 along one axis, at the
 * parameter t in [0, 1]. Its bracket [lo, hi] (values flo, fhi) keeps one
 * end on each side of the sign rule (f < 0 inside, NaN outside). A step
 * takes f at the guess t and returns the next guess.
 */
#ifndef MPR_MESH_REFINE_H
#define MPR_MESH_REFINE_H

#if !defined(__OPENCL_VERSION__)
#  include <stdint.h>
#endif

/* Bisection steps on a crossing into a NaN corner (1/256 of a cell). */
#define MPR__MESH_NAN_STEPS 8
/* Regula falsi steps at most on a crossing between finite values: the
 * Illinois steps converge fast where the field is smooth along the edge;
 * more are taken only where it is not (a kink of min or max between
 * fields of unlike slopes, where the linear guess lands on the wrong
 * branch and the Hermite sample would describe the other surface). */
#define MPR__MESH_MAX_STEPS 12
/* A step that moves the guess less than this share of the edge ends the
 * refinement. */
#define MPR__MESH_MOVE 0.02f
/* The steps byte of a crossing: the steps it takes (low 7 bits), 0x80 for
 * a crossing into a NaN (or infinite) corner. */
#define MPR__MESH_STEP_NAN 0x80u

/* x is finite (x - x is NaN for an infinity or a NaN). */
MPR__HD int mpr__mesh_finite(float x) { return x - x == 0.0f; }

/* The point at parameter t along [p0, p1], clamped to it. */
MPR__HD float mpr__mesh_along(float p0, float p1, float t) {
    float pa = p0 + t * (p1 - p0);
    if (pa < p0) pa = p0;
    if (pa > p1) pa = p1;
    return pa;
}

/* The first guess: linear interpolation of the end values, or the middle
 * when a value is not finite. */
MPR__HD float mpr__mesh_guess(float f0, float f1) {
    float t = 0.5f;
    if (mpr__mesh_finite(f0) && mpr__mesh_finite(f1) && f0 != f1) t = f0 / (f0 - f1);
    if (!(t >= 0.0f)) t = 0.0f;
    if (t > 1.0f) t = 1.0f;
    return t;
}

/* One Illinois step with f at the guess t: the bracket keeps one end on
 * each side, the end kept twice has its value halved; returns the
 * regula falsi point of the new bracket, or its middle when that is not
 * strictly inside or a value is not finite. */
MPR__HD float mpr__mesh_refine_step(float f, float t, MPR__PRIVATE float *lo, MPR__PRIVATE float *hi,
                                    MPR__PRIVATE float *flo, MPR__PRIVATE float *fhi) {
    const int lo_in = *flo < 0.0f, in = f < 0.0f;
    if (in == lo_in) { *lo = t; *flo = f; *fhi *= 0.5f; }
    else { *hi = t; *fhi = f; *flo *= 0.5f; }
    const float a0 = *lo, a1 = *hi, g0 = *flo, g1 = *fhi;
    float nt = 0.5f * (a0 + a1);
    if (mpr__mesh_finite(g0) && mpr__mesh_finite(g1) && g0 != g1) {
        const float r = a0 + (a1 - a0) * (g0 / (g0 - g1));
        if (r > a0 && r < a1) nt = r;
    }
    return nt;
}

/* The steps byte after step `step` (from 0) moved the guess from t to nt:
 * one more step while a finite crossing is still moving. A crossing takes
 * step s iff (steps & 0x7f) > s. */
MPR__HD uint32_t mpr__mesh_refine_more(uint32_t steps, uint32_t step, float t, float nt) {
    float d = nt - t;
    if (d < 0.0f) d = -d;
    if (!(steps & MPR__MESH_STEP_NAN) && steps == step + 1u && steps < MPR__MESH_MAX_STEPS && d > MPR__MESH_MOVE)
        steps++;
    return steps;
}

#endif /* MPR_MESH_REFINE_H */
