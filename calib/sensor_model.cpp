#include "calib/sensor_model.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cassert>

namespace calbench::calib {

double apply_piecewise_axis(const PiecewiseAxis& axis, double counts) {
  const auto& x = axis.counts;
  const auto& y = axis.values;
  assert(x.size() >= 2 && x.size() == y.size());
  // Index of the segment: the first knot above counts, clamped so that values
  // outside the knots use the end segments (eq. 10 extrapolated).
  auto it = std::upper_bound(x.begin(), x.end(), counts);
  std::size_t hi = static_cast<std::size_t>(it - x.begin());
  hi = std::clamp<std::size_t>(hi, 1, x.size() - 1);
  const std::size_t lo = hi - 1;
  const double slope = (y[hi] - y[lo]) / (x[hi] - x[lo]);
  return y[lo] + slope * (counts - x[lo]);
}

namespace {
struct Apply {
  const Eigen::Vector3d& raw;
  Eigen::Vector3d operator()(const PerAxisLinear& m) const {
    return ((raw - m.offset).array() / m.sensitivity.array()).matrix();
  }
  Eigen::Vector3d operator()(const Piecewise& m) const {
    Eigen::Vector3d out;
    for (int i = 0; i < 3; ++i) out[i] = apply_piecewise_axis(m.axes[static_cast<std::size_t>(i)], raw[i]);
    return out;
  }
  Eigen::Vector3d operator()(const MatrixModel& m) const {
    Eigen::Matrix<double, 3, 3, Eigen::RowMajor> rm = m.matrix;
    Eigen::Vector3d out;
    apply_matrix_model<double>(rm.data(), m.bias.data(), m.quadratic.data(), m.cubic.data(), m.normaliser.data(),
                               raw.data(), out.data());
    return out;
  }
};
}  // namespace

Eigen::Vector3d calibrate(const SensorModel& model, const Eigen::Vector3d& raw) {
  return std::visit(Apply{raw}, model);
}

std::string model_problem(const SensorModel& model) {
  const double probes[3] = {-2147483648.0, 0.0, 2147483648.0};
  for (double x : probes)
    for (double y : probes)
      for (double z : probes) {
        const Eigen::Vector3d v = calibrate(model, Eigen::Vector3d(x, y, z));
        if (!v.allFinite())
          return fmt::format(
              "it turns raw counts [{}, {}, {}] into [{}, {}, {}], which is not a finite value "
              "(a sensitivity or normaliser near 0?)",
              x, y, z, v[0], v[1], v[2]);
      }
  return {};
}

const char* model_kind(const SensorModel& model) {
  switch (model.index()) {
    case 0:
      return "per_axis_linear";
    case 1:
      return "piecewise";
    default:
      return "matrix";
  }
}

}  // namespace calbench::calib
