/*
 * stream-feed.h - feeds bytes to mpr_tree_read_fd in chunks of a chosen
 * size: a thread writes them to a SOCK_SEQPACKET socket, whose every
 * read() returns exactly one write, so the reader sees the input arrive
 * exactly `chunk` bytes at a time. Optionally the writer then repeats a
 * pattern for ever (until the reader gives up and closes its end), and
 * counts the bytes it got rid of: that shows how far a reader read.
 *
 *   feed_spec f = {data, len, chunk};         // .tail/.tail_len: repeat
 *   mpr_status st = feed_read(&f, fmt, flags, max_bytes, &tree, msg, sizeof msg);
 *   f.written                                  // bytes the reader took
 *
 * What to feed is often a file read whole: slurp.h.
 */
#ifndef MPR_STREAM_FEED_H
#define MPR_STREAM_FEED_H

#include "mpr.h"
#include "slurp.h"

#include <errno.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <unistd.h>

typedef struct feed_spec {
    const char *data;
    size_t len;
    size_t chunk;           /* bytes per message (>= 1) */
    const char *tail;       /* repeated for ever after data when not NULL */
    size_t tail_len;
    size_t written;         /* out: bytes sent before the reader closed */
    int fd;                 /* the writer's end */
} feed_spec;

static int feed__send(feed_spec *f, const char *p, size_t n) {
    while (n > 0) {
        size_t k = n < f->chunk ? n : f->chunk;
        ssize_t r = send(f->fd, p, k, MSG_NOSIGNAL);
        if (r < 0 && errno == EINTR) continue;
        if (r < 0) return -1;
        f->written += (size_t)r;
        p += r;
        n -= (size_t)r;
    }
    return 0;
}

static void *feed__writer(void *arg) {
    feed_spec *f = arg;
    if (feed__send(f, f->data, f->len) == 0 && f->tail)
        while (feed__send(f, f->tail, f->tail_len) == 0) {}
    shutdown(f->fd, SHUT_WR);
    return NULL;
}

/* Reads f's bytes with mpr_tree_read_fd (name "<feed>"); msg gets the
 * message on failure. MPR_ERR_INTERNAL if the plumbing fails. */
static mpr_status feed_read(feed_spec *f, mpr_format fmt, unsigned flags, size_t max_bytes,
                            mpr_tree **out, char *msg, size_t msgn) {
    int sv[2];
    *out = NULL;
    msg[0] = 0;
    f->written = 0;
    if (f->chunk == 0) f->chunk = 1;
    if (socketpair(AF_UNIX, SOCK_SEQPACKET, 0, sv) != 0) return MPR_ERR_INTERNAL;
    f->fd = sv[1];
    pthread_t th;
    if (pthread_create(&th, NULL, feed__writer, f) != 0) {
        close(sv[0]);
        close(sv[1]);
        return MPR_ERR_INTERNAL;
    }
    mpr_status st = mpr_tree_read_fd(sv[0], "<feed>", fmt, flags, max_bytes, out);
    if (st != MPR_OK) snprintf(msg, msgn, "%s", mpr_errmsg());
    /* The writer stops at EPIPE once this end is closed. */
    close(sv[0]);
    pthread_join(th, NULL);
    close(sv[1]);
    return st;
}

#endif /* MPR_STREAM_FEED_H */
