#include "calib/static_detection.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

namespace calbench::calib {

std::optional<std::string> StaticDetectionOptions::validate() const {
  if (!(window_s > 0)) return "static detection: the window must be positive";
  if (!(min_duration_s >= window_s)) return "static detection: the minimum duration must be at least the window";
  if (!(threshold_factor > 1)) return "static detection: the threshold factor must be above 1";
  return std::nullopt;
}

namespace {

// Variance (summed over the 3 axes) over a centred window, from prefix sums.
std::vector<double> window_variance(const std::vector<Eigen::Vector3d>& v, std::size_t half) {
  const std::size_t n = v.size();
  std::vector<Eigen::Vector3d> s(n + 1, Eigen::Vector3d::Zero()), s2(n + 1, Eigen::Vector3d::Zero());
  // Centre on the first sample so sums of squares keep their precision.
  const Eigen::Vector3d c = v.front();
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d d = v[i] - c;
    s[i + 1] = s[i] + d;
    s2[i + 1] = s2[i] + d.cwiseAbs2();
  }
  std::vector<double> out(n);
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t lo = i >= half ? i - half : 0, hi = std::min(n, i + half + 1);
    const double m = static_cast<double>(hi - lo);
    const Eigen::Vector3d mean = (s[hi] - s[lo]) / m;
    out[i] = ((s2[hi] - s2[lo]) / m - mean.cwiseAbs2()).sum();
  }
  return out;
}

double floor_of(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 10), v.end());
  // Quantisation alone gives 1/12 count² per axis; never go below it.
  return std::max(v[v.size() / 10], 0.25);
}

}  // namespace

Expected<std::vector<StaticInterval>> detect_static(const Recording& rec, const StaticDetectionOptions& opt) {
  if (auto bad = opt.validate()) return fail(ErrorKind::invalid_input, *bad);
  const std::size_t n = rec.rows.size();
  if (n < 10)
    return fail(ErrorKind::insufficient, fmt::format("{}: too few samples to detect static intervals", rec.source));
  for (std::size_t i = 1; i < n; ++i)
    if (rec.rows[i].t < rec.rows[i - 1].t)
      return fail(ErrorKind::invalid_input,
                  fmt::format("{}:{}: time goes backwards ({} s after {} s); static detection needs the samples in "
                              "time order",
                              rec.source, rec.rows[i].line, rec.rows[i].t, rec.rows[i - 1].t));
  const double span = rec.rows.back().t - rec.rows.front().t;
  if (!(span > 0)) return fail(ErrorKind::invalid_input, fmt::format("{}: time does not advance", rec.source));
  const double dt = span / static_cast<double>(n - 1);
  const auto half = static_cast<std::size_t>(std::max(2.0, std::round(opt.window_s / dt / 2)));
  std::vector<Eigen::Vector3d> acc, gyr;
  for (const auto& r : rec.rows) {
    acc.push_back(r.acc);
    if (rec.has_gyro) gyr.push_back(r.gyr);
  }
  const auto va = window_variance(acc, half);
  const double fa = floor_of(va);
  std::vector<double> vg;
  double fg = 0;
  if (rec.has_gyro) {
    vg = window_variance(gyr, half);
    fg = floor_of(vg);
  }
  std::vector<StaticInterval> out;
  std::size_t i = 0;
  while (i < n) {
    auto still = [&](std::size_t k) {
      return va[k] < opt.threshold_factor * fa && (!rec.has_gyro || vg[k] < opt.threshold_factor * fg);
    };
    if (!still(i)) {
      ++i;
      continue;
    }
    std::size_t j = i;
    while (j + 1 < n && still(j + 1)) ++j;
    // Trim the window's reach at both ends so no moving sample leaks in.
    const std::size_t a = std::min(i + half, j), b = j >= half ? std::max(j - half, a) : a;
    if (rec.rows[b].t - rec.rows[a].t >= opt.min_duration_s) out.push_back({a, b});
    i = j + 1;
  }
  if (out.empty())
    return fail(ErrorKind::insufficient,
                fmt::format("{}: no static interval of at least {} s found; the node must rest between moves",
                            rec.source, opt.min_duration_s));
  return out;
}

void label_static(Recording& rec, References& refs, const std::vector<StaticInterval>& intervals) {
  for (auto& r : rec.rows) r.segment.clear();
  auto name = [](std::size_t k) { return fmt::format("static_{:03}", k + 1); };
  for (std::size_t k = 0; k < intervals.size(); ++k) {
    for (std::size_t i = intervals[k].first_row; i <= intervals[k].last_row; ++i) rec.rows[i].segment = name(k);
    SegmentReference s;
    s.name = name(k);
    s.kind = ReferenceKind::static_unknown;
    refs.segments.push_back(s);
  }
  // The moves between rests: the gyroscope must turn gravity from one rest's
  // direction into the next one's.
  if (!rec.has_gyro) return;
  for (std::size_t k = 0; k + 1 < intervals.size(); ++k) {
    const std::size_t first = intervals[k].last_row + 1, last = intervals[k + 1].first_row - 1;
    if (last <= first) continue;
    const std::string move = fmt::format("move_{:03}", k + 1);
    for (std::size_t i = first; i <= last; ++i) rec.rows[i].segment = move;
    SegmentReference s;
    s.name = move;
    s.kind = ReferenceKind::transition;
    s.from = name(k);
    s.to = name(k + 1);
    refs.segments.push_back(s);
  }
}

}  // namespace calbench::calib
