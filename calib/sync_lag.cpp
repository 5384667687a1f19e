// The lag between two nodes' gyroscopes and what it costs in angle (sync_lag.hpp).
#include "calib/sync_lag.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "calib/calibration_file.hpp"
#include "calib/recording.hpp"

namespace calbench::calib {

namespace {

std::vector<double> demeaned(std::span<const double> v, std::size_t n) {
  double mean = 0;
  for (std::size_t k = 0; k < n; ++k) mean += v[k] / static_cast<double>(n);
  std::vector<double> out(n);
  for (std::size_t k = 0; k < n; ++k) out[k] = v[k] - mean;
  return out;
}

// The trapezoidal integral of a rate, less its least-squares line (a bias integrates to a ramp that is the
// node's own, not the sync error's).
std::vector<double> detrended_angle(std::span<const double> rate, std::size_t n, double dt) {
  std::vector<double> th(n, 0.0);
  for (std::size_t k = 1; k < n; ++k) th[k] = th[k - 1] + 0.5 * (rate[k - 1] + rate[k]) * dt;
  double st = 0, sy = 0, stt = 0, sty = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const double t = static_cast<double>(k);
    st += t, sy += th[k], stt += t * t, sty += t * th[k];
  }
  const double nn = static_cast<double>(n);
  const double slope = (nn * sty - st * sy) / (nn * stt - st * st);
  const double icpt = (sy - slope * st) / nn;
  for (std::size_t k = 0; k < n; ++k) th[k] -= icpt + slope * static_cast<double>(k);
  return th;
}

}  // namespace

Expected<LagEstimate> estimate_lag(std::span<const double> a, std::span<const double> b, double rate_hz,
                                   double max_lag_s) {
  const std::size_t n = std::min(a.size(), b.size());
  if (!(rate_hz > 0)) return fail(ErrorKind::invalid_input, "the sample rate must be positive");
  const auto max_lag = static_cast<long>(std::llround(max_lag_s * rate_hz));
  if (n < static_cast<std::size_t>(4 * max_lag + 8))
    return fail(ErrorKind::insufficient,
                fmt::format("{} samples cannot show a lag of up to ±{:g} s at {:g} Hz: record at least {:.1f} s of "
                            "motion",
                            n, max_lag_s, rate_hz, 4 * max_lag_s));
  const auto x = demeaned(a, n), y = demeaned(b, n);
  double vx = 0, vy = 0, ma = 0, mb = 0;
  for (std::size_t k = 0; k < n; ++k) vx += x[k] * x[k], vy += y[k] * y[k], ma += a[k], mb += b[k];
  vx /= static_cast<double>(n), vy /= static_cast<double>(n), ma /= static_cast<double>(n),
      mb /= static_cast<double>(n);
  // Still (to the rounding of its mean): nothing to correlate.
  if (vx <= 1e-24 * std::max(1.0, ma * ma) || vy <= 1e-24 * std::max(1.0, mb * mb))
    return fail(ErrorKind::insufficient, "a node's rate does not move: the motion must turn both nodes");
  // The same samples of a for every lag (its middle, max_lag in from each end), b's window sliding over them,
  // normalised by that window's energy: the normalised cross-correlation, whose peak is the lag itself
  // however the motion's energy drifts across the record.
  const auto L = static_cast<std::size_t>(max_lag);
  const std::size_t k0 = L, k1 = n - L;
  std::vector<double> ey(n + 1, 0.0);  // prefix sums of y²
  for (std::size_t k = 0; k < n; ++k) ey[k + 1] = ey[k] + y[k] * y[k];
  double ex = 0;
  for (std::size_t k = k0; k < k1; ++k) ex += x[k] * x[k];
  std::vector<double> c(static_cast<std::size_t>(2 * max_lag + 1));
  for (long l = -max_lag; l <= max_lag; ++l) {
    double s = 0;
    for (std::size_t k = k0; k < k1; ++k) s += x[k] * y[static_cast<std::size_t>(static_cast<long>(k) + l)];
    const auto from = static_cast<std::size_t>(static_cast<long>(k0) + l);
    const double energy = ey[from + (k1 - k0)] - ey[from];
    c[static_cast<std::size_t>(l + max_lag)] = energy > 0 ? s / std::sqrt(ex * energy) : 0;
  }
  const auto peak = static_cast<std::size_t>(std::max_element(c.begin(), c.end()) - c.begin());
  LagEstimate e;
  e.peak_samples = static_cast<int>(static_cast<long>(peak) - max_lag);
  double frac = 0;
  if (peak > 0 && peak + 1 < c.size()) {
    const double lo = c[peak - 1], mid = c[peak], hi = c[peak + 1];
    const double den = lo - 2 * mid + hi;
    if (den < 0) frac = 0.5 * (lo - hi) / den;
  }
  e.lag_s = (e.peak_samples + frac) / rate_hz;
  e.correlation = c[peak];
  return e;
}

Expected<LagCost> lag_cost(std::span<const double> a, std::span<const double> b, double rate_hz, double span_s,
                           double step_s) {
  const std::size_t n = std::min(a.size(), b.size());
  if (!(rate_hz > 0) || !(step_s > 0) || !(span_s > 0))
    return fail(ErrorKind::invalid_input, "the rate, the span and the step must be positive");
  const double dt = 1 / rate_hz;
  if (static_cast<double>(n) * dt < 4 * span_s)
    return fail(ErrorKind::insufficient, fmt::format("{:.1f} s of motion cannot show lags of ±{:g} s: record at "
                                                     "least {:.1f} s",
                                                     static_cast<double>(n) * dt, span_s, 4 * span_s));
  const auto ta = detrended_angle(a, n, dt), tb = detrended_angle(b, n, dt);
  LagCost out;
  const auto steps = static_cast<long>(std::llround(span_s / step_s));
  const auto margin = static_cast<std::size_t>(std::ceil(span_s * rate_hz)) + 1;
  for (long i = -steps; i <= steps; ++i) {
    const double L = static_cast<double>(i) * step_s;
    double ss = 0;
    std::size_t count = 0;
    for (std::size_t k = margin; k + margin < n; ++k) {
      // θ_b at t_k + L, linearly between its samples.
      const double pos = static_cast<double>(k) + L * rate_hz;
      const auto j = static_cast<std::size_t>(std::floor(pos));
      const double f = pos - static_cast<double>(j);
      const double thb = tb[j] + f * (tb[j + 1] - tb[j]);
      const double d = ta[k] - thb;
      ss += d * d;
      ++count;
    }
    out.curve.push_back({L, std::sqrt(ss / static_cast<double>(count))});
  }
  const auto best = std::min_element(out.curve.begin(), out.curve.end(),
                                     [](auto& x, auto& y) { return x.rms_angle_deg < y.rms_angle_deg; });
  out.minimum_at_s = best->applied_lag_s;
  if (best->rms_angle_deg < 1) {
    const auto ib = static_cast<std::size_t>(best - out.curve.begin());
    std::optional<double> right, left;
    for (std::size_t i = ib; i < out.curve.size() && !right; ++i)
      if (out.curve[i].rms_angle_deg >= 1) right = out.curve[i - 1].applied_lag_s - best->applied_lag_s;
    for (std::size_t i = ib + 1; i-- > 0 && !left;)
      if (out.curve[i].rms_angle_deg >= 1) left = best->applied_lag_s - out.curve[i + 1].applied_lag_s;
    if (right && left) out.under_1deg_s = std::min(*right, *left);
  }
  return out;
}

namespace {

// A node's gyroscope on a common time grid: °/s through its calibration, or counts.
std::vector<double> on_grid(const Recording& rec, const CalibrationFile* cal, int axis, double t0, double rate,
                            std::size_t n) {
  std::vector<double> out(n);
  std::size_t j = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const double t = t0 + static_cast<double>(k) / rate;
    while (j + 2 < rec.rows.size() && rec.rows[j + 1].t <= t) ++j;
    const auto& r0 = rec.rows[j];
    const auto& r1 = rec.rows[j + 1];
    const double f = r1.t > r0.t ? std::clamp((t - r0.t) / (r1.t - r0.t), 0.0, 1.0) : 0;
    auto value = [&](const RecordingRow& r) {
      return cal && cal->gyro ? apply_section(*cal->gyro, r.gyr, r.temp_c)[axis] : r.gyr[axis];
    };
    out[k] = value(r0) + f * (value(r1) - value(r0));
  }
  return out;
}

}  // namespace

Expected<SyncPair> sync_pair(const Recording& A, const Recording& B, const CalibrationFile* ca,
                             const CalibrationFile* cb, const SyncOptions& o) {
  for (const auto* r : {&A, &B})
    if (!r->has_gyro || r->rows.size() < 2)
      return fail(ErrorKind::invalid_input,
                  fmt::format("{} has no gyroscope columns (gx, gy, gz): the lag is read from the rates", r->source));
  if ((ca != nullptr) != (cb != nullptr))
    return fail(ErrorKind::invalid_input, "give both calibrations or neither: the angles compared must be in one unit");
  SyncPair out;
  const double t0 = std::max(A.rows.front().t, B.rows.front().t);
  const double t1 = std::min(A.rows.back().t, B.rows.back().t);
  const double rate_a = static_cast<double>(A.rows.size() - 1) / (A.rows.back().t - A.rows.front().t);
  const double rate_b = static_cast<double>(B.rows.size() - 1) / (B.rows.back().t - B.rows.front().t);
  out.rate_hz = std::min(rate_a, rate_b);
  if (!(t1 > t0) || !std::isfinite(out.rate_hz))
    return fail(
        ErrorKind::invalid_input,
        fmt::format("{} and {} do not overlap in time (their t): record them on one clock", A.source, B.source));
  out.seconds = t1 - t0;
  const auto n = static_cast<std::size_t>(std::floor((t1 - t0) * out.rate_hz)) + 1;
  out.axis = o.axis.value_or(0);
  if (!o.axis) {  // the busiest axis of A
    double best = -1;
    for (int i = 0; i < 3; ++i) {
      double mean = 0, ss = 0;
      for (const auto& r : A.rows) mean += r.gyr[i] / static_cast<double>(A.rows.size());
      for (const auto& r : A.rows) ss += (r.gyr[i] - mean) * (r.gyr[i] - mean);
      if (ss > best) best = ss, out.axis = i;
    }
  }
  out.degrees = ca && cb;
  const auto ya = on_grid(A, ca, out.axis, t0, out.rate_hz, n);
  const auto yb = on_grid(B, cb, out.axis, t0, out.rate_hz, n);
  auto lag = estimate_lag(ya, yb, out.rate_hz, o.max_lag_s);
  if (!lag) return tl::unexpected(lag.error());
  auto cost = lag_cost(ya, yb, out.rate_hz, o.span_s, o.step_s);
  if (!cost) return tl::unexpected(cost.error());
  out.lag = *lag;
  out.cost = std::move(*cost);
  return out;
}

}  // namespace calbench::calib
