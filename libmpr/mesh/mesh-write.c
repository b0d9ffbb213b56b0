/*
 * mesh-write.c - binary STL, OBJ and binary PLY files of a mesh, written
 * atomically: into a new file beside the target (created with O_EXCL, so
 * the umask applies as for any new file), flushed with fsync, then renamed
 * over the target; on any failure the temporary is removed and the target
 * is left as it was.
 */
#include "config.h"
#include "core/errors.h"

#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <unistd.h>

typedef struct mpr__afile {
    FILE *f;
    char *tmp;
    const char *path;
} mpr__afile;

static atomic_uint mpr__tmp_counter;

static mpr_status mpr__afile_open(mpr__afile *af, const char *path) {
    memset(af, 0, sizeof *af);
    af->path = path;
    size_t n = strlen(path) + 48;
    af->tmp = mpr__malloc(n);
    if (!af->tmp) return mpr__fail(MPR_ERR_NOMEM, "out of memory writing %s", path);
    int fd = -1;
    for (int tries = 0; tries < 100 && fd < 0; tries++) {
        snprintf(af->tmp, n, "%s.tmp%ld.%u", path, (long)getpid(), atomic_fetch_add(&mpr__tmp_counter, 1));
        fd = open(af->tmp, O_WRONLY | O_CREAT | O_EXCL, 0666);
        if (fd < 0 && errno != EEXIST) break;
    }
    if (fd < 0) {
        int e = errno;
        mpr__free(af->tmp);
        af->tmp = NULL;
        return mpr__fail(MPR_ERR_IO, "%s: %s", path, strerror(e));
    }
    af->f = fdopen(fd, "wb");
    if (!af->f) {
        int e = errno;
        close(fd);
        unlink(af->tmp);
        mpr__free(af->tmp);
        af->tmp = NULL;
        return mpr__fail(MPR_ERR_IO, "%s: %s", path, strerror(e));
    }
    return MPR_OK;
}

/* Finishes the file: flush, fsync, close, rename (ok != 0), or removes
 * the temporary (ok == 0, or any step fails). */
static mpr_status mpr__afile_close(mpr__afile *af, int ok) {
    int e = 0;
    if (ok && (fflush(af->f) != 0 || ferror(af->f))) e = errno ? errno : EIO;
    if (ok && !e && fsync(fileno(af->f)) != 0) e = errno;
    if (fclose(af->f) != 0 && ok && !e) e = errno ? errno : EIO;
    af->f = NULL;
    if (ok && !e && rename(af->tmp, af->path) != 0) e = errno;
    if (!ok || e) unlink(af->tmp);
    mpr__free(af->tmp);
    af->tmp = NULL;
    if (!ok) return MPR_ERR_IO;
    if (e) return mpr__fail(MPR_ERR_IO, "%s: %s", af->path, strerror(e));
    return MPR_OK;
}

static void mpr__le32(unsigned char *p, uint32_t v) {
    p[0] = (unsigned char)v; p[1] = (unsigned char)(v >> 8);
    p[2] = (unsigned char)(v >> 16); p[3] = (unsigned char)(v >> 24);
}

static void mpr__lef(unsigned char *p, float f) {
    uint32_t u;
    memcpy(&u, &f, 4);
    mpr__le32(p, u);
}

static int mpr__write_stl(FILE *f, const mpr_mesh *m) {
    unsigned char head[84];
    memset(head, 0, sizeof head);
    snprintf((char *)head, 80, "binary STL written by libmpr %s", mpr_version());
    mpr__le32(head + 80, (uint32_t)m->triangle_count);
    if (fwrite(head, 1, 84, f) != 84) return -1;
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
        if (fwrite(rec, 1, 50, f) != 50) return -1;
    }
    return 0;
}

static int mpr__write_obj(FILE *f, const mpr_mesh *m) {
    if (fprintf(f, "# written by libmpr %s: %zu vertices, %zu triangles\n", mpr_version(),
                m->vertex_count, m->triangle_count) < 0)
        return -1;
    for (size_t v = 0; v < m->vertex_count; v++)
        if (fprintf(f, "v %.9g %.9g %.9g\n", m->vertices[3 * v], m->vertices[3 * v + 1],
                    m->vertices[3 * v + 2]) < 0)
            return -1;
    for (size_t t = 0; t < m->triangle_count; t++)
        if (fprintf(f, "f %lu %lu %lu\n", (unsigned long)m->triangles[3 * t] + 1,
                    (unsigned long)m->triangles[3 * t + 1] + 1, (unsigned long)m->triangles[3 * t + 2] + 1) < 0)
            return -1;
    return 0;
}

static int mpr__write_ply(FILE *f, const mpr_mesh *m) {
    if (fprintf(f, "ply\nformat binary_little_endian 1.0\ncomment written by libmpr %s\n"
                "element vertex %zu\nproperty float x\nproperty float y\nproperty float z\n"
                "element face %zu\nproperty list uchar uint vertex_indices\nend_header\n",
                mpr_version(), m->vertex_count, m->triangle_count) < 0)
        return -1;
    unsigned char rec[13];
    for (size_t v = 0; v < m->vertex_count; v++) {
        for (int d = 0; d < 3; d++) mpr__lef(rec + 4 * d, m->vertices[3 * v + d]);
        if (fwrite(rec, 1, 12, f) != 12) return -1;
    }
    for (size_t t = 0; t < m->triangle_count; t++) {
        rec[0] = 3;
        for (int j = 0; j < 3; j++) mpr__le32(rec + 1 + 4 * j, m->triangles[3 * t + j]);
        if (fwrite(rec, 1, 13, f) != 13) return -1;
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
    int rc = fmt == MPR_MESH_STL ? mpr__write_stl(af.f, m)
           : fmt == MPR_MESH_OBJ ? mpr__write_obj(af.f, m) : mpr__write_ply(af.f, m);
    if (rc != 0) {
        int e = errno ? errno : EIO;
        mpr__afile_close(&af, 0);
        return mpr__fail(MPR_ERR_IO, "%s: %s", path, strerror(e));
    }
    return mpr__afile_close(&af, 1);
}
