/*
 * apribadi-simde.h - our x86 glue for apribadi/prospero-challenge-renderer.
 *
 * build-apribadi replaces the peer's `#include <arm_neon.h>` (simd.h) by
 * an include of this file: the peer's NEON intrinsics then compile on
 * x86 through SIMDe (Debian: libsimde-dev), which maps them onto
 * SSE/AVX2/FMA as -march allows. SIMDe 0.7 lacks the two-register stores
 * the peer uses; they are defined here as two one-register stores.
 */
#ifndef APRIBADI_SIMDE_H
#define APRIBADI_SIMDE_H

#define SIMDE_ENABLE_NATIVE_ALIASES
#include <simde/arm/neon.h>

#ifndef vst1q_u8_x2
static inline void peer_vst1q_u8_x2(uint8_t *p, uint8x16x2_t v) {
    vst1q_u8(p, v.val[0]);
    vst1q_u8(p + 16, v.val[1]);
}
#define vst1q_u8_x2 peer_vst1q_u8_x2
#endif

#ifndef vst1q_u16_x2
static inline void peer_vst1q_u16_x2(uint16_t *p, uint16x8x2_t v) {
    vst1q_u16(p, v.val[0]);
    vst1q_u16(p + 8, v.val[1]);
}
#define vst1q_u16_x2 peer_vst1q_u16_x2
#endif

#endif
