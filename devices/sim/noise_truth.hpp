#pragma once
// The stochastic errors of a simulated node's sensor, per axis, in the
// sensor's unit u (g or °/s) and seconds — the terms of IEEE Std 952 Annex C,
// so an Allan analysis of what it produces is checked against them:
//
//   white noise      N, u·√s (= u/√Hz):  each sample N/√τ0
//   bias instability B, u: flicker, rate PSD B²/(2πf) between flicker_low_hz and
//                    flicker_high_hz, made of first-order Gauss–Markov processes,
//                    two per decade of corner frequency, each of variance B²·ln 10/(2π)
//                    (the sum of Lorentzians at p per decade is ≈ p·σ²/(2f·ln 10))
//   random walk      K, u/√s:  b ← b + K·√τ0·w
//
// and the ADC's quantisation, which the node's rounding to counts adds on its
// own (Q = Δ·τ0/√12 for a step of Δ = 1/S units).
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <vector>

#include "devices/sim/node_truth.hpp"

namespace calbench::devices::sim {

struct NoiseTruth {
  Eigen::Vector3d white = Eigen::Vector3d::Zero();        // N
  Eigen::Vector3d instability = Eigen::Vector3d::Zero();  // B
  Eigen::Vector3d random_walk = Eigen::Vector3d::Zero();  // K
  double flicker_low_hz = 1e-5, flicker_high_hz = 1;
  bool any() const { return !white.isZero(0) || !instability.isZero(0) || !random_walk.isZero(0); }
};

// Standard normal numbers from splitmix64 by Box–Muller: a generator without a
// state array, cheap enough for hours of samples at 1 kHz (and under a sanitizer).
class FastNormal {
 public:
  explicit FastNormal(std::uint64_t seed) : state_(seed) {}
  double operator()();

 private:
  std::uint64_t next_u64();
  std::uint64_t state_;
  double spare_ = 0;
  bool has_spare_ = false;
};

// One sensor's noise as time passes at a fixed rate: the processes' state. A
// Gauss–Markov process whose correlation time spans many samples is stepped
// every D samples (φ^D, held between), D a hundredth of its correlation time:
// below its corner it is the same process, and above it the white noise is
// orders of magnitude larger.
class NoiseProcess {
 public:
  NoiseProcess(const NoiseTruth& truth, double rate_hz, std::uint64_t seed);
  // The next sample's error, u.
  Eigen::Vector3d next();

 private:
  NoiseTruth truth_;
  double dt_;
  struct Markov {
    double phi, drive;  // x ← φ·x + drive·w, once every `every` samples
    std::size_t every;
  };
  std::vector<Markov> markov_;  // the flicker's processes (their shape; scaled per axis by B)
  std::vector<Eigen::Vector3d> markov_state_;
  Eigen::Vector3d walk_ = Eigen::Vector3d::Zero();
  std::size_t step_ = 0;
  FastNormal normal_;
};

// A still capture of one sensor: `seconds` at `rate_hz` of the counts it gives
// `physical` (g or °/s) with its noise, rounded as the ADC rounds (per axis).
std::array<std::vector<double>, 3> still_capture(const SensorTruth& sensor, const NoiseTruth& noise,
                                                 const Eigen::Vector3d& physical, double rate_hz, double seconds,
                                                 std::uint64_t seed);

// The quantisation term the ADC adds, u·s: one count (1/S units) over a sample, /√12.
Eigen::Vector3d quantisation(const SensorTruth& sensor, double rate_hz);

}  // namespace calbench::devices::sim
