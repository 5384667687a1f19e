#include "reports/comparison.hpp"

#include <fmt/format.h>

#include "calib/calibration_file.hpp"

namespace calbench::reports {
using calib::Sensor;

namespace {

std::string cell(std::size_t count, double v, int precision) {
  return count ? fmt::format("{:.{}f}", v, precision) : "-";
}

void accel_table(std::string& out, const calib::NodeFit& fit) {
  bool held_out = true;
  std::size_t n = 0;
  for (const auto& m : fit.methods)
    if (m.accel.fit) {
      held_out = m.accel.scores.held_out;
      n = std::max(n, m.accel.scores.accel.size());
    }
  out += fmt::format("accelerometer — {} ({} segments; tilt by eq. 1)\n",
                     held_out ? "held-out verification" : "fitted segments, nothing held out", n);
  out += fmt::format("  {:<13} {:>11} {:>12} {:>12} {:>12} {:>12}  {}\n", "method", "tilt RMSE°", "mean error°",
                     "max |err|°", "|a|-1 RMS g", "fit RMS g", "solver");
  for (const auto& m : fit.methods) {
    if (!m.accel.fit) continue;
    const auto& s = m.accel.scores;
    const auto& f = *m.accel.fit;
    std::string solver = f.solver.solver;
    if (f.solver.iterations) solver += fmt::format(", {} iterations", f.solver.iterations);
    out += fmt::format("  {:<13} {:>11} {:>12} {:>12} {:>12} {:>12.5f}  {}\n", m.method.name(),
                       cell(s.tilt_count, s.tilt_rmse_deg, 3), cell(s.tilt_count, s.tilt_mean_deg, 3),
                       cell(s.tilt_count, s.tilt_max_abs_deg, 3), cell(s.norm_count, s.norm_rms_g, 5), f.residuals.rms,
                       solver);
  }
}

void gyro_table(std::string& out, const calib::NodeFit& fit) {
  bool held_out = true;
  std::size_t n = 0;
  for (const auto& m : fit.methods)
    if (m.gyro.fit) {
      held_out = m.gyro.scores.held_out;
      n = std::max(n, m.gyro.scores.gyro.size());
    }
  out += fmt::format(
      "gyroscope — {} ({} segments; error on the axis turned about; 3-axis: on and across it, what ranks)\n",
      held_out ? "held-out verification" : "fitted segments, nothing held out", n);
  out += fmt::format("  {:<13} {:>13} {:>14} {:>11} {:>13} {:>15} {:>13}\n", "method", "rate RMSE°/s", "max |err|°/s",
                     "RMS err %", "3-axis °/s", "zero-rate °/s", "fit RMS °/s");
  for (const auto& m : fit.methods) {
    if (!m.gyro.fit) continue;
    const auto& s = m.gyro.scores;
    out += fmt::format("  {:<13} {:>13} {:>14} {:>11} {:>13} {:>15} {:>13.4f}\n", m.method.name(),
                       cell(s.rate_count, s.rate_rmse_dps, 3), cell(s.rate_count, s.rate_max_abs_dps, 3),
                       cell(s.rate_count, s.rate_rms_pct, 3), cell(s.rate_count, s.rate_vector_rmse_dps, 3),
                       cell(s.zero_rate_count, s.zero_rate_rms_dps, 3), m.gyro.fit->residuals.rms);
  }
}

}  // namespace

std::string comparison_text(const calib::NodeFit& fit, const std::string& recording, const std::string& references) {
  std::string out = fmt::format("node {} — recording {}, references {}\n\n", fit.node.serial, recording, references);
  bool any_accel = false, any_gyro = false;
  for (const auto& m : fit.methods) {
    any_accel |= bool(m.accel.fit);
    any_gyro |= bool(m.gyro.fit);
  }
  if (any_accel) {
    accel_table(out, fit);
    out += fmt::format("  recommended: {} — {}\n\n", fit.accel.method, fit.accel.reason);
  }
  if (any_gyro) {
    gyro_table(out, fit);
    out += fmt::format("  recommended: {} — {}\n\n", fit.gyro.method, fit.gyro.reason);
  }
  std::string skipped;
  for (const auto& m : fit.methods) {
    if (!m.accel.fit && m.method.supports(Sensor::accel))
      skipped += fmt::format("  {} (accelerometer): {}\n", m.method.name(), m.accel.skipped);
    if (!m.gyro.fit && m.method.supports(Sensor::gyro) && !m.gyro.skipped.empty())
      skipped += fmt::format("  {} (gyroscope): {}\n", m.method.name(), m.gyro.skipped);
  }
  if (!skipped.empty()) out += "not fitted:\n" + skipped;
  for (const auto& w : fit.warnings) out += "warning: " + w + "\n";
  return out;
}

}  // namespace calbench::reports
