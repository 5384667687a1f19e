#include "devices/sim/node_truth.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numbers>

namespace calbench::devices::sim {

Eigen::Vector3d ThermalTruth::bias_shift(double temp_c, double hysteresis_state) const {
  const double d = temp_c - reference_c;
  return bias_tc[0] * d + bias_tc[1] * d * d + bias_tc[2] * d * d * d + hysteresis_counts * hysteresis_state;
}

Eigen::Vector3d ThermalTruth::scale_shift(double temp_c) const {
  const double d = temp_c - reference_c;
  return scale_tc[0] * d + scale_tc[1] * d * d + scale_tc[2] * d * d * d;
}

double HysteresisState::update(double temp_c) {
  if (last_c) {
    const double change = temp_c - *last_c;
    const double share = std::min(1.0, std::abs(change) / width_c);
    if (change != 0) x += ((change > 0 ? 1.0 : -1.0) - x) * share;
  }
  last_c = temp_c;
  return x;
}

Eigen::Vector3d SensorTruth::ideal_counts(const Eigen::Vector3d& physical) const {
  return ideal_counts(physical, thermal.reference_c, 0);
}

Eigen::Vector3d SensorTruth::ideal_counts(const Eigen::Vector3d& physical, double temp_c,
                                          double hysteresis_state) const {
  const Eigen::Vector3d u = coupling * physical / full_scale;
  const Eigen::Vector3d bias = thermal.bias_shift(temp_c, hysteresis_state), scale = thermal.scale_shift(temp_c);
  Eigen::Vector3d v;
  for (int i = 0; i < 3; ++i) {
    const double f = u[i] + quadratic[i] * u[i] * u[i] + cubic[i] * u[i] * u[i] * u[i];
    v[i] = offset[i] + bias[i] + sensitivity[i] * (1 + scale[i]) * full_scale * f;
  }
  return v;
}

Eigen::Vector3d SensorTruth::sample(const Eigen::Vector3d& physical, std::mt19937_64& rng) const {
  return sample(physical, rng, thermal.reference_c, 0);
}

Eigen::Vector3d SensorTruth::sample(const Eigen::Vector3d& physical, std::mt19937_64& rng, double temp_c,
                                    double hysteresis_state, const Eigen::Vector3d& drift) const {
  std::normal_distribution<double> noise(0.0, noise_counts);
  Eigen::Vector3d v = ideal_counts(physical, temp_c, hysteresis_state) + sensitivity.cwiseProduct(drift);
  for (int i = 0; i < 3; ++i) {
    const double n = noise_counts > 0 ? noise(rng) : 0.0;
    v[i] = std::clamp(std::round(v[i] + n), adc_min, adc_max);
  }
  return v;
}

calib::NodeInfo NodeTruth::info() const {
  calib::NodeInfo n;
  n.serial = serial;
  n.model = model;
  n.firmware = firmware;
  n.accel_datasheet = accel_datasheet;
  n.gyro_datasheet = gyro_datasheet;
  n.adc = calib::AdcRange{accel.adc_min, accel.adc_max};
  return n;
}

namespace {

Eigen::Matrix3d coupling(std::mt19937_64& rng, double cross, double misalign_deg) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Matrix3d c = Eigen::Matrix3d::Identity();
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k)
      if (r != k) c(r, k) = cross * n(rng);
  // Drawn one by one: the order of a constructor's arguments is the compiler's
  // choice, and a seed must give the same node with every compiler (this is
  // the order GCC took, so the bundled recordings stay as they are).
  const double az = n(rng), ay = n(rng), ax = n(rng);
  const Eigen::Vector3d axis = Eigen::Vector3d(ax, ay, az).normalized();
  const double angle = misalign_deg * std::numbers::pi / 180 * std::abs(n(rng));
  return c * Eigen::AngleAxisd(angle, axis).toRotationMatrix();
}

}  // namespace

NodeTruth paper_node(std::uint64_t seed, const std::string& serial) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  NodeTruth t;
  t.serial = serial;
  t.accel_datasheet = {Eigen::Vector3d::Constant(409.6), Eigen::Vector3d::Constant(2048)};
  t.gyro_datasheet = {Eigen::Vector3d::Constant(2.73), Eigen::Vector3d::Constant(2048)};
  auto& a = t.accel;
  a.full_scale = 2.0;  // ±2 g part: the non-linearity is a fraction of full scale
  for (int i = 0; i < 3; ++i) {
    a.sensitivity[i] = 409.6 * (1 + 0.04 * u(rng));
    a.offset[i] = 2048 + 40 * u(rng);
    a.quadratic[i] = 0.01 * u(rng);
    a.cubic[i] = -0.03 + 0.01 * u(rng);
  }
  a.coupling = coupling(rng, 0.003, 0.3);
  a.noise_counts = 1.5;
  auto& g = t.gyro;
  g.full_scale = 300.0;
  for (int i = 0; i < 3; ++i) {
    g.sensitivity[i] = 2.73 * (1 + 0.05 * u(rng));
    g.offset[i] = 2048 + 30 * u(rng);
    g.quadratic[i] = 0.002 * u(rng);
    g.cubic[i] = 0.002 * u(rng);
  }
  g.coupling = coupling(rng, 0.004, 0.5);
  g.noise_counts = 1.0;
  return t;
}

void draw_thermal(NodeTruth& node, std::uint64_t seed, bool hysteresis) {
  std::mt19937_64 rng(seed * 6364136223846793005ull + 1442695040888963407ull);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  // A magnitude between lo and hi with a random sign.
  auto signed_in = [&](double lo, double hi) {
    const double s = u(rng);
    return (s < 0 ? -1 : 1) * (lo + (hi - lo) * std::abs(u(rng)));
  };
  for (SensorTruth* s : {&node.accel, &node.gyro}) {
    const bool accel = s == &node.accel;
    auto& th = s->thermal;
    for (int i = 0; i < 3; ++i) {
      th.bias_tc[0][i] = accel ? signed_in(0.15, 0.3) : signed_in(0.03, 0.06);
      th.bias_tc[1][i] = (accel ? 0.004 : 0.0008) * u(rng);
      th.bias_tc[2][i] = (accel ? 4e-5 : 8e-6) * u(rng);
      th.scale_tc[0][i] = accel ? signed_in(1e-4, 2e-4) : signed_in(2e-4, 4e-4);
      th.scale_tc[1][i] = (accel ? 2e-6 : 4e-6) * u(rng);
      th.hysteresis_counts[i] = hysteresis ? (accel ? 0.2 : 0.137) * (0.75 + 0.25 * std::abs(u(rng))) : 0.0;
    }
  }
}

void draw_noise(NodeTruth& node, std::uint64_t seed) {
  std::mt19937_64 rng(seed * 2862933555777941757ull + 3037000493ull);
  std::uniform_real_distribution<double> u(0.75, 1.25);
  auto draw = [&](NoiseTruth& n, double instability, double random_walk) {
    for (int i = 0; i < 3; ++i) {
      n.instability[i] = instability * u(rng);
      n.random_walk[i] = random_walk * u(rng);
    }
    n.flicker_low_hz = 1e-4;
    n.flicker_high_hz = 1;
    n.start_seed = rng();
  };
  draw(node.accel_noise, 3e-5, 3e-6);
  draw(node.gyro_noise, 0.008, 2e-4);
}

NodeTruth ideal_node(double noise_counts) {
  NodeTruth t;
  t.accel_datasheet = {Eigen::Vector3d::Constant(409.6), Eigen::Vector3d::Constant(2048)};
  t.gyro_datasheet = {Eigen::Vector3d::Constant(2.73), Eigen::Vector3d::Constant(2048)};
  t.accel.sensitivity = t.accel_datasheet.sensitivity;
  t.accel.offset = t.accel_datasheet.offset;
  t.gyro.sensitivity = t.gyro_datasheet.sensitivity;
  t.gyro.offset = t.gyro_datasheet.offset;
  t.accel.noise_counts = noise_counts;
  t.gyro.noise_counts = noise_counts;
  return t;
}

}  // namespace calbench::devices::sim
