/*
 * cl-diag - which frames of a GPU backend work, each tried in a process of
 * its own (a fault on NVIDIA's OpenCL driver breaks every OpenCL context of
 * the process, and a compiler assertion in PoCL aborts it), so that one
 * device call tells what fails and under which variant.
 *
 *   cl-diag [-m MODELS] [-T SECONDS] TRIAL...
 *   cl-diag -l                      the backends and their devices
 *
 * TRIAL: BACKEND|TUNING|COMPILER_OPTIONS|SCENE, where SCENE is
 * MODEL:DIMS:SIZE[:MODE[:brute]] (MODEL a name in MODELS without .vm, or
 * "circle", a disc of radius 0.6 built here; MODE sound, fast or f64), e.g.
 *
 *   "opencl-gp|nvidia=1,sync=1||circle:2:64:sound:brute"
 *   "opencl-gp|nvidia=1,params=1||text:2:256"
 *
 * Each trial prints one line: the trial, then OK with the pixels (mask; 3D
 * depth) that differ from the CPU backend's image of the same scene and
 * mode, or FAIL with the status and the backend's message (which, with
 * tuning sync=1 on opencl-gp, names the step that failed), or CRASH with
 * the signal, or TIMEOUT. The exit status is 0 when every trial ran (OK or
 * not): the lines are the result.
 */
#include "mpr.h"

#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

static const char *models = ".";
static unsigned timeout_s = 120;

static mpr_tape *scene_tape(const char *model) {
    mpr_tree *t = NULL;
    if (!strcmp(model, "circle")) {
        t = mpr_tree_sub(mpr_tree_sqrt(mpr_tree_add(mpr_tree_square(mpr_tree_x()), mpr_tree_square(mpr_tree_y()))),
                         mpr_tree_const(0.6f));
    } else {
        char path[1024];
        snprintf(path, sizeof path, "%s/%s.vm", models, model);
        if (mpr_tree_load(path, MPR_FORMAT_AUTO, 0, &t) != MPR_OK) return NULL;
    }
    mpr_tape *tape = NULL;
    if (!t || mpr_tape_compile(t, &tape) != MPR_OK) tape = NULL;
    mpr_tree_unref(t);
    return tape;
}

static mpr_status render(mpr_backend *be, const mpr_tape *t, const mpr_view *v, int dims,
                         const mpr_render_params *p, mpr_image *a, mpr_image *n) {
    return dims == 2 ? mpr_render_2d(be, t, v, p, a) : mpr_render_3d(be, t, v, p, a, n, NULL);
}

/* The trial, in the child: prints its line, returns the exit status. */
static int trial(const char *spec) {
    char buf[1024], *f[4] = {0}, *sc[5] = {0};
    snprintf(buf, sizeof buf, "%s", spec);
    char *s = buf;
    for (int i = 0; i < 4; i++) {
        f[i] = s;
        char *bar = s ? strchr(s, '|') : NULL;
        if (bar) { *bar = 0; s = bar + 1; } else s = NULL;
    }
    if (!f[3]) { printf("%s: BAD TRIAL (BACKEND|TUNING|COMPILER_OPTIONS|SCENE)\n", spec); return 2; }
    s = f[3];
    for (int i = 0; i < 5 && s; i++) {
        sc[i] = s;
        char *c = strchr(s, ':');
        if (c) { *c = 0; s = c + 1; } else s = NULL;
    }
    if (!sc[2]) { printf("%s: BAD SCENE (MODEL:DIMS:SIZE[:MODE[:brute]])\n", spec); return 2; }
    const int dims = atoi(sc[1]);
    const uint32_t size = (uint32_t)atoi(sc[2]);
    mpr_render_params p;
    mpr_render_params_init(&p);
    if (sc[3] && !strcmp(sc[3], "fast")) p.precision = MPR_PRECISION_FAST;
    else if (sc[3] && !strcmp(sc[3], "f64")) p.precision = MPR_PRECISION_F64;
    p.brute = sc[4] && !strcmp(sc[4], "brute");
    mpr_tape *tape = scene_tape(sc[0]);
    if (!tape) { printf("%s: NO MODEL %s (%s)\n", spec, sc[0], mpr_errmsg()); return 2; }

    mpr_backend_options o;
    mpr_backend_options_init(&o);
    o.tuning = *f[1] ? f[1] : NULL;
    o.compiler_options = *f[2] ? f[2] : NULL;
    mpr_backend *be = NULL, *cpu = NULL;
    mpr_status st = mpr_backend_new_with(f[0], &o, &be);
    if (st != MPR_OK) {
        printf("%s: FAIL at creation: %s: %s\n", spec, mpr_status_name(st), mpr_errmsg());
        mpr_tape_free(tape);
        return 1;
    }
    fflush(stdout);
    mpr_view v;
    mpr_view_init(&v, size, size, dims == 3 ? size : 0);
    if (dims == 3) mpr_view_perspective(&v, 0.3);
    const mpr_pixel_format fmt = dims == 2 ? MPR_PIXEL_GRAY8 : MPR_PIXEL_GRAY16;
    mpr_image a, n, ca, cn;
    if (mpr_image_alloc(&a, size, size, fmt) != MPR_OK || mpr_image_alloc(&n, size, size, MPR_PIXEL_RGB8) != MPR_OK ||
        mpr_image_alloc(&ca, size, size, fmt) != MPR_OK || mpr_image_alloc(&cn, size, size, MPR_PIXEL_RGB8) != MPR_OK) {
        printf("%s: out of memory\n", spec);
        return 2;
    }
    int rc = 0;
    /* two frames: the second runs with whatever the first grew */
    for (int frame = 0; frame < 2 && rc == 0; frame++) {
        st = render(be, tape, &v, dims, &p, &a, &n);
        if (st != MPR_OK) {
            printf("%s: FAIL in frame %d: %s: %s\n", spec, frame + 1, mpr_status_name(st), mpr_backend_errmsg(be));
            rc = 1;
        }
    }
    if (rc == 0) {
        long diff = -1;
        if (mpr_backend_new("cpu", 0, &cpu) == MPR_OK && render(cpu, tape, &v, dims, &p, &ca, &cn) == MPR_OK) {
            const size_t ps = dims == 2 ? 1 : 2;
            diff = 0;
            for (uint32_t r = 0; r < size; r++)
                for (uint32_t i = 0; i < size; i++)
                    diff += memcmp((uint8_t *)a.data + r * a.stride + i * ps, (uint8_t *)ca.data + r * ca.stride + i * ps, ps) != 0;
        }
        printf("%s: OK, %ld px differ from the CPU backend's image\n", spec, diff);
    }
    mpr_image_release(&a); mpr_image_release(&n); mpr_image_release(&ca); mpr_image_release(&cn);
    mpr_backend_free(be);
    mpr_backend_free(cpu);
    mpr_tape_free(tape);
    return rc;
}

static void list(void) {
    for (const char *const *n = mpr_backend_list(); *n; n++) {
        mpr_backend *be = NULL;
        if (mpr_backend_new(*n, -1, &be) == MPR_OK) printf("%s: %s\n", *n, mpr_backend_device(be));
        else printf("%s: %s\n", *n, mpr_errmsg());
        mpr_backend_free(be);
        fflush(stdout);
    }
}

int main(int argc, char **argv) {
    int opt;
    while ((opt = getopt(argc, argv, "m:T:l")) != -1) {
        if (opt == 'm') models = optarg;
        else if (opt == 'T') timeout_s = (unsigned)atoi(optarg);
        else if (opt == 'l') { list(); return 0; }
        else { fprintf(stderr, "usage: cl-diag [-m MODELS] [-T SECONDS] TRIAL... | -l\n"); return 2; }
    }
    for (int i = optind; i < argc; i++) {
        fflush(stdout);
        pid_t pid = fork();
        if (pid < 0) { perror("fork"); return 1; }
        if (pid == 0) {
            alarm(timeout_s);
            int rc = trial(argv[i]);
            fflush(stdout);
            _exit(rc);
        }
        int ws = 0;
        if (waitpid(pid, &ws, 0) < 0) { perror("waitpid"); return 1; }
        if (WIFSIGNALED(ws)) {
            if (WTERMSIG(ws) == SIGALRM) printf("%s: TIMEOUT after %u s\n", argv[i], timeout_s);
            else printf("%s: CRASH, signal %d (%s)\n", argv[i], WTERMSIG(ws), strsignal(WTERMSIG(ws)));
        }
        fflush(stdout);
    }
    return 0;
}
