#pragma once
// The fleet view: every node's recommended calibration reduced to per-axis
// sensitivity S_i and offset O_i (paper eq. 6), compared with the datasheet
// and with the other nodes.
//
// Effective S and O of any model: around the datasheet offset r0, for axis i,
//   S_i = 1 / (∂M_i/∂V_i)   (central difference over ±S_ds,i / 2 counts)
//   O_i = r0_i − M_i(r0) · S_i
// which is exact for the linear and matrix models' diagonal and the slope of
// the piecewise segment through zero.
//
// A node is flagged when a parameter is an outlier among the nodes (robust
// z = 0.6745 (x − median) / MAD above `robust_z` — Iglewicz and Hoaglin; with
// fewer than `min_nodes_for_outliers` nodes the MAD says too little, so only
// the datasheet counts) or off the datasheet by more than the tolerances.
#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "calib/sensor_model.hpp"
#include "reports/report_input.hpp"

namespace calbench::reports {

struct FleetOptions {
  double robust_z = 3.5;
  int min_nodes_for_outliers = 5;
  double sensitivity_tolerance_pct = 10;  // |S / S_ds − 1|
  double accel_offset_tolerance_g = 0.1;  // |O − O_ds| / S
  double gyro_offset_tolerance_dps = 10;
  std::optional<std::string> validate() const;
};

struct EffectiveLinear {
  Eigen::Vector3d sensitivity = Eigen::Vector3d::Ones(), offset = Eigen::Vector3d::Zero();
};
EffectiveLinear effective_linear(const calib::SensorModel& model, const calib::Datasheet& around);

struct FleetParameter {
  std::string sensor;  // "accel" / "gyro"
  std::string name;    // "S_x", "O_z"
  std::optional<double> datasheet;
  std::vector<std::optional<double>> values;  // per node, in ReportInput order
  double median = 0, min = 0, max = 0;
};

struct FleetNode {
  std::string serial, accel_method, gyro_method;
  std::vector<std::string> flags;  // why it stands out
};

struct Fleet {
  std::vector<FleetParameter> parameters;
  std::vector<FleetNode> nodes;
};

Fleet analyse_fleet(const ReportInput& input, const FleetOptions& options = {});

}  // namespace calbench::reports
