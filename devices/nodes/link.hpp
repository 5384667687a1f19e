#pragma once
// What the bench needs from a sensor node, whatever carries it: the libusb
// driver (usb_link.hpp) or the simulated node's in-process link.
#include <chrono>
#include <cstdint>
#include <memory>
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
};

}  // namespace calbench::devices::nodes
