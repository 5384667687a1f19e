#pragma once
// The true error model of a simulated node's sensors (the paper's §4 error
// sources): for a physical vector p (g, or deg/s) in the node's frame,
//
//   u   = C · p                         C: cross-axis sensitivity and misalignment
//   f_i = u_i + q_i u_i² + c_i u_i³     per-axis non-linearity (u in full-scale units)
//   V_i = clamp(round(O_i + S_i·f_i + noise), ADC range)
//
// Tests and fixtures draw nodes from this so that every fit can be checked
// against the parameters that produced the data.
#include <Eigen/Core>
#include <random>
#include <string>

#include "calib/references.hpp"

namespace calbench::devices::sim {

struct SensorTruth {
  Eigen::Matrix3d coupling = Eigen::Matrix3d::Identity();  // C
  Eigen::Vector3d sensitivity = Eigen::Vector3d::Ones();   // S, counts per unit
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();        // O, counts
  Eigen::Vector3d quadratic = Eigen::Vector3d::Zero();     // q_i
  Eigen::Vector3d cubic = Eigen::Vector3d::Zero();         // c_i
  double full_scale = 1;                                   // unit of u in the non-linearity
  double noise_counts = 0;                                 // white noise, standard deviation
  double adc_min = 0, adc_max = 4095;

  // Noise-free, unquantised counts for a physical vector.
  Eigen::Vector3d ideal_counts(const Eigen::Vector3d& physical) const;
  // One sample: noise, rounding and the ADC rails.
  Eigen::Vector3d sample(const Eigen::Vector3d& physical, std::mt19937_64& rng) const;
};

struct NodeTruth {
  std::string serial = "SIM0001";
  std::string model = "simnode-1";
  std::string firmware = "sim";
  SensorTruth accel, gyro;
  calib::Datasheet accel_datasheet, gyro_datasheet;

  calib::NodeInfo info() const;
};

// A 12-bit node like the paper's TEMPO 3.1 with the error sources of §4,
// drawn at random around the datasheet: sensitivity ±4 %, offset ±40 counts,
// cross-axis ~0.5 %, misalignment ~0.5°, non-linearity up to ~2 % of full scale.
NodeTruth paper_node(std::uint64_t seed, const std::string& serial = "SIM0001");

// A node with no error source but noise: datasheet values are the truth.
NodeTruth ideal_node(double noise_counts = 0);

}  // namespace calbench::devices::sim
