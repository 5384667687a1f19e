#pragma once
// The bench file's serial nodes, probed: each port opened with its profile's line settings and read
// for a while, what it sent decoded, its real rate measured and its faults counted. `calbench
// nodes --bench FILE` lists them so, `calbench check` says each is ready or why not.
#include <optional>
#include <string>
#include <vector>

#include "bench/benchfile/bench_file.hpp"
#include "core/process_lock.hpp"
#include "devices/nodes/link.hpp"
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

// A bench file's serial node opened for a capture (a run, `nodes`, `stream`): its port locked as an
// instrument's is (one calbench per port) and opened with its profile's line settings. Errors name
// the file and the node: "lab.yaml: node LAB0007: port … is in use by another calbench …",
// "lab.yaml: node LAB0007 (line 6): serial node port …: cannot open it (…)".
struct OpenSerialNode {
  core::ProcessLock lock;
  std::unique_ptr<devices::nodes::serial::SerialNodeStream> stream;
};
Expected<OpenSerialNode> open_serial_node(const std::string& file, const SerialNodeConfig& node,
                                          std::function<double()> host_clock);

// A calbench-uart node (the node kit over a UART) as a link for its requests (`calbench flash`, the
// calibration `calbench nodes` shows), its port locked the same way. Another format is refused: its
// protocol carries no requests.
struct OpenUartLink {
  core::ProcessLock lock;
  std::unique_ptr<devices::nodes::NodeLink> link;
};
Expected<OpenUartLink> open_uart_link(const std::string& file, const SerialNodeConfig& node);

// Reads what the node sends from now (what waited in the port before is dropped) for `seconds`.
SerialNodeProbe probe_serial_node(const SerialNodeConfig& node, double seconds);

}  // namespace calbench::bench
