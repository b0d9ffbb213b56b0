/*
 * image.c - caller-owned pixel buffers and PNG output through libpng.
 * libpng reports errors by longjmp from its error callback; the callback
 * records the message and every failure unwinds to one place.
 */
#include "config.h"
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

MPR_API mpr_status mpr_image_alloc(mpr_image *img, uint32_t w, uint32_t h, mpr_pixel_format f) {
    if (!img) return mpr__fail(MPR_ERR_INVALID, "mpr_image_alloc: image is NULL");
    memset(img, 0, sizeof *img);
    size_t ps = mpr_pixel_size(f);
    if (!ps) return mpr__fail(MPR_ERR_INVALID, "mpr_image_alloc: unknown pixel format %d", (int)f);
    if (w == 0 || h == 0) return mpr__fail(MPR_ERR_INVALID, "mpr_image_alloc: empty image %ux%u", w, h);
    if ((size_t)w > SIZE_MAX / ps / h) return mpr__fail(MPR_ERR_NOMEM, "image %ux%u is too large", w, h);
    void *d = mpr__calloc((size_t)w * h, ps);
    if (!d) return mpr__fail(MPR_ERR_NOMEM, "out of memory for a %ux%u image", w, h);
    img->width = w; img->height = h; img->format = f;
    img->stride = (size_t)w * ps;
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

MPR_API mpr_status mpr_image_write_png(const mpr_image *img, const char *path) {
    if (!img || !path || !img->data || !img->width || !img->height)
        return mpr__fail(MPR_ERR_INVALID, "mpr_image_write_png: bad image or path");
    int color, depth;
    switch (img->format) {
    case MPR_PIXEL_GRAY8: color = PNG_COLOR_TYPE_GRAY; depth = 8; break;
    case MPR_PIXEL_GRAY16: color = PNG_COLOR_TYPE_GRAY; depth = 16; break;
    case MPR_PIXEL_RGB8: color = PNG_COLOR_TYPE_RGB; depth = 8; break;
    default: return mpr__fail(MPR_ERR_INVALID, "mpr_image_write_png: unknown pixel format");
    }
    if (img->stride < img->width * mpr_pixel_size(img->format))
        return mpr__fail(MPR_ERR_INVALID, "mpr_image_write_png: stride too small");
    FILE *f = fopen(path, "wb");
    if (!f) return mpr__fail(MPR_ERR_IO, "%s: cannot open for writing", path);
    /* volatile: these survive the longjmp back into this frame. */
    mpr__png_err err;
    err.msg[0] = 0;
    err.nomem = 0;
    png_structp volatile png = NULL;
    png_infop volatile info = NULL;
    uint8_t *volatile row = NULL;
    mpr_status st = MPR_ERR_IO;
    png = png_create_write_struct_2(PNG_LIBPNG_VER_STRING, &err, mpr__png_error, mpr__png_warning, &err,
                                    mpr__png_malloc, mpr__png_free);
    if (!png) { st = MPR_ERR_NOMEM; snprintf(err.msg, sizeof err.msg, "out of memory in libpng"); goto done; }
    info = png_create_info_struct(png);
    if (!info) { st = MPR_ERR_NOMEM; snprintf(err.msg, sizeof err.msg, "out of memory in libpng"); goto done; }
    if (setjmp(err.jb)) goto done;
    png_init_io(png, f);
    png_set_IHDR(png, info, img->width, img->height, depth, color, PNG_INTERLACE_NONE,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_write_info(png, info);
    if (depth == 16) {
        row = mpr__malloc((size_t)img->width * 2);
        if (!row) { st = MPR_ERR_NOMEM; snprintf(err.msg, sizeof err.msg, "out of memory"); goto done; }
    }
    for (uint32_t j = 0; j < img->height; j++) {
        const uint8_t *src = (const uint8_t *)img->data + j * img->stride;
        if (depth == 16) {
            /* PNG stores 16-bit samples big-endian. */
            const uint16_t *s16 = (const uint16_t *)src;
            for (uint32_t i = 0; i < img->width; i++) {
                row[2 * i] = (uint8_t)(s16[i] >> 8);
                row[2 * i + 1] = (uint8_t)(s16[i] & 0xff);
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
    if (fclose(f) != 0 && st == MPR_OK) {
        st = MPR_ERR_IO;
        snprintf(err.msg, sizeof err.msg, "write failed");
    }
    if (st == MPR_ERR_IO && err.nomem) st = MPR_ERR_NOMEM;
    if (st != MPR_OK) return mpr__fail(st, "%s: %s", path, err.msg[0] ? err.msg : "write failed");
    return MPR_OK;
}
