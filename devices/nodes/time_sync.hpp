#pragma once
// Time synchronisation (paper §3).
//
// Time transmission (§3.1.3, eq. 4-5). The host asks for the node's clock:
// it sends at host time S, the node stamps T (its own clock), the host
// receives at R. Eq. 4 takes T_node = R - mean(R) + mean(T) + mean(d), which
// assumes both clocks tick at the same rate; eq. 5 rescales by the nominal
// frequency ratio. Real oscillators drift (tens of ppm), so here the
// relation is estimated, not assumed:
//
//   host = α + β · T        (β: the drift-corrected period ratio, α: offset)
//
// fitted by least squares to the midpoints (S + R)/2 of the exchanges with the
// shortest round trips (their delays are the least uncertain), the same delay
// symmetry eq. 4's mean delay relies on. A sample's host time then follows from
// its node timestamp, with a standard uncertainty from the fit residuals and the
// round-trip asymmetry.
//
// Cross-correlation lag (§3.1.2): the lag that maximises the normalised cross-
// correlation of two streams of the same quantity, refined below one sample by a
// parabola through the peak and its neighbours.
#include <cstdint>
#include <span>
#include <vector>

#include "core/error.hpp"

namespace calbench::devices::nodes {

struct ClockExchange {
  double host_send_s = 0, host_receive_s = 0;  // host clock, seconds
  double node_s = 0;                           // node clock, seconds (ticks / nominal rate)
};

struct ClockFit {
  double offset_s = 0;  // α
  double ratio = 1;     // β: host seconds per node second
  double uncertainty_s = 0;
  // The standard uncertainty of `ratio` (and so of the ppm figures, ×1e6):
  // each midpoint's uncertainty over the spread of the node times, σ/√Σ(x−x̄)².
  // A stream twice as long pins the rate down twice as well.
  double ratio_uncertainty = 0;
  std::size_t used = 0;  // exchanges kept after the round-trip filter
  double host_time(double node_s) const { return offset_s + ratio * node_s; }
  double drift_ppm() const { return (ratio - 1) * 1e6; }  // host seconds per node second, minus 1
  // The node's own rate error, as a technician reads it: a node whose crystal
  // runs 1000 ppm fast gives +1000 (drift_ppm is then about -999).
  double node_rate_error_ppm() const { return (1 / ratio - 1) * 1e6; }
};

struct ClockFitOptions {
  double keep_fraction = 0.5;  // keep the exchanges with the shortest round trips
};

Expected<ClockFit> fit_clock(std::span<const ClockExchange> exchanges, const ClockFitOptions& options = {});

// Unwraps a 32-bit tick counter into a monotonic count.
class TickUnwrapper {
 public:
  std::uint64_t unwrap(std::uint32_t ticks);

 private:
  bool first_ = true;
  std::uint32_t last_ = 0;
  std::uint64_t high_ = 0;
};

struct LagEstimate {
  double lag_samples = 0;  // y[n] ≈ x[n - lag]: positive when y lags behind x
  double peak = 0;         // normalised correlation at the peak
};

Expected<LagEstimate> cross_correlation_lag(std::span<const double> x, std::span<const double> y, int max_lag);

}  // namespace calbench::devices::nodes
