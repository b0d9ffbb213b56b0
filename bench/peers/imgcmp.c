/*
 * imgcmp.c - compare two single-channel images pixel for pixel (ours).
 *
 *   imgcmp A B
 *
 * A and B: binary PGM (P5, 8 or 16 bits) or grayscale PNG (8 or 16 bits,
 * read with libpng). 8-bit images are masks: a pixel is filled iff its
 * value is >= 128 (apribadi's renderer writes grays for whole tiles).
 * 16-bit images are depth maps (0 = empty, else voxel index + 1), as
 * mpr-render --mode depth and libfive-render write them.
 *
 * Prints one line:
 *   W x H: D differ (a only X, b only Y), filled a FA b FB
 * and, for depth maps, how many filled pixels have different depths and
 * the largest difference in voxels. Exit status 0 when the sizes match
 * (whatever the count), 1 on unreadable input or different sizes.
 */
#include <png.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct {
    unsigned w, h, bits;
    uint16_t *px;
} image;

static int read_pgm(FILE *f, image *im) {
    unsigned maxv;
    if (fscanf(f, "P5 %u %u %u", &im->w, &im->h, &maxv) != 3 || fgetc(f) == EOF) return -1;
    im->bits = maxv > 255 ? 16 : 8;
    size_t n = (size_t)im->w * im->h;
    im->px = malloc(n * sizeof *im->px);
    if (!im->px) return -1;
    for (size_t i = 0; i < n; i++) {
        int a = fgetc(f);
        if (a == EOF) return -1;
        if (im->bits == 16) {
            int b = fgetc(f);
            if (b == EOF) return -1;
            im->px[i] = (uint16_t)(a << 8 | b);
        } else {
            im->px[i] = (uint16_t)a;
        }
    }
    return 0;
}

static int read_png(FILE *f, image *im) {
    png_structp p = png_create_read_struct(PNG_LIBPNG_VER_STRING, NULL, NULL, NULL);
    png_infop info = p ? png_create_info_struct(p) : NULL;
    png_bytep *rows = NULL;
    if (!info) return -1;
    if (setjmp(png_jmpbuf(p))) {
        png_destroy_read_struct(&p, &info, NULL);
        free(rows);
        return -1;
    }
    png_init_io(p, f);
    png_read_info(p, info);
    im->w = png_get_image_width(p, info);
    im->h = png_get_image_height(p, info);
    im->bits = png_get_bit_depth(p, info) > 8 ? 16 : 8;
    int ct = png_get_color_type(p, info);
    if (ct == PNG_COLOR_TYPE_RGB || ct == PNG_COLOR_TYPE_RGB_ALPHA) png_set_rgb_to_gray_fixed(p, 1, -1, -1);
    if (ct & PNG_COLOR_MASK_ALPHA) png_set_strip_alpha(p);
    if (ct == PNG_COLOR_TYPE_PALETTE) png_set_palette_to_rgb(p);
    if (png_get_bit_depth(p, info) < 8) png_set_expand_gray_1_2_4_to_8(p);
    png_read_update_info(p, info);
    size_t rb = png_get_rowbytes(p, info);
    unsigned char *data = malloc(rb * im->h);
    rows = malloc(im->h * sizeof *rows);
    im->px = malloc((size_t)im->w * im->h * sizeof *im->px);
    if (!data || !rows || !im->px) longjmp(png_jmpbuf(p), 1);
    for (unsigned r = 0; r < im->h; r++) rows[r] = data + r * rb;
    png_read_image(p, rows);
    for (unsigned r = 0; r < im->h; r++)
        for (unsigned c = 0; c < im->w; c++)
            im->px[(size_t)r * im->w + c] = im->bits == 16
                ? (uint16_t)(rows[r][2 * c] << 8 | rows[r][2 * c + 1]) : rows[r][c];
    png_destroy_read_struct(&p, &info, NULL);
    free(rows);
    free(data);
    return 0;
}

static int load(const char *path, image *im) {
    FILE *f = fopen(path, "rb");
    if (!f) { fprintf(stderr, "imgcmp: cannot open %s\n", path); return -1; }
    unsigned char sig[8] = {0};
    size_t got = fread(sig, 1, 8, f);
    rewind(f);
    int rc = (got == 8 && !png_sig_cmp(sig, 0, 8)) ? read_png(f, im) : read_pgm(f, im);
    fclose(f);
    if (rc) fprintf(stderr, "imgcmp: cannot read %s (binary PGM or grayscale PNG)\n", path);
    return rc;
}

int main(int argc, char **argv) {
    if (argc != 3) { fprintf(stderr, "usage: imgcmp A B\n"); return 2; }
    image a = {0}, b = {0};
    if (load(argv[1], &a) || load(argv[2], &b)) return 1;
    if (a.w != b.w || a.h != b.h) {
        printf("size differs: %ux%u vs %ux%u\n", a.w, a.h, b.w, b.h);
        return 1;
    }
    size_t n = (size_t)a.w * a.h, aonly = 0, bonly = 0, fa = 0, fb = 0, ddiff = 0;
    unsigned dmax = 0;
    int depth = a.bits == 16 && b.bits == 16;
    for (size_t i = 0; i < n; i++) {
        int ia = depth ? a.px[i] != 0 : a.px[i] >= 128;
        int ib = depth ? b.px[i] != 0 : b.px[i] >= 128;
        fa += ia; fb += ib;
        aonly += ia && !ib; bonly += ib && !ia;
        if (depth && ia && ib && a.px[i] != b.px[i]) {
            unsigned d = a.px[i] > b.px[i] ? a.px[i] - b.px[i] : b.px[i] - a.px[i];
            ddiff++;
            if (d > dmax) dmax = d;
        }
    }
    printf("%ux%u: %zu differ (a only %zu, b only %zu), filled a %zu b %zu", a.w, a.h, aonly + bonly,
           aonly, bonly, fa, fb);
    if (depth) printf("; depth differs at %zu filled pixels (max %u voxels)", ddiff, dmax);
    printf("\n");
    free(a.px);
    free(b.px);
    return 0;
}
