/*
 * mesh-qef.c - quadric error functions of tangent planes: build, merge,
 * solve.
 *
 * A vertex minimizes E(x) = sum_i (n_i . (x - p_i))^2 over the tangent
 * planes of its crossings. Kept about the mass point m (the mean of the
 * p_i), E(m + d) = d'Ad - 2b'd + c is well conditioned in float. The
 * minimizer is d = A^+ b with the pseudo-inverse from A's eigenvectors
 * (Jacobi, in double), dropping eigenvalues below tau times the largest:
 * two planes at an angle t have eigenvalue ratio tan^2(t / 2), so tau =
 * tan^2(feature_angle / 2) treats planes closer than the feature angle as
 * one smooth surface (then the mass point fixes the free directions) and
 * keeps sharper creases and corners. A solution outside the cell is
 * replaced by the candidate of least error among the solutions of every
 * rank clamped to the cell and the crease line clipped to it: a feature on
 * the cell's boundary clamps well, an intersection far away (nearly
 * parallel planes) loses to a lower rank.
 */
#include "config.h"
#include "mesh/mesh.h"

#include <math.h>
#include <string.h>

void mpr__qef_build(mpr__qef *q, const mpr__mesh_hermite *const *h, int n) {
    double m[3] = {0, 0, 0};
    for (int i = 0; i < n; i++)
        for (int d = 0; d < 3; d++) m[d] += h[i]->p[d];
    for (int d = 0; d < 3; d++) m[d] = n ? m[d] / n : 0.0;
    double a[6] = {0, 0, 0, 0, 0, 0}, b[3] = {0, 0, 0}, c = 0.0;
    for (int i = 0; i < n; i++) {
        const float *nn = h[i]->n;
        if (nn[0] == 0.0f && nn[1] == 0.0f && nn[2] == 0.0f) continue;
        double nx = nn[0], ny = nn[1], nz = nn[2];
        double dd = nx * (h[i]->p[0] - m[0]) + ny * (h[i]->p[1] - m[1]) + nz * (h[i]->p[2] - m[2]);
        a[0] += nx * nx; a[1] += nx * ny; a[2] += nx * nz;
        a[3] += ny * ny; a[4] += ny * nz; a[5] += nz * nz;
        b[0] += nx * dd; b[1] += ny * dd; b[2] += nz * dd;
        c += dd * dd;
    }
    for (int d = 0; d < 3; d++) { q->m[d] = (float)m[d]; q->b[d] = (float)b[d]; }
    for (int d = 0; d < 6; d++) q->a[d] = (float)a[d];
    q->c = (float)c;
    q->count = (float)n;
}

void mpr__qef_merge(mpr__qef *out, const mpr__qef *const *q, int k) {
    double o[3] = {0, 0, 0}, w = 0.0;
    for (int i = 0; i < k; i++) {
        for (int d = 0; d < 3; d++) o[d] += (double)q[i]->count * q[i]->m[d];
        w += q[i]->count;
    }
    for (int d = 0; d < 3; d++) o[d] = w > 0.0 ? o[d] / w : (k ? q[0]->m[d] : 0.0);
    double a[6] = {0, 0, 0, 0, 0, 0}, b[3] = {0, 0, 0}, c = 0.0;
    for (int i = 0; i < k; i++) {
        const mpr__qef *s = q[i];
        double dv[3] = {(double)s->m[0] - o[0], (double)s->m[1] - o[1], (double)s->m[2] - o[2]};
        double A[3][3] = {{s->a[0], s->a[1], s->a[2]}, {s->a[1], s->a[3], s->a[4]}, {s->a[2], s->a[4], s->a[5]}};
        double ad[3];
        for (int r = 0; r < 3; r++) ad[r] = A[r][0] * dv[0] + A[r][1] * dv[1] + A[r][2] * dv[2];
        /* About o: b' = b + A d, c' = c + d'Ad + 2 b'd (d = m_i - o). */
        for (int r = 0; r < 3; r++) b[r] += s->b[r] + ad[r];
        c += s->c + (dv[0] * ad[0] + dv[1] * ad[1] + dv[2] * ad[2]) +
             2.0 * (s->b[0] * dv[0] + s->b[1] * dv[1] + s->b[2] * dv[2]);
        for (int d = 0; d < 6; d++) a[d] += s->a[d];
    }
    for (int d = 0; d < 3; d++) { out->m[d] = (float)o[d]; out->b[d] = (float)b[d]; }
    for (int d = 0; d < 6; d++) out->a[d] = (float)a[d];
    out->c = (float)c;
    out->count = (float)w;
}

/* Eigen-decompositions of n <= MPR__QEF_LANES symmetric 3x3 matrices by
 * cyclic Jacobi rotations: A = V diag(l) V', eigenvalues in decreasing
 * order, V's columns the eigenvectors. The matrices are independent, so
 * each step runs over all of them before the next: a rotation is a chain
 * of dependent divisions and square roots, and the processor overlaps the
 * matrices' chains. Each matrix takes exactly the operations it would
 * alone (a lane stops when its own off-diagonal part is small), so the
 * result does not depend on which matrices share a call. */
void mpr__qef_eigen(const mpr__qef *const *qs, int n, double (*lv)[3], double (*V)[3][3]) {
    double A[MPR__QEF_LANES][3][3];
    int live[MPR__QEF_LANES];
    for (int k = 0; k < n; k++) {
        const float *a6 = qs[k]->a;
        const double a[6] = {a6[0], a6[1], a6[2], a6[3], a6[4], a6[5]};
        A[k][0][0] = a[0]; A[k][0][1] = a[1]; A[k][0][2] = a[2];
        A[k][1][0] = a[1]; A[k][1][1] = a[3]; A[k][1][2] = a[4];
        A[k][2][0] = a[2]; A[k][2][1] = a[4]; A[k][2][2] = a[5];
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++) V[k][i][j] = i == j;
        live[k] = 1;
    }
    for (int sweep = 0; sweep < 12; sweep++) {
        int any = 0;
        for (int k = 0; k < n; k++) {
            if (!live[k]) continue;
            double off = A[k][0][1] * A[k][0][1] + A[k][0][2] * A[k][0][2] + A[k][1][2] * A[k][1][2];
            double diag = A[k][0][0] * A[k][0][0] + A[k][1][1] * A[k][1][1] + A[k][2][2] * A[k][2][2];
            if (off <= 1e-30 * diag || off == 0.0) live[k] = 0;
            any |= live[k];
        }
        if (!any) break;
        for (int p = 0; p < 2; p++)
            for (int q = p + 1; q < 3; q++) {
                double c[MPR__QEF_LANES], sn[MPR__QEF_LANES];
                int rot[MPR__QEF_LANES];
                for (int k = 0; k < n; k++) {
                    rot[k] = live[k] && A[k][p][q] != 0.0;
                    if (!rot[k]) continue;
                    double theta = (A[k][q][q] - A[k][p][p]) / (2.0 * A[k][p][q]);
                    double t = (theta >= 0 ? 1.0 : -1.0) / (fabs(theta) + sqrt(theta * theta + 1.0));
                    c[k] = 1.0 / sqrt(t * t + 1.0);
                    sn[k] = t * c[k];
                }
                for (int k = 0; k < n; k++) {
                    if (!rot[k]) continue;
                    const double ck = c[k], sk = sn[k];
                    for (int r = 0; r < 3; r++) {      /* A <- A J */
                        double akp = A[k][r][p], akq = A[k][r][q];
                        A[k][r][p] = ck * akp - sk * akq;
                        A[k][r][q] = sk * akp + ck * akq;
                    }
                    for (int r = 0; r < 3; r++) {      /* A <- J' A */
                        double apk = A[k][p][r], aqk = A[k][q][r];
                        A[k][p][r] = ck * apk - sk * aqk;
                        A[k][q][r] = sk * apk + ck * aqk;
                    }
                    for (int r = 0; r < 3; r++) {
                        double vkp = V[k][r][p], vkq = V[k][r][q];
                        V[k][r][p] = ck * vkp - sk * vkq;
                        V[k][r][q] = sk * vkp + ck * vkq;
                    }
                }
            }
    }
    for (int k = 0; k < n; k++) {
        double *l = lv[k];
        for (int i = 0; i < 3; i++) l[i] = A[k][i][i];
        /* Sort decreasing. */
        for (int i = 0; i < 2; i++)
            for (int j = i + 1; j < 3; j++)
                if (l[j] > l[i]) {
                    double t = l[i]; l[i] = l[j]; l[j] = t;
                    for (int r = 0; r < 3; r++) { t = V[k][r][i]; V[k][r][i] = V[k][r][j]; V[k][r][j] = t; }
                }
    }
}

static double mpr__qef_eval_d(const mpr__qef *q, const double d[3]) {
    const float *a = q->a;
    double ad0 = a[0] * d[0] + a[1] * d[1] + a[2] * d[2];
    double ad1 = a[1] * d[0] + a[3] * d[1] + a[4] * d[2];
    double ad2 = a[2] * d[0] + a[4] * d[1] + a[5] * d[2];
    double e = d[0] * ad0 + d[1] * ad1 + d[2] * ad2 - 2.0 * (q->b[0] * d[0] + q->b[1] * d[1] + q->b[2] * d[2]) + q->c;
    return e > 0.0 ? e : 0.0;
}

double mpr__qef_error(const mpr__qef *q, const double x[3]) {
    double d[3] = {x[0] - q->m[0], x[1] - q->m[1], x[2] - q->m[2]};
    return mpr__qef_eval_d(q, d);
}

/* The point of the line x + t v inside [lo, hi] nearest to x (t nearest
 * 0), or 0 when the line misses the box. */
static int mpr__clip_line(const double x[3], const double v[3], const double lo[3], const double hi[3],
                          double out[3]) {
    double t0 = -INFINITY, t1 = INFINITY;
    for (int k = 0; k < 3; k++) {
        if (fabs(v[k]) < 1e-12) {
            if (!(x[k] >= lo[k] && x[k] <= hi[k])) return 0;
            continue;
        }
        double a = (lo[k] - x[k]) / v[k], b = (hi[k] - x[k]) / v[k];
        if (a > b) { double t = a; a = b; b = t; }
        if (a > t0) t0 = a;
        if (b < t1) t1 = b;
    }
    if (!(t0 <= t1)) return 0;
    double t = 0.0 < t0 ? t0 : (0.0 > t1 ? t1 : 0.0);
    for (int k = 0; k < 3; k++) out[k] = x[k] + t * v[k];
    return 1;
}

double mpr__qef_solve_ex(const mpr__qef *q, double tau, const double lo[3], const double hi[3],
                         double x[3], double xfree[3], int *rank_free) {
    double l[1][3], V[1][3][3];
    mpr__qef_eigen(&q, 1, l, V);
    return mpr__qef_solve_eig(q, l[0], (const double (*)[3])V[0], tau, lo, hi, x, xfree, rank_free);
}

double mpr__qef_solve_eig(const mpr__qef *q, const double l[3], const double V[3][3], double tau,
                          const double lo[3], const double hi[3], double x[3], double xfree[3],
                          int *rank_free) {
    int rank = 0;
    double floor_ = l[0] * tau;
    if (floor_ < 1e-9) floor_ = 1e-9;
    for (int i = 0; i < 3; i++)
        if (l[i] > floor_) rank = i + 1;
    double proj[3];
    for (int i = 0; i < 3; i++)
        proj[i] = V[0][i] * q->b[0] + V[1][i] * q->b[1] + V[2][i] * q->b[2];
    /* sol[r]: the minimizer keeping the r largest eigenvalues. */
    double sol[4][3];
    for (int r = 0; r <= 3; r++)
        for (int k = 0; k < 3; k++) sol[r][k] = q->m[k];
    for (int r = 1; r <= rank; r++) {
        for (int k = 0; k < 3; k++) sol[r][k] = sol[r - 1][k];
        double s = proj[r - 1] / l[r - 1];
        for (int k = 0; k < 3; k++) sol[r][k] += s * V[k][r - 1];
    }
    if (xfree) {
        for (int k = 0; k < 3; k++) xfree[k] = sol[rank][k];
        *rank_free = rank;
    }
    int inside = 1;
    for (int k = 0; k < 3; k++) inside &= sol[rank][k] >= lo[k] && sol[rank][k] <= hi[k];
    if (inside) {
        for (int k = 0; k < 3; k++) x[k] = sol[rank][k];
        return mpr__qef_error(q, x);
    }
    /* Outside the box: the candidate with the least error among the
     * solutions of every rank pulled into the box and, for a crease or
     * corner, the crease line's point inside it (a feature on the cell's
     * boundary clamps well; an intersection far away, of nearly parallel
     * planes, does not, and a lower rank wins). */
    double best = INFINITY;
    for (int r = rank; r >= -1; r--) {
        double y[3];
        if (r >= 0) {
            for (int k = 0; k < 3; k++) y[k] = fmin(fmax(sol[r][k], lo[k]), hi[k]);
        } else {
            double v[3] = {V[0][2], V[1][2], V[2][2]};
            if (rank < 2 || !mpr__clip_line(sol[2], v, lo, hi, y)) continue;
        }
        double e = mpr__qef_error(q, y);
        if (e < best) {
            best = e;
            for (int k = 0; k < 3; k++) x[k] = y[k];
        }
    }
    if (best == INFINITY)
        for (int k = 0; k < 3; k++) x[k] = fmin(fmax(q->m[k], lo[k]), hi[k]);
    return mpr__qef_error(q, x);
}

double mpr__qef_solve(const mpr__qef *q, double tau, const double lo[3], const double hi[3],
                      double x[3]) {
    return mpr__qef_solve_ex(q, tau, lo, hi, x, NULL, NULL);
}
