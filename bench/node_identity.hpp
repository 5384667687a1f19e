#pragma once
// A node's identity as the bench keeps it: the devices layer reports the
// datasheet the node carries; calib fits against calib::Datasheet. One place
// converts between them.
#include "calib/references.hpp"
#include "devices/nodes/protocol.hpp"

namespace calbench::bench {

inline calib::Datasheet to_datasheet(const devices::nodes::NodeDatasheet& d) {
  return {d.sensitivity, d.offset};
}
inline devices::nodes::NodeDatasheet to_node_datasheet(const calib::Datasheet& d) {
  return {d.sensitivity, d.offset};
}

}  // namespace calbench::bench
