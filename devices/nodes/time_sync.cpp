#include "devices/nodes/time_sync.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numeric>

namespace calbench::devices::nodes {

Expected<ClockFit> fit_clock(std::span<const ClockExchange> ex, const ClockFitOptions& o) {
  if (ex.size() < 4)
    return fail(ErrorKind::insufficient, fmt::format("clock fit needs at least 4 exchanges, got {}", ex.size()));
  std::vector<std::size_t> idx(ex.size());
  std::iota(idx.begin(), idx.end(), 0);
  std::sort(idx.begin(), idx.end(), [&](auto a, auto b) {
    return ex[a].host_receive_s - ex[a].host_send_s < ex[b].host_receive_s - ex[b].host_send_s;
  });
  const std::size_t keep =
      std::max<std::size_t>(4, static_cast<std::size_t>(o.keep_fraction * static_cast<double>(ex.size())));
  idx.resize(std::min(keep, idx.size()));
  // Centre both axes before the fit: node and host times are large numbers.
  double mx = 0, my = 0, half_rtt = 0;
  for (auto i : idx) {
    mx += ex[i].node_s;
    my += 0.5 * (ex[i].host_send_s + ex[i].host_receive_s);
    half_rtt = std::max(half_rtt, 0.5 * (ex[i].host_receive_s - ex[i].host_send_s));
  }
  const double n = static_cast<double>(idx.size());
  mx /= n;
  my /= n;
  double sxx = 0, sxy = 0;
  for (auto i : idx) {
    const double x = ex[i].node_s - mx, y = 0.5 * (ex[i].host_send_s + ex[i].host_receive_s) - my;
    sxx += x * x;
    sxy += x * y;
  }
  if (!(sxx > 0)) return fail(ErrorKind::degenerate, "clock fit: the exchanges all carry the same node time");
  ClockFit f;
  f.ratio = sxy / sxx;
  f.offset_s = my - f.ratio * mx;
  f.used = idx.size();
  double ss = 0;
  for (auto i : idx) {
    const double r = 0.5 * (ex[i].host_send_s + ex[i].host_receive_s) - f.host_time(ex[i].node_s);
    ss += r * r;
  }
  // The midpoint is exact only for a symmetric link; any asymmetry hides within
  // half the round trip, taken as uniform: σ = half_rtt / √3.
  f.uncertainty_s = std::sqrt(ss / std::max(1.0, n - 2) + half_rtt * half_rtt / 3);
  f.ratio_uncertainty = f.uncertainty_s / std::sqrt(sxx);
  return f;
}

std::uint64_t TickUnwrapper::unwrap(std::uint32_t ticks) {
  if (!first_ && ticks < last_ && last_ - ticks > 0x80000000u) high_ += 0x100000000ull;
  first_ = false;
  last_ = ticks;
  return high_ + ticks;
}

Expected<LagEstimate> cross_correlation_lag(std::span<const double> x, std::span<const double> y, int max_lag) {
  if (x.size() != y.size() || x.size() < 8)
    return fail(ErrorKind::insufficient, "cross-correlation needs two streams of the same length, at least 8 samples");
  if (max_lag < 1 || static_cast<std::size_t>(max_lag) * 2 >= x.size())
    return fail(ErrorKind::invalid_input, "cross-correlation: the lag range must be below half the stream");
  const auto n = static_cast<long>(x.size());
  const double mxv = std::accumulate(x.begin(), x.end(), 0.0) / static_cast<double>(n);
  const double myv = std::accumulate(y.begin(), y.end(), 0.0) / static_cast<double>(n);
  auto corr = [&](long lag) {
    double sxy = 0, sxx = 0, syy = 0;
    for (long i = std::max(0L, lag); i < std::min(n, n + lag); ++i) {
      const double a = x[static_cast<std::size_t>(i - lag)] - mxv, b = y[static_cast<std::size_t>(i)] - myv;
      sxy += a * b;
      sxx += a * a;
      syy += b * b;
    }
    return sxx > 0 && syy > 0 ? sxy / std::sqrt(sxx * syy) : 0.0;
  };
  long best = 0;
  double best_c = -2;
  std::vector<double> c(static_cast<std::size_t>(2 * max_lag + 1));
  for (long lag = -max_lag; lag <= max_lag; ++lag) {
    c[static_cast<std::size_t>(lag + max_lag)] = corr(lag);
    if (c[static_cast<std::size_t>(lag + max_lag)] > best_c) {
      best_c = c[static_cast<std::size_t>(lag + max_lag)];
      best = lag;
    }
  }
  LagEstimate e;
  e.lag_samples = static_cast<double>(best);
  e.peak = best_c;
  if (best > -max_lag && best < max_lag) {
    const double cm = c[static_cast<std::size_t>(best - 1 + max_lag)], c0 = best_c,
                 cp = c[static_cast<std::size_t>(best + 1 + max_lag)];
    const double den = cm - 2 * c0 + cp;
    if (den < 0) e.lag_samples += 0.5 * (cm - cp) / den;
  }
  return e;
}

}  // namespace calbench::devices::nodes
