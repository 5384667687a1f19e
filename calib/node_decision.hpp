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
#include <optional>
#include <string>
#include <string_view>

#include "calib/comparison.hpp"

namespace calbench::calib {

enum class NodeAction { flash, recalibrate, reject };

struct NodeDecision {
  NodeAction action = NodeAction::recalibrate;
  std::string why;  // one sentence, for the closing line and the report
};

NodeDecision decide_node(const Comparison& comparison, bool has_node_calibration);

// "flash", "recalibrate", "reject"; and back (nullopt for another word).
const char* action_name(NodeAction action);
std::optional<NodeAction> node_action(std::string_view name);

// What to do with the node in one line, as the closing lines and the report
// say it: "flash SERIAL.calib.json (accel newton, gyro full)" with the file
// and calib::methods_summary, or "recalibrate: WHY", "reject: WHY".
std::string to_do_line(const NodeDecision& decision, const std::string& calibration_file, const std::string& methods);

}  // namespace calbench::calib
