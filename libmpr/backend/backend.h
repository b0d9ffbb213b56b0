/*
 * backend.h - the internal backend interface (one vtable, one folder per
 * backend). Public wrappers in backend.c check arguments and NULL slots, so
 * a backend only implements what it has.
 */
#ifndef MPR_BACKEND_H
#define MPR_BACKEND_H

#include "mpr.h"
#include "core/errors.h"
#include "core/tape.h"
#include "math/mpr-math.h"
#include "math/mpr-sample.h"
#include "math/mpr-shade.h"

#include <stdarg.h>

typedef struct mpr__backend_iface {
    const char *name;
    /* Creates the backend's private state in be->ctx with the options
     * (never NULL; defaults filled in). On failure returns a status, sets
     * be's message (mpr__be_fail) and leaves nothing allocated. */
    mpr_status (*init)(mpr_backend *be, const mpr_backend_options *opts);
    /* Fills what differs from the defaults the wrapper set (f32 sound and
     * fast, 2D and 3D, 65536 x 65536 x 65535, no device memory). */
    void (*caps)(mpr_backend *be, mpr_backend_caps *caps);
    /* Frees be->ctx and every resource (device memory) it owns. */
    void (*free)(mpr_backend *be);
    /* (optional) Makes `tape` resident on the device. Tape caching lives in
     * the render wrappers alone: they call this whenever the tape's serial
     * differs from be->tape_serial, and set be->tape_serial after it
     * succeeded, so a backend never checks serials itself. */
    mpr_status (*upload)(mpr_backend *be, const mpr_tape *tape);
    /* (optional) 2D render into a GRAY8 mask (or a BIT1 one: bits2d),
     * view/params validated. */
    mpr_status (*render_2d)(mpr_backend *be, const mpr_tape *tape,
                            const mpr__xform *xf, const mpr_view *view,
                            const mpr_render_params *params, mpr_image *mask);
    /* (optional) 3D render; each output may be NULL; formats validated. */
    mpr_status (*render_3d)(mpr_backend *be, const mpr_tape *tape,
                            const mpr__xform *xf, const mpr_view *view,
                            const mpr_render_params *params, mpr_image *depth,
                            mpr_image *normals, mpr_image *shaded);
    /* (optional) The mesher's point evaluator (libmpr/mesh/mesh.h): meshes
     * on this backend evaluate their points with it. NULL: mpr_mesh_build
     * refuses the backend with MPR_ERR_UNSUPPORTED. */
    const struct mpr__mesh_evaluator *mesh;
    /* (optional, with MPR_CAP_DEVICE_FRAMES) The kept frame (the last
     * render, which had params.on_device; the wrappers check that it is
     * there and that the images match): copy its images into out[0..3]
     * (mask; or depth, normals, shaded; NULL: not wanted), or describe
     * image `which` of it. */
    mpr_status (*fetch)(mpr_backend *be, mpr_image *const out[4]);
    mpr_status (*device_image)(mpr_backend *be, int which, mpr_device_image *out);
    /* 1: render_2d writes MPR_PIXEL_BIT1 masks itself; 0: it is given
     * GRAY8 masks only (the wrapper renders into a GRAY8 scratch image and
     * packs its bits). */
    int bits2d;
} mpr__backend_iface;

struct mpr_backend {
    uint32_t magic;                  /* MPR__BACKEND_MAGIC while alive */
    const mpr__backend_iface *iface;
    void *ctx;
    uint64_t tape_serial;            /* serial of the uploaded tape, 0 none */
    char device[256];
    char errmsg[1024];
    struct {                         /* the frame kept on the device */
        int valid, is3d;
        uint32_t width, height;
        int have[4];                 /* mpr_frame_image rendered */
        mpr_pixel_format format[4];
    } kept;
    /* what every render checks (precisions, features): fixed for the
     * backend's life, so asked once (a backend's caps may query the
     * device: cudaMemGetInfo is a driver call of microseconds) */
    int have_fixed;
    unsigned fixed_precisions, fixed_features;
};

#define MPR__BACKEND_MAGIC 0xbacc0de5u

/* Records a failure on the backend (and as the thread's mpr_errmsg). */
mpr_status mpr__be_fail(mpr_backend *be, mpr_status st, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

/* Builds the transform for a validated view. */
void mpr__xform_from_view(const mpr_view *v, mpr__xform *x);

/* The unit light direction of a render: params->light, or the default
 * (-0.4, 0.5, 0.75) when that is all zero. */
void mpr__light_dir(const mpr_render_params *params, float light[3]);

/* Writes the requested 3D outputs (each may be NULL) from a w x h heightmap
 * (z index + 1, 0 = empty) and 3 floats of unit normal per pixel (NULL if
 * neither normals nor shaded is wanted). Row 0 of the maps is the top of
 * the picture, or the bottom when bottom_up. */
void mpr__write_3d(const uint32_t *height, const float *nrm, uint32_t w, uint32_t h,
                   int bottom_up, const float light[3], mpr_image *depth, mpr_image *normals,
                   mpr_image *shaded);

/* The interfaces compiled in (the registry in backend.c lists them). */
extern const mpr__backend_iface mpr__cpu_iface;
#ifdef MPR_HAVE_CUDA
extern const mpr__backend_iface mpr__cuda_iface;
#endif
#ifdef MPR_HAVE_OPENCL
extern const mpr__backend_iface mpr__opencl_iface;
#endif

#endif /* MPR_BACKEND_H */
