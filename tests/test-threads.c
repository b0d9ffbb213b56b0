/*
 * test-threads.c - renders from 8 host threads at once, each with its own
 * backend and all sharing one tape per model, give the very images one
 * thread gives alone: 2D masks, 3D depth and shaded images, byte for byte.
 * For every backend that can be opened here (the CPU always; CUDA and
 * OpenCL when a device is present: PoCL runs OpenCL on the CPU).
 *
 * A backend is used by one thread at a time (mpr.h); tapes are immutable
 * and may be shared. So nothing here may differ: a difference means state
 * shared between backends (a static buffer, a kernel cache, a device
 * context, a tape cache keyed by address) that one thread changed under
 * another. The threads start together (a barrier after their backends are
 * created) and each renders every model several times, so renders of
 * different backends overlap on the device.
 *
 * Models: two built in (so the test never depends on files), plus gears-2d
 * and bear from MPR_MODELS when set.
 */
#include "mpr.h"
#include "tap.h"

#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define N_THREADS 8
#define ROUNDS 3
#define SIZE_2D 192
#define SIZE_3D 48

typedef struct model {
    char name[64];
    int is3d;
    mpr_tape *tape;
    mpr_view view;
    /* What one thread renders alone: the mask (2D) or depth and shaded. */
    mpr_image ref[2];
} model;

static model models[8];

static void bail_out(const char *why) {
    printf("Bail out! %s\n", why);
    exit(1);
}
static int n_models;

static void add_model(const char *name, mpr_tree *t, int is3d) {
    mpr_tape *tape = NULL;
    if (!t || mpr_tape_compile(t, &tape) != MPR_OK) {
        diag("%s: cannot compile: %s", name, mpr_errmsg());
        mpr_tree_unref(t);
        return;
    }
    mpr_tree_unref(t);
    model *m = &models[n_models++];
    memset(m, 0, sizeof *m);
    snprintf(m->name, sizeof m->name, "%s", name);
    m->is3d = is3d;
    m->tape = tape;
    if (is3d) mpr_view_init(&m->view, SIZE_3D, SIZE_3D, SIZE_3D);
    else mpr_view_init(&m->view, SIZE_2D, SIZE_2D, 0);
}

static void add_text(const char *name, const char *text, int is3d) {
    mpr_tree *t = NULL;
    if (mpr_tree_parse(text, strlen(text), MPR_FORMAT_SEXP, 0, &t) != MPR_OK) {
        diag("%s: %s", name, mpr_errmsg());
        return;
    }
    add_model(name, t, is3d);
}

static void add_file(const char *name, int is3d) {
    const char *dir = tap_models_dir();
    if (!dir) return;
    char path[4096];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    mpr_tree *t = NULL;
    if (mpr_tree_load(path, MPR_FORMAT_AUTO, 0, &t) != MPR_OK) {
        diag("%s", mpr_errmsg());
        return;
    }
    add_model(name, t, is3d);
}

/* Renders model m with be into out[0] (and out[1] in 3D), allocated here.
 * Returns the status. */
static mpr_status render(mpr_backend *be, const model *m, mpr_image out[2]) {
    memset(out, 0, 2 * sizeof *out);
    mpr_status st;
    if (!m->is3d) {
        if ((st = mpr_image_alloc(&out[0], SIZE_2D, SIZE_2D, MPR_PIXEL_GRAY8)) != MPR_OK) return st;
        memset(out[0].data, 0x5a, out[0].stride * out[0].height);   /* poison */
        return mpr_render_2d(be, m->tape, &m->view, NULL, &out[0]);
    }
    if ((st = mpr_image_alloc(&out[0], SIZE_3D, SIZE_3D, MPR_PIXEL_GRAY16)) != MPR_OK) return st;
    if ((st = mpr_image_alloc(&out[1], SIZE_3D, SIZE_3D, MPR_PIXEL_GRAY8)) != MPR_OK) return st;
    memset(out[0].data, 0x5a, out[0].stride * out[0].height);
    memset(out[1].data, 0x5a, out[1].stride * out[1].height);
    return mpr_render_3d(be, m->tape, &m->view, NULL, &out[0], NULL, &out[1]);
}

static int same_image(const mpr_image *a, const mpr_image *b) {
    if (a->width != b->width || a->height != b->height || a->format != b->format) return 0;
    size_t row = a->width * mpr_pixel_size(a->format);
    for (uint32_t r = 0; r < a->height; r++)
        if (memcmp((const char *)a->data + r * a->stride, (const char *)b->data + r * b->stride,
                   row) != 0)
            return 0;
    return 1;
}

typedef struct job {
    const char *backend;
    int index;
    pthread_barrier_t *start;
    int renders, differ, failed;
    char msg[512];
} job;

static void *worker(void *arg) {
    job *j = arg;
    mpr_backend *be = NULL;
    mpr_backend_options o;
    mpr_backend_options_init(&o);
    o.threads = 1;      /* cpu: one worker each, so that 8 backends overlap */
    mpr_status st = mpr_backend_new_with(j->backend, &o, &be);
    if (st != MPR_OK) {
        j->failed++;
        snprintf(j->msg, sizeof j->msg, "mpr_backend_new: %s", mpr_errmsg());
    }
    pthread_barrier_wait(j->start);
    for (int r = 0; be && r < ROUNDS; r++)
        for (int k = 0; k < n_models; k++) {
            /* Each thread walks the models in its own order. */
            const model *m = &models[(k + j->index + r) % n_models];
            mpr_image out[2];
            st = render(be, m, out);
            j->renders++;
            if (st != MPR_OK) {
                if (!j->failed++)
                    snprintf(j->msg, sizeof j->msg, "%s: %s", m->name, mpr_backend_errmsg(be));
            } else if (!same_image(&out[0], &m->ref[0]) ||
                       (m->is3d && !same_image(&out[1], &m->ref[1]))) {
                if (!j->differ++)
                    snprintf(j->msg, sizeof j->msg, "%s: differs from the one-thread image",
                             m->name);
            }
            mpr_image_release(&out[0]);
            mpr_image_release(&out[1]);
        }
    mpr_backend_free(be);
    return NULL;
}

static void run_backend(const char *name) {
    mpr_backend *be = NULL;
    if (mpr_backend_new(name, -1, &be) != MPR_OK) {
        tap_skip(2, name);
        diag("%s: %s", name, mpr_errmsg());
        return;
    }
    /* The references: this backend, one thread. */
    int refs_ok = 1;
    for (int k = 0; k < n_models; k++) {
        mpr_status st = render(be, &models[k], models[k].ref);
        if (st != MPR_OK) {
            diag("%s, %s: %s", name, models[k].name, mpr_backend_errmsg(be));
            refs_ok = 0;
        }
    }
    ok(refs_ok, "%s (%s): every model renders in one thread", name, mpr_backend_device(be));
    mpr_backend_free(be);

    job jobs[N_THREADS];
    pthread_t th[N_THREADS];
    pthread_barrier_t start;
    pthread_barrier_init(&start, NULL, N_THREADS);
    memset(jobs, 0, sizeof jobs);
    int started = 0;
    for (int i = 0; i < N_THREADS; i++) {
        jobs[i].backend = name;
        jobs[i].index = i;
        jobs[i].start = &start;
    }
    for (int i = 0; i < N_THREADS; i++)
        if (pthread_create(&th[i], NULL, worker, &jobs[i]) == 0) started++;
    /* The barrier counts N_THREADS; a thread that could not start would
     * leave the others waiting, so that is a failure of the test itself. */
    if (started != N_THREADS) bail_out("pthread_create failed");
    int renders = 0, differ = 0, failed = 0;
    for (int i = 0; i < N_THREADS; i++) {
        pthread_join(th[i], NULL);
        renders += jobs[i].renders;
        differ += jobs[i].differ;
        failed += jobs[i].failed;
        if (jobs[i].msg[0]) diag("%s, thread %d: %s", name, i, jobs[i].msg);
    }
    pthread_barrier_destroy(&start);
    ok(refs_ok && failed == 0 && differ == 0 && renders == N_THREADS * ROUNDS * n_models,
       "%s: %d threads, one backend each, one shared tape per model: %d renders, %d failed, "
       "%d differ from the one-thread images", name, N_THREADS, renders, failed, differ);
    for (int k = 0; k < n_models; k++) {
        mpr_image_release(&models[k].ref[0]);
        mpr_image_release(&models[k].ref[1]);
    }
}

int main(void) {
    /* A ring of circles minus a box (many min/max choices, so tapes get
     * shortened per tile), and a rippled sphere minus a cylinder. */
    add_text("ring-2d",
             "(max (min (- (sqrt (+ (square (- x 0.5)) (square y))) 0.3)"
             "          (- (sqrt (+ (square (+ x 0.5)) (square y))) 0.3)"
             "          (- (sqrt (+ (square x) (square (- y 0.5)))) 0.3)"
             "          (- (sqrt (+ (square x) (square (+ y 0.5)))) 0.3)"
             "          (- (abs (- (sqrt (+ (square x) (square y))) 0.6)) 0.05))"
             "     (- 0.1 (max (abs x) (abs y))))",
             0);
    add_text("ripple-3d",
             "(max (- (sqrt (+ (square x) (square y) (square z))) (+ 0.7 (* 0.05 (sin (* 9 x)))))"
             "     (- 0.25 (sqrt (+ (square x) (square z)))))",
             1);
    add_file("gears-2d.vm", 0);
    add_file("bear.vm", 1);
    if (n_models < 2) bail_out("the built-in models did not compile");

    static const char *const names[] = {"cpu", "opencl", "cuda"};
    for (size_t i = 0; i < sizeof names / sizeof *names; i++) {
        if (!mpr_backend_available(names[i])) {
            tap_skip(2, names[i]);
            diag("%s: not compiled in", names[i]);
            continue;
        }
        run_backend(names[i]);
    }
    for (int k = 0; k < n_models; k++) mpr_tape_free(models[k].tape);
    return tap_done();
}
