#include "calib/metrics.hpp"

#include <Eigen/Geometry>
#include <cmath>
#include <numbers>

#include "calib/fit_support.hpp"
#include "core/units.hpp"

namespace calbench::calib {

namespace {
using core::kDeg;

bool scores_accel(const SegmentObservation& s) {
  return s.ref.is_static();
}
bool scores_gyro(const SegmentObservation& s) {
  return !s.gyr.empty() && s.ref.kind != ReferenceKind::transition;
}
}  // namespace

double tilt_angle_deg(const Eigen::Vector3d& a, int axis) {
  const int j = (axis + 1) % 3, k = (axis + 2) % 3;
  return std::atan2(a[axis], std::hypot(a[j], a[k])) * kDeg;
}

bool has_segments(const Observations& obs, SegmentUse use, Sensor sensor) {
  for (const auto& s : obs.segments)
    if (s.ref.use == use && (sensor == Sensor::accel ? scores_accel(s) : scores_gyro(s))) return true;
  return false;
}

Scores score(const FitResult& fit, const Observations& obs, SegmentUse use) {
  if (fit.thermal) {
    // A thermal model is its model applied to the counts brought to the reference temperature.
    FitResult at_reference = fit;
    at_reference.thermal.reset();
    return score(at_reference, corrected(obs, fit.sensor, *fit.thermal), use);
  }
  Scores out;
  out.held_out = use == SegmentUse::verify;
  double tilt_ss = 0, tilt_sum = 0, norm_ss = 0, rate_ss = 0, pct_ss = 0, zero_ss = 0, vector_ss = 0;
  for (const auto& s : obs.segments) {
    if (s.ref.use != use) continue;
    if (fit.sensor == Sensor::accel && scores_accel(s)) {
      AccelScore a;
      a.segment = s.ref.name;
      a.tilt_axis = s.ref.tilt_axis;
      const Eigen::Vector3d m = detail::calibrated_mean(fit.model, s.acc);
      a.norm_error_g = m.norm() - 1.0;
      norm_ss += a.norm_error_g * a.norm_error_g;
      ++out.norm_count;
      a.known = s.ref.kind == ReferenceKind::static_known;
      if (a.known) {
        a.reference_tilt_deg = tilt_angle_deg(s.ref.value, a.tilt_axis);
        a.measured_tilt_deg = tilt_angle_deg(m, a.tilt_axis);
        a.tilt_error_deg = a.measured_tilt_deg - a.reference_tilt_deg;
        a.direction_error_deg = std::atan2(m.cross(s.ref.value).norm(), m.dot(s.ref.value)) * kDeg;
        tilt_ss += a.tilt_error_deg * a.tilt_error_deg;
        tilt_sum += a.tilt_error_deg;
        out.tilt_max_abs_deg = std::max(out.tilt_max_abs_deg, std::abs(a.tilt_error_deg));
        ++out.tilt_count;
      }
      out.accel.push_back(a);
    }
    if (fit.sensor == Sensor::gyro && scores_gyro(s)) {
      GyroScore g;
      g.segment = s.ref.name;
      g.reference_dps = s.mean_rate();
      g.measured_dps = detail::calibrated_mean_rate(fit.model, s);
      const Eigen::Vector3d err = g.measured_dps - g.reference_dps;
      if (s.ref.is_static()) {
        g.rate_error_dps = g.vector_error_dps = err.norm();
        zero_ss += err.squaredNorm();
        ++out.zero_rate_count;
      } else {
        Eigen::Index ax = 0;
        g.reference_dps.cwiseAbs().maxCoeff(&ax);
        g.axis = static_cast<int>(ax);
        g.rate_error_dps = err[ax];
        g.rate_error_pct = 100.0 * err[ax] / g.reference_dps[ax];
        g.vector_error_dps = err.norm();
        rate_ss += g.rate_error_dps * g.rate_error_dps;
        vector_ss += err.squaredNorm();
        pct_ss += g.rate_error_pct * g.rate_error_pct;
        out.rate_max_abs_dps = std::max(out.rate_max_abs_dps, std::abs(g.rate_error_dps));
        ++out.rate_count;
        if (s.ref.kind == ReferenceKind::rotation) {
          g.rotation = true;
          g.angle_error_deg = err[ax] * s.duration;
        }
      }
      out.gyro.push_back(g);
    }
  }
  auto rms = [](double ss, std::size_t n) { return n ? std::sqrt(ss / static_cast<double>(n)) : 0.0; };
  out.tilt_rmse_deg = rms(tilt_ss, out.tilt_count);
  out.tilt_mean_deg = out.tilt_count ? tilt_sum / static_cast<double>(out.tilt_count) : 0;
  out.norm_rms_g = rms(norm_ss, out.norm_count);
  out.rate_rmse_dps = rms(rate_ss, out.rate_count);
  out.rate_rms_pct = rms(pct_ss, out.rate_count);
  out.rate_vector_rmse_dps = rms(vector_ss, out.rate_count);
  out.zero_rate_rms_dps = rms(zero_ss, out.zero_rate_count);
  return out;
}

}  // namespace calbench::calib
