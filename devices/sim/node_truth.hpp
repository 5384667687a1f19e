#pragma once
// The true error model of a simulated node's sensors (the paper's §4 error
// sources): for a physical vector p (g, or deg/s) in the node's frame,
//
//   u   = C · p                         C: cross-axis sensitivity and misalignment
//   f_i = u_i + q_i u_i² + c_i u_i³     per-axis non-linearity (u in full-scale units)
//   V_i = clamp(round(O_i + β_i(ΔT) + h_i·x + S_i·(1 + σ_i(ΔT))·f_i + noise), ADC range)
//
// with ΔT = T − T_ref the node's temperature from where O and S hold,
// β_i(ΔT) = Σ_k bias_tc[k-1]_i ΔT^k (counts) and σ_i(ΔT) = Σ_k scale_tc[k-1]_i ΔT^k
// (relative), k = 1..3, and a hysteresis: x ∈ [−1, 1] follows the sign of the
// temperature's last change (+1 after warming, −1 after cooling; node_truth's
// HysteresisState), so warming and cooling through one temperature differ by 2·h_i.
//
// Tests and fixtures draw nodes from this so that every fit can be checked
// against the parameters that produced the data.
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <optional>
#include <random>
#include <string>

#include "calib/references.hpp"

namespace calbench::devices::sim {

// How a sensor's bias and scale move with temperature (all zero: they do not).
struct ThermalTruth {
  double reference_c = 25;  // where offset and sensitivity hold
  std::array<Eigen::Vector3d, 3> bias_tc{Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(),
                                         Eigen::Vector3d::Zero()};  // counts / °C^k, k = 1, 2, 3
  std::array<Eigen::Vector3d, 3> scale_tc{Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(),
                                          Eigen::Vector3d::Zero()};  // relative / °C^k
  Eigen::Vector3d hysteresis_counts = Eigen::Vector3d::Zero();       // h_i
  // β(ΔT) + h·x and σ(ΔT) at a temperature.
  Eigen::Vector3d bias_shift(double temp_c, double hysteresis_state) const;
  Eigen::Vector3d scale_shift(double temp_c) const;
};

// The hysteresis state x: it moves toward +1 while the temperature rises and
// toward −1 while it falls, by |ΔT| / width_c of the way (a play of width_c).
struct HysteresisState {
  double x = 0, width_c = 3;
  std::optional<double> last_c;
  double update(double temp_c);
};

// The stochastic errors of a sensor beyond its white noise, per axis, in the
// sensor's unit u (g or °/s) and seconds — the terms of IEEE Std 952 Annex C
// (noise_truth.hpp simulates them):
//
//   white noise      N, u·√s (= u/√Hz):  each sample N/√τ0
//   bias instability B, u: flicker, rate PSD B²/(2πf) between flicker_low_hz and
//                    flicker_high_hz, made of first-order Gauss–Markov processes,
//                    two per decade of corner frequency, each of variance B²·ln 10/(2π)
//                    (the sum of Lorentzians at p per decade is ≈ p·σ²/(2f·ln 10))
//   random walk      K, u/√s:  b ← b + K·√τ0·w
//
// A simulated node's white noise is its SensorTruth::noise_counts (per sample,
// whatever the rate), so its NoiseTruth::white is 0 and its density at a rate r
// is noise_counts / (S·√r).
struct NoiseTruth {
  Eigen::Vector3d white = Eigen::Vector3d::Zero();        // N
  Eigen::Vector3d instability = Eigen::Vector3d::Zero();  // B
  Eigen::Vector3d random_walk = Eigen::Vector3d::Zero();  // K
  double flicker_low_hz = 1e-5, flicker_high_hz = 1;
  std::uint64_t start_seed = 0;  // the processes' stationary state at the start of every step (a node's)
  bool any() const { return !white.isZero(0) || !instability.isZero(0) || !random_walk.isZero(0); }
};

struct SensorTruth {
  Eigen::Matrix3d coupling = Eigen::Matrix3d::Identity();  // C
  Eigen::Vector3d sensitivity = Eigen::Vector3d::Ones();   // S, counts per unit
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();        // O, counts
  Eigen::Vector3d quadratic = Eigen::Vector3d::Zero();     // q_i
  Eigen::Vector3d cubic = Eigen::Vector3d::Zero();         // c_i
  double full_scale = 1;                                   // unit of u in the non-linearity
  double noise_counts = 0;                                 // white noise, standard deviation
  double adc_min = 0, adc_max = 4095;
  ThermalTruth thermal;

  // Noise-free, unquantised counts for a physical vector (at the reference temperature, or at temp_c).
  Eigen::Vector3d ideal_counts(const Eigen::Vector3d& physical) const;
  Eigen::Vector3d ideal_counts(const Eigen::Vector3d& physical, double temp_c, double hysteresis_state = 0) const;
  // One sample: noise, rounding and the ADC rails.
  Eigen::Vector3d sample(const Eigen::Vector3d& physical, std::mt19937_64& rng) const;
  // `drift` (u) is the slow noise (NodeNoise) added before the white noise and the rounding.
  Eigen::Vector3d sample(const Eigen::Vector3d& physical, std::mt19937_64& rng, double temp_c, double hysteresis_state,
                         const Eigen::Vector3d& drift = Eigen::Vector3d::Zero()) const;
};

struct NodeTruth {
  std::string serial = "SIM0001";
  std::string model = "simnode-1";
  std::string firmware = "sim";
  SensorTruth accel, gyro;
  NoiseTruth accel_noise, gyro_noise;  // beyond the white noise (draw_noise); none: zero
  calib::Datasheet accel_datasheet, gyro_datasheet;

  calib::NodeInfo info() const;
};

// A 12-bit node like the paper's TEMPO 3.1 with the error sources of §4,
// drawn at random around the datasheet: sensitivity ±4 %, offset ±40 counts,
// cross-axis ~0.5 %, misalignment ~0.5°, non-linearity up to ~2 % of full scale.
NodeTruth paper_node(std::uint64_t seed, const std::string& serial = "SIM0001");

// Temperature coefficients like a MEMS part's, drawn from their own stream
// (paper_node's other draws stay as they were): accelerometer bias 0.15–0.3
// counts/°C (0.4–0.7 mg/°C) with curvature, scale 1–2·10⁻⁴/°C; gyroscope bias
// 0.03–0.06 counts/°C (0.01–0.02 °/s/°C), scale 2–4·10⁻⁴/°C. With `hysteresis`,
// the gyroscope's bias differs by ~0.1 °/s between warming and cooling (and the
// accelerometer's by ~1 mg), as analog devices' notes show.
void draw_thermal(NodeTruth& node, std::uint64_t seed, bool hysteresis);

// Bias instability and random walk like a consumer MEMS part's, drawn from
// their own stream (the other draws stay as they were), each axis within ±25 %
// of: accelerometer B 0.03 mg, K 3·10⁻⁶ g/√s; gyroscope B 0.008 °/s (29 °/h),
// K 2·10⁻⁴ °/s/√s; flicker from 10⁻⁴ Hz to 1 Hz. At the default 200 Hz the
// white noise still dominates every capture of a calibration (a ~1 % rise in
// its spread); over a long still capture at the node's full rate the flat
// minimum and the random walk's slope show.
void draw_noise(NodeTruth& node, std::uint64_t seed);

// A node with no error source but noise: datasheet values are the truth.
NodeTruth ideal_node(double noise_counts = 0);

}  // namespace calbench::devices::sim
