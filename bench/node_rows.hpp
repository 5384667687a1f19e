#pragma once
// One conversion from a node's sample to a recording row: raw ADC counts as
// they came, the temperature in °C, the host time the clock fit gave it.
#include "calib/recording.hpp"
#include "devices/nodes/node_stream.hpp"
#include "devices/nodes/protocol.hpp"

namespace calbench::bench {

// (Its segment is set by the recording it joins: Recording::add_row.)
inline calib::RecordingRow recording_row(const devices::nodes::Sample& s, double t_s) {
  calib::RecordingRow row;
  row.t = t_s;
  for (int a = 0; a < 3; ++a) {
    row.acc[a] = s.raw[static_cast<std::size_t>(a)];
    row.gyr[a] = s.raw[static_cast<std::size_t>(3 + a)];
  }
  row.temp_c = s.temp_centi_c / 100.0;
  return row;
}

// A node stream's sample (USB or serial), its counts as the stream gave them.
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
