#pragma once
// The bench file's serial nodes, probed: each port opened with its profile's line settings and read
// for a while, what it sent decoded, its real rate measured and its faults counted. `calbench
// nodes --bench FILE` lists them so, `calbench check` says each is ready or why not.
#include <optional>
#include <string>
#include <vector>

#include "bench/benchfile/bench_file.hpp"
#include "devices/nodes/serial/serial_node_stream.hpp"

namespace calbench::bench {

struct SerialNodeProbe {
  std::string serial, model, format, port;
  double profile_rate_hz = 0;
  std::optional<double> rate_hz;  // measured
  std::size_t samples = 0;
  devices::nodes::serial::SerialStreamStats stats;
  bool device_time = false;
  std::optional<std::string> problem;  // why it is not ready: no port, no samples, a rate 10 % off

  bool ok() const { return !problem; }
  // "LAB0007  mpu6050-i2cdevlib on /dev/ttyACM0: 75.1 Hz (profile 75), 150 samples, 0 bad checksums, 0 unparsable"
  std::string line() const;
};

// Reads what the node sends from now (what waited in the port before is dropped) for `seconds`.
SerialNodeProbe probe_serial_node(const SerialNodeConfig& node, double seconds);

// Why a run cannot take this bench file's serial nodes yet (none when it has none): one message
// for `run`, which refuses, and `check`, which must not give a green that `run` takes back.
std::optional<std::string> serial_nodes_not_runnable(const BenchFile& file);

}  // namespace calbench::bench
