#pragma once
// What a sync error between two nodes costs (the paper's Figure 3), and how
// large it is: two nodes in one bracket turned by a periodic motion see the
// same rotation, so their gyroscopes differ only by the time between their
// clocks.
//
// Lag: the cross-correlation of the two nodes' rates about the motion's axis
// (each demeaned), c(ℓ) = Σ_k a_k·b_{k+ℓ} over the overlap, at every whole
// sample ℓ within ±max_lag; its peak refined to a fraction of a sample by the
// parabola through the peak and its neighbours (as Kalibr refines its
// camera–IMU time shift). A positive lag: b's samples are stamped later than
// a's for the same motion (b lags a).
//
// Cost: θ_a, θ_b the integrals of the rates (trapezoidal, each demeaned), the
// RMS angle between the two nodes when b's time is shifted by an applied lag L,
//     e(L) = √(mean_t (θ_a(t) − θ_b(t + L))²)      (b interpolated linearly)
// for L from −2 s to +2 s: its minimum sits at the true lag, and the largest
// |L − lag| that keeps e under 1° is the sync error the motion affords.
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "core/error.hpp"

namespace calbench::calib {

struct LagEstimate {
  double lag_s = 0;        // b relative to a, sub-sample
  double correlation = 0;  // the normalised correlation at the peak (1: identical shapes)
  int peak_samples = 0;    // the whole-sample peak
};

// `a`, `b`: the rates (any unit) at `rate_hz`, from the same start; ±max_lag_s searched.
Expected<LagEstimate> estimate_lag(std::span<const double> a, std::span<const double> b, double rate_hz,
                                   double max_lag_s = 2);

struct LagCostPoint {
  double applied_lag_s = 0;
  double rms_angle_deg = 0;
};
struct LagCost {
  std::vector<LagCostPoint> curve;
  double minimum_at_s = 0;             // the applied lag of the curve's minimum
  std::optional<double> under_1deg_s;  // the largest |L − minimum| with e(L) < 1° on both sides
};

// `a`, `b` in °/s; the curve at every `step_s` over ±span_s.
Expected<LagCost> lag_cost(std::span<const double> a, std::span<const double> b, double rate_hz, double span_s = 2,
                           double step_s = 0.001);

// Two recordings of one motion on one clock (their t): both gyroscopes put on one time grid (their t,
// at the slower one's rate, over their overlap; linear between samples), in °/s through their
// calibrations when both are given (else counts), about `axis` (0–2; none: a's busiest), then the
// lag and the cost above.
struct SyncPair {
  int axis = 0;
  double rate_hz = 0, seconds = 0;
  bool degrees = false;  // through calibrations; else the angle is counts·s
  LagEstimate lag;
  LagCost cost;
};
struct Recording;
struct CalibrationFile;
struct SyncOptions {
  std::optional<int> axis;
  double max_lag_s = 2, span_s = 2, step_s = 0.001;
};
Expected<SyncPair> sync_pair(const Recording& a, const Recording& b, const CalibrationFile* calibration_a,
                             const CalibrationFile* calibration_b, const SyncOptions& options = {});

}  // namespace calbench::calib
