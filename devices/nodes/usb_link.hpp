#pragma once
// The libusb driver for sensor nodes: enumerate by VID:PID (and serial), open,
// claim interface 0, identity and clock by control requests, and stream the
// bulk IN endpoint with several asynchronous transfers in flight so that a
// slow poll never loses data. A node unplugged mid-stream becomes a
// connection error for that node; the others go on. Where libusb supports
// hot-plug, a departure is noticed at once.
#include <memory>
#include <string>
#include <vector>

#include "devices/nodes/link.hpp"

namespace calbench::devices::nodes {

struct UsbOptions {
  std::uint16_t vid = kDefaultVid, pid = kDefaultPid;
  std::vector<std::string> serials;  // empty: every node with that VID:PID
  int transfers_in_flight = 8;
  int transfer_bytes = 4096;
  std::chrono::milliseconds control_timeout{500};
  std::optional<std::string> validate() const;
};

class UsbContext;

struct UsbNodes {
  std::shared_ptr<UsbContext> context;
  std::vector<std::unique_ptr<NodeLink>> links;
};

Expected<UsbNodes> open_usb_nodes(const UsbOptions& options);

// "1209:0001" -> vid, pid.
Expected<std::pair<std::uint16_t, std::uint16_t>> parse_vid_pid(const std::string& text);

}  // namespace calbench::devices::nodes
