/*
 * calbench node kit: the calibration a node holds, in the compact binary form
 * calbench writes into it (`calbench flash`, docs/node-protocol.md, "The
 * calibration in the node"): a node's SERIAL.calib.json, its recommended
 * accelerometer and gyroscope models, as a record of little-endian fields.
 *
 *   offset size
 *   0      4    magic "CBCL"
 *   4      1    record version = 1
 *   5      1    flags = 0
 *   6      2    length n of the whole record, crc included
 *   8      32   the file's checksum (the SHA-256 of its "checksum": "sha256:...")
 *   40     16   the node's serial the file is for, ASCII, NUL-padded
 *   56     16   the session's id (its manifest's 32 hex digits as 16 bytes; zeros: none)
 *   72     4    the file's creation time, u32 s since 1970 UTC
 *   76     4    reserved, 0
 *   80          the accelerometer's model (g), then the gyroscope's (°/s), each:
 *                 kind u8 (0 none, 1 per-axis linear, 2 piecewise, 3 matrix) | thermal u8 (0, 1) |
 *                 knots u8 x3 (piecewise: 2..CALBENCH_MAX_KNOTS an axis, else 0) | f32 parameters:
 *                 linear     sensitivity[3] offset[3]                       value_i = (c_i - o_i) / s_i
 *                 piecewise  per axis: knot counts[k], knot values[k]       linear between knots, ends extended
 *                 matrix     matrix[9] (row-major) bias[3] normaliser[3] quadratic[3] cubic[3]
 *                            u_i = (c_i - b_i) / n_i; w_i = u_i + q_i u_i^2 + k_i u_i^3; value = matrix w
 *                 thermal    t_ref t_min t_max pivot[3] bias_tc[3][3] scale_tc[3][3], applied first:
 *                            dT = clamp(T, t_min, t_max) - t_ref,
 *                            c_i = pivot_i + (c_i - pivot_i - sum_k bias_tc[i][k] dT^(k+1))
 *                                            / (1 + sum_k scale_tc[i][k] dT^(k+1))
 *   n-2    2    crc u16, CRC-16/CCITT-FALSE over bytes 0..n-3
 *
 * The same models and arithmetic as the C header export's calbench_apply(), in float.
 */
#ifndef CALBENCH_CALIBRATION_H
#define CALBENCH_CALIBRATION_H

#include "calbench/node.h"

#ifdef __cplusplus
extern "C" {
#endif

#define CALBENCH_CAL_RECORD_VERSION_1 1u
enum calbench_model_kind {
  CALBENCH_KIND_NONE = 0,
  CALBENCH_KIND_LINEAR = 1,
  CALBENCH_KIND_PIECEWISE = 2,
  CALBENCH_KIND_MATRIX = 3
};

/* Checks a record (magic, version, lengths, kinds, knots, every parameter finite, the crc): a
 * calbench_cal_result; on CALBENCH_CAL_OK sensor_at[] gives where each model starts. */
int calbench_calibration_check(const uint8_t* record, uint16_t length, uint16_t sensor_at[2]);

/* One sensor's calibrated values from a checked record's model at sensor_at: 0, or -1 when the record
 * has no model for that sensor. temp_c: the sample's temperature, for a thermal model. */
int calbench_calibration_apply(const uint8_t* record, uint16_t sensor_at, const int16_t counts[3], float temp_c,
                               float out[3]);

#ifdef __cplusplus
}
#endif

#endif /* CALBENCH_CALIBRATION_H */
