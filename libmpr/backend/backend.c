/*
 * backend.c - the registry of backends and the public render wrappers.
 * Wrappers validate everything a backend would otherwise have to, so each
 * backend sees only well-formed requests.
 */
#include "config.h"
#include "backend/backend.h"

#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* The registry: every backend libmpr knows, whether compiled in or not, and
 * what to do to get one that is missing. */
typedef struct mpr__backend_entry {
    const char *name;
    const mpr__backend_iface *iface;      /* NULL: not compiled in */
    const char *how;                      /* how to get it */
} mpr__backend_entry;

static const mpr__backend_entry mpr__registry[] = {
    {"cpu", &mpr__cpu_iface, NULL},
#ifdef MPR_HAVE_CUDA
    {"cuda", &mpr__cuda_iface, NULL},
#else
    {"cuda", NULL, "install the CUDA toolkit (nvcc) and reconfigure with --with-cuda"},
#endif
#ifdef MPR_HAVE_OPENCL
    {"opencl", &mpr__opencl_iface, NULL},
#else
    {"opencl", NULL, "install ocl-icd-opencl-dev and opencl-headers and reconfigure with "
                     "--with-opencl"},
#endif
};
#define MPR__NREG (sizeof mpr__registry / sizeof mpr__registry[0])

/* The compiled-in names, in registry order, NULL-terminated. */
static const char *mpr__names[MPR__NREG + 1];
static pthread_once_t mpr__names_once = PTHREAD_ONCE_INIT;

static void mpr__names_init(void) {
    size_t n = 0;
    for (size_t i = 0; i < MPR__NREG; i++)
        if (mpr__registry[i].iface) mpr__names[n++] = mpr__registry[i].name;
    mpr__names[n] = NULL;
}

MPR_API const char *const *mpr_backend_list(void) {
    pthread_once(&mpr__names_once, mpr__names_init);
    return mpr__names;
}

/* Names kept for scripts written before a backend was renamed: "cuda-gp"
 * and "opencl-gp" (the shared pipeline, which became "cuda" and
 * "opencl"). Accepted, not listed. */
static const char *const mpr__aliases[][2] = {{"cuda-gp", "cuda"}, {"opencl-gp", "opencl"}};

static const mpr__backend_entry *mpr__find(const char *name) {
    for (size_t i = 0; i < sizeof mpr__aliases / sizeof mpr__aliases[0]; i++)
        if (strcmp(mpr__aliases[i][0], name) == 0) name = mpr__aliases[i][1];
    for (size_t i = 0; i < MPR__NREG; i++)
        if (strcmp(mpr__registry[i].name, name) == 0) return &mpr__registry[i];
    return NULL;
}

MPR_API int mpr_backend_available(const char *name) {
    const mpr__backend_entry *e = name ? mpr__find(name) : NULL;
    return e && e->iface;
}

MPR_API void mpr_backend_options_init(mpr_backend_options *o) {
    if (!o) return;
    memset(o, 0, sizeof *o);
    o->device = -1;
}

MPR_API mpr_status mpr_backend_new_with(const char *name, const mpr_backend_options *opts,
                                        mpr_backend **out) {
    if (!out) return mpr__fail(MPR_ERR_INVALID, "mpr_backend_new: out is NULL");
    *out = NULL;
    if (!name) return mpr__fail(MPR_ERR_INVALID, "mpr_backend_new: name is NULL");
    const mpr__backend_entry *ent = mpr__find(name);
    if (!ent) {
        char known[128] = "";
        for (size_t i = 0; i < MPR__NREG; i++)
            snprintf(known + strlen(known), sizeof known - strlen(known), "%s%s", i ? ", " : "",
                     mpr__registry[i].name);
        return mpr__fail(MPR_ERR_NOBACKEND, "unknown backend '%s' (known: %s)", name, known);
    }
    if (!ent->iface)
        return mpr__fail(MPR_ERR_NOBACKEND, "backend '%s' is not compiled in: %s", name, ent->how);
    mpr_backend_options defaults;
    if (!opts) {
        mpr_backend_options_init(&defaults);
        opts = &defaults;
    }
    if (opts->device < -1)
        return mpr__fail(MPR_ERR_INVALID, "mpr_backend_new: device %d is not an index", opts->device);
    mpr_backend *be = mpr__calloc(1, sizeof *be);
    if (!be) return mpr__fail(MPR_ERR_NOMEM, "out of memory creating a backend");
    be->magic = MPR__BACKEND_MAGIC;
    be->iface = ent->iface;
    mpr_status st = ent->iface->init(be, opts);
    if (st != MPR_OK) {
        /* init leaves nothing allocated on failure; keep its message. */
        be->magic = 0;
        mpr__free(be);
        return st;
    }
    *out = be;
    return MPR_OK;
}

MPR_API mpr_status mpr_backend_new(const char *name, int device, mpr_backend **out) {
    mpr_backend_options o;
    mpr_backend_options_init(&o);
    o.device = device < 0 ? -1 : device;
    return mpr_backend_new_with(name, &o, out);
}

static int mpr__be_ok(const mpr_backend *be) { return be && be->magic == MPR__BACKEND_MAGIC; }

MPR_API void mpr_backend_free(mpr_backend *be) {
    if (!mpr__be_ok(be)) return;
    be->iface->free(be);
    be->magic = 0;
    mpr__free(be);
}

MPR_API const char *mpr_backend_name(const mpr_backend *be) {
    return mpr__be_ok(be) ? be->iface->name : "";
}
MPR_API const char *mpr_backend_device(const mpr_backend *be) {
    return mpr__be_ok(be) ? be->device : "";
}
MPR_API const char *mpr_backend_errmsg(const mpr_backend *be) {
    return mpr__be_ok(be) ? be->errmsg : "not a backend";
}

static void mpr__caps(mpr_backend *be, mpr_backend_caps *caps) {
    memset(caps, 0, sizeof *caps);
    caps->precisions = (1u << MPR_PRECISION_SOUND) | (1u << MPR_PRECISION_FAST);
    caps->features = MPR_CAP_2D | MPR_CAP_3D;
    caps->max_size[0] = caps->max_size[1] = 65536;
    caps->max_size[2] = 65535;
    caps->parallelism = 1;
    be->iface->caps(be, caps);
}

MPR_API mpr_status mpr_backend_capabilities(mpr_backend *be, mpr_backend_caps *caps) {
    if (!mpr__be_ok(be)) return mpr__fail(MPR_ERR_MISUSE, "mpr_backend_capabilities: not a live backend");
    if (!caps) return mpr__be_fail(be, MPR_ERR_INVALID, "mpr_backend_capabilities: caps is NULL");
    mpr__caps(be, caps);
    return MPR_OK;
}

MPR_API void mpr_view_init(mpr_view *v, uint32_t w, uint32_t h, uint32_t d) {
    if (!v) return;
    memset(v, 0, sizeof *v);
    v->width = w; v->height = h; v->depth = d;
    for (int a = 0; a < 3; a++) { v->lower[a] = -1.0; v->upper[a] = 1.0; }
    for (int r = 0; r < 4; r++) v->matrix[r][r] = 1.0;
}

MPR_API void mpr_view_perspective(mpr_view *v, double p) {
    if (v) v->matrix[3][2] = p;
}

MPR_API void mpr_render_params_init(mpr_render_params *p) {
    if (p) memset(p, 0, sizeof *p);
}

void mpr__xform_from_view(const mpr_view *v, mpr__xform *x) {
    memset(x, 0, sizeof *x);
    int id = 1;
    for (int r = 0; r < 4; r++)
        for (int c = 0; c < 4; c++) {
            x->m[4 * r + c] = v->matrix[r][c];
            if (v->matrix[r][c] != (r == c ? 1.0 : 0.0)) id = 0;
        }
    x->identity = id;
    uint32_t n[3] = {v->width, v->height, v->depth ? v->depth : 1};
    for (int a = 0; a < 3; a++) {
        x->lo[a] = v->lower[a];
        x->step[a] = (v->upper[a] - v->lower[a]) / (double)n[a];
    }
    x->z2d = 0.5 * (v->lower[2] + v->upper[2]);
}

/* The view's validity; be may be NULL (then only the thread's message). */
static mpr_status mpr__check_view(mpr_backend *be, const mpr_view *v, int is3d) {
    if (!v) return mpr__be_fail(be, MPR_ERR_INVALID, "view is NULL");
    if (v->width == 0 || v->height == 0 || (is3d && v->depth == 0))
        return mpr__be_fail(be, MPR_ERR_INVALID, "view size %ux%ux%u has a zero side",
                            v->width, v->height, v->depth);
    if (v->width > 65536 || v->height > 65536 || v->depth > 65535)
        return mpr__be_fail(be, MPR_ERR_LIMIT, "view size %ux%ux%u exceeds 65536 per side "
                            "(65535 in depth)", v->width, v->height, v->depth);
    for (int a = 0; a < 3; a++)
        if (!isfinite(v->lower[a]) || !isfinite(v->upper[a]) || !(v->lower[a] <= v->upper[a]))
            return mpr__be_fail(be, MPR_ERR_INVALID, "bounds of axis %c are not finite and ordered",
                                "xyz"[a]);
    for (int r = 0; r < 4; r++)
        for (int c = 0; c < 4; c++)
            if (!isfinite(v->matrix[r][c]))
                return mpr__be_fail(be, MPR_ERR_INVALID, "view matrix has a non-finite entry");
    return MPR_OK;
}

/* Checks a view and a sample index box of it for the mpr_view_* calls. */
static mpr_status mpr__check_samples(const char *who, const mpr_view *v, int dims, uint32_t i1,
                                     uint32_t j1, uint32_t k1) {
    if (dims != 2 && dims != 3) return mpr__fail(MPR_ERR_INVALID, "%s: dims must be 2 or 3", who);
    mpr_status st = mpr__check_view(NULL, v, dims == 3);
    if (st) return st;
    if (i1 >= v->width || j1 >= v->height || (dims == 3 && k1 >= v->depth))
        return mpr__fail(MPR_ERR_INVALID, "%s: sample (%u, %u, %u) is outside the %ux%ux%u view",
                         who, i1, j1, k1, v->width, v->height, v->depth);
    return MPR_OK;
}

/* The two public sample calls: the float point into pf or the double one
 * into pd (the other is NULL). */
static mpr_status mpr__view_sample(const char *who, const mpr_view *v, int dims, uint32_t i,
                                   uint32_t j, uint32_t k, float *pf, double *pd) {
    mpr_status st = mpr__check_samples(who, v, dims, i, j, k);
    if (st) return st;
    if (!pf && !pd) return mpr__fail(MPR_ERR_INVALID, "%s: p is NULL", who);
    mpr__xform xf;
    mpr__xform_from_view(v, &xf);
    double sx = mpr__world(&xf, 0, i), sy = mpr__world(&xf, 1, j);
    double sz = dims == 3 ? mpr__world(&xf, 2, k) : xf.z2d;
    if (pf) mpr__point(&xf, sx, sy, sz, pf);
    else mpr__point_d(&xf, sx, sy, sz, pd);
    return MPR_OK;
}

MPR_API mpr_status mpr_view_sample(const mpr_view *v, int dims, uint32_t i, uint32_t j,
                                   uint32_t k, float p[3]) {
    return mpr__view_sample("mpr_view_sample", v, dims, i, j, k, p, NULL);
}

MPR_API mpr_status mpr_view_sample_d(const mpr_view *v, int dims, uint32_t i, uint32_t j,
                                     uint32_t k, double p[3]) {
    return mpr__view_sample("mpr_view_sample_d", v, dims, i, j, k, NULL, p);
}

MPR_API mpr_status mpr_view_box(const mpr_view *v, int dims, uint32_t i0, uint32_t i1,
                                uint32_t j0, uint32_t j1, uint32_t k0, uint32_t k1,
                                mpr_interval box[3]) {
    mpr_status st = mpr__check_samples("mpr_view_box", v, dims, i1, j1, k1);
    if (st) return st;
    if (!box) return mpr__fail(MPR_ERR_INVALID, "mpr_view_box: box is NULL");
    if (i0 > i1 || j0 > j1 || (dims == 3 && k0 > k1))
        return mpr__fail(MPR_ERR_INVALID, "mpr_view_box: an index range is reversed");
    mpr__xform xf;
    mpr__xform_from_view(v, &xf);
    mpr__iv b[3];
    mpr__box(&xf, dims == 2, i0, i1, j0, j1, k0, k1, b);
    for (int a = 0; a < 3; a++) { box[a].lower = b[a].lo; box[a].upper = b[a].hi; }
    return MPR_OK;
}

static mpr_status mpr__check_image(mpr_backend *be, const mpr_image *img, const mpr_view *v,
                                   const char *what, int fmt_a, int fmt_b) {
    if (!img) return MPR_OK;
    if (!img->data) return mpr__be_fail(be, MPR_ERR_INVALID, "%s image has no data", what);
    if ((int)img->format != fmt_a && (int)img->format != fmt_b)
        return mpr__be_fail(be, MPR_ERR_INVALID, "%s image has the wrong pixel format", what);
    if (img->width != v->width || img->height != v->height)
        return mpr__be_fail(be, MPR_ERR_INVALID, "%s image is %ux%u, the view %ux%u", what,
                            img->width, img->height, v->width, v->height);
    if (img->stride < mpr_image_row_bytes(img->format, img->width))
        return mpr__be_fail(be, MPR_ERR_INVALID, "%s image stride is too small", what);
    return MPR_OK;
}

static mpr_status mpr__prepare(mpr_backend *be, const mpr_tape *tape,
                               const mpr_render_params *params, unsigned feature) {
    static const char *const pnames[] = {"sound", "fast", "f64"};
    if (!mpr__tape_get(tape)) return mpr__be_fail(be, MPR_ERR_INVALID, "not a live tape");
    if (params && (params->precision < MPR_PRECISION_SOUND || params->precision > MPR_PRECISION_F64))
        return mpr__be_fail(be, MPR_ERR_INVALID, "unknown precision %d", (int)params->precision);
    if (!be->have_fixed) {
        mpr_backend_caps c;
        mpr__caps(be, &c);
        be->fixed_precisions = c.precisions;
        be->fixed_features = c.features;
        be->have_fixed = 1;
    }
    mpr_precision prec = params ? params->precision : MPR_PRECISION_SOUND;
    if (!(be->fixed_precisions & (1u << prec)))
        return mpr__be_fail(be, MPR_ERR_UNSUPPORTED, "backend '%s' (%s) has no %s precision mode",
                            be->iface->name, be->device, pnames[prec]);
    if (!(be->fixed_features & feature))
        return mpr__be_fail(be, MPR_ERR_UNSUPPORTED, "backend '%s' cannot render %s",
                            be->iface->name, feature == MPR_CAP_3D ? "3D" : "2D");
    if (params && params->trace && !(be->fixed_features & MPR_CAP_TRACE))
        return mpr__be_fail(be, MPR_ERR_UNSUPPORTED, "backend '%s' has no per-tile trace",
                            be->iface->name);
    if (params && params->on_device && (!(be->fixed_features & MPR_CAP_DEVICE_FRAMES) || !be->iface->fetch))
        return mpr__be_fail(be, MPR_ERR_UNSUPPORTED, "backend '%s' keeps no frames on a device",
                            be->iface->name);
    be->kept.valid = 0;         /* this render reuses the device memory */
    if (params && params->stats) memset(params->stats, 0, sizeof *params->stats);
    if (be->iface->upload && be->tape_serial != tape->serial) {
        be->tape_serial = 0;
        mpr_status st = be->iface->upload(be, tape);
        if (st != MPR_OK) return st;
        be->tape_serial = tape->serial;
    }
    be->errmsg[0] = 0;
    return MPR_OK;
}

/* A GRAY8 mask's pixels as bits (MPR_PIXEL_BIT1, same size): nonzero is
 * 1; a row's bits past the width are 0. */
static void mpr__pack_bits(const mpr_image *g, mpr_image *b) {
    for (uint32_t j = 0; j < g->height; j++) {
        const uint8_t *src = (const uint8_t *)g->data + (size_t)j * g->stride;
        uint8_t *dst = (uint8_t *)b->data + (size_t)j * b->stride;
        for (uint32_t x0 = 0; x0 < g->width; x0 += 8) {
            unsigned v = 0;
            for (uint32_t k = 0; k < 8 && x0 + k < g->width; k++) v |= (unsigned)(src[x0 + k] != 0) << k;
            dst[x0 / 8] = (uint8_t)v;
        }
    }
}

/* Notes the frame a render with params.on_device left on the device. */
static void mpr__keep(mpr_backend *be, int is3d, const mpr_view *view, mpr_image *const im[4]) {
    be->kept.valid = 1;
    be->kept.is3d = is3d;
    be->kept.width = view->width;
    be->kept.height = view->height;
    for (int q = 0; q < 4; q++) {
        be->kept.have[q] = im[q] != NULL;
        be->kept.format[q] = im[q] ? im[q]->format : MPR_PIXEL_GRAY8;
    }
}

MPR_API mpr_status mpr_render_2d(mpr_backend *be, const mpr_tape *tape, const mpr_view *view,
                                 const mpr_render_params *params, mpr_image *mask) {
    if (!mpr__be_ok(be)) return mpr__fail(MPR_ERR_MISUSE, "mpr_render_2d: not a live backend");
    mpr_status st = mpr__check_view(be, view, 0);
    if (st) return st;
    if (!mask) return mpr__be_fail(be, MPR_ERR_INVALID, "mask image is NULL");
    if ((st = mpr__check_image(be, mask, view, "mask", MPR_PIXEL_GRAY8, MPR_PIXEL_BIT1))) return st;
    if (!be->iface->render_2d)
        return mpr__be_fail(be, MPR_ERR_UNSUPPORTED, "backend '%s' cannot render 2D", be->iface->name);
    const int bits = mask->format == MPR_PIXEL_BIT1;
    if (bits && params && params->on_device)
        return mpr__be_fail(be, MPR_ERR_UNSUPPORTED, "a frame kept on the device is GRAY8: render it into a GRAY8 mask");
    if ((st = mpr__prepare(be, tape, params, MPR_CAP_2D))) return st;
    mpr_render_params defaults;
    mpr_render_params_init(&defaults);
    mpr__xform xf;
    mpr__xform_from_view(view, &xf);
    if (bits && !be->iface->bits2d) {
        /* A backend that writes bytes: into a GRAY8 scratch image, packed
         * into the caller's bits after. */
        mpr_image g;
        if (mpr_image_alloc(&g, mask->width, mask->height, MPR_PIXEL_GRAY8) != MPR_OK)
            return mpr__be_fail(be, MPR_ERR_NOMEM, "out of memory for a %ux%u mask", mask->width, mask->height);
        st = be->iface->render_2d(be, tape, &xf, view, params ? params : &defaults, &g);
        if (st == MPR_OK) mpr__pack_bits(&g, mask);
        mpr_image_release(&g);
        return st;
    }
    st = be->iface->render_2d(be, tape, &xf, view, params ? params : &defaults, mask);
    if (st == MPR_OK && params && params->on_device) {
        mpr_image *im[4] = {mask, NULL, NULL, NULL};
        mpr__keep(be, 0, view, im);
    }
    return st;
}

MPR_API mpr_status mpr_render_3d(mpr_backend *be, const mpr_tape *tape, const mpr_view *view,
                                 const mpr_render_params *params, mpr_image *depth,
                                 mpr_image *normals, mpr_image *shaded) {
    if (!mpr__be_ok(be)) return mpr__fail(MPR_ERR_MISUSE, "mpr_render_3d: not a live backend");
    mpr_status st = mpr__check_view(be, view, 1);
    if (st) return st;
    if ((st = mpr__check_image(be, depth, view, "depth", MPR_PIXEL_GRAY16, MPR_PIXEL_GRAY16)) ||
        (st = mpr__check_image(be, normals, view, "normals", MPR_PIXEL_RGB8, MPR_PIXEL_RGB8)) ||
        (st = mpr__check_image(be, shaded, view, "shaded", MPR_PIXEL_GRAY8, MPR_PIXEL_RGB8)))
        return st;
    if (!be->iface->render_3d)
        return mpr__be_fail(be, MPR_ERR_UNSUPPORTED, "backend '%s' cannot render 3D", be->iface->name);
    if ((st = mpr__prepare(be, tape, params, MPR_CAP_3D))) return st;
    mpr_render_params defaults;
    mpr_render_params_init(&defaults);
    mpr__xform xf;
    mpr__xform_from_view(view, &xf);
    st = be->iface->render_3d(be, tape, &xf, view, params ? params : &defaults, depth, normals, shaded);
    if (st == MPR_OK && params && params->on_device) {
        mpr_image *im[4] = {NULL, depth, normals, shaded};
        mpr__keep(be, 1, view, im);
    }
    return st;
}

/* ---- frames kept on the device ------------------------------------- */

static mpr_status mpr__kept_ok(mpr_backend *be, const char *fn, int is3d) {
    if (!be->iface->fetch)
        return mpr__be_fail(be, MPR_ERR_UNSUPPORTED, "%s: backend '%s' keeps no frames on a device", fn,
                            be->iface->name);
    if (!be->kept.valid)
        return mpr__be_fail(be, MPR_ERR_INVALID, "%s: no frame is kept (render with params.on_device = 1 "
                            "first; a later render or tape upload replaces it)", fn);
    if (is3d >= 0 && be->kept.is3d != is3d)
        return mpr__be_fail(be, MPR_ERR_INVALID, "%s: the kept frame is %s", fn, be->kept.is3d ? "3D" : "2D");
    return MPR_OK;
}

static const char *const mpr__frame_names[4] = {"mask", "depth", "normals", "shaded"};

static mpr_status mpr__fetch(mpr_backend *be, const char *fn, int is3d, mpr_image *const im[4]) {
    mpr_status st = mpr__kept_ok(be, fn, is3d);
    if (st) return st;
    for (int q = 0; q < 4; q++) {
        if (!im[q]) continue;
        if (!be->kept.have[q])
            return mpr__be_fail(be, MPR_ERR_INVALID, "%s: the kept frame has no %s image", fn, mpr__frame_names[q]);
        if (!im[q]->data || im[q]->width != be->kept.width || im[q]->height != be->kept.height ||
            im[q]->format != be->kept.format[q] || im[q]->stride < mpr_image_row_bytes(im[q]->format, im[q]->width))
            return mpr__be_fail(be, MPR_ERR_INVALID, "%s: the %s image does not match the kept frame's "
                                "(%ux%u, the render's format)", fn, mpr__frame_names[q], be->kept.width, be->kept.height);
    }
    be->errmsg[0] = 0;
    return be->iface->fetch(be, im);
}

MPR_API mpr_status mpr_backend_fetch_2d(mpr_backend *be, mpr_image *mask) {
    if (!mpr__be_ok(be)) return mpr__fail(MPR_ERR_MISUSE, "mpr_backend_fetch_2d: not a live backend");
    if (!mask) return mpr__be_fail(be, MPR_ERR_INVALID, "mpr_backend_fetch_2d: mask image is NULL");
    mpr_image *const im[4] = {mask, NULL, NULL, NULL};
    return mpr__fetch(be, "mpr_backend_fetch_2d", 0, im);
}

MPR_API mpr_status mpr_backend_fetch_3d(mpr_backend *be, mpr_image *depth, mpr_image *normals,
                                        mpr_image *shaded) {
    if (!mpr__be_ok(be)) return mpr__fail(MPR_ERR_MISUSE, "mpr_backend_fetch_3d: not a live backend");
    mpr_image *const im[4] = {NULL, depth, normals, shaded};
    return mpr__fetch(be, "mpr_backend_fetch_3d", 1, im);
}

MPR_API mpr_status mpr_backend_device_image(mpr_backend *be, mpr_frame_image which, mpr_device_image *out) {
    if (!mpr__be_ok(be)) return mpr__fail(MPR_ERR_MISUSE, "mpr_backend_device_image: not a live backend");
    if (!out) return mpr__be_fail(be, MPR_ERR_INVALID, "mpr_backend_device_image: out is NULL");
    memset(out, 0, sizeof *out);
    mpr_status st = mpr__kept_ok(be, "mpr_backend_device_image", -1);
    if (st) return st;
    if ((int)which < 0 || (int)which > 3 || !be->kept.have[which] || !be->iface->device_image)
        return mpr__be_fail(be, MPR_ERR_INVALID, "mpr_backend_device_image: the kept frame has no image %d",
                            (int)which);
    st = be->iface->device_image(be, (int)which, out);
    if (st == MPR_OK) {
        out->width = be->kept.width;
        out->height = be->kept.height;
        out->format = be->kept.format[which];
    }
    return st;
}

void mpr__light_dir(const mpr_render_params *params, float light[3]) {
    light[0] = params->light[0]; light[1] = params->light[1]; light[2] = params->light[2];
    if (light[0] == 0.0f && light[1] == 0.0f && light[2] == 0.0f) {
        light[0] = -0.4f; light[1] = 0.5f; light[2] = 0.75f;
    }
    mpr__normal(light[0], light[1], light[2], light);
}

void mpr__write_3d(const uint32_t *height, const float *nrm, uint32_t w, uint32_t h,
                   int bottom_up, const float light[3], mpr_image *depth, mpr_image *normals,
                   mpr_image *shaded) {
    for (uint32_t r = 0; r < h; r++) {
        size_t src = (size_t)(bottom_up ? h - 1 - r : r) * w;
        /* Bytes: a caller's stride need not keep 16-bit samples aligned. */
        uint8_t *drow = depth ? (uint8_t *)depth->data + r * depth->stride : NULL;
        uint8_t *nrow = normals ? (uint8_t *)normals->data + r * normals->stride : NULL;
        uint8_t *srow = shaded ? (uint8_t *)shaded->data + r * shaded->stride : NULL;
        for (uint32_t i = 0; i < w; i++) {
            uint32_t hgt = height[src + i];
            const float *n = nrm ? nrm + 3 * (src + i) : NULL;
            if (drow) {
                uint16_t d = (uint16_t)hgt;
                memcpy(drow + 2 * (size_t)i, &d, sizeof d);
            }
            if (nrow)
                for (int c = 0; c < 3; c++) nrow[3 * i + c] = hgt ? mpr__normal_byte(n[c]) : 0;
            if (srow) {
                uint8_t g = hgt ? mpr__shade_byte(n, light) : 0;
                if (shaded->format == MPR_PIXEL_RGB8) srow[3 * i] = srow[3 * i + 1] = srow[3 * i + 2] = g;
                else srow[i] = g;
            }
        }
    }
}
