#include "bench/engine/live_allan.hpp"

#include <algorithm>
#include <cmath>

#include "calib/allan.hpp"

namespace calbench::bench {

LiveAllan::LiveAllan(double rate_hz, const calib::Datasheet* accel, const calib::Datasheet* gyro)
    : per_block_(static_cast<std::size_t>(std::max(1.0, std::round(rate_hz)))) {
  for (int c = 0; c < 6; ++c) {
    const calib::Datasheet* d = c < 3 ? accel : gyro;
    const double s = d ? d->sensitivity[c % 3] : 0;
    in_units_[static_cast<std::size_t>(c)] = s > 0;
    scale_[static_cast<std::size_t>(c)] = s > 0 ? 1 / s : 1;
  }
}

void LiveAllan::add(const std::array<double, 6>& counts) {
  for (std::size_t c = 0; c < 6; ++c) sum_[c] += counts[c];
  ++samples_;
  if (++in_block_ < per_block_) return;
  for (std::size_t c = 0; c < 6; ++c) {
    means_[c].push_back(sum_[c] / static_cast<double>(per_block_) * scale_[c]);
    sum_[c] = 0;
  }
  in_block_ = 0;
}

std::vector<NoiseProgress::Axis> LiveAllan::curves() const {
  std::vector<NoiseProgress::Axis> out;
  if (means_[0].size() < 20) return out;  // allan_deviation's least: τ up to 2 s
  calib::AllanOptions o;
  o.per_decade = 10;
  o.full_overlap = true;  // a few thousand blocks at most
  for (std::size_t c = 0; c < 6; ++c) {
    NoiseProgress::Axis a;
    a.sensor = c < 3 ? "accel" : "gyro";
    a.unit = !in_units_[c] ? "counts" : c < 3 ? "g" : "deg/s";
    a.axis = static_cast<int>(c % 3);
    for (const auto& p : calib::allan_deviation(means_[c], 1.0, o)) {
      a.tau_s.push_back(p.tau_s);
      a.adev.push_back(p.adev);
    }
    out.push_back(std::move(a));
  }
  return out;
}

}  // namespace calbench::bench
