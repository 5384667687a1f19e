#include "devices/sim/noise_truth.hpp"

#include <algorithm>
#include <cmath>

namespace calbench::devices::sim {

namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr int kPerDecade = 2;
}  // namespace

NoiseProcess::NoiseProcess(const NoiseTruth& truth, double rate_hz, std::mt19937_64& rng)
    : truth_(truth), dt_(1 / rate_hz) {
  // Unit-variance shapes; each axis's B scales them: variance B²·ln 10/(2π) per process.
  const double unit_sd = std::sqrt(std::log(10.0) / (kPerDecade * kPi));
  if (!truth.instability.isZero(0) && truth.flicker_high_hz > truth.flicker_low_hz) {
    const int count =
        static_cast<int>(std::ceil(kPerDecade * std::log10(truth.flicker_high_hz / truth.flicker_low_hz))) + 1;
    for (int i = 0; i < count; ++i) {
      const double fc = truth.flicker_low_hz * std::pow(10.0, static_cast<double>(i) / kPerDecade);
      const double tau_c = 1 / (2 * kPi * fc);
      const double phi = std::exp(-dt_ / tau_c);
      markov_.push_back({phi, unit_sd * std::sqrt(1 - phi * phi)});
      // Started in their stationary state: the capture does not begin at a special moment.
      Eigen::Vector3d x;
      for (int a = 0; a < 3; ++a) x[a] = unit_sd * normal_(rng);
      markov_state_.push_back(x);
    }
  }
}

Eigen::Vector3d NoiseProcess::next(std::mt19937_64& rng) {
  Eigen::Vector3d e = Eigen::Vector3d::Zero();
  const double white_sd = 1 / std::sqrt(dt_);
  const double walk_sd = std::sqrt(dt_);
  for (int a = 0; a < 3; ++a) {
    double flicker = 0;
    for (std::size_t i = 0; i < markov_.size(); ++i) {
      double& x = markov_state_[i][a];
      x = markov_[i].phi * x + markov_[i].drive * normal_(rng);
      flicker += x;
    }
    if (truth_.random_walk[a] != 0) walk_[a] += truth_.random_walk[a] * walk_sd * normal_(rng);
    e[a] = truth_.white[a] * white_sd * normal_(rng) + truth_.instability[a] * flicker + walk_[a];
  }
  return e;
}

std::array<std::vector<double>, 3> still_capture(const SensorTruth& sensor, const NoiseTruth& noise,
                                                 const Eigen::Vector3d& physical, double rate_hz, double seconds,
                                                 std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  NoiseProcess process(noise, rate_hz, rng);
  const auto n = static_cast<std::size_t>(std::llround(seconds * rate_hz));
  const Eigen::Vector3d ideal = sensor.ideal_counts(physical);
  std::array<std::vector<double>, 3> out;
  for (auto& axis : out) axis.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    const Eigen::Vector3d v = ideal + sensor.sensitivity.cwiseProduct(process.next(rng));
    for (int a = 0; a < 3; ++a)
      out[static_cast<std::size_t>(a)][k] = std::clamp(std::round(v[a]), sensor.adc_min, sensor.adc_max);
  }
  return out;
}

Eigen::Vector3d quantisation(const SensorTruth& sensor, double rate_hz) {
  return sensor.sensitivity.cwiseInverse() / (rate_hz * std::sqrt(12.0));
}

}  // namespace calbench::devices::sim
