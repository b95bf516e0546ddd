/* Calibration record check and decode (calrec.h). Bitwise CRC: 52 bytes once at boot, no table needed. */
#include "calrec.h"

uint32_t calrec_crc32(const uint8_t *data, uint32_t n)
{
    uint32_t crc = 0xFFFFFFFFu;
    uint32_t i;
    uint32_t k;
    for (i = 0u; i < n; ++i) {
        crc ^= data[i];
        for (k = 0u; k < 8u; ++k) {
            crc = (crc & 1u) != 0u ? (crc >> 1) ^ 0xEDB88320u : crc >> 1;
        }
    }
    return crc ^ 0xFFFFFFFFu;
}

static uint32_t rd_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

/* bytes -> float through a union: the record is IEEE 754 binary32, as the M7's FPU and the host are */
static float rd_f32(const uint8_t *p)
{
    union {
        uint32_t u;
        float f;
    } v;
    v.u = rd_u32(p);
    return v.f;
}

/* finite without libm: NaN fails every comparison, +-inf fails the magnitude bound */
static int is_finite_f(float x)
{
    return x >= -3.0e38f && x <= 3.0e38f;
}

calrec_status_t calrec_parse(const uint8_t *p, calrec_t *out)
{
    calrec_t r;
    uint32_t i;
    if (rd_u32(p) != CALREC_MAGIC) {
        return CALREC_MISSING;
    }
    if (((uint32_t)p[4] | ((uint32_t)p[5] << 8)) != CALREC_VERSION) {
        return CALREC_BAD_VERSION;
    }
    if (((uint32_t)p[6] | ((uint32_t)p[7] << 8)) != CALREC_BYTES) {
        return CALREC_BAD_LENGTH;
    }
    if (calrec_crc32(p, CALREC_BYTES - 4u) != rd_u32(p + CALREC_BYTES - 4u)) {
        return CALREC_BAD_CRC;
    }
    for (i = 0u; i < CALREC_CHANNELS; ++i) {
        r.slope[i] = rd_f32(p + 8u + 4u * i);
        r.intercept[i] = rd_f32(p + 28u + 4u * i);
        if (!is_finite_f(r.slope[i]) || !(r.slope[i] > 0.0f) || !is_finite_f(r.intercept[i])) {
            return CALREC_BAD_VALUE;
        }
    }
    r.metres_per_count = rd_f32(p + 48u);
    if (!is_finite_f(r.metres_per_count) || !(r.metres_per_count > 0.0f)) {
        return CALREC_BAD_VALUE;
    }
    *out = r;
    return CALREC_OK;
}
