#include "devices/sim/noise_truth.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace calbench::devices::sim {

namespace {
constexpr double kPi = std::numbers::pi;
constexpr int kPerDecade = 2;
}  // namespace

std::uint64_t FastNormal::next_u64() {
  std::uint64_t z = (state_ += 0x9e3779b97f4a7c15ULL);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

double FastNormal::operator()() {
  if (has_spare_) {
    has_spare_ = false;
    return spare_;
  }
  // Two uniforms, the first in (0, 1] (its logarithm finite): 53 random bits each.
  const double u1 = (static_cast<double>(next_u64() >> 11) + 1) * 0x1.0p-53;
  const double u2 = static_cast<double>(next_u64() >> 11) * 0x1.0p-53;
  const double r = std::sqrt(-2 * std::log(u1));
  spare_ = r * std::sin(2 * kPi * u2);
  has_spare_ = true;
  return r * std::cos(2 * kPi * u2);
}

NoiseProcess::NoiseProcess(const NoiseTruth& truth, double rate_hz, std::uint64_t seed,
                           std::optional<std::uint64_t> start_seed)
    : truth_(truth), dt_(1 / rate_hz), normal_(seed) {
  std::optional<FastNormal> start;
  if (start_seed) start.emplace(*start_seed);
  // Unit-variance shapes; each axis's B scales them: variance B²·ln 10/(2π) per process.
  const double unit_sd = std::sqrt(std::log(10.0) / (kPerDecade * kPi));
  if (!truth.instability.isZero(0) && truth.flicker_high_hz > truth.flicker_low_hz) {
    const int count =
        static_cast<int>(std::ceil(kPerDecade * std::log10(truth.flicker_high_hz / truth.flicker_low_hz))) + 1;
    for (int i = 0; i < count; ++i) {
      const double fc = truth.flicker_low_hz * std::pow(10.0, static_cast<double>(i) / kPerDecade);
      const double tau_c = 1 / (2 * kPi * fc);
      const auto every = std::max<std::size_t>(1, static_cast<std::size_t>(tau_c / (100 * dt_)));
      const double phi = std::exp(-static_cast<double>(every) * dt_ / tau_c);
      markov_.push_back({phi, unit_sd * std::sqrt(1 - phi * phi), every});
      // Started in their stationary state: the capture does not begin at a special moment.
      Eigen::Vector3d x;
      for (int a = 0; a < 3; ++a) x[a] = unit_sd * (start ? (*start)() : normal_());
      markov_state_.push_back(x);
    }
  }
}

Eigen::Vector3d NoiseProcess::next() {
  Eigen::Vector3d e = Eigen::Vector3d::Zero();
  const double white_sd = 1 / std::sqrt(dt_);
  const double walk_sd = std::sqrt(dt_);
  for (std::size_t i = 0; i < markov_.size(); ++i)
    if (step_ % markov_[i].every == 0)
      for (int a = 0; a < 3; ++a) {
        double& x = markov_state_[i][a];
        x = markov_[i].phi * x + markov_[i].drive * normal_();
      }
  ++step_;
  for (int a = 0; a < 3; ++a) {
    double flicker = 0;
    for (const auto& x : markov_state_) flicker += x[a];
    if (truth_.random_walk[a] != 0) walk_[a] += truth_.random_walk[a] * walk_sd * normal_();
    e[a] = truth_.white[a] * white_sd * normal_() + truth_.instability[a] * flicker + walk_[a];
  }
  return e;
}

void NodeNoise::reseed(std::uint64_t seed) {
  seed_ = seed;
  accel_.reset();
  gyro_.reset();
}

void NodeNoise::next(const NodeTruth& truth, double rate_hz, Eigen::Vector3d& accel, Eigen::Vector3d& gyro) {
  if (!truth.accel_noise.any() && !truth.gyro_noise.any()) {
    accel.setZero();
    gyro.setZero();
    return;
  }
  if (!accel_ || rate_hz != rate_hz_) {
    rate_hz_ = rate_hz;
    accel_.emplace(truth.accel_noise, rate_hz, seed_ * 2 + 1, truth.accel_noise.start_seed);
    gyro_.emplace(truth.gyro_noise, rate_hz, seed_ * 2 + 2, truth.gyro_noise.start_seed);
  }
  accel = accel_->next();
  gyro = gyro_->next();
}

std::array<std::vector<double>, 3> still_capture(const SensorTruth& sensor, const NoiseTruth& noise,
                                                 const Eigen::Vector3d& physical, double rate_hz, double seconds,
                                                 std::uint64_t seed) {
  NoiseProcess process(noise, rate_hz, seed);
  const auto n = static_cast<std::size_t>(std::llround(seconds * rate_hz));
  const Eigen::Vector3d ideal = sensor.ideal_counts(physical);
  std::array<std::vector<double>, 3> out;
  for (auto& axis : out) axis.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    const Eigen::Vector3d v = ideal + sensor.sensitivity.cwiseProduct(process.next());
    for (int a = 0; a < 3; ++a)
      out[static_cast<std::size_t>(a)][k] = std::clamp(std::round(v[a]), sensor.adc_min, sensor.adc_max);
  }
  return out;
}

Eigen::Vector3d quantisation(const SensorTruth& sensor, double rate_hz) {
  return sensor.sensitivity.cwiseInverse() / (rate_hz * std::sqrt(12.0));
}

}  // namespace calbench::devices::sim
