#include "bench/serial_nodes.hpp"

#include <fmt/format.h>

#include "bench/engine/real_bench.hpp"
#include "devices/nodes/serial/serial_port.hpp"
#include "devices/nodes/serial/uart_node_link.hpp"
#include "devices/sim/sim_node.hpp"

namespace calbench::bench {
namespace serial = devices::nodes::serial;

std::string SerialNodeProbe::line() const {
  std::string s = fmt::format("{}  {} ({}) on {}: ", serial, model, format, port);
  if (rate_hz)
    s += fmt::format("{:.1f} Hz (profile {:g}), {} samples{}, {} bad checksums, {} unparsable lines, {} bytes skipped",
                     *rate_hz, profile_rate_hz, samples, device_time ? " stamped by the node" : " timed on arrival",
                     stats.bad_checksums, stats.unparsable_lines, stats.skipped_bytes);
  if (problem) s += (rate_hz ? "; " : "") + *problem;
  return s;
}

namespace {

// The node's port locked (one calbench per port) and opened with its profile's line settings.
struct LockedPort {
  core::ProcessLock lock;
  std::unique_ptr<serial::SerialPort> port;
};
Expected<LockedPort> lock_and_open(const std::string& file, const SerialNodeConfig& node) {
  auto lock = lock_serial_port(node.port);
  if (!lock) return fail(lock.error().kind, fmt::format("{}: node {}: {}", file, node.serial, lock.error().message));
  auto port = serial::SerialPort::open(node.port, node.profile.line);
  if (!port)
    return fail(port.error().kind,
                fmt::format("{}: node {} (line {}): {}", file, node.serial, node.line, port.error().message));
  return LockedPort{std::move(*lock), std::move(*port)};
}

}  // namespace

Expected<OpenSerialNode> open_serial_node(const std::string& file, const SerialNodeConfig& node,
                                          std::function<double()> host_clock) {
  auto p = lock_and_open(file, node);
  if (!p) return tl::unexpected(p.error());
  return OpenSerialNode{std::move(p->lock),
                        std::make_unique<serial::SerialNodeStream>(
                            node.profile, serial::port_source(std::move(p->port)), std::move(host_clock), node.serial)};
}

Expected<OpenUartLink> open_uart_link(const std::string& file, const SerialNodeConfig& node) {
  if (node.profile.format != serial::SerialFormat::calbench_uart)
    return fail(ErrorKind::invalid_input,
                fmt::format("{}: node {} is a {} node: its protocol carries no requests (only the node kit's "
                            "calbench-uart does)",
                            file, node.serial, serial::to_string(node.profile.format)));
  auto p = lock_and_open(file, node);
  if (!p) return tl::unexpected(p.error());
  p->port->flush_input();
  return OpenUartLink{std::move(p->lock),
                      std::make_unique<serial::UartNodeLink>(serial::port_source(std::move(p->port)), node.serial)};
}

SerialNodeProbe probe_serial_node(const SerialNodeConfig& node, double seconds) {
  SerialNodeProbe p;
  p.serial = node.serial;
  p.model = node.profile.model;
  p.format = serial::to_string(node.profile.format);
  p.port = node.port;
  p.profile_rate_hz = node.profile.rate_hz;
  // A port a run holds is not read from under it (its bytes would be lost to the run).
  auto lock = lock_serial_port(node.port);
  if (!lock) {
    p.problem = lock.error().message;
    return p;
  }
  auto port = serial::SerialPort::open(node.port, node.profile.line);
  if (!port) {
    p.problem = port.error().message;
    return p;
  }
  (*port)->flush_input();
  const auto clock = devices::sim::steady_host_clock();
  serial::SerialNodeStream s(node.profile, serial::port_source(std::move(*port)), clock);
  // A node kit over a UART streams only when told (START at its profile's rate); the others stream
  // from power-up.
  const bool commanded = node.profile.format == serial::SerialFormat::calbench_uart;
  if (commanded)
    if (auto b = s.begin({}, clock()); !b) {
      p.problem = b.error().message;
      return p;
    }
  const double until = clock() + seconds;
  while (clock() < until) {
    auto got = s.poll(std::chrono::milliseconds(20));
    if (!got) {
      p.problem = got.error().message;
      break;
    }
  }
  if (commanded) (void)s.end();
  p.samples = s.samples();
  p.stats = s.stats();
  p.rate_hz = s.measured_rate_hz();
  p.device_time = s.has_device_time();
  if (!p.problem && p.samples == 0)
    p.problem = fmt::format(
        "no sample in {:g} s ({} bytes began no frame, {} lines did not read as the profile says): check that the "
        "node runs, its baud ({} in the profile) and its profile",
        seconds, p.stats.skipped_bytes, p.stats.unparsable_lines, node.profile.line.baud);
  if (!p.problem)
    if (auto mismatch = s.rate_mismatch(node.serial)) p.problem = *mismatch;
  return p;
}

}  // namespace calbench::bench
