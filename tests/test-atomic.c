/*
 * test-atomic.c - output files appear whole or not at all: PNG images
 * (mpr_image_write_png, mpr_image_write_png_fd) and saved models
 * (mpr_tree_save) on a full disk (RLIMIT_FSIZE), on /dev/full, in a
 * missing directory, through a symbolic link, from several threads at
 * once, under failing allocations, and killed by SIGINT half-way: the
 * previous file always survives intact, and no temporary is left behind
 * except by the killed writer.
 */
#include "mpr.h"
#include "tap.h"
#include "alloc-hook.h"
#include "slurp.h"

#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <pthread.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

static char dir[256];

/* ---- helpers ------------------------------------------------------- */

/* dir/name in a buffer that lives until free_paths (the main thread names
 * a few dozen files). */
static char *paths[64];
static int npaths;

static const char *path_in(const char *name) {
    size_t n = strlen(dir) + strlen(name) + 2;
    char *p = malloc(n);
    if (!p || npaths == 64) exit(1);
    snprintf(p, n, "%s/%s", dir, name);
    return paths[npaths++] = p;
}

static void free_paths(void) {
    while (npaths > 0) free(paths[--npaths]);
}

static void entry_path(char *out, size_t n, const char *name) {
    snprintf(out, n, "%s/%s", dir, name);
}

/* Entries of dir whose name starts with '.' (the temporaries), but . and .. */
static int count_temps(void) {
    DIR *d = opendir(dir);
    if (!d) return -1;
    int n = 0;
    struct dirent *e;
    while ((e = readdir(d)))
        if (e->d_name[0] == '.' && strcmp(e->d_name, ".") && strcmp(e->d_name, "..")) n++;
    closedir(d);
    return n;
}

static void remove_temps(void) {
    DIR *d = opendir(dir);
    if (!d) return;
    struct dirent *e;
    while ((e = readdir(d)))
        if (e->d_name[0] == '.' && strcmp(e->d_name, ".") && strcmp(e->d_name, "..")) {
            char p[1024];
            entry_path(p, sizeof p, e->d_name);
            unlink(p);
        }
    closedir(d);
}

/* A PNG from signature to IEND. */
static int png_whole(const unsigned char *b, size_t n) {
    static const unsigned char sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    static const unsigned char iend[12] = {0, 0, 0, 0, 'I', 'E', 'N', 'D', 0xae, 0x42, 0x60, 0x82};
    return b && n >= 20 && memcmp(b, sig, 8) == 0 && memcmp(b + n - 12, iend, 12) == 0;
}

static int file_is_png(const char *path) {
    size_t n;
    unsigned char *b = slurp(path, &n);
    int r = png_whole(b, n);
    free(b);
    return r;
}

static int same_bytes(const char *path, const unsigned char *want, size_t n) {
    size_t m;
    unsigned char *b = slurp(path, &m);
    int r = b && m == n && memcmp(b, want, n) == 0;
    free(b);
    return r;
}

/* Noise compresses badly, so the PNG is about as large as the pixels. */
static void noise_image(mpr_image *img, uint32_t w, uint32_t h, mpr_pixel_format f,
                        uint32_t seed) {
    if (mpr_image_alloc(img, w, h, f) != MPR_OK) {
        diag("mpr_image_alloc: %s", mpr_errmsg());
        exit(1);
    }
    uint32_t x = seed * 2654435761u + 1;
    unsigned char *p = img->data;
    for (size_t i = 0; i < img->stride * h; i++) {
        x ^= x << 13; x ^= x >> 17; x ^= x << 5;
        p[i] = (unsigned char)x;
    }
}

/* Runs fn in a child process under a file size limit of `limit` bytes
 * (SIGXFSZ ignored, so writes fail with EFBIG as on a full disk). The
 * child sends back its status and message through a pipe. */
static mpr_status limited(long limit, mpr_status (*fn)(void *), void *arg, char *msg,
                          size_t msgn) {
    int fds[2];
    msg[0] = 0;
    if (pipe(fds) != 0) return MPR_ERR_INTERNAL;
    pid_t pid = fork();
    if (pid == 0) {
        close(fds[0]);
        signal(SIGXFSZ, SIG_IGN);
        struct rlimit rl = {(rlim_t)limit, (rlim_t)limit};
        int st = setrlimit(RLIMIT_FSIZE, &rl) == 0 ? (int)fn(arg) : (int)MPR_ERR_INTERNAL;
        char out[1100];
        int n = snprintf(out, sizeof out, "%d %s", st, mpr_errmsg());
        if (write(fds[1], out, (size_t)n) < 0) _exit(3);
        _exit(0);
    }
    close(fds[1]);
    char in[1100];
    size_t n = 0;
    ssize_t k;
    while (n < sizeof in - 1 && (k = read(fds[0], in + n, sizeof in - 1 - n)) > 0) n += (size_t)k;
    in[n] = 0;
    close(fds[0]);
    int ws = 0;
    waitpid(pid, &ws, 0);
    int st = (int)MPR_ERR_INTERNAL;
    char *sp = strchr(in, ' ');
    if (sp) {
        st = atoi(in);
        snprintf(msg, msgn, "%s", sp + 1);
    }
    return (mpr_status)st;
}

/* ---- PNG ----------------------------------------------------------- */

static mpr_image small, big;
static const char *target;

static mpr_status write_big(void *arg) { (void)arg; return mpr_image_write_png(&big, target); }

static void test_png(void) {
    noise_image(&small, 16, 16, MPR_PIXEL_GRAY8, 1);
    noise_image(&big, 256, 256, MPR_PIXEL_RGB8, 2);
    const char *p = path_in("a.png");

    ok(mpr_image_write_png(&small, p) == MPR_OK && file_is_png(p) && count_temps() == 0,
       "a new PNG is whole and no temporary is left");
    struct stat st;
    unsigned mode = stat(p, &st) == 0 ? (unsigned)(st.st_mode & 0777) : 0;
    ok(mode == 0644, "a new file gets 0666 less the umask (%o)", mode);
    chmod(p, 0640);
    int wrote = mpr_image_write_png(&big, p) == MPR_OK && file_is_png(p);
    mode = stat(p, &st) == 0 ? (unsigned)(st.st_mode & 0777) : 0;
    ok(wrote && mode == 0640, "replacing a file keeps its permissions (%o)", mode);

    /* A full disk: the old file survives. */
    mpr_image_write_png(&small, p);
    size_t oldn;
    unsigned char *old = slurp(p, &oldn);
    char msg[1100];
    target = p;
    mpr_status s = limited(4096, write_big, NULL, msg, sizeof msg);
    ok(s == MPR_ERR_IO && strstr(msg, strerror(EFBIG)) && strstr(msg, p),
       "a full disk is MPR_ERR_IO with the reason (%s)", msg);
    ok(same_bytes(p, old, oldn), "... and the previous file is intact");
    ok(count_temps() == 0, "... and the temporary was removed");
    free(old);

    /* Devices are written in place; their errors are reported. */
    ok(mpr_image_write_png(&small, "/dev/null") == MPR_OK, "/dev/null is written in place");
    s = mpr_image_write_png(&big, "/dev/full");
    ok(s == MPR_ERR_IO && strstr(mpr_errmsg(), strerror(ENOSPC)) &&
       strstr(mpr_errmsg(), "/dev/full"), "/dev/full: MPR_ERR_IO (%s)", mpr_errmsg());
    int fd = open("/dev/full", O_WRONLY);
    s = fd >= 0 ? mpr_image_write_png_fd(&big, fd) : MPR_ERR_INTERNAL;
    ok(s == MPR_ERR_IO && strstr(mpr_errmsg(), strerror(ENOSPC)) && strstr(mpr_errmsg(), "<fd"),
       "mpr_image_write_png_fd on /dev/full: MPR_ERR_IO (%s)", mpr_errmsg());
    if (fd >= 0) close(fd);

    /* To a descriptor: a pipe read back whole. */
    int pf[2];
    if (pipe(pf) == 0) {
        s = mpr_image_write_png_fd(&small, pf[1]);
        close(pf[1]);
        unsigned char buf[4096];
        size_t n = 0;
        ssize_t k;
        while (n < sizeof buf && (k = read(pf[0], buf + n, sizeof buf - n)) > 0) n += (size_t)k;
        close(pf[0]);
        ok(s == MPR_OK && png_whole(buf, n), "mpr_image_write_png_fd into a pipe (%zu bytes)", n);
    } else {
        tap_skip(1, "no pipe");
    }

    s = mpr_image_write_png(&small, path_in("no/such/dir.png"));
    ok(s == MPR_ERR_IO && strstr(mpr_errmsg(), strerror(ENOENT)),
       "a missing directory: MPR_ERR_IO (%s)", mpr_errmsg());
    s = mpr_image_write_png(&small, dir);
    ok(s == MPR_ERR_IO && strstr(mpr_errmsg(), strerror(EISDIR)),
       "a directory as the target: MPR_ERR_IO (%s)", mpr_errmsg());
    ok(mpr_image_write_png(&small, "") == MPR_ERR_INVALID, "an empty path is invalid");
    ok(mpr_image_write_png(NULL, p) == MPR_ERR_INVALID &&
       mpr_image_write_png_fd(&small, -1) == MPR_ERR_INVALID, "misuse is MPR_ERR_INVALID");

    /* A symbolic link: its file is replaced, the link stays. */
    const char *real = path_in("real.png"), *link = path_in("link.png");
    mpr_image_write_png(&small, real);
    if (symlink("real.png", link) == 0) {
        s = mpr_image_write_png(&big, link);
        struct stat ls;
        size_t n;
        unsigned char *b = slurp(real, &n);
        ok(s == MPR_OK && lstat(link, &ls) == 0 && S_ISLNK(ls.st_mode) && png_whole(b, n) &&
           n > 100000 && count_temps() == 0, "through a symbolic link: the file it names is "
           "replaced, the link stays");
        free(b);
        unlink(link);
    } else {
        tap_skip(1, "no symbolic links here");
    }
    unlink(real);
    unlink(p);

    /* 16-bit pixels at an odd address and an odd stride (a caller's buffer
     * need not align them): the same PNG as the packed image. Under
     * UndefinedBehaviorSanitizer (make check-sanitize) a 16-bit load
     * there is an error. */
    mpr_image g16, odd;
    noise_image(&g16, 33, 17, MPR_PIXEL_GRAY16, 3);
    size_t ostride = g16.stride + 3;
    unsigned char *obuf = malloc(1 + ostride * g16.height);
    if (obuf) {
        for (uint32_t r = 0; r < g16.height; r++)
            memcpy(obuf + 1 + r * ostride, (unsigned char *)g16.data + r * g16.stride, g16.stride);
        odd = g16;
        odd.data = obuf + 1;
        odd.stride = ostride;
        const char *q = path_in("packed.png");
        size_t n;
        int good = mpr_image_write_png(&g16, q) == MPR_OK;
        unsigned char *want = good ? slurp(q, &n) : NULL;
        good = want && mpr_image_write_png(&odd, q) == MPR_OK && same_bytes(q, want, n);
        ok(good, "gray16 at an odd address and stride: the same PNG as packed");
        free(want);
        free(obuf);
        unlink(q);
    } else {
        ok(0, "gray16 at an odd address: out of memory");
    }
    mpr_image_release(&g16);
}

/* ---- SIGINT half-way ----------------------------------------------- */

/* A temporary with data in it, i.e. the writer is half-way. */
static int temp_has_data(void) {
    DIR *d = opendir(dir);
    if (!d) return 0;
    int yes = 0;
    struct dirent *e;
    while ((e = readdir(d)))
        if (e->d_name[0] == '.' && strstr(e->d_name, ".tmp-")) {
            struct stat st;
            char p[1024];
            entry_path(p, sizeof p, e->d_name);
            if (stat(p, &st) == 0 && st.st_size > 0) yes = 1;
        }
    closedir(d);
    return yes;
}

static void test_sigint(void) {
    const char *p = path_in("kill.png");
    mpr_image_write_png(&small, p);
    size_t oldn;
    unsigned char *old = slurp(p, &oldn);
    int killed = 0, intact = 0, left = 0;
    uint32_t side = 2048;
    for (int attempt = 0; attempt < 4 && !killed; attempt++, side *= 2) {
        pid_t pid = fork();
        if (pid == 0) {
            /* (a harness may start the tests with SIGINT ignored, as a
             * non-interactive shell does for a command run with &: the
             * writer must die of it here) */
            signal(SIGINT, SIG_DFL);
            mpr_image huge;
            noise_image(&huge, side, side, MPR_PIXEL_RGB8, 3);
            mpr_image_write_png(&huge, p);
            _exit(0);
        }
        /* Poll (up to 20 s) until the writer has put data in its
         * temporary, then interrupt it. */
        int ws = 0;
        for (int i = 0; i < 20000; i++) {
            if (temp_has_data()) { kill(pid, SIGINT); break; }
            if (waitpid(pid, &ws, WNOHANG) == pid) { pid = 0; break; }
            struct timespec ts = {0, 1000000};
            nanosleep(&ts, NULL);
        }
        if (pid) waitpid(pid, &ws, 0);
        killed = pid && WIFSIGNALED(ws) && WTERMSIG(ws) == SIGINT;
        if (!killed) {
            diag("%ux%u: the writer finished before it could be interrupted; larger", side, side);
            mpr_image_write_png(&small, p);
        }
    }
    intact = same_bytes(p, old, oldn);
    left = count_temps();
    ok(killed && intact, "SIGINT half-way through a write: the previous file is intact "
       "(killed %d, intact %d)", killed, intact);
    ok(left == 1, "... and the killed writer's temporary is the only thing left (%d)", left);
    remove_temps();
    free(old);
    unlink(p);
}

/* ---- saved models -------------------------------------------------- */

static mpr_tree *chain(int n) {
    mpr_tree *t = mpr_tree_x();
    for (int i = 0; i < n; i++) t = mpr_tree_add(t, mpr_tree_const((float)i + 0.5f));
    return t;
}

static mpr_tree *save_tree;
static mpr_status save_big(void *arg) { (void)arg; return mpr_tree_save(save_tree, target, MPR_FORMAT_AUTO); }

static void test_save(void) {
    mpr_tree *t = chain(3);
    const char *vm = path_in("m.vm"), *sx = path_in("m.sexp");
    mpr_tree *back = NULL, *back2 = NULL;
    ok(mpr_tree_save(t, vm, MPR_FORMAT_AUTO) == MPR_OK &&
       mpr_tree_load(vm, MPR_FORMAT_AUTO, 0, &back) == MPR_OK && back == t,
       "mpr_tree_save as .vm reads back as the same tree");
    ok(mpr_tree_save(t, sx, MPR_FORMAT_AUTO) == MPR_OK &&
       mpr_tree_load(sx, MPR_FORMAT_AUTO, 0, &back2) == MPR_OK && back2 == t,
       "mpr_tree_save as .sexp reads back as the same tree");
    size_t n;
    unsigned char *b = slurp(sx, &n);
    ok(b && n > 0 && b[n - 1] == '\n', "a saved model ends in a newline");
    free(b);
    mpr_tree_unref(back);
    mpr_tree_unref(back2);
    ok(mpr_tree_save(t, path_in("m.txt"), MPR_FORMAT_AUTO) == MPR_ERR_INVALID &&
       mpr_tree_save(t, vm, MPR_FORMAT_FREP) == MPR_ERR_INVALID &&
       mpr_tree_save(NULL, vm, MPR_FORMAT_VM) == MPR_ERR_INVALID,
       "an unknown extension, .frep, a NULL tree are MPR_ERR_INVALID");

    /* A full disk: the old model survives. */
    size_t oldn;
    unsigned char *old = slurp(vm, &oldn);
    save_tree = chain(2000);
    target = vm;
    char msg[1100];
    mpr_status s = limited(4096, save_big, NULL, msg, sizeof msg);
    ok(s == MPR_ERR_IO && strstr(msg, strerror(EFBIG)) && same_bytes(vm, old, oldn) &&
       count_temps() == 0, "mpr_tree_save on a full disk: MPR_ERR_IO, the previous file intact, "
       "no temporary (%s)", msg);
    free(old);
    mpr_tree_unref(save_tree);
    mpr_tree_unref(t);
    unlink(vm);
    unlink(sx);
}

/* ---- mpr_file_write ------------------------------------------------ */

static const char *fw_data;
static size_t fw_len;
static mpr_status write_bytes(void *arg) { (void)arg; return mpr_file_write(target, fw_data, fw_len); }

static void test_file_write(void) {
    const char *p = path_in("any.txt");
    ok(mpr_file_write(p, "hello\n", 6) == MPR_OK && same_bytes(p, (const unsigned char *)"hello\n", 6),
       "mpr_file_write writes the bytes");
    ok(mpr_file_write(p, NULL, 0) == MPR_OK && same_bytes(p, (const unsigned char *)"", 0),
       "... an empty file too");
    static char blob[65536];
    memset(blob, 'x', sizeof blob);
    mpr_file_write(p, "old\n", 4);
    target = p;
    fw_data = blob;
    fw_len = sizeof blob;
    char msg[1100];
    mpr_status s = limited(4096, write_bytes, NULL, msg, sizeof msg);
    ok(s == MPR_ERR_IO && strstr(msg, strerror(EFBIG)) &&
       same_bytes(p, (const unsigned char *)"old\n", 4) && count_temps() == 0,
       "mpr_file_write on a full disk keeps the previous file (%s)", msg);
    ok(mpr_file_write(NULL, "x", 1) == MPR_ERR_INVALID && mpr_file_write(p, NULL, 3) == MPR_ERR_INVALID,
       "mpr_file_write: NULL path or data is MPR_ERR_INVALID");
    unlink(p);
}

/* ---- threads ------------------------------------------------------- */

static mpr_image timgs[4];
static const char *shared_path;
static void *writer(void *arg) {
    int k = (int)(intptr_t)arg;
    for (int i = 0; i < 20; i++)
        if (mpr_image_write_png(&timgs[k], shared_path) != MPR_OK) return (void *)1;
    return NULL;
}

static void test_threads(void) {
    pthread_t th[4];
    shared_path = path_in("shared.png");
    for (int k = 0; k < 4; k++) noise_image(&timgs[k], 64, 64, MPR_PIXEL_GRAY8, 10u + (unsigned)k);
    int good = 1;
    for (int k = 0; k < 4; k++)
        if (pthread_create(&th[k], NULL, writer, (void *)(intptr_t)k) != 0) good = 0;
    for (int k = 0; k < 4; k++) {
        void *r = NULL;
        pthread_join(th[k], &r);
        if (r) good = 0;
    }
    ok(good && file_is_png(shared_path) && count_temps() == 0,
       "4 threads writing one file 20 times each: every write succeeds, the file is whole, "
       "no temporary is left");
    for (int k = 0; k < 4; k++) mpr_image_release(&timgs[k]);
    unlink(shared_path);
}

/* ---- failing allocations ------------------------------------------- */

static void test_oom(void) {
#if ALLOC_HOOKS
    const char *p = path_in("oom.png");
    mpr_image_write_png(&small, p);
    size_t oldn;
    unsigned char *old = slurp(p, &oldn);
    int good = 1;
    long n;
    for (n = 0; n < 10000; n++) {
        long before = alloc_live;
        alloc_seen = 0;
        alloc_fail_at = n;
        mpr_status s = mpr_image_write_png(&big, p);
        alloc_fail_at = -1;
        int reached = alloc_seen > n;
        if (s == MPR_OK && !reached) break;      /* every allocation has been failed once */
        if (s != MPR_OK && s != MPR_ERR_NOMEM) {
            diag("allocation %ld: %s: %s", n, mpr_status_name(s), mpr_errmsg());
            good = 0;
        }
        if (s != MPR_OK && !same_bytes(p, old, oldn)) {
            diag("allocation %ld: the previous file changed", n);
            good = 0;
        }
        if (s == MPR_OK) mpr_image_write_png(&small, p);     /* restore the old file */
        if (alloc_live != before) {
            diag("allocation %ld: %ld blocks leaked", n, alloc_live - before);
            good = 0;
        }
        if (count_temps() != 0) {
            diag("allocation %ld: a temporary was left", n);
            good = 0;
            remove_temps();
        }
    }
    ok(good && n > 2, "PNG writing: every allocation failure is MPR_ERR_NOMEM, leaks nothing, "
       "keeps the previous file and leaves no temporary (%ld)", n);
    free(old);
    unlink(p);
#else
    tap_skip(1, "allocation hooks need glibc and no AddressSanitizer");
#endif
}

int main(void) {
    tap_plan(0);
    umask(022);
    const char *tmp = getenv("TMPDIR");
    snprintf(dir, sizeof dir, "%s/mpr-test-atomic-XXXXXX", tmp && *tmp ? tmp : "/tmp");
    if (!mkdtemp(dir)) tap_skip_all("no temporary folder");
    test_png();
    test_sigint();
    test_save();
    test_file_write();
    test_threads();
    test_oom();
    mpr_image_release(&small);
    mpr_image_release(&big);
    remove_temps();
    rmdir(dir);
    free_paths();
    return tap_done();
}
