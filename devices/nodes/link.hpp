#pragma once
// What the bench needs from a sensor node, whatever carries it: the libusb
// driver (usb_link.hpp) or the simulated node's in-process link.
#include <chrono>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "devices/nodes/protocol.hpp"
#include "devices/nodes/time_sync.hpp"

namespace calbench::devices::nodes {

class NodeLink {
 public:
  virtual ~NodeLink() = default;
  virtual Expected<Identity> identity() = 0;
  // One time-transmission exchange (host send, node stamp, host receive).
  virtual Expected<ClockExchange> exchange_clock() = 0;
  virtual Expected<void> start(int rate_hz) = 0;
  virtual Expected<void> stop() = 0;
  // Stream bytes that arrived, waiting up to `timeout` for the first. An
  // unplugged node is a connection error naming the node.
  virtual Expected<std::vector<std::uint8_t>> receive(std::chrono::milliseconds timeout) = 0;
  virtual std::string describe() const = 0;

  // The node kit's requests beyond streaming (identity version 2's capabilities: CAL_*,
  // START_CALIBRATED). A link that cannot carry them (the simulated nodes' in-process links) says so.
  // A STALL is a device_exception naming the request.
  virtual Expected<std::vector<std::uint8_t>> request_in(Request r, std::uint16_t value, std::uint16_t length) {
    (void)value;
    (void)length;
    return fail(ErrorKind::bench, describe() + ": its link carries no " + request_name(r));
  }
  virtual Expected<void> request_out(Request r, std::uint16_t value, std::span<const std::uint8_t> data) {
    (void)value;
    (void)data;
    return fail(ErrorKind::bench, describe() + ": its link carries no " + request_name(r));
  }
  // START_CALIBRATED and the stream it starts (receive() as after start()).
  virtual Expected<void> start_calibrated(int rate_hz) {
    (void)rate_hz;
    return fail(ErrorKind::bench, describe() + ": its link carries no START_CALIBRATED");
  }
};

}  // namespace calbench::devices::nodes
