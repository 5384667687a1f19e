#pragma once
// The method comparison for one node, as `calbench compare` prints it: per
// sensor, every method's held-out errors laid out like the paper's Table 1
// (accelerometer) and Figure 5 (gyroscope), and the recommended method.
#include <string>

#include "calib/node_fit.hpp"
#include "calib/observations.hpp"

namespace calbench::reports {

// (The comparison as a file is calib::Comparison: calib/comparison.hpp.)
std::string comparison_text(const calib::NodeFit& fit, const std::string& recording, const std::string& references);

}  // namespace calbench::reports
