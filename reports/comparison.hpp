#pragma once
// The method comparison for one node, as `calbench compare` prints it: per
// sensor, every method's held-out errors laid out like the paper's Table 1
// (accelerometer) and Figure 5 (gyroscope), and the recommended method.
#include <string>

#include <nlohmann/json.hpp>

#include "calib/node_fit.hpp"

namespace calbench::reports {

std::string comparison_text(const calib::NodeFit& fit, const std::string& recording, const std::string& references);
nlohmann::json comparison_json(const calib::NodeFit& fit);

}  // namespace calbench::reports
