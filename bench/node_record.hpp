#pragma once
// A node's calibration file as the record a node kit holds (devices/nodes/calibration_record.hpp):
// the recommended models' parameters in the record's order, the file's checksum, serial, the
// session's id and the file's creation time.
#include <cstdint>
#include <string>
#include <vector>

#include "calib/calibration_file.hpp"
#include "core/error.hpp"

namespace calbench::bench {

// `session_id`: the session's (its manifest's id, 32 hex digits) or "". Refused: a model the kit
// cannot hold (a thermal polynomial above the third order, more than 255 knots an axis).
Expected<std::vector<std::uint8_t>> node_record_of(const calib::CalibrationFile& file, const std::string& session_id);

// "2026-12-25T06:27:18Z" -> seconds since 1970 (0 when it does not read as one).
std::uint32_t unix_seconds(const std::string& utc);

}  // namespace calbench::bench
