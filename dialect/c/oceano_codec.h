/*
 * Oceano sample codec for boat firmware: packs the 16-byte OCEANO_SAMPLE state exactly as
 * dialect/codec.py does (same fields, widths, rounding and bit order), so a boat built on the
 * mavgen C headers sends frames the GCS decodes bit for bit. Header-only, C99, no allocation.
 *
 * Usage:
 *   double v[OCEANO_NUM_FIELDS] = {x_m, y_m, vx_mps, vy_mps, ax_body_mps2, ay_body_mps2,
 *                                  heading_rad, yaw_rate_radps};
 *   uint8_t state[16];
 *   if (oceano_pack_state(v, valid, state, &bad_field) == OCEANO_OK)
 *       mavlink_msg_oceano_sample_pack(sysid, compid, &msg, time_boot_ms, state);
 */
#ifndef OCEANO_CODEC_H
#define OCEANO_CODEC_H

#include <math.h>
#include <stdint.h>
#include <string.h>

#define OCEANO_NUM_FIELDS 8
#define OCEANO_STATE_BYTES 16
#define OCEANO_OK 0
#define OCEANO_ERR_RANGE (-1)  /* a valid field is not finite or out of range; *bad_field says which */

static const uint8_t oceano_field_bits[OCEANO_NUM_FIELDS] = {22, 22, 12, 12, 11, 11, 16, 14};
static const double oceano_field_step[OCEANO_NUM_FIELDS] = {
    0.01, 0.01, 0.01, 0.01, 0.02, 0.02, 3.14159265358979311600 / 18000.0, 0.0005};
#define OCEANO_HEADING_FIELD 6
#define OCEANO_HEADING_COUNTS 36000

/* Quantize field i; returns OCEANO_OK and the raw wire bits, or OCEANO_ERR_RANGE. */
static inline int oceano_quantize(int i, double value, uint32_t *raw)
{
    if (!isfinite(value)) return OCEANO_ERR_RANGE;
    double q = floor(value / oceano_field_step[i] + 0.5);
    if (i == OCEANO_HEADING_FIELD) {
        double m = fmod(q, (double)OCEANO_HEADING_COUNTS);
        if (m < 0) m += OCEANO_HEADING_COUNTS;
        *raw = (uint32_t)m;
        return OCEANO_OK;
    }
    double lim = (double)(1L << (oceano_field_bits[i] - 1));
    if (q < -lim || q > lim - 1) return OCEANO_ERR_RANGE;
    *raw = (uint32_t)((int64_t)q) & ((1u << oceano_field_bits[i]) - 1u);
    return OCEANO_OK;
}

/* Pack eight measurements (SI units, local ENU, body-frame accelerations) and the validity
 * bits into the 16-byte little-endian bit stream. A field whose bit is clear is sent as 0. */
static inline int oceano_pack_state(const double values[OCEANO_NUM_FIELDS], uint8_t valid,
                                    uint8_t out[OCEANO_STATE_BYTES], int *bad_field)
{
    uint8_t bytes[OCEANO_STATE_BYTES];
    unsigned pos = 0;
    memset(bytes, 0, sizeof bytes);
    for (int i = 0; i <= OCEANO_NUM_FIELDS; i++) {
        uint32_t raw = 0;
        unsigned bits = 8;
        if (i < OCEANO_NUM_FIELDS) {
            bits = oceano_field_bits[i];
            if (valid >> i & 1u) {
                if (oceano_quantize(i, values[i], &raw) != OCEANO_OK) {
                    if (bad_field) *bad_field = i;
                    return OCEANO_ERR_RANGE;
                }
            }
        } else {
            raw = valid;
        }
        for (unsigned b = 0; b < bits; b++, pos++)
            if (raw >> b & 1u) bytes[pos / 8] |= (uint8_t)(1u << (pos % 8));
    }
    memcpy(out, bytes, OCEANO_STATE_BYTES);
    return OCEANO_OK;
}

#endif /* OCEANO_CODEC_H */
