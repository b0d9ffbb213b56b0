/*
 * test-stream.c - reading models as they arrive (mpr_tree_read_fd,
 * mpr_tree_load): the same tree or the same message as mpr_tree_parse of
 * the whole input, whatever the chunks (the seed corpora, the fuzzers'
 * regression inputs, every truncation and many one-byte changes of them,
 * the shared models); reading stops at the first error of an endless
 * input (/dev/zero, an endless pipe on standard input, garbage after a
 * complete model); the size limit; read errors; failing allocations.
 */
#include "mpr.h"
#include "tap.h"
#include "alloc-hook.h"
#include "stream-feed.h"
#include "tree-equiv.h"

#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#ifndef __has_feature
#define __has_feature(x) 0
#endif
#if defined(__SANITIZE_ADDRESS__) || __has_feature(address_sanitizer)
#define UNDER_ASAN 1
#else
#define UNDER_ASAN 0
#endif


/* ---- the same result, chunk by chunk ---------------------------------- */

static long compared, mismatched;

/* Parses data whole and through the socket in chunks; 1 if they agree on
 * the status, the tree and the message ("<feed>:" + the parse's). */
static int same(const char *data, size_t len, mpr_format fmt, unsigned flags, size_t chunk,
                const char *what) {
    mpr_tree *a = NULL, *b = NULL;
    mpr_status sa = mpr_tree_parse(data, len, fmt, flags, &a);
    char ma[1100];
    snprintf(ma, sizeof ma, "<feed>:%s", sa == MPR_OK ? "" : mpr_errmsg());
    char mb[1100];
    feed_spec f = {data, len, chunk, NULL, 0, 0, -1};
    mpr_status sb = feed_read(&f, fmt, flags, 0, &b, mb, sizeof mb);
    int good = sa == sb && (sa == MPR_OK ? tree_equiv_named(a, b) : strcmp(ma, mb) == 0);
    compared++;
    if (!good) {
        mismatched++;
        if (mismatched <= 10)
            diag("%s (format %d, flags %u, chunk %zu): whole %s \"%s\", streamed %s \"%s\"", what,
                 (int)fmt, flags, chunk, mpr_status_name(sa), ma, mpr_status_name(sb), mb);
    }
    mpr_tree_unref(a);
    mpr_tree_unref(b);
    return good;
}

static const char *const corpus_dirs[] = {"corpus-sexp", "corpus-vm", "corpus-frep", "regress"};

static void test_corpora(void) {
    const char *top = getenv("top_srcdir");
    char base[1024];
    snprintf(base, sizeof base, "%s/tests/fuzz", top && *top ? top : ".");
    static const size_t chunks[] = {1, 2, 4, 64, 4096};
    static const char subst[] = {'\n', ' ', ')', '(', '#', ';', '"', '\\', 0, (char)0xff};
    long files = 0, before = mismatched;
    long cmp_before = compared;
    for (size_t d = 0; d < sizeof corpus_dirs / sizeof *corpus_dirs; d++) {
        char dpath[1200];
        snprintf(dpath, sizeof dpath, "%s/%s", base, corpus_dirs[d]);
        DIR *dir = opendir(dpath);
        if (!dir) continue;
        struct dirent *e;
        while ((e = readdir(dir))) {
            if (e->d_name[0] == '.') continue;
            char path[2400];
            snprintf(path, sizeof path, "%s/%s", dpath, e->d_name);
            size_t len;
            char *buf = slurp(path, &len);
            if (!buf) continue;
            files++;
            mpr_format own = strstr(e->d_name, ".sexp") ? MPR_FORMAT_SEXP
                           : strstr(e->d_name, ".vm") ? MPR_FORMAT_VM : MPR_FORMAT_FREP;
            /* Whole, every format and every chunk size. */
            static const mpr_format fmts[] = {MPR_FORMAT_AUTO, MPR_FORMAT_SEXP, MPR_FORMAT_VM,
                                              MPR_FORMAT_FREP};
            for (int k = 0; k < 4; k++)
                for (size_t c = 0; c < sizeof chunks / sizeof *chunks; c++)
                    same(buf, len, fmts[k], 0, chunks[c], path);
            if (own == MPR_FORMAT_FREP)
                for (unsigned fl = 1; fl <= 2; fl++) same(buf, len, own, fl, 1, path);
            /* Every truncation, one byte at a time (or two, sniffed). */
            for (size_t n = 0; n < len; n++)
                same(buf, n, n % 4 ? own : MPR_FORMAT_AUTO, 0, n % 4 ? 1 : 2, path);
            /* One byte changed at every place, to a byte that matters to
             * some reader (the fuzzers try all the others). */
            char *m = malloc(len ? len : 1);
            for (size_t i = 0; i < len; i++) {
                memcpy(m, buf, len);
                m[i] = subst[(i + files) % sizeof subst];
                same(m, len, own, 0, 1, path);
            }
            free(m);
            free(buf);
        }
        closedir(dir);
    }
    ok(files >= 15 && mismatched == before,
       "%ld corpus files, their truncations and one-byte changes: streaming in chunks of "
       "1..4096 bytes gives the whole parse's tree or message (%ld comparisons)", files,
       compared - cmp_before);
}

static void test_models(void) {
    const char *dir = tap_models_dir();
    if (!dir) {
        tap_skip(1, "MPR_MODELS is not set");
        return;
    }
    static const char *names[] = {"text.vm", "text.sexp", "text.frep", "gears-2d.vm",
                                  "bear.sexp", "bear.frep", "prospero.vm"};
    long before = mismatched, n = 0;
    for (size_t i = 0; i < sizeof names / sizeof *names; i++) {
        char path[1024];
        snprintf(path, sizeof path, "%s/%s", dir, names[i]);
        size_t len;
        char *buf = slurp(path, &len);
        if (!buf) continue;
        n++;
        same(buf, len, MPR_FORMAT_AUTO, 0, 64, path);
        same(buf, len, MPR_FORMAT_AUTO, 0, 4096, path);
        /* Cut in the middle: an error at the end, found the same way. */
        same(buf, len / 2, MPR_FORMAT_AUTO, 0, 64, path);
        free(buf);
    }
    ok(n == 7 && mismatched == before, "shared models, whole and cut in half, streamed in chunks "
       "of 64 and 4096 bytes: the same trees and messages (%ld files)", n);
}

/* ---- stopping at the first error -------------------------------------- */

/* An endless input: a prefix, then a pattern for ever. Reading must fail
 * with `want` in the message, having taken little of it. */
static void endless(const char *prefix, size_t plen, const char *tail, size_t tlen,
                    mpr_format fmt, const char *want, const char *what) {
    feed_spec f = {prefix, plen, 4096, tail, tlen, 0, -1};
    mpr_tree *t = NULL;
    char msg[1100];
    mpr_status st = feed_read(&f, fmt, 0, 0, &t, msg, sizeof msg);
    /* The socket holds a few hundred KiB; the reader's first chunks are
     * 64 KiB. */
    ok(st == MPR_ERR_PARSE && !t && strstr(msg, want) && f.written < (4u << 20),
       "%s: fails after %zu bytes (%s)", what, f.written, msg);
    mpr_tree_unref(t);
}

static void test_endless(void) {
    static const char zeros[4096];
    endless("", 0, zeros, sizeof zeros, MPR_FORMAT_AUTO, "<feed>:1:1: unexpected byte 0x00",
            "endless zeros");
    endless("(+ x y)\n", 8, "z ", 2, MPR_FORMAT_AUTO, "<feed>:2:1: unexpected text after",
            "a model and then endless text");
    endless("(- x", 4, " y", 2, MPR_FORMAT_SEXP, "too many operands", "an endless list of a "
            "binary operator");
    endless("_0 var-x\n", 9, "_0 var-x\n", 9, MPR_FORMAT_VM, "<feed>:2:1: duplicate id '_0'",
            "an SSA id defined again, endlessly");
    endless("_0 var-x\n_1 ", 12, "\x01", 1, MPR_FORMAT_VM, "<feed>:2:4: unexpected byte 0x01",
            "an SSA line of control bytes without end");
    endless("T\"\"\"\"", 5, "\xee", 1, MPR_FORMAT_FREP, "<feed>:5: unknown opcode 238",
            "an archive of unknown opcodes");
    /* Free variables (the formats' newer syntax) stop at the first error
     * the same way. */
    endless("(+ (var a 1) ", 13, "(var a 2) ", 10, MPR_FORMAT_SEXP,
            "<feed>:1:21: variable 'a' has the value 1 (given at 1:9)",
            "a variable given another value, endlessly");
    endless("(var a 1", 8, "1", 1, MPR_FORMAT_SEXP,
            "<feed>:1:8: number longer than 128 characters", "a variable's endless value");
    endless("_0 var a 1\n", 11, "_1 var a 2\n", 11, MPR_FORMAT_VM,
            "<feed>:2:10: variable 'a' has the value 1", "SSA: a variable given another value");
    endless("_0 var a 1", 10, "1", 1, MPR_FORMAT_VM,
            "<feed>:1:10: number longer than 128 characters", "SSA: a variable's endless value");
    endless("_0 const -", 10, "7", 1, MPR_FORMAT_VM,
            "<feed>:1:10: number longer than 128 characters", "SSA: an endless constant");
    /* Text longer than the limit: fails at the limit, not at the end. */
    feed_spec f = {";", 1, 4096, "comment ", 8, 0, -1};
    mpr_tree *t = NULL;
    char msg[1100];
    mpr_status st = feed_read(&f, MPR_FORMAT_AUTO, 0, 1 << 20, &t, msg, sizeof msg);
    ok(st == MPR_ERR_LIMIT && !t && strstr(msg, "<feed>: the input is larger than the limit of "
       "1048576 bytes") && f.written < (5u << 20),
       "an endless comment stops at the limit (%zu bytes read: %s)", f.written, msg);
}

static void test_limit(void) {
    /* Exactly the limit is fine, one byte more is not. */
    char text[64];
    int n = snprintf(text, sizeof text, "(+ x %s)", "1.25                     ");
    feed_spec f = {text, (size_t)n, 4, NULL, 0, 0, -1};
    mpr_tree *t = NULL;
    char msg[1100];
    mpr_status st = feed_read(&f, MPR_FORMAT_SEXP, 0, (size_t)n, &t, msg, sizeof msg);
    ok(st == MPR_OK && t, "input of exactly max_bytes reads (%s)", msg);
    mpr_tree_unref(t);
    t = NULL;
    st = feed_read(&f, MPR_FORMAT_SEXP, 0, (size_t)n - 1, &t, msg, sizeof msg);
    ok(st == MPR_ERR_LIMIT && !t && strstr(msg, "limit"), "one byte more fails: %s", msg);
    ok(MPR_LOAD_MAX_BYTES == ((size_t)1 << 30), "the default limit is 1 GiB");
}

/* mpr_tree_load of /dev/zero and of an endless standard input, in a child
 * with its address space limited (not under ASan, which needs far more)
 * so that reading everything would fail by running out of memory. */
static void load_child(const char *path, int stdin_fd, char *msg, size_t msgn, int *status) {
    int p[2];
    msg[0] = 0;
    *status = -1;
    if (pipe(p) != 0) return;
    pid_t pid = fork();
    if (pid == 0) {
        close(p[0]);
        if (!UNDER_ASAN) {
            struct rlimit rl = {(rlim_t)1 << 30, (rlim_t)1 << 30};
            setrlimit(RLIMIT_AS, &rl);
        }
        if (stdin_fd >= 0) dup2(stdin_fd, 0);
        mpr_tree *t = NULL;
        mpr_status st = mpr_tree_load(path, MPR_FORMAT_AUTO, 0, &t);
        char out[1100];
        int n = snprintf(out, sizeof out, "%d %s", (int)st, mpr_errmsg());
        if (write(p[1], out, (size_t)n) < 0) _exit(3);
        _exit(0);
    }
    close(p[1]);
    char in[1100];
    size_t n = 0;
    ssize_t k;
    while (n < sizeof in - 1 && (k = read(p[0], in + n, sizeof in - 1 - n)) > 0) n += (size_t)k;
    in[n] = 0;
    close(p[0]);
    waitpid(pid, NULL, 0);
    char *sp = strchr(in, ' ');
    if (sp) {
        *status = atoi(in);
        snprintf(msg, msgn, "%s", sp + 1);
    }
}

static void *zero_writer(void *arg) {
    int fd = *(int *)arg;
    static const char zeros[65536];
    while (write(fd, zeros, sizeof zeros) > 0) {}
    return NULL;
}

static void test_load_endless(void) {
    char msg[1100];
    int st;
    load_child("/dev/zero", -1, msg, sizeof msg, &st);
    ok(st == MPR_ERR_PARSE && strcmp(msg, "/dev/zero:1:1: unexpected byte 0x00") == 0,
       "mpr_tree_load(\"/dev/zero\") fails at once (%s)", msg);
    int p[2];
    if (pipe(p) == 0) {
        signal(SIGPIPE, SIG_IGN);
        pthread_t th;
        int wfd = p[1];
        if (pthread_create(&th, NULL, zero_writer, &wfd) == 0) {
            load_child("-", p[0], msg, sizeof msg, &st);
            close(p[0]);        /* the writer now fails with EPIPE */
            pthread_join(th, NULL);
            ok(st == MPR_ERR_PARSE && strcmp(msg, "<stdin>:1:1: unexpected byte 0x00") == 0,
               "an endless standard input fails at once (%s)", msg);
        } else {
            close(p[0]);
            tap_skip(1, "no thread");
        }
        close(p[1]);
    } else {
        tap_skip(1, "no pipe");
    }
}

/* ---- errors and misuse ------------------------------------------------ */

static void test_errors(void) {
    mpr_tree *t = (mpr_tree *)(uintptr_t)1;
    int fd = open(".", O_RDONLY);
    mpr_status st = fd >= 0 ? mpr_tree_read_fd(fd, "dir", MPR_FORMAT_AUTO, 0, 0, &t)
                            : MPR_ERR_INTERNAL;
    ok(st == MPR_ERR_IO && !t && strstr(mpr_errmsg(), "dir: read error: ") &&
       strstr(mpr_errmsg(), strerror(EISDIR)), "reading a directory: MPR_ERR_IO (%s)",
       mpr_errmsg());
    if (fd >= 0) close(fd);
    fd = open("/dev/null", O_WRONLY);
    t = (mpr_tree *)(uintptr_t)1;
    st = fd >= 0 ? mpr_tree_read_fd(fd, NULL, MPR_FORMAT_AUTO, 0, 0, &t) : MPR_ERR_INTERNAL;
    ok(st == MPR_ERR_IO && !t && strstr(mpr_errmsg(), "<input>: read error: ") &&
       strstr(mpr_errmsg(), strerror(EBADF)), "a descriptor open for writing: MPR_ERR_IO (%s)",
       mpr_errmsg());
    if (fd >= 0) close(fd);
    fd = open("/dev/null", O_RDONLY);
    st = fd >= 0 ? mpr_tree_read_fd(fd, "empty", MPR_FORMAT_AUTO, 0, 0, &t) : MPR_ERR_INTERNAL;
    ok(st == MPR_ERR_PARSE && !t && strncmp(mpr_errmsg(), "empty:1:1: empty input", 22) == 0,
       "empty input: %s", mpr_errmsg());
    if (fd >= 0) close(fd);
    ok(mpr_tree_read_fd(0, "x", MPR_FORMAT_AUTO, 0, 0, NULL) == MPR_ERR_INVALID &&
       mpr_tree_read_fd(-1, "x", MPR_FORMAT_AUTO, 0, 0, &t) == MPR_ERR_INVALID && !t &&
       mpr_tree_read_fd(0, "x", (mpr_format)9, 0, 0, &t) == MPR_ERR_INVALID &&
       mpr_tree_read_fd(0, "x", MPR_FORMAT_FREP, 9, 0, &t) == MPR_ERR_INVALID &&
       mpr_tree_load("x", (mpr_format)9, 0, &t) == MPR_ERR_INVALID,
       "misuse: NULL out, a bad descriptor, format or flags");
}

/* ---- failing allocations ---------------------------------------------- */

static void test_oom(void) {
#if ALLOC_HOOKS
    /* An SSA model of some 300 KiB, read from a file in several chunks. */
    char path[] = "/tmp/mpr-test-stream-XXXXXX";
    int fd = mkstemp(path);
    if (fd < 0) {
        tap_skip(1, "no temporary file");
        return;
    }
    FILE *f = fdopen(fd, "w");
    fprintf(f, "_0 var-x\n");
    for (int i = 1; i < 20000; i++) fprintf(f, "_%d add _%d _0 # clause %d\n", i, i - 1, i);
    fclose(f);
    int good = 1;
    long n;
    for (n = 0; n < 100000; n++) {
        long before = alloc_live;
        alloc_seen = 0;
        alloc_fail_at = n;
        mpr_tree *t = NULL;
        mpr_status st = mpr_tree_load(path, MPR_FORMAT_AUTO, 0, &t);
        alloc_fail_at = -1;
        int reached = alloc_seen > n;
        mpr_tree_unref(t);
        if (st == MPR_OK && !reached) break;
        if (st != MPR_OK && (st != MPR_ERR_NOMEM || t)) {
            diag("allocation %ld: %s %s", n, mpr_status_name(st), mpr_errmsg());
            good = 0;
        }
        if (alloc_live != before) {
            diag("allocation %ld: %ld blocks leaked", n, alloc_live - before);
            good = 0;
        }
        /* Allocations of the tree nodes are many and alike: after the first
         * hundred, try every 97th. */
        if (n > 100) n += 96;
    }
    unlink(path);
    ok(good && n > 100, "mpr_tree_load in chunks: allocation failures are MPR_ERR_NOMEM and "
       "leak nothing (%ld tried)", n);
#else
    tap_skip(1, "allocation hooks need glibc and no AddressSanitizer");
#endif
}

int main(void) {
    tap_plan(0);
    signal(SIGPIPE, SIG_IGN);
    test_corpora();
    test_models();
    test_endless();
    test_limit();
    test_load_endless();
    test_errors();
    test_oom();
    return tap_done();
}
