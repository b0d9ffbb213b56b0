/*
 * render-check.h - renders a scene on a backend and judges the images
 * against a reference, with the one tolerance rule of every test that
 * compares backends (tests/test-backends.c, tests/test-cuda.c,
 * tests/test-opencl.c, tests/test-extremes.c). Include it in one file of a
 * test; everything is static.
 *
 * THE RULE. The reference is the CPU backend's brute force (every sample
 * runs the whole tape) at the same precision. A mask sample, or the depth
 * of a pixel, may differ from the reference only where f is within
 * rounding of zero:
 *
 *     |f_d(p)| <= RC_TOL_F + w(p)
 *
 * where p is the sample's point in double (mpr_view_sample_d; for a depth,
 * the nearer of the two voxels, which one image calls filled and the other
 * empty), f_d = mpr_tape_eval_d (the double rules), and w(p) the width of
 * the sound interval of f at the float sample point (mpr_tape_eval_interval
 * over the degenerate box; infinite where f may be NaN there). RC_TOL_F
 * (1e-4) covers the float rounding of unit-scale scenes and of the sample
 * coordinates (every scene here has bounds and values of order 1); w(p)
 * bounds what the float rounding of each op, and library functions that
 * differ by up to the sound mode's ulps, can move f at p, which is what
 * matters where intermediate values are large (random expressions with huge
 * constants). A NaN f_d is within the rule only where w(p) is infinite.
 *
 * Where both depths agree and are filled, the normals' and shading's bytes
 * may differ by 1 (a gradient rounded differently); more only at up to
 * 1 / RC_NORMAL_FRAC of those pixels (creases, where min/max branches are
 * within rounding of each other and the backends' gradients pick different
 * ones). Images must be well formed: masks 0 or 255; depths within the
 * view; unit normals and shading at least the ambient level where filled,
 * zeros where empty; nothing written into the padding of a row.
 */
#ifndef MPR_RENDER_CHECK_H
#define MPR_RENDER_CHECK_H

#include "mpr.h"
#include "tap.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define RC_TOL_F 1e-4
#define RC_NORMAL_FRAC 200
#define RC_PAD 13            /* bytes of padding after each row of a checked image */
#define RC_POISON 0x5a

/* A scene: what is rendered. dims 2 (mask) or 3 (depth, normals, shaded). */
typedef struct rc_scene {
    const char *name;
    const mpr_tape *tape;
    mpr_view view;
    int dims;
    mpr_pixel_format shade;  /* 3D: MPR_PIXEL_GRAY8 or MPR_PIXEL_RGB8 */
} rc_scene;

/* The images of one render. */
typedef struct rc_images {
    mpr_image mask, depth, normals, shaded;
} rc_images;

/* What a comparison found; sums over several scenes add up (rc_add). */
typedef struct rc_result {
    uint64_t renders, failed;        /* renders compared; renders that failed */
    uint64_t samples, differ, beyond;
    double max_f;                    /* largest |f_d| at a differing sample */
    uint64_t agree, off1, big;       /* filled pixels with equal depths; normal /
                                        shading off by 1; by more */
    int max_byte;                    /* largest normal / shading difference */
    uint64_t malformed;
} rc_result;

static inline void rc_release(rc_images *im) {
    mpr_image_release(&im->mask);
    mpr_image_release(&im->depth);
    mpr_image_release(&im->normals);
    mpr_image_release(&im->shaded);
}

/* A zero-filled image whose rows carry RC_PAD bytes of poisoned padding. */
static inline mpr_status rc_image(mpr_image *m, const mpr_view *v, mpr_pixel_format f) {
    memset(m, 0, sizeof *m);
    size_t ps = mpr_pixel_size(f), stride = v->width * ps + RC_PAD;
    /* mpr_image_release frees with the library's allocator. */
    mpr_status st = mpr_image_alloc(m, (uint32_t)stride, v->height, MPR_PIXEL_GRAY8);
    if (st != MPR_OK) return st;
    memset(m->data, RC_POISON, stride * v->height);
    m->width = v->width;
    m->stride = stride;
    m->format = f;
    return MPR_OK;
}

/* Renders sc on be with params p (NULL: defaults). Returns the status; the
 * images are valid (and must be released) whatever it is. */
static inline mpr_status rc_render(mpr_backend *be, const rc_scene *sc, const mpr_render_params *p,
                            rc_images *im) {
    memset(im, 0, sizeof *im);
    const mpr_view *v = &sc->view;
    mpr_status st;
    if (sc->dims == 2) {
        if ((st = rc_image(&im->mask, v, MPR_PIXEL_GRAY8)) != MPR_OK) return st;
        return mpr_render_2d(be, sc->tape, v, p, &im->mask);
    }
    if ((st = rc_image(&im->depth, v, MPR_PIXEL_GRAY16)) != MPR_OK ||
        (st = rc_image(&im->normals, v, MPR_PIXEL_RGB8)) != MPR_OK ||
        (st = rc_image(&im->shaded, v, sc->shade)) != MPR_OK)
        return st;
    return mpr_render_3d(be, sc->tape, v, p, &im->depth, &im->normals, &im->shaded);
}

/* Applies the rule at sample (i, j, k) (j from the bottom): 1 if a
 * difference there is acceptable. *f gets |f_d| (NaN possible). */
static inline int rc_near_zero(const rc_scene *sc, uint32_t i, uint32_t j, uint32_t k, double *f) {
    double pd[3];
    float pf[3];
    if (mpr_view_sample_d(&sc->view, sc->dims, i, j, k, pd) != MPR_OK ||
        mpr_view_sample(&sc->view, sc->dims, i, j, k, pf) != MPR_OK) {
        *f = NAN;
        return 0;
    }
    *f = fabs(mpr_tape_eval_d(sc->tape, pd[0], pd[1], pd[2]));
    mpr_interval x = {pf[0], pf[0]}, y = {pf[1], pf[1]}, z = {pf[2], pf[2]};
    mpr_interval r = mpr_tape_eval_interval(sc->tape, x, y, z);
    double w = (double)r.upper - (double)r.lower;
    if (!(w >= 0.0)) w = INFINITY;
    return *f <= RC_TOL_F + w || (isnan(*f) && isinf(w));
}

/* Counts bytes of the row padding that a render changed. */
static inline uint64_t rc_padding(const mpr_image *m) {
    if (!m->data) return 0;
    uint64_t n = 0;
    size_t used = m->width * mpr_pixel_size(m->format);
    for (uint32_t r = 0; r < m->height; r++)
        for (size_t b = used; b < m->stride; b++) n += ((const uint8_t *)m->data)[r * m->stride + b] != RC_POISON;
    return n;
}

static inline void rc_differ(rc_result *r, const rc_scene *sc, uint32_t i, uint32_t j, uint32_t k) {
    double f;
    r->differ++;
    if (!rc_near_zero(sc, i, j, k, &f)) {
        if (r->beyond++ < 3)
            diag("  %s: sample (%u, %u, %u) differs, |f| = %g there", sc->name, i, j, k, f);
    }
    if (f > r->max_f) r->max_f = f;
}

/* Is a filled pixel's normal a unit vector (within 8-bit quantization) and
 * its shading at least the ambient level? */
static inline int rc_shaded_ok(const uint8_t *n, const uint8_t *s) {
    double l2 = 0;
    for (int c = 0; c < 3; c++) {
        double q = n[c] / 255.0 * 2.0 - 1.0;
        l2 += q * q;
    }
    return fabs(sqrt(l2) - 1.0) < 0.02 && s[0] >= 63;
}

/* Compares `got` with the reference `ref` of the same scene. */
static inline void rc_compare(rc_result *r, const rc_scene *sc, const rc_images *ref, const rc_images *got) {
    const mpr_view *v = &sc->view;
    r->renders++;
    if (sc->dims == 2) {
        r->malformed += rc_padding(&got->mask);
        for (uint32_t row = 0; row < v->height; row++) {
            const uint8_t *a = (const uint8_t *)ref->mask.data + row * ref->mask.stride;
            const uint8_t *b = (const uint8_t *)got->mask.data + row * got->mask.stride;
            for (uint32_t i = 0; i < v->width; i++) {
                r->samples++;
                if (b[i] != 0 && b[i] != 255) r->malformed++;
                else if (a[i] != b[i]) rc_differ(r, sc, i, v->height - 1 - row, 0);
            }
        }
        return;
    }
    r->malformed += rc_padding(&got->depth) + rc_padding(&got->normals) + rc_padding(&got->shaded);
    size_t sp = mpr_pixel_size(sc->shade);
    for (uint32_t row = 0; row < v->height; row++) {
        /* Depth rows as bytes: a padded stride leaves them unaligned. */
        const uint8_t *da8 = (const uint8_t *)ref->depth.data + row * ref->depth.stride;
        const uint8_t *db8 = (const uint8_t *)got->depth.data + row * got->depth.stride;
        const uint8_t *na = (const uint8_t *)ref->normals.data + row * ref->normals.stride;
        const uint8_t *nb = (const uint8_t *)got->normals.data + row * got->normals.stride;
        const uint8_t *sa = (const uint8_t *)ref->shaded.data + row * ref->shaded.stride;
        const uint8_t *sb = (const uint8_t *)got->shaded.data + row * got->shaded.stride;
        for (uint32_t i = 0; i < v->width; i++) {
            uint16_t dai, dbi;
            memcpy(&dai, da8 + 2 * (size_t)i, 2);
            memcpy(&dbi, db8 + 2 * (size_t)i, 2);
            r->samples++;
            const uint8_t *n = nb + 3 * i, *s = sb + sp * i;
            if (dbi > v->depth ||
                (dbi == 0 && (n[0] || n[1] || n[2] || s[0] || s[sp - 1])) ||
                (dbi != 0 && !rc_shaded_ok(n, s))) {
                r->malformed++;
                continue;
            }
            if (dai != dbi) {
                uint32_t top = dai > dbi ? dai : dbi;
                rc_differ(r, sc, i, v->height - 1 - row, top - 1);
                continue;
            }
            if (!dai) continue;
            r->agree++;
            int worst = 0;
            for (int c = 0; c < 3; c++) {
                int d = abs((int)na[3 * i + c] - (int)n[c]);
                worst = d > worst ? d : worst;
            }
            for (size_t c = 0; c < sp; c++) {
                int d = abs((int)sa[sp * i + c] - (int)s[c]);
                worst = d > worst ? d : worst;
            }
            r->off1 += worst == 1;
            r->big += worst > 1;
            if (worst > r->max_byte) r->max_byte = worst;
        }
    }
}

static inline void rc_add(rc_result *a, const rc_result *b) {
    a->renders += b->renders; a->failed += b->failed;
    a->samples += b->samples; a->differ += b->differ; a->beyond += b->beyond;
    if (b->max_f > a->max_f) a->max_f = b->max_f;
    a->agree += b->agree; a->off1 += b->off1; a->big += b->big;
    if (b->max_byte > a->max_byte) a->max_byte = b->max_byte;
    a->malformed += b->malformed;
}

/* The rule, over everything r has summed. */
static inline int rc_pass(const rc_result *r) {
    return r->failed == 0 && r->renders > 0 && r->beyond == 0 && r->malformed == 0 &&
           r->big * RC_NORMAL_FRAC <= r->agree;
}

/* One TAP line for r: `what` names the scenes and the backend. */
static inline int rc_ok(const rc_result *r, const char *what) {
    int good = ok(rc_pass(r), "%s: %llu samples, %llu differ (max |f| %.3g), %llu beyond the bound; "
                  "normals/shading: %llu off by 1, %llu by more (of %llu); %llu malformed%s",
                  what, (unsigned long long)r->samples, (unsigned long long)r->differ, r->max_f,
                  (unsigned long long)r->beyond, (unsigned long long)r->off1, (unsigned long long)r->big,
                  (unsigned long long)r->agree, (unsigned long long)r->malformed,
                  r->failed ? ", renders FAILED" : "");
    return good;
}

/* The reference render of sc at precision p: CPU brute force. */
static inline mpr_status rc_reference(mpr_backend *cpu, const rc_scene *sc, mpr_precision p, rc_images *ref) {
    mpr_render_params prm;
    mpr_render_params_init(&prm);
    prm.precision = p;
    prm.brute = 1;
    return rc_render(cpu, sc, &prm, ref);
}

/* Renders sc on `be` with params p, compares with the CPU brute force at
 * p's precision and adds to *r. */
static inline void rc_check(rc_result *r, mpr_backend *cpu, mpr_backend *be, const rc_scene *sc,
                     const mpr_render_params *p) {
    rc_images ref, got;
    mpr_status s1 = rc_reference(cpu, sc, p ? p->precision : MPR_PRECISION_SOUND, &ref);
    mpr_status s2 = rc_render(be, sc, p, &got);
    if (s1 != MPR_OK || s2 != MPR_OK) {
        r->failed++;
        diag("  %s: renders: reference %s, %s %s: %s", sc->name, mpr_status_name(s1),
             mpr_backend_name(be), mpr_status_name(s2), mpr_backend_errmsg(be));
    } else {
        rc_compare(r, sc, &ref, &got);
    }
    rc_release(&ref);
    rc_release(&got);
}

/* Renders t over v (2D) on `be` into a GRAY8 mask and into a BIT1 one
 * whose stride is 3 bytes wider than a row and whose bytes start as 0xa5:
 * returns the pixels whose bit differs from the byte, plus every bit past
 * the width that is not 0 and every padding byte that was written (so 0
 * when the two agree and the bits are well formed); -1 when a render
 * failed (its message in mpr_errmsg). */
static inline long rc_bits_vs_gray(mpr_backend *be, const mpr_tape *t, const mpr_view *v) {
    mpr_image g, b;
    memset(&b, 0, sizeof b);
    if (mpr_image_alloc(&g, v->width, v->height, MPR_PIXEL_GRAY8) != MPR_OK) return -1;
    const size_t row = mpr_image_row_bytes(MPR_PIXEL_BIT1, v->width);
    b.width = v->width;
    b.height = v->height;
    b.format = MPR_PIXEL_BIT1;
    b.stride = row + 3;
    b.data = malloc(b.stride * b.height);
    long bad = -1;
    if (b.data) {
        memset(b.data, 0xa5, b.stride * b.height);
        if (mpr_render_2d(be, t, v, NULL, &g) == MPR_OK && mpr_render_2d(be, t, v, NULL, &b) == MPR_OK) {
            bad = 0;
            for (uint32_t j = 0; j < v->height; j++) {
                const uint8_t *gr = (const uint8_t *)g.data + (size_t)j * g.stride;
                const uint8_t *br = (const uint8_t *)b.data + (size_t)j * b.stride;
                for (uint32_t i = 0; i < v->width; i++) bad += ((br[i / 8] >> (i % 8)) & 1) != (gr[i] == 255);
                for (uint32_t i = v->width; i < 8 * row; i++) bad += (br[i / 8] >> (i % 8)) & 1;
                for (size_t q = row; q < b.stride; q++) bad += br[q] != 0xa5;
            }
        }
    }
    free(b.data);
    mpr_image_release(&g);
    return bad;
}

/* Opens backend `name` for a test: the whole test is skipped ("1..0 #
 * SKIP") when the backend is not compiled in or has no usable device; any
 * other failure bails out. The caller starts the plan. */
static inline mpr_backend *rc_open(const char *name) {
    char why[1200];
    if (!mpr_backend_available(name)) {
        snprintf(why, sizeof why, "the %s backend is not compiled in", name);
        tap_skip_all(why);
    }
    mpr_backend *be = NULL;
    mpr_status st = mpr_backend_new(name, -1, &be);
    if (st == MPR_ERR_NOBACKEND || st == MPR_ERR_UNSUPPORTED) {
        snprintf(why, sizeof why, "no usable %s device: %s", name, mpr_errmsg());
        tap_skip_all(why);
    }
    if (st != MPR_OK) {
        printf("Bail out! the %s backend: %s: %s\n", name, mpr_status_name(st), mpr_errmsg());
        exit(1);
    }
    return be;
}

/* Shapes most tests use: a disc of radius r at (cx, cy) (a cylinder in
 * 3D) and a ball of radius r at the origin (distance fields). */
static inline mpr_tree *rc_disc(float cx, float cy, float r) {
    return mpr_tree_sub(mpr_tree_sqrt(mpr_tree_add(mpr_tree_square(mpr_tree_sub(mpr_tree_x(), mpr_tree_const(cx))),
                                                   mpr_tree_square(mpr_tree_sub(mpr_tree_y(), mpr_tree_const(cy))))),
                        mpr_tree_const(r));
}

static inline mpr_tree *rc_ball(float r) {
    return mpr_tree_sub(mpr_tree_sqrt(mpr_tree_add(mpr_tree_add(mpr_tree_square(mpr_tree_x()),
                                                                mpr_tree_square(mpr_tree_y())),
                                                   mpr_tree_square(mpr_tree_z()))),
                        mpr_tree_const(r));
}

/* Compiles t (consumed); NULL on failure. */
static inline mpr_tape *rc_compile(mpr_tree *t) {
    mpr_tape *tape = NULL;
    if (!t || mpr_tape_compile(t, &tape) != MPR_OK) tape = NULL;
    mpr_tree_unref(t);
    return tape;
}

/* Loads a shared model (MPR_MODELS/NAME) and compiles it; NULL if missing. */
static inline mpr_tape *rc_model(const char *name) {
    const char *dir = tap_models_dir();
    if (!dir) return NULL;
    char path[4096];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    mpr_tree *t = NULL;
    if (mpr_tree_load(path, MPR_FORMAT_AUTO, 0, &t) != MPR_OK) {
        diag("cannot load %s: %s", path, mpr_errmsg());
        return NULL;
    }
    return rc_compile(t);
}

#endif /* MPR_RENDER_CHECK_H */
