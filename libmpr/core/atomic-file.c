/*
 * atomic-file.c - output files that appear whole or not at all (see
 * atomic-file.h): a temporary beside the target, fsync, rename, fsync of
 * the directory; the temporary is removed on every failure.
 */
#include "config.h"
#include "core/atomic-file.h"
#include "core/errors.h"

#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <stdarg.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <unistd.h>

#ifndef O_CLOEXEC
#define O_CLOEXEC 0
#endif

#define MPR__AFILE_BUF ((size_t)1 << 16)

/* Temporary names are ".NAME.tmp-PID-N"; N is unique in the process. */
static atomic_uint mpr__afile_serial;

static void mpr__afile_release(mpr__afile *a) {
    mpr__free(a->path);
    mpr__free(a->tmp);
    mpr__free(a->dir);
    mpr__free(a->buf);
    memset(a, 0, sizeof *a);
    a->fd = -1;
}

static char *mpr__strdup(const char *s) {
    size_t n = strlen(s) + 1;
    char *p = mpr__malloc(n);
    if (p) memcpy(p, s, n);
    return p;
}

/* The directory part of path ("." when there is none). */
static char *mpr__dirname(const char *path) {
    const char *slash = strrchr(path, '/');
    if (!slash) return mpr__strdup(".");
    if (slash == path) return mpr__strdup("/");
    size_t n = (size_t)(slash - path);
    char *d = mpr__malloc(n + 1);
    if (!d) return NULL;
    memcpy(d, path, n);
    d[n] = '\0';
    return d;
}

/* Creates the temporary beside a->path; sets a->tmp and a->fd. Returns 0
 * or an errno value. */
static int mpr__afile_create(mpr__afile *a) {
    const char *slash = strrchr(a->path, '/');
    size_t dirn = slash ? (size_t)(slash - a->path) + 1 : 0;
    const char *base = a->path + dirn;
    /* Keep the name within NAME_MAX whatever the target's length. */
    size_t basen = strlen(base);
    if (basen > 200) basen = 200;
    size_t cap = dirn + basen + 64;
    a->tmp = mpr__malloc(cap);
    if (!a->tmp) return ENOMEM;
    for (int tries = 0; tries < 100; tries++) {
        unsigned k = atomic_fetch_add(&mpr__afile_serial, 1);
        snprintf(a->tmp, cap, "%.*s.%.*s.tmp-%ld-%u", (int)dirn, a->path, (int)basen, base,
                 (long)getpid(), k);
        a->fd = open(a->tmp, O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC | O_NOCTTY, 0666);
        if (a->fd >= 0) return 0;
        if (errno != EEXIST && errno != EINTR) return errno;
    }
    return EEXIST;
}

mpr_status mpr__afile_open(mpr__afile *a, const char *path) {
    if (!a) return mpr__fail(MPR_ERR_INVALID, "mpr__afile_open: file is NULL");
    memset(a, 0, sizeof *a);
    a->fd = -1;
    if (!path || !*path) return mpr__fail(MPR_ERR_INVALID, "output path is empty");
    a->buf = mpr__malloc(MPR__AFILE_BUF);
    if (!a->buf) goto nomem;
    /* Follow a link to the file it names, so that the link stays. A link
     * to nothing is replaced like a missing file. */
    struct stat st;
    if (lstat(path, &st) == 0 && S_ISLNK(st.st_mode)) {
        char *real = realpath(path, NULL);
        if (real) {
            a->path = mpr__strdup(real);
            free(real);     /* realpath's buffer comes from malloc */
        }
    }
    if (!a->path) a->path = mpr__strdup(path);
    if (!a->path) goto nomem;
    int have = stat(a->path, &st) == 0;
    if (have && S_ISDIR(st.st_mode)) {
        mpr__fail(MPR_ERR_IO, "%s: cannot write: %s", path, strerror(EISDIR));
        mpr__afile_release(a);
        return MPR_ERR_IO;
    }
    if (have && !S_ISREG(st.st_mode)) {
        /* A device or a FIFO: there is nothing to rename onto. */
        a->in_place = 1;
        do a->fd = open(a->path, O_WRONLY | O_CLOEXEC | O_NOCTTY);
        while (a->fd < 0 && errno == EINTR);
        if (a->fd < 0) {
            int e = errno;
            mpr__fail(MPR_ERR_IO, "%s: cannot open for writing: %s", path, strerror(e));
            mpr__afile_release(a);
            return MPR_ERR_IO;
        }
        return MPR_OK;
    }
    a->dir = mpr__dirname(a->path);
    if (!a->dir) goto nomem;
    int e = mpr__afile_create(a);
    if (e == ENOMEM) goto nomem;
    if (e) {
        mpr__fail(MPR_ERR_IO, "%s: cannot create: %s", path, strerror(e));
        mpr__afile_release(a);
        return MPR_ERR_IO;
    }
    /* Replacing a file keeps its permissions, as rewriting it would. */
    if (have) (void)fchmod(a->fd, st.st_mode & 07777);
    return MPR_OK;
nomem:
    mpr__afile_release(a);
    return mpr__fail(MPR_ERR_NOMEM, "%s: out of memory", path);
}

mpr_status mpr__afile_open_fd(mpr__afile *a, int fd, const char *name) {
    if (!a) return mpr__fail(MPR_ERR_INVALID, "mpr__afile_open_fd: file is NULL");
    memset(a, 0, sizeof *a);
    a->fd = -1;
    if (fd < 0) return mpr__fail(MPR_ERR_INVALID, "bad file descriptor %d", fd);
    a->buf = mpr__malloc(MPR__AFILE_BUF);
    a->path = mpr__strdup(name ? name : "<output>");
    if (!a->buf || !a->path) {
        mpr__afile_release(a);
        return mpr__fail(MPR_ERR_NOMEM, "%s: out of memory", name ? name : "<output>");
    }
    a->fd = fd;
    a->in_place = 1;
    a->borrowed = 1;
    return MPR_OK;
}

/* Writes all of p, retrying after signals and short writes. */
static int mpr__write_all(mpr__afile *a, const unsigned char *p, size_t n) {
    while (n > 0) {
        ssize_t k = write(a->fd, p, n);
        if (k < 0) {
            if (errno == EINTR) continue;
            a->err = errno ? errno : EIO;
            return -1;
        }
        if (k == 0) { a->err = EIO; return -1; }
        p += k;
        n -= (size_t)k;
    }
    return 0;
}

static int mpr__afile_flush(mpr__afile *a) {
    if (a->err) return -1;
    if (a->n == 0) return 0;
    size_t n = a->n;
    a->n = 0;
    return mpr__write_all(a, a->buf, n);
}

int mpr__afile_put(mpr__afile *a, const void *p, size_t n) {
    if (!a || a->fd < 0 || a->err) return -1;
    const unsigned char *s = p;
    if (n > MPR__AFILE_BUF - a->n) {
        if (mpr__afile_flush(a) != 0) return -1;
        if (n >= MPR__AFILE_BUF) return mpr__write_all(a, s, n);
    }
    memcpy(a->buf + a->n, s, n);
    a->n += n;
    return 0;
}

int mpr__afile_printf(mpr__afile *a, const char *fmt, ...) {
    if (!a || a->fd < 0 || a->err) return -1;
    char tmp[512];
    va_list ap;
    va_start(ap, fmt);
    int k = vsnprintf(tmp, sizeof tmp, fmt, ap);
    va_end(ap);
    if (k < 0) { a->err = EINVAL; return -1; }
    if ((size_t)k < sizeof tmp) return mpr__afile_put(a, tmp, (size_t)k);
    char *big = mpr__malloc((size_t)k + 1);
    if (!big) { a->err = ENOMEM; return -1; }
    va_start(ap, fmt);
    vsnprintf(big, (size_t)k + 1, fmt, ap);
    va_end(ap);
    int r = mpr__afile_put(a, big, (size_t)k);
    mpr__free(big);
    return r;
}

void mpr__afile_set_error(mpr__afile *a, int err) {
    if (a && !a->err) a->err = err ? err : EIO;
}

/* fsync of the directory dir, so that the rename is on disk.
 * File systems that cannot sync a directory say EINVAL (or the like):
 * there is nothing more to do there. Returns 0 or an errno value. */
static int mpr__sync_dir(const char *dir) {
    int fd = open(dir, O_RDONLY | O_CLOEXEC
#ifdef O_DIRECTORY
                  | O_DIRECTORY
#endif
                  );
    if (fd < 0) return 0;       /* an unreadable directory: cannot be synced */
    int e = 0;
    if (fsync(fd) != 0 && errno != EINVAL && errno != EROFS && errno != EBADF
#ifdef ENOTSUP
        && errno != ENOTSUP
#endif
#ifdef EOPNOTSUPP
        && errno != EOPNOTSUPP
#endif
        )
        e = errno;
    close(fd);
    return e;
}

mpr_status mpr__afile_commit(mpr__afile *a) {
    if (!a || (a->fd < 0 && !a->path))
        return mpr__fail(MPR_ERR_INVALID, "mpr__afile_commit: the file is not open");
    mpr__afile_flush(a);
    if (a->borrowed) {
        mpr_status st = MPR_OK;
        if (a->err) st = mpr__fail(MPR_ERR_IO, "%s: write failed: %s", a->path, strerror(a->err));
        mpr__afile_release(a);
        return st;
    }
    /* Devices have no data of their own to sync (and often refuse). */
    if (!a->err && !a->in_place && fsync(a->fd) != 0) a->err = errno;
    if (close(a->fd) != 0 && errno != EINTR && !a->err) a->err = errno;
    a->fd = -1;
    mpr_status st = MPR_OK;
    if (a->err) {
        st = mpr__fail(MPR_ERR_IO, "%s: write failed: %s", a->path, strerror(a->err));
        if (a->tmp) unlink(a->tmp);
    } else if (a->tmp) {
        if (rename(a->tmp, a->path) != 0) {
            int e = errno;
            unlink(a->tmp);
            st = mpr__fail(MPR_ERR_IO, "%s: cannot replace it: %s", a->path, strerror(e));
        } else {
            int e = mpr__sync_dir(a->dir);
            if (e)
                st = mpr__fail(MPR_ERR_IO, "%s: written, but its directory could not be "
                               "synced: %s", a->path, strerror(e));
        }
    }
    mpr__afile_release(a);
    return st;
}

void mpr__afile_abort(mpr__afile *a) {
    if (!a) return;
    if (a->fd >= 0 && !a->borrowed) close(a->fd);
    if (a->tmp) unlink(a->tmp);
    mpr__afile_release(a);
}

mpr_status mpr__afile_write(const char *path, const void *data, size_t len) {
    mpr__afile a;
    mpr_status st = mpr__afile_open(&a, path);
    if (st != MPR_OK) return st;
    mpr__afile_put(&a, data, len);
    return mpr__afile_commit(&a);
}

MPR_API mpr_status mpr_file_write(const char *path, const void *data, size_t len) {
    if (!path) return mpr__fail(MPR_ERR_INVALID, "mpr_file_write: path is NULL");
    if (!data && len > 0) return mpr__fail(MPR_ERR_INVALID, "mpr_file_write: data is NULL");
    return mpr__afile_write(path, data ? data : "", len);
}
