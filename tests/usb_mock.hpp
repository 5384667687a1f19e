#pragma once
// Emulated USB sensor nodes under umockdev: each serves the node protocol of
// docs/node-protocol.md at the usbdevfs level (control requests, string
// descriptors, a bulk IN stream from a simulated node), so the real libusb
// driver runs unchanged. The test binary must run under `umockdev-wrapper`.
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "devices/sim/sim_node.hpp"

namespace calbench::test {

struct MockNodeFaults {
  std::optional<int> stall_request;   // this control request answers STALL
  std::optional<int> silent_request;  // this control request never completes (libusb times out)
  int stall_bulk = 0;                 // the next N bulk reads STALL
};

class MockUsbBus {
 public:
  MockUsbBus();
  ~MockUsbBus();
  static bool in_mock_environment();  // running under umockdev-wrapper?
  // Adds a node on bus 1 served by `sim`; returns its index.
  std::size_t add_node(std::shared_ptr<devices::sim::SimNode> sim, std::uint16_t vid = 0x1209,
                       std::uint16_t pid = 0x0001);
  void set_faults(std::size_t node, const MockNodeFaults& f);
  void unplug(std::size_t node);
  std::uint64_t bulk_bytes(std::size_t node) const;

  struct Node;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace calbench::test
