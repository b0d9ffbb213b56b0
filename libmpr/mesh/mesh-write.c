/*
 * mesh-write.c - binary STL, OBJ and binary PLY files of a mesh, written
 * atomically through core/atomic-file.h: a temporary beside the target,
 * flushed, fsync'ed and renamed over it; on any failure the target is left
 * as it was.
 */
#include "config.h"
#include "core/atomic-file.h"
#include "core/errors.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

static void mpr__le32(unsigned char *p, uint32_t v) {
    p[0] = (unsigned char)v; p[1] = (unsigned char)(v >> 8);
    p[2] = (unsigned char)(v >> 16); p[3] = (unsigned char)(v >> 24);
}

static void mpr__lef(unsigned char *p, float f) {
    uint32_t u;
    memcpy(&u, &f, 4);
    mpr__le32(p, u);
}

static int mpr__write_stl(mpr__afile *f, const mpr_mesh *m) {
    unsigned char head[84];
    memset(head, 0, sizeof head);
    snprintf((char *)head, 80, "binary STL written by libmpr %s", mpr_version());
    mpr__le32(head + 80, (uint32_t)m->triangle_count);
    if (mpr__afile_put(f, head, 84) != 0) return -1;
    unsigned char rec[50];
    for (size_t t = 0; t < m->triangle_count; t++) {
        const float *p[3];
        for (int j = 0; j < 3; j++) p[j] = m->vertices + 3 * (size_t)m->triangles[3 * t + j];
        double u[3], v[3], n[3];
        for (int d = 0; d < 3; d++) { u[d] = (double)p[1][d] - p[0][d]; v[d] = (double)p[2][d] - p[0][d]; }
        n[0] = u[1] * v[2] - u[2] * v[1];
        n[1] = u[2] * v[0] - u[0] * v[2];
        n[2] = u[0] * v[1] - u[1] * v[0];
        double l = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        for (int d = 0; d < 3; d++) mpr__lef(rec + 4 * d, l > 0.0 ? (float)(n[d] / l) : 0.0f);
        for (int j = 0; j < 3; j++)
            for (int d = 0; d < 3; d++) mpr__lef(rec + 12 + 12 * j + 4 * d, p[j][d]);
        rec[48] = rec[49] = 0;
        if (mpr__afile_put(f, rec, 50) != 0) return -1;
    }
    return 0;
}

static int mpr__write_obj(mpr__afile *f, const mpr_mesh *m) {
    if (mpr__afile_printf(f, "# written by libmpr %s: %zu vertices, %zu triangles\n", mpr_version(),
                          m->vertex_count, m->triangle_count) != 0)
        return -1;
    for (size_t v = 0; v < m->vertex_count; v++)
        if (mpr__afile_printf(f, "v %.9g %.9g %.9g\n", m->vertices[3 * v], m->vertices[3 * v + 1],
                              m->vertices[3 * v + 2]) != 0)
            return -1;
    for (size_t t = 0; t < m->triangle_count; t++)
        if (mpr__afile_printf(f, "f %lu %lu %lu\n", (unsigned long)m->triangles[3 * t] + 1,
                              (unsigned long)m->triangles[3 * t + 1] + 1,
                              (unsigned long)m->triangles[3 * t + 2] + 1) != 0)
            return -1;
    return 0;
}

static int mpr__write_ply(mpr__afile *f, const mpr_mesh *m) {
    if (mpr__afile_printf(f, "ply\nformat binary_little_endian 1.0\ncomment written by libmpr %s\n"
                          "element vertex %zu\nproperty float x\nproperty float y\nproperty float z\n"
                          "element face %zu\nproperty list uchar uint vertex_indices\nend_header\n",
                          mpr_version(), m->vertex_count, m->triangle_count) != 0)
        return -1;
    unsigned char rec[13];
    for (size_t v = 0; v < m->vertex_count; v++) {
        for (int d = 0; d < 3; d++) mpr__lef(rec + 4 * d, m->vertices[3 * v + d]);
        if (mpr__afile_put(f, rec, 12) != 0) return -1;
    }
    for (size_t t = 0; t < m->triangle_count; t++) {
        rec[0] = 3;
        for (int j = 0; j < 3; j++) mpr__le32(rec + 1 + 4 * j, m->triangles[3 * t + j]);
        if (mpr__afile_put(f, rec, 13) != 0) return -1;
    }
    return 0;
}

static int mpr__ends_with_ci(const char *s, const char *suf) {
    size_t n = strlen(s), k = strlen(suf);
    return n >= k && strcasecmp(s + n - k, suf) == 0;
}

MPR_API mpr_status mpr_mesh_write(const mpr_mesh *m, const char *path, mpr_mesh_format fmt) {
    if (!m || !path || !*path) return mpr__fail(MPR_ERR_INVALID, "mpr_mesh_write: bad argument");
    if ((m->vertex_count && !m->vertices) || (m->triangle_count && !m->triangles))
        return mpr__fail(MPR_ERR_INVALID, "mpr_mesh_write: the mesh has counts but no arrays");
    for (size_t i = 0; i < 3 * m->triangle_count; i++)
        if (m->triangles[i] >= m->vertex_count)
            return mpr__fail(MPR_ERR_INVALID, "mpr_mesh_write: triangle %zu refers to vertex %lu of %zu",
                             i / 3, (unsigned long)m->triangles[i], m->vertex_count);
    if (fmt == MPR_MESH_AUTO) {
        if (mpr__ends_with_ci(path, ".stl")) fmt = MPR_MESH_STL;
        else if (mpr__ends_with_ci(path, ".obj")) fmt = MPR_MESH_OBJ;
        else if (mpr__ends_with_ci(path, ".ply")) fmt = MPR_MESH_PLY;
        else return mpr__fail(MPR_ERR_INVALID, "%s: unknown mesh format (use .stl, .obj or .ply)", path);
    }
    if (fmt != MPR_MESH_STL && fmt != MPR_MESH_OBJ && fmt != MPR_MESH_PLY)
        return mpr__fail(MPR_ERR_INVALID, "mpr_mesh_write: unknown format %d", (int)fmt);
    if (fmt == MPR_MESH_STL && m->triangle_count > UINT32_MAX)
        return mpr__fail(MPR_ERR_LIMIT, "%s: binary STL holds at most 2^32 - 1 triangles", path);
    mpr__afile af;
    mpr_status st = mpr__afile_open(&af, path);
    if (st != MPR_OK) return st;
    /* A failed put is sticky: commit reports it and removes the temporary. */
    if (fmt == MPR_MESH_STL) mpr__write_stl(&af, m);
    else if (fmt == MPR_MESH_OBJ) mpr__write_obj(&af, m);
    else mpr__write_ply(&af, m);
    return mpr__afile_commit(&af);
}
