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

/* ---- OCEANO_TELEMETRY: status and samples at the link plan's steps, residuals, Rice codes ----
 * The same frame as dialect/telemetry_codec.py packs (see its docstring for the layout).
 *
 *   oceano_status_t st = {mode, armed, failsafe, has_path, path_id, held_end, current_index, last};
 *   uint8_t data[OCEANO_TELEMETRY_BYTES]; int len, bad = -1;
 *   len = oceano_pack_telemetry(&st, n, times_ms, values, valids, step_mult, coarse, data, &bad);
 *   if (len >= 0) mavlink_msg_oceano_telemetry_pack(sysid, compid, &msg, times_ms[0], data);
 * (data is zero-filled to its end; len is the number of bytes used.)
 */
#define OCEANO_TELEMETRY_BYTES 248
#define OCEANO_MAX_SAMPLES 255
#define OCEANO_ERR_OVERFLOW (-2)  /* the samples do not fit one frame */
#define OCEANO_ERR_TIME (-3)      /* time goes back (serially) or a status field is out of range */
#define OCEANO_RICE_LIMIT 24
#define OCEANO_RICE_ESCAPE_BITS 34

typedef struct {
    uint8_t mode, armed, failsafe, has_path, last;
    uint16_t path_id, held_end, current_index;
} oceano_status_t;

typedef struct { uint8_t *buf; unsigned pos; int overflow; } oceano_bits_t;

static const int8_t oceano_first_drop[OCEANO_NUM_FIELDS] = {4, 4, 4, 4, 9, 9, -1, 9};

static inline void oceano_put(oceano_bits_t *w, uint64_t raw, unsigned bits)
{
    for (unsigned b = 0; b < bits; b++, w->pos++) {
        if (w->pos >= 8u * OCEANO_TELEMETRY_BYTES) { w->overflow = 1; return; }
        if (raw >> b & 1u) w->buf[w->pos / 8] |= (uint8_t)(1u << (w->pos % 8));
    }
}

static inline uint64_t oceano_zigzag(int64_t v) { return v >= 0 ? (uint64_t)v * 2u : (uint64_t)(-v) * 2u - 1u; }

/* floor(n / d) for d > 0 (C division truncates towards zero) */
static inline int64_t oceano_floordiv(int64_t n, int64_t d)
{
    int64_t q = n / d;
    return (n % d != 0 && n < 0) ? q - 1 : q;
}

static inline int64_t oceano_mod(int64_t n, int64_t m) { int64_t r = n % m; return r < 0 ? r + m : r; }

static inline int64_t oceano_rdiv(int64_t num, int64_t den) { return oceano_floordiv(2 * num + den, 2 * den); }

static inline unsigned oceano_rice_bits(uint64_t u, unsigned k)
{
    uint64_t q = u >> k;
    return q >= OCEANO_RICE_LIMIT ? OCEANO_RICE_LIMIT + OCEANO_RICE_ESCAPE_BITS : (unsigned)q + 1u + k;
}

static inline void oceano_put_rice(oceano_bits_t *w, uint64_t u, unsigned k)
{
    uint64_t q = u >> k;
    if (q >= OCEANO_RICE_LIMIT) {
        oceano_put(w, (1u << OCEANO_RICE_LIMIT) - 1u, OCEANO_RICE_LIMIT);
        oceano_put(w, u, OCEANO_RICE_ESCAPE_BITS);
        return;
    }
    oceano_put(w, (1ull << q) - 1u, (unsigned)q + 1u);
    oceano_put(w, u, k);
}

static inline unsigned oceano_best_k(const uint64_t *u, unsigned n)
{
    unsigned best = 0; unsigned long cost_best = 0;
    for (unsigned k = 0; k <= 7; k++) {
        unsigned long cost = 0;
        for (unsigned j = 0; j < n; j++) cost += oceano_rice_bits(u[j], k);
        if (k == 0 || cost < cost_best) { best = k; cost_best = cost; }
    }
    return best;
}

static inline unsigned oceano_bit_length(uint64_t v) { unsigned n = 0; while (v) { n++; v >>= 1; } return n; }

static inline unsigned oceano_field_width(int i, unsigned mult)
{
    if (i == OCEANO_HEADING_FIELD) return oceano_bit_length(OCEANO_HEADING_COUNTS / mult - 1);
    return oceano_field_bits[i] - (oceano_bit_length(mult) - 1);
}

/* Count of field i at mult times its resolution; OCEANO_ERR_RANGE if out of range. */
static inline int oceano_quantize_step(int i, double value, unsigned mult, int64_t *count)
{
    if (!isfinite(value)) return OCEANO_ERR_RANGE;
    double q = floor(value / (oceano_field_step[i] * mult) + 0.5);
    if (i == OCEANO_HEADING_FIELD) {
        double m = fmod(q, (double)(OCEANO_HEADING_COUNTS / mult));
        if (m < 0) m += OCEANO_HEADING_COUNTS / mult;
        *count = (int64_t)m;
        return OCEANO_OK;
    }
    double lim = (double)(1L << (oceano_field_width(i, mult) - 1));
    if (q < -lim || q > lim - 1) return OCEANO_ERR_RANGE;
    *count = (int64_t)q;
    return OCEANO_OK;
}

/* What both ends expect dt_ms after counts prev: position moves by the velocity, heading turns
 * by the yaw rate, the rest holds (the integer arithmetic of telemetry_codec.predict). */
static inline void oceano_predict(const int64_t prev[OCEANO_NUM_FIELDS], int64_t dt_ms, const unsigned m[OCEANO_NUM_FIELDS],
                                  int64_t out[OCEANO_NUM_FIELDS])
{
    for (int i = 0; i < OCEANO_NUM_FIELDS; i++) out[i] = prev[i];
    out[0] = prev[0] + oceano_rdiv(prev[2] * m[2] * dt_ms, 1000 * (int64_t)m[0]);
    out[1] = prev[1] + oceano_rdiv(prev[3] * m[3] * dt_ms, 1000 * (int64_t)m[1]);
    out[6] = oceano_mod(prev[6] + oceano_rdiv(prev[7] * m[7] * dt_ms * 2865, 1000000000LL * m[6]),
                        OCEANO_HEADING_COUNTS / m[6]);
}

/* Pack n samples (values[k][field], SI units) and the status; returns the bytes used or an error. */
static inline int oceano_pack_telemetry(const oceano_status_t *st, unsigned n, const uint32_t *times_ms,
                                        const double (*values)[OCEANO_NUM_FIELDS], const uint8_t *valids,
                                        const uint8_t step_mult[OCEANO_NUM_FIELDS], int coarse,
                                        uint8_t out[OCEANO_TELEMETRY_BYTES], int *bad_field)
{
    static int64_t counts[OCEANO_MAX_SAMPLES][OCEANO_NUM_FIELDS];
    static uint64_t cols[OCEANO_NUM_FIELDS + 1][OCEANO_MAX_SAMPLES];
    unsigned m[OCEANO_NUM_FIELDS], ncol[OCEANO_NUM_FIELDS + 1], ks[OCEANO_NUM_FIELDS + 1];
    oceano_bits_t w = {out, 0, 0};
    if (n < 1 || n > OCEANO_MAX_SAMPLES || st->mode > 31) return OCEANO_ERR_TIME;
    for (int i = 0; i < OCEANO_NUM_FIELDS; i++) m[i] = (coarse && step_mult[i]) ? step_mult[i] : 1u;
    for (unsigned k = 0; k < n; k++)
        for (int i = 0; i < OCEANO_NUM_FIELDS; i++) {
            counts[k][i] = 0;
            if ((valids[k] >> i & 1u) && oceano_quantize_step(i, values[k][i], m[i], &counts[k][i]) != OCEANO_OK) {
                if (bad_field) *bad_field = i;
                return OCEANO_ERR_RANGE;
            }
        }
    memset(out, 0, OCEANO_TELEMETRY_BYTES);
    oceano_put_rice(&w, n - 1, 3);
    oceano_put(&w, st->mode, 5); oceano_put(&w, st->armed ? 1 : 0, 1); oceano_put(&w, st->failsafe ? 1 : 0, 1);
    oceano_put(&w, coarse ? 1 : 0, 1); oceano_put(&w, st->has_path ? 1 : 0, 1);
    if (st->has_path) {
        oceano_put(&w, st->path_id, 16); oceano_put(&w, st->current_index, 16);
        oceano_put_rice(&w, oceano_zigzag((int64_t)st->held_end - st->current_index), 4);
        oceano_put(&w, st->last ? 1 : 0, 1);
    }
    oceano_put(&w, valids[0], 8);
    for (int i = 0; i < OCEANO_NUM_FIELDS; i++) {
        if (!(valids[0] >> i & 1u)) continue;
        unsigned width = oceano_field_width(i, m[i]);
        if (oceano_first_drop[i] < 0) oceano_put(&w, (uint64_t)counts[0][i], width);
        else oceano_put_rice(&w, oceano_zigzag(counts[0][i]),
                             width > (unsigned)oceano_first_drop[i] ? width - (unsigned)oceano_first_drop[i] : 0u);
    }
    if (n > 1) {
        int64_t prev[OCEANO_NUM_FIELDS], pred[OCEANO_NUM_FIELDS], dt_before = 0;
        int constant = 1;
        for (int i = 0; i < OCEANO_NUM_FIELDS; i++) prev[i] = counts[0][i];
        for (int i = 0; i <= OCEANO_NUM_FIELDS; i++) ncol[i] = 0;
        for (unsigned k = 1; k < n; k++) {
            /* time_boot_ms wraps after 49.7 days: a step is modulo 2^32, back if over half of it */
            uint32_t step = times_ms[k] - times_ms[k - 1];
            if (step >= 0x80000000u) return OCEANO_ERR_TIME;
            int64_t dt = (int64_t)step;
            if (k > 1) cols[0][ncol[0]++] = oceano_zigzag(dt - dt_before);
            dt_before = dt;
            if (valids[k] != valids[0]) constant = 0;
            oceano_predict(prev, dt, m, pred);
            for (int i = 0; i < OCEANO_NUM_FIELDS; i++) {
                if (valids[k] >> i & 1u) {
                    int64_t d = counts[k][i] - pred[i];
                    if (i == OCEANO_HEADING_FIELD) {
                        int64_t mod = OCEANO_HEADING_COUNTS / m[i];
                        d = oceano_mod(d + mod / 2, mod) - mod / 2;
                    }
                    cols[i + 1][ncol[i + 1]++] = oceano_zigzag(d);
                    prev[i] = counts[k][i];
                } else {
                    prev[i] = pred[i];
                }
            }
        }
        for (int i = 0; i <= OCEANO_NUM_FIELDS; i++) ks[i] = oceano_best_k(cols[i], ncol[i]);
        oceano_put(&w, constant ? 1 : 0, 1);
        for (int i = 0; i <= OCEANO_NUM_FIELDS; i++) oceano_put(&w, ks[i], 3);
        unsigned pos[OCEANO_NUM_FIELDS + 1] = {0};
        for (unsigned k = 1; k < n; k++) {
            if (!constant) oceano_put(&w, valids[k], 8);
            if (k == 1) oceano_put_rice(&w, (uint64_t)(times_ms[1] - times_ms[0]), 7);
            else oceano_put_rice(&w, cols[0][pos[0]++], ks[0]);
            for (int i = 0; i < OCEANO_NUM_FIELDS; i++)
                if (valids[k] >> i & 1u) oceano_put_rice(&w, cols[i + 1][pos[i + 1]++], ks[i + 1]);
        }
    }
    if (w.overflow) return OCEANO_ERR_OVERFLOW;
    return (int)((w.pos + 7) / 8);
}

#endif /* OCEANO_CODEC_H */
