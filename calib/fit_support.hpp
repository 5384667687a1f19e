#pragma once
// Small pieces the methods share. Internal to calib/.
#include <Eigen/Core>
#include <string>
#include <vector>

#include "calib/fit_result.hpp"
#include "calib/observations.hpp"

namespace calbench::calib::detail {

inline constexpr const char* kAxis[3] = {"x", "y", "z"};

// One reference level on one axis: a known value and the mean raw counts there.
struct AxisPoint {
  double value = 0;  // g or deg/s
  double counts = 0;
  std::string segment;
};

// Fit segments of a sensor: static segments with a known direction for the
// accelerometer; rate and rotation segments for the gyroscope.
bool is_fit(const SegmentObservation& s);

// Points for a per-axis fit of `axis`, where that axis is the one being
// excited (|value_axis| >= 0.9·|value|). The gyroscope adds one pooled
// zero-rate point from the static segments when it has fewer than two rates.
std::vector<AxisPoint> principal_axis_points(const Observations& obs, Sensor sensor, int axis);

// Least-squares line counts = offset + sensitivity·value (exact for 2 points).
struct Line {
  double sensitivity = 0;
  double offset = 0;
};
Line fit_line(const std::vector<AxisPoint>& pts);

// Pooled zero-rate point from all static fit segments (gyroscope bias).
bool zero_rate_point(const Observations& obs, int axis, AxisPoint& out);

// Residuals of a model over the sensor's fit segments: accelerometer known
// directions give a − e (3 values), unknown ones |a| − 1; gyroscope segments
// give mean rate − reference (3 values).
ResidualStats fit_residuals(const SensorModel& model, Sensor sensor, const Observations& obs);

// Mean of the calibrated samples (exact for non-linear models too).
Eigen::Vector3d calibrated_mean(const SensorModel& model, const std::vector<Eigen::Vector3d>& raw);
// Trapezoidal integral of the calibrated gyro over the segment (eq. 3), deg.
Eigen::Vector3d calibrated_integral(const SensorModel& model, const SegmentObservation& seg);
// Calibrated mean rate over a segment as its reference defines it (deg/s).
Eigen::Vector3d calibrated_mean_rate(const SensorModel& model, const SegmentObservation& seg);

std::string fmt_vec(const Eigen::Vector3d& v, int precision = 3);

// Sorts the segment names and drops repeats (a segment may serve several axes).
void sort_unique(std::vector<std::string>& names);

}  // namespace calbench::calib::detail
