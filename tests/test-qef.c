/*
 * test-qef - the mesher's quadric error functions (libmpr/mesh/mesh-qef.c,
 * compiled in): the batched eigen-decomposition gives each matrix exactly
 * the result it has alone, the decompositions are right (A V = V diag(l),
 * V orthonormal, l decreasing) on random, degenerate and feature-shaped
 * matrices, and the solve finds planes, creases and corners.
 */
#include "config.h"
#include "mesh/mesh.h"
#include "tap.h"

#include <math.h>
#include <stdint.h>
#include <string.h>

static uint64_t rng = 0x9e3779b97f4a7c15ull;
static double urand(void) {
    rng ^= rng << 13;
    rng ^= rng >> 7;
    rng ^= rng << 17;
    return (double)(rng >> 11) / 9007199254740992.0;
}

/* The QEF of n planes through points p[i] with unit normals nv[i]. */
static void planes(mpr__qef *q, int n, const double (*p)[3], const double (*nv)[3]) {
    mpr__mesh_hermite h[16];
    const mpr__mesh_hermite *hp[16];
    for (int i = 0; i < n; i++) {
        for (int d = 0; d < 3; d++) { h[i].p[d] = (float)p[i][d]; h[i].n[d] = (float)nv[i][d]; }
        hp[i] = &h[i];
    }
    mpr__qef_build(q, hp, n);
}

static void unit(double v[3]) {
    double l = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    for (int d = 0; d < 3; d++) v[d] /= l;
}

/* A QEF of kind k: 0 random planes, 1 nearly parallel planes (a smooth
 * patch), 2 two families at a random angle (a crease), 3 three axis planes
 * (a box corner: a degenerate spectrum), 4 two perpendicular planes (equal
 * eigenvalues), 5 no planes. */
static void make(mpr__qef *q, int k) {
    double p[8][3], nv[8][3];
    int n = 3 + (int)(urand() * 5);
    double base[3] = {urand() - 0.5, urand() - 0.5, urand() - 0.5}, other[3];
    unit(base);
    for (int d = 0; d < 3; d++) other[d] = urand() - 0.5;
    unit(other);
    for (int i = 0; i < n; i++) {
        for (int d = 0; d < 3; d++) p[i][d] = 0.3 + 0.01 * (urand() - 0.5);
        switch (k) {
        case 0: for (int d = 0; d < 3; d++) nv[i][d] = urand() - 0.5; break;
        case 1: for (int d = 0; d < 3; d++) nv[i][d] = base[d] + 0.01 * (urand() - 0.5); break;
        case 2: for (int d = 0; d < 3; d++) nv[i][d] = (i & 1 ? other : base)[d] + 1e-3 * (urand() - 0.5); break;
        case 3: for (int d = 0; d < 3; d++) nv[i][d] = d == i % 3; break;
        default: for (int d = 0; d < 3; d++) nv[i][d] = d == i % 2; break;
        }
        unit(nv[i]);
    }
    planes(q, k == 5 ? 0 : n, p, nv);
}

int main(void) {
    tap_plan(0);
    /* 1. batches against one at a time, bit for bit */
    enum { N = 4000 };
    static mpr__qef qs[N];
    for (int i = 0; i < N; i++) make(&qs[i], i % 6);
    int same = 1, bad_decomp = 0, bad_order = 0, bad_ortho = 0;
    for (int i = 0; i + MPR__QEF_LANES <= N; i += 3) {
        int n = 1 + i % MPR__QEF_LANES;
        const mpr__qef *b[MPR__QEF_LANES];
        double l[MPR__QEF_LANES][3], V[MPR__QEF_LANES][3][3];
        for (int k = 0; k < n; k++) b[k] = &qs[i + k];
        mpr__qef_eigen(b, n, l, V);
        for (int k = 0; k < n; k++) {
            double l1[1][3], V1[1][3][3];
            mpr__qef_eigen(&b[k], 1, l1, V1);
            same &= !memcmp(l1[0], l[k], sizeof l1[0]) && !memcmp(V1[0], V[k], sizeof V1[0]);
            /* 2. the decomposition: A v_j = l_j v_j, V'V = I, l sorted */
            const float *a = b[k]->a;
            const double A[3][3] = {{a[0], a[1], a[2]}, {a[1], a[3], a[4]}, {a[2], a[4], a[5]}};
            double scale = fabs(l[k][0]) + fabs(l[k][1]) + fabs(l[k][2]) + 1e-30;
            for (int j = 0; j < 3; j++) {
                for (int r = 0; r < 3; r++) {
                    double av = A[r][0] * V[k][0][j] + A[r][1] * V[k][1][j] + A[r][2] * V[k][2][j];
                    if (fabs(av - l[k][j] * V[k][r][j]) > 1e-9 * scale) bad_decomp++;
                }
                for (int m = 0; m < 3; m++) {
                    double dot = V[k][0][j] * V[k][0][m] + V[k][1][j] * V[k][1][m] + V[k][2][j] * V[k][2][m];
                    if (fabs(dot - (j == m)) > 1e-12) bad_ortho++;
                }
            }
            bad_order += l[k][0] < l[k][1] || l[k][1] < l[k][2];
        }
    }
    ok(same, "a batch of up to %d matrices gives each the eigen-decomposition it has alone, bit for bit",
       MPR__QEF_LANES);
    ok(bad_decomp == 0, "A v = l v within 1e-9 of the spectrum on random, smooth, crease, corner and degenerate "
       "matrices (%d off)", bad_decomp);
    ok(bad_ortho == 0, "eigenvectors orthonormal within 1e-12 (%d off)", bad_ortho);
    ok(bad_order == 0, "eigenvalues in decreasing order (%d not)", bad_order);

    /* 3. the solve: a corner, a crease, a plane in the box [0, 1]^3 */
    const double lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};
    const double tau = tan(30.0 * 3.14159265358979323846 / 360.0) * tan(30.0 * 3.14159265358979323846 / 360.0);
    {
        const double p[3][3] = {{0.4, 0.9, 0.1}, {0.2, 0.6, 0.8}, {0.7, 0.3, 0.55}};
        const double nv[3][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
        mpr__qef q;
        planes(&q, 3, p, nv);
        double x[3], xf[3];
        int rank = -1;
        double e = mpr__qef_solve_ex(&q, tau, lo, hi, x, xf, &rank);
        ok(rank == 3 && fabs(x[0] - 0.4) < 1e-6 && fabs(x[1] - 0.6) < 1e-6 && fabs(x[2] - 0.55) < 1e-6 && e < 1e-10,
           "three axis planes: the corner (0.4, 0.6, 0.55), rank 3 (got %.7f %.7f %.7f, rank %d, error %g)",
           x[0], x[1], x[2], rank, e);
    }
    {
        const double p[4][3] = {{0.3, 0.5, 0.1}, {0.3, 0.5, 0.9}, {0.5, 0.7, 0.2}, {0.5, 0.7, 0.8}};
        const double s = sqrt(0.5);
        const double nv[4][3] = {{1, 0, 0}, {1, 0, 0}, {0, s, s}, {0, s, s}};
        mpr__qef q;
        planes(&q, 4, p, nv);
        double x[3], xf[3];
        int rank = -1;
        mpr__qef_solve_ex(&q, tau, lo, hi, x, xf, &rank);
        /* on both planes: x = 0.3 and y + z = 1.2 */
        ok(rank == 2 && fabs(x[0] - 0.3) < 1e-6 && fabs(x[1] + x[2] - 1.2) < 1e-6,
           "two planes at 45 degrees: a point of their crease, rank 2 (got %.7f %.7f %.7f, rank %d)", x[0], x[1],
           x[2], rank);
    }
    {
        const double p[3][3] = {{0.1, 0.2, 0.25}, {0.8, 0.5, 0.25}, {0.4, 0.9, 0.25}};
        const double nv[3][3] = {{0, 0, 1}, {0, 0, 1}, {0, 0, 1}};
        mpr__qef q;
        planes(&q, 3, p, nv);
        double x[3], xf[3];
        int rank = -1;
        mpr__qef_solve_ex(&q, tau, lo, hi, x, xf, &rank);
        ok(rank == 1 && fabs(x[2] - 0.25) < 1e-6 && fabs(x[0] - (0.1 + 0.8 + 0.4) / 3) < 1e-6,
           "three points of one plane: their mass point on it, rank 1 (got %.7f %.7f %.7f, rank %d)", x[0], x[1],
           x[2], rank);
    }
    return tap_done();
}
