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

// Variance (summed over the 3 axes) of one sensor's rows over a centred
// window, from sums that slide with the window, without copying the samples.
// Values are centred on the first sample so that squares keep their
// precision, and the sums are recomputed exactly every 4 096 samples so that
// rounding cannot pile up along a long recording.
std::vector<double> window_variance(const Recording& rec, Eigen::Vector3d RecordingRow::*sensor, std::size_t half) {
  const std::size_t n = rec.rows.size();
  const Eigen::Vector3d c = rec.rows.front().*sensor;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero(), sum2 = Eigen::Vector3d::Zero();
  std::size_t lo = 0, hi = 0;  // the sums cover rows [lo, hi)
  auto add = [&](std::size_t k, double sign) {
    const Eigen::Vector3d d = rec.rows[k].*sensor - c;
    sum += sign * d;
    sum2 += sign * d.cwiseAbs2();
  };
  std::vector<double> out(n);
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t want_lo = i >= half ? i - half : 0, want_hi = std::min(n, i + half + 1);
    if (i % 4096 == 0) {
      sum.setZero();
      sum2.setZero();
      for (lo = hi = want_lo; hi < want_hi; ++hi) add(hi, 1);
    }
    for (; hi < want_hi; ++hi) add(hi, 1);
    for (; lo < want_lo; ++lo) add(lo, -1);
    const double m = static_cast<double>(hi - lo);
    const Eigen::Vector3d mean = sum / m;
    out[i] = std::max(0.0, (sum2 / m - mean.cwiseAbs2()).sum());
  }
  return out;
}

// The 10th percentile of a variance: the noise floor of a rest. `scratch` is
// reused between the two sensors, so the copy that nth_element reorders costs
// its pages once.
double floor_of(const std::vector<double>& v, std::vector<double>& scratch) {
  scratch.assign(v.begin(), v.end());
  std::nth_element(scratch.begin(), scratch.begin() + static_cast<std::ptrdiff_t>(scratch.size() / 10), scratch.end());
  // Quantisation alone gives 1/12 count² per axis; never go below it.
  return std::max(scratch[scratch.size() / 10], 0.25);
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
  const auto va = window_variance(rec, &RecordingRow::acc, half);
  std::vector<double> scratch;
  const double fa = floor_of(va, scratch);
  std::vector<double> vg;
  double fg = 0;
  if (rec.has_gyro) {
    vg = window_variance(rec, &RecordingRow::gyr, half);
    fg = floor_of(vg, scratch);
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
  for (auto& r : rec.rows) r.segment = 0;
  auto name = [](std::size_t k) { return fmt::format("static_{:03}", k + 1); };
  for (std::size_t k = 0; k < intervals.size(); ++k) {
    const auto id = rec.segment_id(name(k));
    for (std::size_t i = intervals[k].first_row; i <= intervals[k].last_row; ++i) rec.rows[i].segment = id;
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
    const auto id = rec.segment_id(move);
    for (std::size_t i = first; i <= last; ++i) rec.rows[i].segment = id;
    SegmentReference s;
    s.name = move;
    s.kind = ReferenceKind::transition;
    s.from = name(k);
    s.to = name(k + 1);
    refs.segments.push_back(s);
  }
}

}  // namespace calbench::calib
