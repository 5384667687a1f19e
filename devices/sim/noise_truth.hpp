#pragma once
// The stochastic errors of a simulated node's sensor (NoiseTruth, node_truth.hpp
// has its terms) made sample by sample, so an Allan analysis of what it
// produces is checked against them; the ADC's quantisation the node's rounding
// to counts adds on its own (Q = Δ·τ0/√12 for a step of Δ = 1/S units).
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <optional>
#include <vector>

#include "devices/sim/node_truth.hpp"

namespace calbench::devices::sim {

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
  // The slow processes start in a stationary state drawn from `start_seed` when
  // given (a node's own, the same at every step), else from `seed`'s stream.
  NoiseProcess(const NoiseTruth& truth, double rate_hz, std::uint64_t seed,
               std::optional<std::uint64_t> start_seed = std::nullopt);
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

// A node's noise as it streams, both sensors, in their units (g, °/s): the
// processes begin at the node's own stationary state at every reseed and
// evolve from the reseed's stream, so a step of the simulated bench repeats
// exactly however the run before it went (a resumed run gives an
// uninterrupted one's samples). Built when the first sample at a rate is
// asked for; nothing at all for a node whose truth has no noise.
class NodeNoise {
 public:
  void reseed(std::uint64_t seed);
  void next(const NodeTruth& truth, double rate_hz, Eigen::Vector3d& accel, Eigen::Vector3d& gyro);

 private:
  std::uint64_t seed_ = 0;
  double rate_hz_ = 0;
  std::optional<NoiseProcess> accel_, gyro_;
};

// A still capture of one sensor: `seconds` at `rate_hz` of the counts it gives
// `physical` (g or °/s) with its noise, rounded as the ADC rounds (per axis).
std::array<std::vector<double>, 3> still_capture(const SensorTruth& sensor, const NoiseTruth& noise,
                                                 const Eigen::Vector3d& physical, double rate_hz, double seconds,
                                                 std::uint64_t seed);

// The quantisation term the ADC adds, u·s: one count (1/S units) over a sample, /√12.
Eigen::Vector3d quantisation(const SensorTruth& sensor, double rate_hz);

}  // namespace calbench::devices::sim
