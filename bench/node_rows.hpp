#pragma once
// One conversion from a node's sample to a recording row: counts as the node
// stream gave them, the temperature in °C (0 when it has none), the host time
// its clock relation gave it.
#include "calib/recording.hpp"
#include "devices/nodes/node_stream.hpp"

namespace calbench::bench {

// A node stream's sample, USB or serial. (Its segment is set by the recording
// it joins: Recording::add_row.)
inline calib::RecordingRow recording_row(const devices::nodes::StreamSample& s, double t_s) {
  calib::RecordingRow row;
  row.t = t_s;
  for (int a = 0; a < 3; ++a) {
    row.acc[a] = s.counts[static_cast<std::size_t>(a)];
    row.gyr[a] = s.counts[static_cast<std::size_t>(3 + a)];
  }
  row.temp_c = s.temp_c.value_or(0);
  return row;
}

}  // namespace calbench::bench
