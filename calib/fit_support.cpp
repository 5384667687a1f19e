#include "calib/fit_support.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

namespace calbench::calib::detail {

bool is_fit(const SegmentObservation& s) {
  return s.ref.use == SegmentUse::fit;
}

bool zero_rate_point(const Observations& obs, int axis, AxisPoint& out) {
  double sum = 0;
  std::size_t n = 0;
  for (const auto& s : obs.segments)
    if (is_fit(s) && s.ref.is_static()) {
      sum += s.gyr_mean[axis] * static_cast<double>(s.size());
      n += s.size();
    }
  if (!n) return false;
  out = AxisPoint{0.0, sum / static_cast<double>(n), "static segments"};
  return true;
}

std::vector<AxisPoint> principal_axis_points(const Observations& obs, Sensor sensor, int axis) {
  std::vector<AxisPoint> pts;
  for (const auto& s : obs.segments) {
    if (!is_fit(s)) continue;
    if (sensor == Sensor::accel) {
      if (s.ref.kind != ReferenceKind::static_known) continue;
      if (std::abs(s.ref.value[axis]) < 0.9 * s.ref.value.norm()) continue;
      pts.push_back({s.ref.value[axis], s.acc_mean[axis], s.ref.name});
    } else {
      if (s.ref.kind != ReferenceKind::rate && s.ref.kind != ReferenceKind::rotation) continue;
      const Eigen::Vector3d w = s.mean_rate();
      if (w.norm() == 0 || std::abs(w[axis]) < 0.9 * w.norm()) continue;
      pts.push_back({w[axis], s.gyr_time_mean()[axis], s.ref.name});
    }
  }
  if (sensor == Sensor::gyro) {
    double lo = INFINITY, hi = -INFINITY;
    for (const auto& p : pts) {
      lo = std::min(lo, p.value);
      hi = std::max(hi, p.value);
    }
    AxisPoint z;
    if ((pts.empty() || hi - lo < 1.0) && zero_rate_point(obs, axis, z)) pts.push_back(z);
  }
  return pts;
}

Line fit_line(const std::vector<AxisPoint>& pts) {
  double mx = 0, my = 0;
  for (const auto& p : pts) {
    mx += p.value;
    my += p.counts;
  }
  mx /= static_cast<double>(pts.size());
  my /= static_cast<double>(pts.size());
  double sxx = 0, sxy = 0;
  for (const auto& p : pts) {
    sxx += (p.value - mx) * (p.value - mx);
    sxy += (p.value - mx) * (p.counts - my);
  }
  Line l;
  l.sensitivity = sxy / sxx;
  l.offset = my - l.sensitivity * mx;
  return l;
}

Eigen::Vector3d calibrated_mean(const SensorModel& model, const std::vector<Eigen::Vector3d>& raw) {
  // Linear models commute with the mean; skip the per-sample pass for them.
  if (model.index() == 0)
    return calib::calibrate(model, [&] {
      Eigen::Vector3d m = Eigen::Vector3d::Zero();
      for (const auto& r : raw) m += r;
      return Eigen::Vector3d(m / static_cast<double>(raw.size()));
    }());
  Eigen::Vector3d m = Eigen::Vector3d::Zero();
  for (const auto& r : raw) m += calib::calibrate(model, r);
  return m / static_cast<double>(raw.size());
}

Eigen::Vector3d calibrated_integral(const SensorModel& model, const SegmentObservation& seg) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  if (seg.gyr.empty()) return sum;
  Eigen::Vector3d prev = calib::calibrate(model, seg.gyr.front());
  for (std::size_t k = 1; k < seg.gyr.size(); ++k) {
    const Eigen::Vector3d cur = calib::calibrate(model, seg.gyr[k]);
    sum += 0.5 * (prev + cur) * (seg.t[k] - seg.t[k - 1]);
    prev = cur;
  }
  return sum;
}

Eigen::Vector3d calibrated_mean_rate(const SensorModel& model, const SegmentObservation& seg) {
  if (seg.ref.kind == ReferenceKind::rotation) return calibrated_integral(model, seg) / seg.duration;
  return calibrated_mean(model, seg.gyr);
}

ResidualStats fit_residuals(const SensorModel& model, Sensor sensor, const Observations& obs) {
  ResidualStats r;
  r.unit = sensor == Sensor::accel ? "g" : "deg/s";
  double ss = 0;
  auto add = [&](double v) {
    ss += v * v;
    r.max_abs = std::max(r.max_abs, std::abs(v));
    ++r.count;
  };
  for (const auto& s : obs.segments) {
    if (!is_fit(s)) continue;
    if (sensor == Sensor::accel) {
      if (!s.ref.is_static()) continue;
      const Eigen::Vector3d a = calibrated_mean(model, s.acc);
      if (s.ref.kind == ReferenceKind::static_known)
        for (int i = 0; i < 3; ++i) add(a[i] - s.ref.value[i]);
      else
        add(a.norm() - 1.0);
    } else {
      if (s.gyr.empty() || s.ref.kind == ReferenceKind::transition) continue;
      const Eigen::Vector3d e = calibrated_mean_rate(model, s) - s.mean_rate();
      for (int i = 0; i < 3; ++i) add(e[i]);
    }
  }
  r.rms = r.count ? std::sqrt(ss / static_cast<double>(r.count)) : 0;
  return r;
}

void sort_unique(std::vector<std::string>& names) {
  std::sort(names.begin(), names.end());
  names.erase(std::unique(names.begin(), names.end()), names.end());
}

std::string fmt_vec(const Eigen::Vector3d& v_in, int precision) {
  // Round first so that a tiny negative does not print as "-0".
  const double scale = std::pow(10.0, precision);
  const Eigen::Vector3d v = (v_in * scale).array().round() / scale + 0.0;
  return fmt::format("[{:.{}f}, {:.{}f}, {:.{}f}]", v[0], precision, v[1], precision, v[2], precision);
}

}  // namespace calbench::calib::detail
