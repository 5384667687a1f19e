#pragma once
// The stochastic errors a calibration cannot remove, from a still capture:
// the overlapping Allan deviation of one axis and the noise terms of IEEE Std
// 952-1997 (Annex C) read from it.
//
// For samples y_k at the rate 1/τ0, θ_k = τ0·Σ_{j<k} (y_j − y_ref) (prefix sums
// of the samples less a reference, so raw counts offset by thousands keep
// their digits; in double they are exact for integer counts up to 2^53), and
// τ = m·τ0:
//
//   σ²(τ) = 1 / (2 τ² n_k) · Σ_k (θ_{k+2m} − 2 θ_{k+m} + θ_k)²      overlapping, O(N) per τ
//
// over the cluster starts k = 0, d, 2d, … ≤ N − 2m (n_k of them): every start
// (d = 1) while m ≤ 8, every ⌊m/8⌋-th beyond — clusters still overlap by 7/8 or
// more, which keeps the fully overlapping estimator's confidence, at a fifth of
// its time (`full_overlap` takes every start);
//
// at log-spaced τ (≥ 10 per decade) up to a tenth of the capture, each with the
// confidence interval of its number of independent clusters n = ⌊N/m⌋:
// σ·(1 ± 1/√(2(n − 1))).
//
// The five-term model (quantisation Q, white noise N, bias instability B, random
// walk K, ramp R):
//
//   σ²(τ) = 3Q²/τ² + N²/τ + (2 ln 2/π)·B² + K²·τ/3 + R²·τ²/2
//
// is read the standard way — N where the curve runs at slope −½ (its line at
// τ = 1 s, through every point on that slope, weighted by its clusters), K where
// it runs at +½ (its line at τ = 3 s), B at the flat minimum
// (σ_min / 0.664, 0.664 = √(2 ln 2/π)) — and fitted: non-negative least squares
// of σ² on the five shapes, each point weighted by its confidence (relative
// residuals). Units are the samples' (u: g or °/s) and seconds: Q u·s, N u·√s,
// B u, K u/√s, R u/s.
#include <cmath>
#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "core/error.hpp"

namespace calbench::calib {

struct AllanOptions {
  int per_decade = 10;           // τ values per decade of τ, log-spaced (at least 10)
  double max_fraction = 0.1;     // the largest τ, as a fraction of the capture
  bool full_overlap = false;     // every cluster start (else every ⌊m/8⌋-th once m > 8: 7/8 overlapping)
  std::string validate() const;  // "" when usable
};

struct AllanPoint {
  double tau_s = 0;
  double adev = 0;           // σ(τ)
  double low = 0, high = 0;  // its confidence interval (one standard error)
  std::size_t clusters = 0;  // independent clusters ⌊N/m⌋
};

// σ(τ) of `samples` taken at `rate_hz`; empty when fewer than 20 samples.
std::vector<AllanPoint> allan_deviation(std::span<const double> samples, double rate_hz,
                                        const AllanOptions& options = {});
// The prefix sums P[0] = 0, P[k+1] = P[k] + (y_k − y_ref) of the n samples `sample(k)`, into P (resized),
// y_ref the first 1000 samples' mean — rounded when `integer` (counts: the sums then stay exact integers).
template <typename Sample>
void fill_prefix_sums(std::vector<double>& P, std::size_t n, Sample sample, bool integer) {
  double ref = 0;
  const std::size_t head = n < 1000 ? n : 1000;
  for (std::size_t k = 0; k < head; ++k) ref += sample(k) / static_cast<double>(head);
  if (integer) ref = std::round(ref);
  P.resize(n + 1);
  P[0] = 0;
  for (std::size_t k = 0; k < n; ++k) P[k + 1] = P[k] + (sample(k) - ref);
}

// σ(τ) from such prefix sums, of N = P.size() − 1 samples (the caller builds them from what it holds,
// into storage it reuses).
std::vector<AllanPoint> allan_deviation_of_sums(const std::vector<double>& P, double rate_hz,
                                                const AllanOptions& options = {});

// One term read from the curve: its value and where (for N and K the geometric mean τ of the points
// on the slope their line was drawn through, weighted by clusters; for B the minimum's τ).
struct ReadTerm {
  double value = 0;
  double tau_s = 0;
};

struct NoiseTerms {
  // Read the standard way (IEEE Std 952 Annex C); none where the curve does not reach that slope.
  std::optional<ReadTerm> white;        // N, u·√s (the −½ line at τ = 1 s)
  std::optional<ReadTerm> instability;  // B, u (σ_min / 0.664)
  std::optional<ReadTerm> random_walk;  // K, u/√s (the +½ line at τ = 3 s)
  // The five-term fit (non-negative), u·s, u·√s, u, u/√s, u/s.
  double Q = 0, N = 0, B = 0, K = 0, R = 0;
  double fit_rms_relative = 0;  // RMS of (σ²_fit − σ²)/σ² over the points
  double tau_min_s = 0, tau_max_s = 0;
};

NoiseTerms noise_terms(const std::vector<AllanPoint>& curve);

// σ(τ) of the five-term model.
double five_term_adev(const NoiseTerms& t, double tau_s);

}  // namespace calbench::calib
