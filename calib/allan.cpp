// Overlapping Allan deviation and the IEEE Std 952 noise terms (allan.hpp has the maths).
#include "calib/allan.hpp"

#include <fmt/format.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

namespace calbench::calib {

namespace {

constexpr double kFlatFactor = 0.6642824702679596;  // √(2 ln 2 / π): σ_min = 0.664·B on the flat

// The cluster sizes m, log-spaced at `per_decade` per decade, distinct, up to m_max.
std::vector<std::size_t> cluster_sizes(std::size_t m_max, int per_decade) {
  // Every m of the first decade (rounding 10^(j/k) would repeat its small values), then log-spaced.
  std::vector<std::size_t> out;
  for (std::size_t m = 1; m <= static_cast<std::size_t>(per_decade) && m <= m_max; ++m) out.push_back(m);
  for (int j = per_decade;; ++j) {
    const auto m = static_cast<std::size_t>(std::llround(std::pow(10.0, static_cast<double>(j) / per_decade)));
    if (m > m_max) break;
    if (out.empty() || m != out.back()) out.push_back(m);
  }
  if (m_max >= 1 && (out.empty() || out.back() != m_max)) out.push_back(m_max);  // the curve ends at its limit
  return out;
}

// Σ over k = 0, d, 2d, … (`terms` of them) of (P[k+2m] − 2P[k+m] + P[k])², four sums side by side
// (independent sums keep the floating-point units busy without reassociating one).
double second_differences(const std::vector<double>& P, std::size_t m, std::size_t d, std::size_t terms) {
  double s0 = 0, s1 = 0, s2 = 0, s3 = 0;
  const double* a = P.data();
  const double* b = P.data() + m;
  const double* c = P.data() + 2 * m;
  std::size_t j = 0, k = 0;
  for (; j + 4 <= terms; j += 4, k += 4 * d) {
    const double d0 = c[k] - 2 * b[k] + a[k];
    const double d1 = c[k + d] - 2 * b[k + d] + a[k + d];
    const double d2 = c[k + 2 * d] - 2 * b[k + 2 * d] + a[k + 2 * d];
    const double d3 = c[k + 3 * d] - 2 * b[k + 3 * d] + a[k + 3 * d];
    s0 += d0 * d0, s1 += d1 * d1, s2 += d2 * d2, s3 += d3 * d3;
  }
  for (; j < terms; ++j, k += d) {
    const double x = c[k] - 2 * b[k] + a[k];
    s0 += x * x;
  }
  return (s0 + s1) + (s2 + s3);
}

// log-log slope of the curve around point i (its neighbours').
double local_slope(const std::vector<AllanPoint>& c, std::size_t i) {
  const std::size_t lo = i == 0 ? 0 : i - 1, hi = std::min(c.size() - 1, i + 1);
  if (hi == lo) return 0;
  return std::log(c[hi].adev / c[lo].adev) / std::log(c[hi].tau_s / c[lo].tau_s);
}

// The line of slope `slope` through the points of [from, to) that run at it (within ±0.15), each
// weighted by its clusters: log σ(τ_at) of that line, and the points' geometric mean τ.
std::optional<ReadTerm> line_on_slope(const std::vector<AllanPoint>& c, std::size_t from, std::size_t to, double slope,
                                      double tau_at) {
  double w_sum = 0, log_sum = 0, log_tau = 0;
  for (std::size_t i = from; i < to; ++i) {
    if (std::abs(local_slope(c, i) - slope) > 0.15) continue;
    const double w = static_cast<double>(c[i].clusters);
    log_sum += w * (std::log(c[i].adev) - slope * std::log(c[i].tau_s / tau_at));
    log_tau += w * std::log(c[i].tau_s);
    w_sum += w;
  }
  if (w_sum == 0) return std::nullopt;
  return ReadTerm{std::exp(log_sum / w_sum), std::exp(log_tau / w_sum)};
}

// The five shapes of σ²(τ): Q², N², B², K², R² times these.
Eigen::Matrix<double, 5, 1> shapes(double tau) {
  Eigen::Matrix<double, 5, 1> s;
  s << 3 / (tau * tau), 1 / tau, 2 * std::numbers::ln2 / std::numbers::pi, tau / 3, tau * tau / 2;
  return s;
}

}  // namespace

std::string AllanOptions::validate() const {
  if (per_decade < 10 || per_decade > 100)
    return fmt::format("{} τ per decade: give 10 to 100 (IEEE Std 952 reads slopes off at least 10)", per_decade);
  if (!(max_fraction > 0 && max_fraction <= 0.5))
    return fmt::format("the largest τ as a fraction of the capture must be in (0, 0.5], not {}", max_fraction);
  return "";
}

std::vector<AllanPoint> allan_deviation(std::span<const double> y, double rate_hz, const AllanOptions& o) {
  const std::size_t n = y.size();
  if (n < 20 || !(rate_hz > 0)) return {};
  std::vector<double> P;
  fill_prefix_sums(
      P, n, [&](std::size_t k) { return y[k]; }, true);
  return allan_deviation_of_sums(P, rate_hz, o);
}

std::vector<AllanPoint> allan_deviation_of_sums(const std::vector<double>& P, double rate_hz, const AllanOptions& o) {
  std::vector<AllanPoint> out;
  if (P.size() < 21 || !(rate_hz > 0)) return out;
  const std::size_t n = P.size() - 1;
  const double tau0 = 1 / rate_hz;
  const auto m_max = static_cast<std::size_t>(std::floor(o.max_fraction * static_cast<double>(n)));
  for (const std::size_t m : cluster_sizes(std::min(m_max, (n - 1) / 2), o.per_decade)) {
    // Clusters start every d-th sample: every one while m ≤ 8, then every ⌊m/8⌋-th (7/8 overlapping or more:
    // the rest of the overlap adds next to nothing to the confidence, and costs most of the time).
    const std::size_t d = o.full_overlap ? 1 : std::max<std::size_t>(1, m / 8);
    const std::size_t terms = (n - 2 * m) / d + 1;
    const double s = second_differences(P, m, d, terms);
    // σ² = τ0²·S / (2 τ² · terms), τ = m τ0 (θ = τ0·P)
    const double md = static_cast<double>(m);
    const double avar = s / (2 * md * md * static_cast<double>(terms));
    AllanPoint p;
    p.tau_s = md * tau0;
    p.adev = std::sqrt(avar);
    p.clusters = n / m;
    const double rel = p.clusters > 1 ? 1 / std::sqrt(2.0 * static_cast<double>(p.clusters - 1)) : 1.0;
    p.low = p.adev * std::max(0.0, 1 - rel);
    p.high = p.adev * (1 + rel);
    if (p.adev > 0 && std::isfinite(p.adev)) out.push_back(p);
  }
  return out;
}

NoiseTerms noise_terms(const std::vector<AllanPoint>& c) {
  NoiseTerms t;
  if (c.size() < 3) return t;
  t.tau_min_s = c.front().tau_s;
  t.tau_max_s = c.back().tau_s;
  const auto min_it = std::min_element(c.begin(), c.end(), [](auto& a, auto& b) { return a.adev < b.adev; });
  const auto imin = static_cast<std::size_t>(min_it - c.begin());
  // B: a flat minimum inside the curve (not its last points, where it may still be falling).
  if (imin + 2 < c.size() && imin > 0) t.instability = ReadTerm{min_it->adev / kFlatFactor, min_it->tau_s};
  // N: the −½ line at τ = 1 s (σ = N/√τ); K: the +½ line at τ = 3 s (σ = K·√(τ/3)).
  t.white = line_on_slope(c, 0, imin + 1, -0.5, 1);
  t.random_walk = line_on_slope(c, imin, c.size(), 0.5, 3);
  // The five-term fit: non-negative least squares of σ² on the shapes, residuals relative to each point's
  // σ² and weighted by its confidence (√ of its clusters). Five unknowns: every subset of them is tried,
  // which is the exact non-negative solution.
  const auto rows = static_cast<Eigen::Index>(c.size());
  Eigen::MatrixXd A(rows, 5);
  Eigen::VectorXd b(rows);
  for (Eigen::Index i = 0; i < rows; ++i) {
    const auto& p = c[static_cast<std::size_t>(i)];
    const double avar = p.adev * p.adev;
    const double w = std::sqrt(static_cast<double>(std::max<std::size_t>(p.clusters, 2) - 1)) / avar;
    A.row(i) = shapes(p.tau_s).transpose() * w;
    b[i] = avar * w;
  }
  double best = std::numeric_limits<double>::infinity();
  Eigen::Matrix<double, 5, 1> coef = Eigen::Matrix<double, 5, 1>::Zero();
  for (int mask = 1; mask < 32; ++mask) {
    std::vector<Eigen::Index> cols;
    for (int j = 0; j < 5; ++j)
      if (mask & (1 << j)) cols.push_back(j);
    if (static_cast<Eigen::Index>(cols.size()) > rows) continue;
    Eigen::MatrixXd As(rows, static_cast<Eigen::Index>(cols.size()));
    for (std::size_t j = 0; j < cols.size(); ++j) As.col(static_cast<Eigen::Index>(j)) = A.col(cols[j]);
    const Eigen::VectorXd x = As.colPivHouseholderQr().solve(b);
    if ((x.array() < 0).any() || !x.allFinite()) continue;
    const double cost = (As * x - b).squaredNorm();
    if (cost < best) {
      best = cost;
      coef.setZero();
      for (std::size_t j = 0; j < cols.size(); ++j) coef[cols[j]] = x[static_cast<Eigen::Index>(j)];
    }
  }
  t.Q = std::sqrt(coef[0]), t.N = std::sqrt(coef[1]), t.B = std::sqrt(coef[2]), t.K = std::sqrt(coef[3]),
  t.R = std::sqrt(coef[4]);
  double ss = 0;
  for (const auto& p : c) {
    const double f = five_term_adev(t, p.tau_s);
    const double r = (f * f - p.adev * p.adev) / (p.adev * p.adev);
    ss += r * r;
  }
  t.fit_rms_relative = std::sqrt(ss / static_cast<double>(c.size()));
  return t;
}

double five_term_adev(const NoiseTerms& t, double tau) {
  Eigen::Matrix<double, 5, 1> sq;
  sq << t.Q * t.Q, t.N * t.N, t.B * t.B, t.K * t.K, t.R * t.R;
  return std::sqrt(shapes(tau).dot(sq));
}

}  // namespace calbench::calib
