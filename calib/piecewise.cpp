// piecewise:N — paper eq. 10 generalised. For each axis, N reference levels
// are chosen from the recording: for the accelerometer the levels g·cos θ_k,
// θ_k = 180°·k/(N-1) (the paper's 0°, 90°, 180° for N = 3); for the gyroscope
// N rates spread evenly over the rates available about that axis. The map
// passes through the mean counts at each level and is extended beyond the
// outer levels by the end segments. Counts must be monotonic in the reference:
// a fold means a reference or a segment label is wrong.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "calib/fit_support.hpp"
#include "calib/methods.hpp"

namespace calbench::calib {
using namespace detail;
namespace {

struct Level {
  double value = 0, counts = 0;
  std::vector<std::string> segments;
};

std::vector<AxisPoint> candidates(const Observations& obs, Sensor sensor, int axis) {
  std::vector<AxisPoint> pts;
  if (sensor == Sensor::accel) {
    for (const auto& s : obs.segments)
      if (is_fit(s) && s.ref.kind == ReferenceKind::static_known)
        pts.push_back({s.ref.value[axis], s.acc_mean[axis], s.ref.name});
    return pts;
  }
  for (const auto& s : obs.segments) {
    if (!is_fit(s) || (s.ref.kind != ReferenceKind::rate && s.ref.kind != ReferenceKind::rotation)) continue;
    const Eigen::Vector3d w = s.mean_rate();
    if (w.norm() > 0 && std::abs(w[axis]) >= 0.9 * w.norm())
      pts.push_back({w[axis], s.gyr_time_mean()[axis], s.ref.name});
  }
  AxisPoint z;
  if (zero_rate_point(obs, axis, z)) pts.push_back(z);
  return pts;
}

// Groups points whose reference values lie within `tol` of their neighbour.
std::vector<Level> cluster(std::vector<AxisPoint> pts, double tol) {
  std::sort(pts.begin(), pts.end(), [](const auto& a, const auto& b) { return a.value < b.value; });
  std::vector<Level> out;
  std::vector<AxisPoint> cur;
  auto flush = [&] {
    if (cur.empty()) return;
    Level l;
    for (const auto& p : cur) {
      l.value += p.value;
      l.counts += p.counts;
      l.segments.push_back(p.segment);
    }
    l.value /= static_cast<double>(cur.size());
    l.counts /= static_cast<double>(cur.size());
    out.push_back(l);
    cur.clear();
  };
  for (const auto& p : pts) {
    if (!cur.empty() && p.value - cur.back().value > tol) flush();
    cur.push_back(p);
  }
  flush();
  return out;
}

std::string unit(Sensor s) {
  return s == Sensor::accel ? "g" : "deg/s";
}

}  // namespace

Expected<FitResult> fit_piecewise(const Observations& obs, Sensor sensor, int pieces) {
  const std::string name = fmt::format("piecewise:{}", pieces);
  if (pieces < 2) return fail(ErrorKind::invalid_input, name + ": needs at least 2 references per axis");
  if (sensor == Sensor::gyro && !obs.has_gyro)
    return fail(ErrorKind::insufficient, fmt::format("{}: {} has no gyroscope columns", name, obs.recording_source));
  Piecewise model;
  FitResult r;
  r.method = name;
  r.sensor = sensor;
  for (int a = 0; a < 3; ++a) {
    auto pts = candidates(obs, sensor, a);
    double maxabs = 0;
    for (const auto& p : pts) maxabs = std::max(maxabs, std::abs(p.value));
    const double tol = sensor == Sensor::accel ? 0.02 : std::max(1.0, 0.01 * maxabs);
    const auto levels = cluster(std::move(pts), tol);
    if (static_cast<int>(levels.size()) < pieces)
      return fail(ErrorKind::insufficient,
                  fmt::format(
                      "{}: {} axis {} has {} distinct reference level{} ({}); it needs {}", name, to_string(sensor),
                      kAxis[a], levels.size(), levels.size() == 1 ? "" : "s",
                      [&] {
                        std::vector<std::string> v;
                        for (const auto& l : levels) v.push_back(fmt::format("{:.3g} {}", l.value, unit(sensor)));
                        return v.empty() ? std::string("none") : fmt::format("{}", fmt::join(v, ", "));
                      }(),
                      pieces));
    // The ideal levels, and for each the nearest available one.
    std::vector<double> ideal;
    double min_gap = INFINITY;
    for (int k = 0; k < pieces; ++k) {
      const double f = static_cast<double>(k) / (pieces - 1);
      ideal.push_back(sensor == Sensor::accel
                          ? std::cos(std::numbers::pi * (1.0 - f))  // -1 .. +1
                          : levels.front().value + f * (levels.back().value - levels.front().value));
      if (k) min_gap = std::min(min_gap, ideal[static_cast<std::size_t>(k)] - ideal[static_cast<std::size_t>(k - 1)]);
    }
    std::vector<std::size_t> chosen;
    for (double want : ideal) {
      std::size_t best = 0;
      for (std::size_t i = 1; i < levels.size(); ++i)
        if (std::abs(levels[i].value - want) < std::abs(levels[best].value - want)) best = i;
      const bool too_far = sensor == Sensor::accel && std::abs(levels[best].value - want) > 0.3 * min_gap;
      const bool reused = !chosen.empty() && chosen.back() == best;
      if (too_far || reused) {
        const std::string angle =
            sensor == Sensor::accel
                ? fmt::format(" (θ = {:.0f}°)", std::acos(std::clamp(want, -1.0, 1.0)) * 180 / std::numbers::pi)
                : "";
        return fail(ErrorKind::insufficient,
                    fmt::format("{}: {} axis {} has no reference near {:.3f} {}{}; the nearest is {:.3f} {} ({})", name,
                                to_string(sensor), kAxis[a], want, unit(sensor), angle, levels[best].value,
                                unit(sensor), fmt::join(levels[best].segments, ", ")));
      }
      chosen.push_back(best);
    }
    // Monotonic: counts must move one way as the reference rises.
    int direction = 0;
    for (std::size_t k = 1; k < chosen.size(); ++k) {
      const auto& lo = levels[chosen[k - 1]];
      const auto& hi = levels[chosen[k]];
      const int d = hi.counts > lo.counts ? 1 : hi.counts < lo.counts ? -1 : 0;
      if (d == 0 || (direction != 0 && d != direction))
        return fail(ErrorKind::degenerate,
                    fmt::format("{}: {} axis {}: the references are not monotonic: {} ({:.3f} {}) reads {:.1f} "
                                "counts and {} ({:.3f} {}) reads {:.1f}; check the segment labels and references",
                                name, to_string(sensor), kAxis[a], fmt::join(lo.segments, "+"), lo.value, unit(sensor),
                                lo.counts, fmt::join(hi.segments, "+"), hi.value, unit(sensor), hi.counts));
      direction = d;
    }
    auto& axis = model.axes[static_cast<std::size_t>(a)];
    for (std::size_t k : chosen) {
      axis.counts.push_back(levels[k].counts);
      axis.values.push_back(levels[k].value);
      for (const auto& s : levels[k].segments) r.references.push_back(s);
    }
    if (direction < 0) {
      std::reverse(axis.counts.begin(), axis.counts.end());
      std::reverse(axis.values.begin(), axis.values.end());
    }
  }
  sort_unique(r.references);
  r.model = model;
  r.solver = SolverSummary{"closed form", true, "knots through the mean counts at each reference level", 0, 0, 0};
  return r;
}

}  // namespace calbench::calib
