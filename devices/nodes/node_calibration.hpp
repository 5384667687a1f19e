#pragma once
// A node kit's calibration over its link (docs/node-protocol.md, "The calibration in the node"):
// written in chunks (CAL_BEGIN, CAL_WRITE of 64 bytes and their CRC each, CAL_COMMIT), read back
// (CAL_STATUS for its length, CAL_READ), and the node's own calibrated stream (START_CALIBRATED).
// A refused request is named with the reason the node gives in CAL_STATUS.
#include <chrono>
#include <optional>
#include <span>
#include <vector>

#include "core/error.hpp"
#include "devices/nodes/link.hpp"

namespace calbench::devices::nodes {

Expected<void> write_calibration(NodeLink& link, std::span<const std::uint8_t> record);
// What the node holds, byte for byte; none when it holds nothing.
Expected<std::optional<std::vector<std::uint8_t>>> read_calibration(NodeLink& link);

struct CalibratedCapture {
  std::vector<CalibratedSample> samples;
  StreamStats stats;
  std::size_t stale_dropped = 0;  // calibrated frames stamped before the stream began: left out
};
// The node's calibrated frames for `duration` at `rate_hz` (then STOP), those stamped after the node's
// clock read just before START_CALIBRATED.
Expected<CalibratedCapture> capture_calibrated(NodeLink& link, int rate_hz, std::chrono::milliseconds duration);

}  // namespace calbench::devices::nodes
