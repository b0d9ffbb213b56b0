/*
 * mesh-grid.h - the mesher's grid and the rules that decide its topology,
 * written once for every evaluator (internal). Plain C with MPR__HD, so a
 * GPU evaluator (nvcc) can include it and produce exactly the corner
 * signs, face decisions and edge lists the CPU produces.
 *
 * GRID. A region [lower, upper] split into n[a] cells per axis (nearly
 * cubic cells; see mpr__mesh_grid_init). Corner i of axis a sits at
 *       lower_a + (upper_a - lower_a) * i / n_a    (double, rounded to float once),
 * with i == n_a giving upper_a exactly; coordinates never decrease with i,
 * so the float hull of a block's corners bounds every point of its edges.
 *
 * SIGNS. A corner is inside iff it is interior (0 < index < n on every
 * axis) and f < 0 there (NaN counts as outside, as in the renderer).
 * Corners on the region's faces are always outside: the mesh is the
 * boundary of (shape ∩ region), closed even where the shape leaves the
 * region. An edge from an inside corner to a boundary corner where f < 0
 * crosses at the boundary corner itself, with the region face's outward
 * normal ("forced" crossing).
 *
 * NUMBERING inside one cell (corner c = x + 2y + 4z, bit set = inside):
 *   edge e = 4a + (bu + 2 bv), along axis a, at offsets bu, bv on the other
 *            two axes taken in increasing order (u < v);
 *   face f = 2a + s, perpendicular to axis a, at side s (0 lower, 1 upper).
 * Leaf blocks are MPR__MESH_B^3 = 64 cells; a cell's index in its block is
 * the Morton code of its local coordinates (x in bit 0). A block owns the
 * edges whose lower end is one of its cells' lower corners: edge id
 * a * 64 + morton(owner cell).
 *
 * FACE DECISIONS. A face whose two inside corners are diagonal is
 * ambiguous; the asymptotic decider on its four corner values (in global
 * (u, v) order, so both cells sharing the face compute the same bits)
 * says whether the inside corners are joined across it.
 */
#ifndef MPR_MESH_GRID_H
#define MPR_MESH_GRID_H

#include "math/mpr-math.h"

#define MPR__MESH_B 4u                 /* leaf block edge, in cells */
#define MPR__MESH_BC (MPR__MESH_B + 1) /* corners per block edge */
#define MPR__MESH_BCORNERS (MPR__MESH_BC * MPR__MESH_BC * MPR__MESH_BC)
#define MPR__MESH_TILE 64u             /* top-level tile edge, in cells */

typedef struct mpr__mesh_grid {
    uint32_t n[3];              /* cells per axis */
    uint32_t nb[3];             /* leaf blocks per axis */
    double lower[3], upper[3];
} mpr__mesh_grid;

/* Float coordinate of corner i on axis a. */
MPR__HD float mpr__mesh_coord(const MPR__PRIVATE mpr__mesh_grid *g, int a, uint32_t i) {
    if (i >= g->n[a]) return (float)g->upper[a];
    return (float)(g->lower[a] + (g->upper[a] - g->lower[a]) * ((double)i / (double)g->n[a]));
}

/* 1 if corner (i, j, k) lies on the region's boundary. */
MPR__HD int mpr__mesh_on_boundary(const MPR__PRIVATE mpr__mesh_grid *g, uint32_t i, uint32_t j,
                                  uint32_t k) {
    return i == 0 || j == 0 || k == 0 || i >= g->n[0] || j >= g->n[1] || k >= g->n[2];
}

/* The sign rule: is a corner with value f inside? */
MPR__HD int mpr__mesh_inside(int boundary, float f) {
    return !boundary && f < 0.0f;
}

/* Morton code of 2-bit local coordinates (0..3 each). */
MPR__HD uint32_t mpr__mesh_morton2(uint32_t x, uint32_t y, uint32_t z) {
    uint32_t m = 0;
    for (int b = 0; b < 2; b++)
        m |= (((x >> b) & 1u) << (3 * b)) | (((y >> b) & 1u) << (3 * b + 1)) |
             (((z >> b) & 1u) << (3 * b + 2));
    return m;
}

MPR__HD void mpr__mesh_demorton2(uint32_t m, MPR__PRIVATE uint32_t *x, MPR__PRIVATE uint32_t *y,
                                 MPR__PRIVATE uint32_t *z) {
    *x = (m & 1u) | ((m >> 2) & 2u);
    *y = ((m >> 1) & 1u) | ((m >> 3) & 2u);
    *z = ((m >> 2) & 1u) | ((m >> 4) & 2u);
}

/* The two axes other than a, in increasing order. */
MPR__HD int mpr__mesh_axis_u(int a) { return a == 0 ? 1 : 0; }
MPR__HD int mpr__mesh_axis_v(int a) { return a == 2 ? 1 : 2; }

/* Corner (0..7) of a cell at offset (bu, bv) on the axes other than a and
 * offset ba on a. */
MPR__HD int mpr__mesh_corner(int a, int ba, int bu, int bv) {
    int u = mpr__mesh_axis_u(a), v = mpr__mesh_axis_v(a);
    return (ba << a) | (bu << u) | (bv << v);
}

/* Endpoints of cell edge e (lower along its axis first). */
MPR__HD int mpr__mesh_edge_c0(int e) { return mpr__mesh_corner(e >> 2, 0, e & 1, (e >> 1) & 1); }
MPR__HD int mpr__mesh_edge_c1(int e) { return mpr__mesh_corner(e >> 2, 1, e & 1, (e >> 1) & 1); }

/* The cell edge along axis b joining corner c to corner c ^ (1 << b). */
MPR__HD int mpr__mesh_edge_of(int c, int b) {
    int u = mpr__mesh_axis_u(b), v = mpr__mesh_axis_v(b);
    return 4 * b + ((c >> u) & 1) + 2 * ((c >> v) & 1);
}

/* Corner q (q = qu + 2 qv, in the face's global (u, v) order) of face f. */
MPR__HD int mpr__mesh_face_corner(int f, int q) {
    return mpr__mesh_corner(f >> 1, f & 1, q & 1, (q >> 1) & 1);
}

/* Is face f of a cell with inside-corner mask `config` ambiguous? Then
 * *pair is 0 when corners q0 and q3 are the inside ones, 1 for q1, q2. */
MPR__HD int mpr__mesh_face_ambiguous(uint32_t config, int f, MPR__PRIVATE int *pair) {
    int in[4];
    for (int q = 0; q < 4; q++) in[q] = (int)((config >> mpr__mesh_face_corner(f, q)) & 1u);
    if (in[0] && in[3] && !in[1] && !in[2]) { *pair = 0; return 1; }
    if (in[1] && in[2] && !in[0] && !in[3]) { *pair = 1; return 1; }
    return 0;
}

/* Asymptotic decider: are the two diagonal inside corners of an ambiguous
 * face joined through it? f0..f3 are the face's corner values in (u, v)
 * order; `pair` as from mpr__mesh_face_ambiguous. NaN or infinite values
 * give "not joined" on both sides alike. */
MPR__HD int mpr__mesh_face_joined(float f0, float f1, float f2, float f3, int pair) {
    double a = f0, b = f1, c = f2, d = f3;
    double num = a * d - b * c, den = a + d - b - c;
    /* The saddle value num / den is negative (inside) iff num and den have
     * opposite signs; den is nonzero on an ambiguous face with finite
     * values (< 0 when q0, q3 are inside, > 0 otherwise). */
    if (pair == 0) return den < 0.0 && num > 0.0;
    return den > 0.0 && num < 0.0;
}

/*
 * Components of a cell: one mesh vertex per connected piece of the cell's
 * surface. The surface crosses the cell's sign-changing edges; on each face
 * it runs along arcs joining them in pairs (two edges on a plain face; on
 * an ambiguous face the pairs around the two outside corners when the
 * inside corners are joined, else around the inside corners), and the arcs
 * close into loops, one per piece. comp[e] gets the piece of edge e
 * (0xff where e does not change sign); returns the number of pieces (0..4).
 * `joined` has bit f set when the inside corners of ambiguous face f are
 * joined.
 */
MPR__HD int mpr__mesh_components(uint32_t config, uint32_t joined, MPR__PRIVATE uint8_t *comp) {
    uint8_t parent[12];
    for (int e = 0; e < 12; e++) {
        int s0 = (int)((config >> mpr__mesh_edge_c0(e)) & 1u), s1 = (int)((config >> mpr__mesh_edge_c1(e)) & 1u);
        parent[e] = (uint8_t)(s0 != s1 ? e : 0xff);
    }
    for (int f = 0; f < 6; f++) {
        /* The face's corners and, between consecutive ones around it, its
         * edges: q0 -u- q1 -v- q3 -u- q2 -v- q0. */
        int a = f >> 1;
        int u = mpr__mesh_axis_u(a), v = mpr__mesh_axis_v(a);
        int cq[4];
        for (int q = 0; q < 4; q++) cq[q] = mpr__mesh_face_corner(f, q);
        const int ring[4] = {0, 1, 3, 2};
        int ed[4];           /* ed[r]: edge between ring[r] and ring[r + 1] */
        for (int r = 0; r < 4; r++) {
            int c0 = cq[ring[r]], c1 = cq[ring[(r + 1) & 3]];
            int b = (c0 ^ c1) == (1 << u) ? u : v;
            ed[r] = mpr__mesh_edge_of(c0, b);
        }
        int live[4], nl = 0;
        for (int r = 0; r < 4; r++)
            if (parent[ed[r]] != 0xff) live[nl++] = r;
        int pa[2][2], np = 0;
        if (nl == 2) {
            pa[0][0] = ed[live[0]]; pa[0][1] = ed[live[1]]; np = 1;
        } else if (nl == 4) {
            /* Arcs cut off one corner each: corner ring[r] lies between
             * edges ed[r - 1] and ed[r]. Cut off the inside corners unless
             * they are joined, else the outside ones. */
            int first_in = (int)((config >> cq[ring[0]]) & 1u);   /* ring[0] = q0 */
            int cut_in = !((joined >> f) & 1u);
            /* ring positions 0 and 2 hold q0 and q3 (one diagonal). */
            int cut_even = first_in == cut_in;
            int r0 = cut_even ? 0 : 1, r1 = r0 + 2;
            pa[0][0] = ed[(r0 + 3) & 3]; pa[0][1] = ed[r0];
            pa[1][0] = ed[(r1 + 3) & 3]; pa[1][1] = ed[r1];
            np = 2;
        }
        for (int k = 0; k < np; k++) {
            int x = pa[k][0], y = pa[k][1];
            while (parent[x] != x) x = parent[x];
            while (parent[y] != y) y = parent[y];
            if (x != y) parent[x > y ? x : y] = (uint8_t)(x < y ? x : y);
        }
    }
    int n = 0;
    uint8_t label[12];
    for (int e = 0; e < 12; e++) {
        label[e] = 0xff;
        comp[e] = 0xff;
    }
    for (int e = 0; e < 12; e++) {
        if (parent[e] == 0xff) continue;
        int r = e;
        while (parent[r] != r) r = parent[r];
        if (label[r] == 0xff) label[r] = (uint8_t)n++;
        comp[e] = label[r];
    }
    return n;
}

/* 1 if both arcs of ambiguous face f belong to one piece (comp from
 * mpr__mesh_components). */
MPR__HD int mpr__mesh_face_together(int f, const MPR__PRIVATE uint8_t *comp) {
    int a = f >> 1, s = f & 1;
    int u = mpr__mesh_axis_u(a), v = mpr__mesh_axis_v(a);
    /* The face's four edges: along u at v = 0, 1 and along v at u = 0, 1,
     * all in the plane a = s. */
    int e0 = mpr__mesh_edge_of(mpr__mesh_corner(a, s, 0, 0), u);
    int e1 = mpr__mesh_edge_of(mpr__mesh_corner(a, s, 0, 1), u);
    int e2 = mpr__mesh_edge_of(mpr__mesh_corner(a, s, 0, 0), v);
    int e3 = mpr__mesh_edge_of(mpr__mesh_corner(a, s, 1, 0), v);
    return comp[e0] == comp[e1] && comp[e1] == comp[e2] && comp[e2] == comp[e3];
}

#endif /* MPR_MESH_GRID_H */
