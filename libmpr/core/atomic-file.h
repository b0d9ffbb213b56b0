/*
 * atomic-file.h - output files that appear whole or not at all. Every
 * writer of the library (PNG images, saved models, meshes) goes through
 * this, so that a full disk, a failing device, a crash or a signal during
 * the write never leaves a truncated file and never destroys the previous
 * one.
 *
 *     mpr__afile a;
 *     if ((st = mpr__afile_open(&a, path)) != MPR_OK) return st;
 *     mpr__afile_put(&a, bytes, n);           // as often as needed
 *     mpr__afile_printf(&a, "%d\n", 42);      // errors are sticky
 *     return mpr__afile_commit(&a);           // or mpr__afile_abort(&a)
 *
 * A regular file (or a new name) is written as a temporary file in the
 * same directory, ".NAME.tmp-PID-N", created with mode 0666 less the
 * umask (or the mode of the file it replaces), then flushed, fsync'ed,
 * renamed onto NAME, and the directory is fsync'ed. Any failure removes
 * the temporary and leaves NAME as it was. A symbolic link is followed:
 * the file it names is replaced, the link stays. An existing target that
 * is not a regular file (a character device such as /dev/null or
 * /dev/full, a FIFO) is written in place, since it cannot be renamed onto;
 * errors are still reported. A writer killed by a signal leaves its
 * temporary behind (NAME itself is intact); nothing else ever does.
 * Renaming replaces the directory entry, so other hard links to the old
 * file keep the old contents, and the new file belongs to the writer.
 *
 * Failures are recorded with mpr__fail as "PATH: what: strerror(errno)"
 * and returned as MPR_ERR_IO (MPR_ERR_NOMEM when memory runs out).
 * THREADS: one mpr__afile is used by one thread; different ones may be
 * used concurrently (temporary names never collide).
 */
#ifndef MPR_ATOMIC_FILE_H
#define MPR_ATOMIC_FILE_H

#include "mpr.h"

#include <stddef.h>

typedef struct mpr__afile {
    int fd;                 /* -1 once closed */
    int err;                /* the first errno of a failed write; 0: none */
    int in_place;           /* 1: writing the target itself (not a regular file) */
    int borrowed;           /* 1: fd belongs to the caller (mpr__afile_open_fd) */
    char *path;             /* the target (after following a link), for messages */
    char *tmp;              /* the temporary; NULL when in_place */
    char *dir;              /* the directory holding path (synced after the rename) */
    unsigned char *buf;     /* output buffer */
    size_t n;               /* bytes in buf */
} mpr__afile;

/* Starts writing `path`. On failure nothing exists to release and nothing
 * was created. */
mpr_status mpr__afile_open(mpr__afile *a, const char *path);

/* Starts writing to the open descriptor fd (borrowed: never closed,
 * synced or renamed), e.g. standard output; `name` is used in messages.
 * Commit flushes; abort only drops what is buffered. */
mpr_status mpr__afile_open_fd(mpr__afile *a, int fd, const char *name);

/* Appends n bytes. Returns 0, or -1 once any write has failed (the errno
 * is kept for mpr__afile_commit's message; later calls do nothing). */
int mpr__afile_put(mpr__afile *a, const void *p, size_t n);

/* Appends printf-formatted text; 0 or -1 as mpr__afile_put. */
int mpr__afile_printf(mpr__afile *a, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

/* Records that the caller's own encoding failed with `err` (an errno
 * value, or 0 for EIO), so that commit fails; for writers whose errors
 * arrive by other roads (libpng's callbacks). */
void mpr__afile_set_error(mpr__afile *a, int err);

/* Finishes: flush, fsync, close, rename, fsync of the directory. On any
 * failure the temporary is removed, the target is left as it was, and the
 * status says why. Always releases a (commit or abort, never both). */
mpr_status mpr__afile_commit(mpr__afile *a);

/* Gives up: closes and removes the temporary, leaves the target as it
 * was, releases a. Records nothing. Safe to call on a released file. */
void mpr__afile_abort(mpr__afile *a);

/* Writes len bytes as the whole new contents of path (open, put,
 * commit). */
mpr_status mpr__afile_write(const char *path, const void *data, size_t len);

#endif /* MPR_ATOMIC_FILE_H */
