#pragma once
// The nodes a command without a procedure reads (`nodes`, `stream`): simulated ones (`--sim N`,
// of the kinds `--sim-as` names), the USB bus, or a bench file's serial and USB nodes.
#include <memory>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "core/process_lock.hpp"
#include "devices/nodes/link.hpp"
#include "devices/nodes/node_stream.hpp"
#include "devices/sim/sim_node.hpp"
#include "devices/sim/sim_serial_node.hpp"

namespace calbench::bench {

struct NodeSourceOptions {
  int sim = 0;
  std::string sim_as;  // simulated_nodes.hpp: "" every simulated node USB
  std::uint64_t seed = 1;
  std::string vid_pid = "1209:0001";
  std::vector<std::string> serials;
  std::string bench_file;  // its serial nodes, and its USB nodes when it names some or has no serial ones
};

struct NodeSet {
  std::vector<core::ProcessLock> port_locks;                // a bench file's serial ports, held as a run holds them
  std::vector<std::shared_ptr<devices::sim::SimNode>> sim;  // keeps simulated nodes alive
  std::vector<std::unique_ptr<devices::sim::SimSerialNode>> sim_serial;  // simulated serial nodes, in process
  std::shared_ptr<void> usb;                                             // keeps the USB context alive
  std::vector<std::unique_ptr<devices::nodes::NodeLink>> links;          // the USB (or simulated USB) links
  std::vector<std::unique_ptr<devices::nodes::NodeStream>> owned;        // every node as a stream
  std::vector<devices::nodes::NodeStream*> streams() const;
};

Expected<NodeSet> open_nodes(const NodeSourceOptions& options);

}  // namespace calbench::bench
