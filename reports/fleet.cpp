#include "reports/fleet.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

namespace calbench::reports {

std::optional<std::string> FleetOptions::validate() const {
  if (min_nodes_for_outliers < 3) return "outliers among the nodes need at least 3 nodes";
  if (!(robust_z > 0) || !(sensitivity_tolerance_pct > 0) || !(accel_offset_tolerance_g > 0) ||
      !(gyro_offset_tolerance_dps > 0))
    return "the fleet's thresholds must be positive";
  return std::nullopt;
}

EffectiveLinear effective_linear(const calib::SensorModel& model, const calib::Datasheet& ds) {
  EffectiveLinear e;
  const Eigen::Vector3d r0 = ds.offset;
  const Eigen::Vector3d m0 = calib::calibrate(model, r0);
  for (int i = 0; i < 3; ++i) {
    Eigen::Vector3d d = Eigen::Vector3d::Zero();
    d[i] = std::max(1.0, std::abs(ds.sensitivity[i]) / 2);
    const double slope = (calib::calibrate(model, r0 + d)[i] - calib::calibrate(model, r0 - d)[i]) / (2 * d[i]);
    e.sensitivity[i] = 1 / slope;
    e.offset[i] = r0[i] - m0[i] * e.sensitivity[i];
  }
  return e;
}

namespace {

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// A parameter off the datasheet is an advisory, not a limit: the calibration
// corrects it, but a node this far off may be damaged. It is decided on the
// value as shown (`decimals`), so "+10.00 against ±10" reads as at the
// tolerance and is flagged as such, never as beyond it.
std::optional<std::string> datasheet_advisory(const std::string& sensor, const std::string& parameter, double off,
                                              double tolerance, const char* unit, int decimals) {
  const double scale = std::pow(10.0, decimals);
  const double as_shown = std::round(std::abs(off) * scale), tol = std::round(std::abs(tolerance) * scale);
  const std::string shown = fmt::format("{:+.{}f}", off, decimals);
  if (as_shown < tol) return std::nullopt;
  const char* where = as_shown > tol ? "beyond" : "at";
  return fmt::format("advisory: {} {} is {} {} off the datasheet, {} its ±{:g} {} tolerance", sensor, parameter, shown,
                     unit, where, tolerance, unit);
}

}  // namespace

Fleet analyse_fleet(const ReportInput& in, const FleetOptions& o) {
  Fleet f;
  for (const auto& n : in.nodes) f.nodes.push_back({n.serial, n.recommended("accel"), n.recommended("gyro"), {}});
  for (const std::string sensor : {"accel", "gyro"}) {
    std::vector<std::optional<EffectiveLinear>> eff;
    std::vector<std::optional<calib::Datasheet>> sheets;
    for (const auto& n : in.nodes) {
      const auto& ds = sensor == "accel" ? n.accel_datasheet : n.gyro_datasheet;
      const auto* cal = n.recommended_calibration(sensor);
      sheets.push_back(ds);
      eff.push_back(cal && ds ? std::optional(effective_linear(cal->model, *ds)) : std::nullopt);
    }
    for (int kind = 0; kind < 2; ++kind)
      for (int axis = 0; axis < 3; ++axis) {
        FleetParameter p;
        p.sensor = sensor;
        p.name = fmt::format("{}_{}", kind == 0 ? 'S' : 'O', "xyz"[axis]);
        std::vector<double> present;
        for (std::size_t k = 0; k < in.nodes.size(); ++k) {
          std::optional<double> v;
          if (eff[k]) v = kind == 0 ? eff[k]->sensitivity[axis] : eff[k]->offset[axis];
          p.values.push_back(v);
          if (v) present.push_back(*v);
          if (sheets[k] && !p.datasheet)
            p.datasheet = kind == 0 ? sheets[k]->sensitivity[axis] : sheets[k]->offset[axis];
          // Against the datasheet.
          if (v && sheets[k]) {
            const double s_ds = sheets[k]->sensitivity[axis];
            if (kind == 0) {
              const double pct = 100 * (*v / s_ds - 1);
              if (auto flag = datasheet_advisory(sensor, p.name, pct, o.sensitivity_tolerance_pct, "%", 1))
                f.nodes[k].flags.push_back(*flag);
            } else {
              const double off = (*v - sheets[k]->offset[axis]) / std::abs(eff[k]->sensitivity[axis]);
              const double tol = sensor == "accel" ? o.accel_offset_tolerance_g : o.gyro_offset_tolerance_dps;
              const bool accel = sensor == "accel";
              if (auto flag = datasheet_advisory(sensor, p.name, off, tol, accel ? "g" : "°/s", accel ? 3 : 2))
                f.nodes[k].flags.push_back(*flag);
            }
          }
        }
        if (!present.empty()) {
          p.median = median(present);
          p.min = *std::min_element(present.begin(), present.end());
          p.max = *std::max_element(present.begin(), present.end());
        }
        // Among the nodes.
        if (present.size() >= static_cast<std::size_t>(std::max(3, o.min_nodes_for_outliers))) {
          std::vector<double> dev;
          for (double x : present) dev.push_back(std::abs(x - p.median));
          const double mad = median(dev);
          for (std::size_t k = 0; k < p.values.size(); ++k) {
            if (!p.values[k]) continue;
            const double diff = *p.values[k] - p.median;
            const double z = mad > 0 ? 0.6745 * diff / mad
                                     : (std::abs(diff) > 1e-12 * std::max(1.0, std::abs(p.median)) ? INFINITY : 0);
            if (std::abs(z) > o.robust_z)
              f.nodes[k].flags.push_back(
                  fmt::format("advisory: {} {} = {:.6g} is an outlier among the nodes (median {:.6g}, robust z {:.1f})",
                              sensor, p.name, *p.values[k], p.median, z));
          }
        }
        f.parameters.push_back(std::move(p));
      }
  }
  for (std::size_t k = 0; k < in.nodes.size(); ++k) {
    if (!in.nodes[k].comparison.verdicts) continue;
    for (const auto& x : *in.nodes[k].comparison.verdicts)
      if (x.verdict == "FAIL") f.nodes[k].flags.push_back(fmt::format("FAIL: {} on step {}", x.measurement, x.step));
  }
  return f;
}

}  // namespace calbench::reports
