#include "bench/engine/bench.hpp"

#include <cmath>
#include <numbers>

#include "core/units.hpp"

namespace calbench::bench {

namespace {
using core::kDeg;
}

void gravity_to_tilt(const Eigen::Vector3d& g, double& x_deg, double& y_deg) {
  const Eigen::Vector3d n = g.normalized();
  x_deg = std::atan2(n[1], n[2]) * kDeg;
  y_deg = std::atan2(-n[0], std::hypot(n[1], n[2])) * kDeg;
}

Eigen::Vector3d tilt_to_gravity(double x_deg, double y_deg) {
  const double r = x_deg / kDeg, p = y_deg / kDeg;
  return Eigen::Vector3d(-std::sin(p), std::cos(p) * std::sin(r), std::cos(p) * std::cos(r));
}

}  // namespace calbench::bench
