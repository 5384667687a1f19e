/* The calibration record: checked once when it arrives (or is loaded), applied per sample from its
 * bytes (calbench/calibration.h). Applying straight from the record keeps one copy in RAM. */
#include "calbench/calibration.h"

#include <string.h>

static uint32_t get_u32(const uint8_t* p) {
  return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

static float get_f32(const uint8_t* p) {
  const uint32_t bits = get_u32(p);
  float f;
  memcpy(&f, &bits, sizeof f);
  return f;
}

/* Without <math.h>: an exponent of all ones is an infinity or a NaN. */
static int finite_bits(const uint8_t* p) {
  return ((get_u32(p) >> 23) & 0xFFu) != 0xFFu;
}

#define MODEL_MAX ((6 * CALBENCH_MAX_KNOTS > 21 ? 6 * CALBENCH_MAX_KNOTS : 21) + 24)

/* Parameters of one model: the count of f32s after its 5-byte head, or -1 when the head is unusable. */
static int parameters(const uint8_t* head) {
  int n = 0, a;
  if (head[1] > 1u) return -1;
  for (a = 0; a < 3; ++a) {
    const uint8_t k = head[2 + a];
    if (head[0] == CALBENCH_KIND_PIECEWISE ? k < 2u || k > CALBENCH_MAX_KNOTS : k != 0u) return -1;
    n += 2 * k;
  }
  switch (head[0]) {
    case CALBENCH_KIND_NONE:
      return head[1] ? -1 : 0;
    case CALBENCH_KIND_LINEAR:
      n = 6;
      break;
    case CALBENCH_KIND_PIECEWISE:
      break;
    case CALBENCH_KIND_MATRIX:
      n = 21;
      break;
    default:
      return -1;
  }
  return n + (head[1] ? 24 : 0);
}

/* A model's parameters as floats (n of them, as parameters() counted). */
static void load(const uint8_t* head, int n, float* v) {
  int i;
  for (i = 0; i < n; ++i) v[i] = get_f32(head + 5 + 4 * i);
}

/* What would divide by zero: a linear sensitivity or a normaliser of 0, knots not strictly increasing. */
static int divides_safely(const uint8_t* head, const float* v) {
  int i, k;
  for (i = 0; i < 3; ++i) {
    if (head[0] == CALBENCH_KIND_LINEAR && v[i] == 0.0f) return 0;
    if (head[0] == CALBENCH_KIND_MATRIX && v[12 + i] == 0.0f) return 0;
  }
  if (head[0] == CALBENCH_KIND_PIECEWISE)
    for (i = 0; i < 3; ++i) {
      for (k = 1; k < head[2 + i]; ++k)
        if (!(v[k] > v[k - 1])) return 0;
      v += 2 * head[2 + i];
    }
  return 1;
}

int calbench_calibration_check(const uint8_t* record, uint16_t length, uint16_t sensor_at[2]) {
  uint16_t at = CALBENCH_CAL_HEADER_SIZE, crc;
  float v[MODEL_MAX];
  int s, i;
  if (length < CALBENCH_CAL_HEADER_SIZE + 2u * 5u + 2u || length > CALBENCH_CALIBRATION_MAX)
    return CALBENCH_CAL_MALFORMED;
  crc = calbench_crc16(record, (size_t)length - 2u);
  if (record[length - 2u] != (uint8_t)(crc & 0xFFu) || record[length - 1u] != (uint8_t)(crc >> 8))
    return CALBENCH_CAL_RECORD_CRC;
  if (memcmp(record, "CBCL", 4) != 0 || record[4] != CALBENCH_CAL_RECORD_VERSION_1) return CALBENCH_CAL_RECORD_VERSION;
  if ((uint16_t)(record[6] | (record[7] << 8)) != length) return CALBENCH_CAL_MALFORMED;
  for (s = 0; s < 2; ++s) {
    int n;
    if ((uint32_t)at + 5u > (uint32_t)length - 2u) return CALBENCH_CAL_MALFORMED;
    n = parameters(record + at);
    if (n < 0 || (uint32_t)at + 5u + 4u * (uint32_t)n > (uint32_t)length - 2u) return CALBENCH_CAL_MALFORMED;
    for (i = 0; i < n; ++i)
      if (!finite_bits(record + at + 5 + 4 * i)) return CALBENCH_CAL_MALFORMED;
    load(record + at, n, v);
    if (!divides_safely(record + at, v)) return CALBENCH_CAL_MALFORMED;
    sensor_at[s] = at;
    at = (uint16_t)(at + 5u + 4u * (uint16_t)n);
  }
  if (at != length - 2u) return CALBENCH_CAL_MALFORMED;
  return CALBENCH_CAL_OK;
}

int calbench_calibration_apply(const uint8_t* record, uint16_t sensor_at, const int16_t counts[3], float temp_c,
                               float out[3]) {
  const uint8_t* head = record + sensor_at;
  float v[MODEL_MAX], raw[3];
  const int n = parameters(head);
  int i, k;
  if (n <= 0) return -1;
  load(head, n, v);
  for (i = 0; i < 3; ++i) raw[i] = (float)counts[i];
  if (head[1]) {
    /* Thermal, the last 24: t_ref t_min t_max pivot[3] bias_tc[3][3] scale_tc[3][3]. */
    const float* q = v + n - 24;
    const float t = temp_c < q[1] ? q[1] : temp_c > q[2] ? q[2] : temp_c;
    const float d = t - q[0];
    for (i = 0; i < 3; ++i) {
      const float* b = q + 6 + 3 * i;
      const float* c = q + 15 + 3 * i;
      const float bias = d * (b[0] + d * (b[1] + d * b[2]));
      const float scale = d * (c[0] + d * (c[1] + d * c[2]));
      raw[i] = q[3 + i] + (raw[i] - q[3 + i] - bias) / (1.0f + scale);
    }
  }
  if (head[0] == CALBENCH_KIND_LINEAR) {
    for (i = 0; i < 3; ++i) out[i] = (raw[i] - v[3 + i]) / v[i];
  } else if (head[0] == CALBENCH_KIND_PIECEWISE) {
    const float* x = v;
    for (i = 0; i < 3; ++i) {
      const int knots = head[2 + i];
      const float* y = x + knots;
      int hi = 1; /* the first knot above, kept inside the outer segments */
      while (hi < knots - 1 && !(x[hi] > raw[i])) ++hi;
      out[i] = y[hi - 1] + (y[hi] - y[hi - 1]) / (x[hi] - x[hi - 1]) * (raw[i] - x[hi - 1]);
      x += 2 * knots;
    }
  } else {
    float w[3];
    for (i = 0; i < 3; ++i) {
      const float u = (raw[i] - v[9 + i]) / v[12 + i];
      w[i] = u + v[15 + i] * u * u + v[18 + i] * u * u * u;
    }
    for (i = 0; i < 3; ++i) {
      out[i] = 0.0f;
      for (k = 0; k < 3; ++k) out[i] += v[3 * i + k] * w[k];
    }
  }
  return 0;
}
