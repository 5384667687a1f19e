#pragma once
// The calibration a node holds: the compact binary form of its SERIAL.calib.json that `calbench
// flash` writes into a node kit (firmware/include/calbench/calibration.h has the layout, and the
// kit's reading of it):
//
//   "CBCL" | version u8 = 1 | flags u8 | length u16 | file checksum (SHA-256, 32 bytes) |
//   serial char[16] | session id (16 bytes) | created u32 (s, UTC) | reserved u32 |
//   accelerometer model | gyroscope model | crc u16 (CRC-16/CCITT-FALSE over all before it)
//   model: kind u8 (0 none, 1 linear, 2 piecewise, 3 matrix) | thermal u8 | knots u8 x3 | f32 parameters
//
// The parameters are the file's, rounded to float: what the kit computes with (the C header export's
// calbench_apply() with CALBENCH_REAL float does the same arithmetic). What goes in is given here
// in the record's own terms; bench/node_record.hpp makes it of a calibration file.
#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "core/error.hpp"

namespace calbench::devices::nodes {

inline constexpr std::size_t kRecordHeaderLength = 80;
inline constexpr std::uint8_t kRecordVersion = 1;
inline constexpr std::size_t kRecordChunk = 64;  // bytes of record a CAL_WRITE carries at most

using Checksum = std::array<std::uint8_t, 32>;

// What a record says of itself (its header, crc checked).
struct RecordHeader {
  int version = 0;
  std::size_t length = 0;
  Checksum checksum{};
  std::string serial;
  std::string session_id;  // 32 hex digits, or "" for none
  std::uint32_t created_s = 0;
};

// One sensor's model as the record holds it: kind 0 none, 1 per-axis linear, 2 piecewise, 3 matrix;
// the parameters in the record's order (calbench/calibration.h), the thermal ones last.
struct RecordModel {
  std::uint8_t kind = 0;
  bool thermal = false;
  std::array<std::uint8_t, 3> knots{};
  std::vector<double> parameters;
};
struct RecordContent {
  Checksum checksum{};
  std::string serial;
  std::string session_id;  // 32 hex digits, or ""
  std::uint32_t created_s = 0;
  RecordModel accel, gyro;
};
// Refused: a serial longer than 16, a session id that is not 32 hex digits, a parameter count that
// does not fit its kind, a record longer than 65535 bytes.
Expected<std::vector<std::uint8_t>> encode_record(const RecordContent& content);
// A record's header, its magic, version, length and crc checked (the models are the kit's to check).
Expected<RecordHeader> decode_record_header(std::span<const std::uint8_t> record);

// "sha256:<hex>" <-> 32 bytes.
std::string checksum_text(const Checksum& sum);
Expected<Checksum> parse_checksum(const std::string& text);

// What the kit's CAL_STATUS result codes mean (calbench_cal_result), for messages.
std::string cal_result_text(int code);

}  // namespace calbench::devices::nodes
