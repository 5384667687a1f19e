#pragma once
// Device time to host time for a node that stamps its samples but cannot be asked for its clock
// (MAVLink's time_usec, a sketch's millis() column): a one-way clock translation.
//
// Each sample gives a pair (d, r): the device's stamp and the host's receive time. With the
// device's offset a and drift s, and a delay δ ≥ 0 on the line (USB polling, the OS, buffering),
//
//     r = d + a + s·d + δ,        so  y = r − d  lies on or above  y = a + s·d.
//
// The line is taken from the lower convex hull of the points (d, y): of every line below all the
// points, the one highest at the mean device time d̄ — the line the lower hull's edge over d̄ lies
// on — maximises Σ (a + s·dᵢ) and so minimises the total delay it implies (a linear programme whose
// solution is that edge). Delayed reads lift points above the hull and never move it; only the
// few fastest deliveries shape it. (This is the convex-hull one-way translator of
// cuckoo_time_translator, and of Moon, Skelly and Towsley's estimator for network clocks.)
//
// What one way cannot know: a delay every sample shares (the line's own latency) is inseparable
// from the offset, so host times are "as received without queueing". The residuals above the line
// are what `delay_s` (their median) and `jitter_s` (their spread, 1.4826 MAD) report: the node's
// timing error as it is recorded in the session.
#include <cstddef>
#include <optional>
#include <vector>

namespace calbench::devices::nodes::serial {

struct ClockLine {
  double offset_s = 0;  // a
  double drift = 0;     // s (dimensionless: 50e-6 is 50 ppm fast)
  double host_time(double device_s) const { return device_s + offset_s + drift * device_s; }
};

struct ClockTranslationStats {
  std::size_t points = 0;
  double delay_s = 0;   // median delay above the line
  double jitter_s = 0;  // robust spread of the delays
  // The 5th percentile of the delays: how closely the fastest deliveries hug the line, and so how
  // well they pin it (the error of a translated time, beyond the latency every sample shares).
  double floor_s = 0;
};

class OneWayClockTranslation {
 public:
  // A sample's device stamp and the host's receive time, device stamps increasing (a stamp that
  // does not increase — the device restarted — starts the translation again).
  void add(double device_s, double receive_s);
  // The line (none before two points).
  std::optional<ClockLine> line() const;
  ClockTranslationStats stats() const;

 private:
  struct Point {
    double d, y;
  };
  std::vector<Point> hull_;    // the lower hull, device time increasing
  std::vector<Point> points_;  // every point, for the statistics
  double sum_d_ = 0;
};

}  // namespace calbench::devices::nodes::serial
