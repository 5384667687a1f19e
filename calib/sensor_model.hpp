#pragma once
// Sensor models: how raw counts V of one 3-axis sensor map to the physical
// quantity (g for an accelerometer, deg/s for a gyroscope).
//
//   PerAxisLinear  (paper eq. 6)     M_i = (V_i - O_i) / S_i
//   Piecewise      (paper eq. 10)    M_i = knot interpolation of V_i, the end
//                                    segments extended beyond the outer knots
//   MatrixModel    (beyond the paper) u_i = (V_i - b_i) / n_i          (n: fixed normaliser)
//                                    w_i = u_i + q_i u_i^2 + c_i u_i^3 (per-axis non-linearity)
//                                    M   = T·K · w                     (3x3: scale, misalignment,
//                                                                      cross-axis; stored as one matrix)
//
// The matrix model is written once, templated on the scalar, so the Ceres cost
// functions differentiate exactly the code that later applies the calibration.
#include <Eigen/Core>
#include <array>
#include <string>
#include <variant>
#include <vector>

namespace calbench::calib {

struct PerAxisLinear {
  Eigen::Vector3d sensitivity = Eigen::Vector3d::Ones();  // counts per unit
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();       // counts
};

struct PiecewiseAxis {
  std::vector<double> counts;  // knot positions, strictly increasing
  std::vector<double> values;  // physical value at each knot
};

struct Piecewise {
  std::array<PiecewiseAxis, 3> axes;
};

struct MatrixModel {
  Eigen::Matrix3d matrix = Eigen::Matrix3d::Identity();  // T·K
  Eigen::Vector3d bias = Eigen::Vector3d::Zero();        // counts
  Eigen::Vector3d normaliser = Eigen::Vector3d::Ones();  // counts per unit, fixed before the fit
  Eigen::Vector3d quadratic = Eigen::Vector3d::Zero();   // q_i
  Eigen::Vector3d cubic = Eigen::Vector3d::Zero();       // c_i
};

using SensorModel = std::variant<PerAxisLinear, Piecewise, MatrixModel>;

// The matrix model on any scalar (double or ceres::Jet). Parameter layout:
// m: 9 values, row-major; b: 3; q, c: 3 each (may be null for a linear model).
template <typename T>
void apply_matrix_model(const T* m, const T* b, const T* q, const T* c, const double* normaliser, const double* raw,
                        T* out) {
  T w[3];
  for (int i = 0; i < 3; ++i) {
    const T u = (T(raw[i]) - b[i]) / T(normaliser[i]);
    w[i] = u;
    if (q) w[i] += q[i] * u * u;
    if (c) w[i] += c[i] * u * u * u;
  }
  for (int r = 0; r < 3; ++r) out[r] = m[3 * r] * w[0] + m[3 * r + 1] * w[1] + m[3 * r + 2] * w[2];
}

double apply_piecewise_axis(const PiecewiseAxis& axis, double counts);

// Calibrated value of one raw sample.
Eigen::Vector3d calibrate(const SensorModel& model, const Eigen::Vector3d& raw);

// Why a model cannot be applied, or "" when it can: every parameter finite and
// every raw value an ADC can give (probed at 0 and ±2^31 counts per axis)
// calibrated to a finite value. A file that passes its checksum can still
// hold such a model (written by another tool, or a sensitivity of 1e-320), and
// applying it would silently fill a recording with infinities.
std::string model_problem(const SensorModel& model);

// Name of the model kind as written in calibration files.
const char* model_kind(const SensorModel& model);

}  // namespace calbench::calib
