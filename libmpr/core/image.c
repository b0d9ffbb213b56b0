/*
 * image.c - caller-owned pixel buffers and PNG output through libpng.
 * libpng reports errors by longjmp from its error callback; the callback
 * records the message and every failure unwinds to one place. Files are
 * written through core/atomic-file.h: a failed or interrupted write never
 * leaves a truncated PNG and never destroys the previous file.
 */
#include "config.h"
#include "core/atomic-file.h"
#include "core/errors.h"

#include <png.h>
#include <setjmp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

MPR_API size_t mpr_pixel_size(mpr_pixel_format f) {
    switch (f) {
    case MPR_PIXEL_GRAY8: return 1;
    case MPR_PIXEL_GRAY16: return 2;
    case MPR_PIXEL_RGB8: return 3;
    default: return 0;
    }
}

MPR_API size_t mpr_image_row_bytes(mpr_pixel_format f, uint32_t width) {
    if (f == MPR_PIXEL_BIT1) return ((size_t)width + 7) / 8;
    return (size_t)width * mpr_pixel_size(f);
}

MPR_API mpr_status mpr_image_alloc(mpr_image *img, uint32_t w, uint32_t h, mpr_pixel_format f) {
    if (!img) return mpr__fail(MPR_ERR_INVALID, "mpr_image_alloc: image is NULL");
    memset(img, 0, sizeof *img);
    if (!mpr_image_row_bytes(f, 1)) return mpr__fail(MPR_ERR_INVALID, "mpr_image_alloc: unknown pixel format %d", (int)f);
    if (w == 0 || h == 0) return mpr__fail(MPR_ERR_INVALID, "mpr_image_alloc: empty image %ux%u", w, h);
    const size_t row = mpr_image_row_bytes(f, w);     /* (w < 2^32, at most 3 bytes a pixel: no overflow) */
    if (row > SIZE_MAX / h) return mpr__fail(MPR_ERR_NOMEM, "image %ux%u is too large", w, h);
    void *d = mpr__calloc(h, row);
    if (!d) return mpr__fail(MPR_ERR_NOMEM, "out of memory for a %ux%u image", w, h);
    img->width = w; img->height = h; img->format = f;
    img->stride = row;
    img->data = d;
    return MPR_OK;
}

MPR_API void mpr_image_release(mpr_image *img) {
    if (!img) return;
    mpr__free(img->data);
    memset(img, 0, sizeof *img);
}

typedef struct { jmp_buf jb; char msg[512]; int nomem; } mpr__png_err;

/* libpng (and zlib under it) allocate through the library's allocator, so
 * that mpr_set_allocator accounts for them and out-of-memory tests reach
 * them; a failure is remembered to report MPR_ERR_NOMEM, not libpng's
 * error. */
static png_voidp mpr__png_malloc(png_structp p, png_alloc_size_t n) {
    void *q = mpr__malloc(n);
    if (!q) ((mpr__png_err *)png_get_mem_ptr(p))->nomem = 1;
    return q;
}

static void mpr__png_free(png_structp p, png_voidp q) {
    (void)p;
    mpr__free(q);
}

static void mpr__png_error(png_structp p, png_const_charp msg) {
    mpr__png_err *e = png_get_error_ptr(p);
    snprintf(e->msg, sizeof e->msg, "libpng: %s", msg);
    longjmp(e->jb, 1);
}

static void mpr__png_warning(png_structp p, png_const_charp msg) { (void)p; (void)msg; }

/* libpng's output goes to an mpr__afile; a failed write (its errno kept in
 * the file) stops the encoder through png_error. */
static void mpr__png_write(png_structp p, png_bytep d, size_t n) {
    if (mpr__afile_put(png_get_io_ptr(p), d, n) != 0) png_error(p, "write failed");
}

/* Without this libpng would fflush() its io pointer as a FILE. */
static void mpr__png_flush(png_structp p) { (void)p; }

/* libpng reports running out of memory through png_error like any other
 * failure ("Out of memory", "zlib: insufficient memory"). */
static int mpr__says_nomem(const char *msg) {
    for (const char *p = msg; *p; p++) {
        static const char w[] = "memory";
        size_t i = 0;
        while (w[i] && (p[i] | 0x20) == w[i]) i++;
        if (!w[i]) return 1;
    }
    return 0;
}

static mpr_status mpr__png_check(const mpr_image *img, int *color, int *depth) {
    if (!img || !img->data || !img->width || !img->height)
        return mpr__fail(MPR_ERR_INVALID, "mpr_image_write_png: bad image");
    switch (img->format) {
    case MPR_PIXEL_GRAY8: *color = PNG_COLOR_TYPE_GRAY; *depth = 8; break;
    case MPR_PIXEL_GRAY16: *color = PNG_COLOR_TYPE_GRAY; *depth = 16; break;
    case MPR_PIXEL_RGB8: *color = PNG_COLOR_TYPE_RGB; *depth = 8; break;
    case MPR_PIXEL_BIT1: *color = PNG_COLOR_TYPE_GRAY; *depth = 1; break;
    default: return mpr__fail(MPR_ERR_INVALID, "mpr_image_write_png: unknown pixel format");
    }
    if (img->stride < mpr_image_row_bytes(img->format, img->width))
        return mpr__fail(MPR_ERR_INVALID, "mpr_image_write_png: stride too small");
    return MPR_OK;
}

/* Encodes img into a. MPR_OK also when a write failed (a->err says so and
 * mpr__afile_commit reports it); other failures are recorded here. */
static mpr_status mpr__png_encode(const mpr_image *img, int color, int depth, mpr__afile *a) {
    /* volatile: these survive the longjmp back into this frame. */
    mpr__png_err err;
    err.msg[0] = 0;
    err.nomem = 0;
    png_structp volatile png = NULL;
    png_infop volatile info = NULL;
    uint8_t *volatile row = NULL;
    mpr_status volatile st = MPR_ERR_IO;
    png = png_create_write_struct_2(PNG_LIBPNG_VER_STRING, &err, mpr__png_error, mpr__png_warning, &err,
                                    mpr__png_malloc, mpr__png_free);
    if (!png) { st = MPR_ERR_NOMEM; snprintf(err.msg, sizeof err.msg, "out of memory in libpng"); goto done; }
    info = png_create_info_struct(png);
    if (!info) { st = MPR_ERR_NOMEM; snprintf(err.msg, sizeof err.msg, "out of memory in libpng"); goto done; }
    if (setjmp(err.jb)) {
        if (a->err) st = MPR_OK;     /* the write's own failure: commit says why */
        else if (mpr__says_nomem(err.msg)) st = MPR_ERR_NOMEM;
        goto done;
    }
    png_set_write_fn(png, a, mpr__png_write, mpr__png_flush);
    png_set_IHDR(png, info, img->width, img->height, depth, color, PNG_INTERLACE_NONE,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_write_info(png, info);
    /* (PNG packs 1-bit pixels leftmost in the most significant bit; the
     * mask's bits are least significant first.) */
    if (depth == 1) png_set_packswap(png);
    if (depth == 16) {
        row = mpr__malloc((size_t)img->width * 2);
        if (!row) { st = MPR_ERR_NOMEM; snprintf(err.msg, sizeof err.msg, "out of memory"); goto done; }
    }
    for (uint32_t j = 0; j < img->height; j++) {
        const uint8_t *src = (const uint8_t *)img->data + j * img->stride;
        if (depth == 16) {
            /* PNG stores 16-bit samples big-endian. Read them bytewise:
             * a caller's stride need not keep them aligned. */
            for (uint32_t i = 0; i < img->width; i++) {
                uint16_t v;
                memcpy(&v, src + 2 * (size_t)i, sizeof v);
                row[2 * i] = (uint8_t)(v >> 8);
                row[2 * i + 1] = (uint8_t)(v & 0xff);
            }
            png_write_row(png, row);
        } else {
            png_write_row(png, (png_const_bytep)src);
        }
    }
    png_write_end(png, NULL);
    st = MPR_OK;
done:
    if (png) {
        png_structp p = png;
        png_infop i = info;
        png_destroy_write_struct(&p, i ? &i : NULL);
    }
    mpr__free(row);
    if (st == MPR_ERR_IO && err.nomem) st = MPR_ERR_NOMEM;
    if (st != MPR_OK) return mpr__fail(st, "%s: %s", a->path, err.msg[0] ? err.msg : "write failed");
    return MPR_OK;
}

MPR_API mpr_status mpr_image_write_png(const mpr_image *img, const char *path) {
    int color, depth;
    if (!path) return mpr__fail(MPR_ERR_INVALID, "mpr_image_write_png: path is NULL");
    mpr_status st = mpr__png_check(img, &color, &depth);
    if (st != MPR_OK) return st;
    mpr__afile a;
    if ((st = mpr__afile_open(&a, path)) != MPR_OK) return st;
    if ((st = mpr__png_encode(img, color, depth, &a)) != MPR_OK) {
        mpr__afile_abort(&a);
        return st;
    }
    return mpr__afile_commit(&a);
}

MPR_API mpr_status mpr_image_write_png_fd(const mpr_image *img, int fd) {
    int color, depth;
    mpr_status st = mpr__png_check(img, &color, &depth);
    if (st != MPR_OK) return st;
    char name[32];
    if (fd == 1) snprintf(name, sizeof name, "<stdout>");
    else snprintf(name, sizeof name, "<fd %d>", fd);
    mpr__afile a;
    if ((st = mpr__afile_open_fd(&a, fd, name)) != MPR_OK) return st;
    if ((st = mpr__png_encode(img, color, depth, &a)) != MPR_OK) {
        mpr__afile_abort(&a);
        return st;
    }
    return mpr__afile_commit(&a);
}
