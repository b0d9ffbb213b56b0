/*
 * mpr-shade.h - the bytes of 3D images, computed the same way by every
 * backend (device code included: MPR__HD functions compile as C, CUDA and
 * OpenCL C). Needs mpr-math.h first.
 */
#ifndef MPR_SHADE_H
#define MPR_SHADE_H

/* Shading shared by all backends: gray level (0..1) of a unit normal. */
MPR__HD float mpr__shade(const float n[3], const float light[3]) {
    float d = n[0] * light[0] + n[1] * light[1] + n[2] * light[2];
    float l = 0.25f + 0.75f * (d > 0.0f ? d : 0.0f);
    return l > 1.0f ? 1.0f : l;
}

/* Image bytes, the same on every backend (device code included). */
MPR__HD uint8_t mpr__normal_byte(float c) { return (uint8_t)((c + 1.0f) * 0.5f * 255.0f + 0.5f); }
MPR__HD uint8_t mpr__shade_byte(const float n[3], const float light[3]) {
    return (uint8_t)(mpr__shade(n, light) * 255.0f + 0.5f);
}

#endif /* MPR_SHADE_H */
