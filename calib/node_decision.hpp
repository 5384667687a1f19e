#pragma once
// What the technician does with a node once it is calibrated, decided in one
// place for `calbench fit`, a session's finish and the report:
//
//   reject       a limit of the procedure FAILed: the sensor is out of its limits
//                (the node's calibration is written, but it is not to be used);
//   recalibrate  the bench's data cannot vouch for the calibration: no sensor
//                could be calibrated, a limit was not measured, or a recommended
//                fit leaves a residual no calibration leaves (references or
//                recording wrong: kSaneAccelResidualG, kSaneGyroResidualDps);
//   flash        otherwise: the node's SERIAL.calib.json goes into the node.
//
// Rejection comes first: a sensor out of limits stays out after a repeat run.
#include <string>

#include "calib/comparison.hpp"

namespace calbench::calib {

enum class NodeAction { flash, recalibrate, reject };

struct NodeDecision {
  NodeAction action = NodeAction::recalibrate;
  std::string why;  // one sentence, for the closing line and the report
};

NodeDecision decide_node(const Comparison& comparison, bool has_node_calibration);

// "flash", "recalibrate", "reject".
const char* action_name(NodeAction action);

}  // namespace calbench::calib
