/*
 * oclgrind-scenes - a few small renders on the OpenCL backend, judged
 * against the CPU brute force (tests/render-check.h), for running under
 * Oclgrind's data-race and memory checks (`make check-oclgrind`,
 * tests/oclgrind.mk). The scenes cover every kernel of the pipeline: the
 * root (wave-parallel, with and without wave tapes), the per-thread and
 * group-per-child level 1, points, 3D voxels and the merge with normals.
 * Oclgrind simulates every work item, so the views are tiny.
 *
 * The backend runs with tuning simulator=1 (Oclgrind reports neither
 * correctly rounded divide/sqrt nor denormals) and -cl-opt-disable
 * (Oclgrind 21.10 cannot run the llvm.experimental.noalias.scope.decl
 * calls its compiler makes when inlining). TAP on stdout; Oclgrind's
 * findings go to stderr. Without the models: two built-in shapes only.
 */
#include "mpr.h"
#include "render-check.h"
#include "tap.h"

#include <string.h>

static mpr_backend *cpu;

static void scene(const char *tuning, const char *name, const mpr_tape *t, uint32_t s, int dims, int persp) {
    if (!t) { tap_skip(1, "model missing"); return; }
    mpr_backend_options o;
    mpr_backend_options_init(&o);
    o.tuning = tuning;
    o.compiler_options = "-cl-opt-disable";
    mpr_backend *be = NULL;
    mpr_status st = mpr_backend_new_with("opencl", &o, &be);
    if (!ok(st == MPR_OK, "opencl with %s: %s", tuning, st ? mpr_errmsg() : mpr_backend_device(be))) return;
    rc_scene sc = {name, t, {0}, dims, MPR_PIXEL_GRAY8};
    mpr_view_init(&sc.view, s, s, dims == 3 ? s : 0);
    if (persp) mpr_view_perspective(&sc.view, 0.3);
    rc_result r;
    memset(&r, 0, sizeof r);
    rc_check(&r, cpu, be, &sc, NULL);
    char what[160];
    snprintf(what, sizeof what, "%s [%s] %u%s%s", name, tuning, s, dims == 3 ? "^3" : "^2", persp ? " perspective" : "");
    rc_ok(&r, what);
    mpr_backend_free(be);
}

int main(void) {
    if (!mpr_backend_available("opencl")) tap_skip_all("the opencl backend is not compiled in");
    cpu = rc_open("cpu");
    tap_plan(0);
    mpr_tape *ball = rc_compile(rc_ball(0.6f));
    mpr_tape *disc = rc_compile(rc_disc(0.1f, -0.2f, 0.5f));
    mpr_tape *text = rc_model("text.vm"), *gears = rc_model("gears-3d.vm"), *hello = rc_model("hello-world.vm");
    scene("simulator=1", "disc", disc, 24, 2, 0);
    scene("simulator=1", "ball", ball, 16, 3, 1);
    scene("simulator=1,coop=1,coop_min=1", "text", text, 16, 2, 0);
    scene("simulator=1,coop=0", "text", text, 16, 2, 0);
    scene("simulator=1,coop=1,coop_min=1", "gears-3d", gears, 12, 3, 1);
    scene("simulator=1,coop=0", "hello-world", hello, 12, 3, 0);
    mpr_tape_free(ball);
    mpr_tape_free(disc);
    mpr_tape_free(text);
    mpr_tape_free(gears);
    mpr_tape_free(hello);
    mpr_backend_free(cpu);
    return tap_done();
}
