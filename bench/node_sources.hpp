#pragma once
// Where the nodes come from: simulated ones (--sim N) or the USB bus.
#include <memory>
#include <vector>

#include "devices/nodes/link.hpp"
#include "devices/sim/sim_node.hpp"

namespace calbench::bench {

struct NodeSourceOptions {
  int sim = 0;
  std::uint64_t seed = 1;
  std::string vid_pid = "1209:0001";
  std::vector<std::string> serials;
};

struct NodeSet {
  std::vector<std::shared_ptr<devices::sim::SimNode>> sim;  // keeps simulated nodes alive
  std::shared_ptr<void> usb;                                // keeps the USB context alive
  std::vector<std::unique_ptr<devices::nodes::NodeLink>> links;
};

Expected<NodeSet> open_nodes(const NodeSourceOptions& options);

}  // namespace calbench::bench
