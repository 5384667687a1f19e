#pragma once
// A long still capture's Allan deviation as it grows, for the time a noise
// step runs (the station page and `run` show it): each channel's samples are
// summed into 1 s blocks, and the overlapping Allan deviation of the block
// means (calib/allan.hpp at a rate of 1 Hz) is σ(τ) at τ = 1, 2, 3 … s with
// clusters starting every second — the full analysis at the finish starts
// them at every sample and reaches down to one sample's τ. Memory is 8 bytes
// a channel a second (2 h: 58 KB a channel), whatever the rate.
#include <array>
#include <cstddef>
#include <vector>

#include "bench/engine/run_events.hpp"
#include "calib/references.hpp"

namespace calbench::bench {

class LiveAllan {
 public:
  // `rate_hz` the node's; the datasheets give the units (their 1/S), none: counts.
  LiveAllan(double rate_hz, const calib::Datasheet* accel, const calib::Datasheet* gyro);
  void add(const std::array<double, 6>& counts);
  std::size_t samples() const { return samples_; }
  // The curve so far, every axis (none until 10 blocks are in).
  std::vector<NoiseProgress::Axis> curves() const;

 private:
  std::size_t per_block_;
  std::array<double, 6> scale_{}, sum_{};
  std::array<bool, 6> in_units_{};
  std::size_t in_block_ = 0, samples_ = 0;
  std::array<std::vector<double>, 6> means_;
};

}  // namespace calbench::bench
