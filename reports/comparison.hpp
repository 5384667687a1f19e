#pragma once
// The method comparison for one node, as `calbench compare` prints it: per
// sensor, every method's held-out errors laid out like the paper's Table 1
// (accelerometer) and Figure 5 (gyroscope), and the recommended method.
#include <string>

#include <nlohmann/json.hpp>

#include "calib/node_fit.hpp"
#include "calib/observations.hpp"

namespace calbench::reports {

std::string comparison_text(const calib::NodeFit& fit, const std::string& recording, const std::string& references);
// With `observations`, also each segment's reference and mean raw counts (what
// the reports plot counts against), and each method's per-segment scores.
nlohmann::json comparison_json(const calib::NodeFit& fit, const calib::Observations* observations = nullptr);

}  // namespace calbench::reports
