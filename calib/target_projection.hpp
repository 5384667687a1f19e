#pragma once
// A calbench calibration projected onto what a downstream tool's model holds
// (Kalibr, OpenVINS, PX4, ArduPilot, imu_tk, ROS), and what is lost doing so.
//
// Input. Every target but imu_tk reads the node's counts V through an input
// conversion, the SI reading the node's driver hands it:
//     m_i = (V_i − Z_i) · u / N_i,     u = g0 (m/s² per g) or π/180 (rad/s per °/s)
// with Z, N the datasheet's offset and sensitivity (or, none being known,
// calbench's own per-axis fit, and the export says so). Kalibr and OpenVINS
// estimate the bias online and their files hold none, so for them Z is
// calbench's fitted bias. imu_tk reads raw counts (Z = 0, N = 1, u = 1).
//
// Affine part. calbench's section is first made affine in counts, at its
// reference temperature:       y = A·(V − b)     (g or °/s, calbench's frame)
// exactly for the per-axis linear model and the matrix model without
// non-linear terms; by least squares over the evaluation samples otherwise
// (the loss then shows what the non-linearity was worth). On the input, in SI:
//     y_SI = P_b·(m − o),   P_b = s·A·D⁻¹,   o = D·(b − Z),   D = diag(u/N),  s = g0 or π/180
//
// What each target keeps, y_t being the target's output in its own frame,
// y_SI = R·y_t with R the frame rotation the export states:
//   px4, ardupilot  accel y_t = (m − c(T) − o) ∘ diag(P_b)   (the off-diagonal terms are lost)
//                   gyro  y_t =  m − c(T) − o                (the gyroscope's scale is lost)
//                   c(T): the thermal bias polynomial; the thermal scale is lost. R = I.
//   kalibr, openvins  m_a = M_a·y_i, m_g = M_g·C_gyro_i·ω_i (bias: online), y_i = Rᵀ·y_b:
//                   P_b⁻¹ = M_a·Rᵀ (M_a lower-triangular: an LQ decomposition),
//                   then P_gb⁻¹·R = M_g·C_gyro_i (another); nothing but non-linearity and
//                   temperature is lost, the frame turns by R
//   imu_tk          y_t = T·K·(V − B): s·A = R·U (QR), U = T·K upper-triangular with T's unit
//                   diagonal (imu_tk's "body" frame); gyro T_g·K_g = Rᵀ·s·A_g
//   ros             imu_calib's y = SM·m − bias: SM = P_b, bias = P_b·o; R = I
//
// The target's model is then written back in calbench's terms (a matrix model
// on counts and, for PX4 and ArduPilot, a bias-only thermal correction), so it
// is scored as calbench's sections are, on the same segments: that score beside
// calbench's own is the projection loss.
#include <Eigen/Core>
#include <array>
#include <optional>
#include <string>
#include <vector>

#include "calib/calibration_file.hpp"
#include "calib/observations.hpp"

namespace calbench::calib {

enum class Target { kalibr, openvins, px4, ardupilot, imu_tk, ros };

struct TargetInfo {
  Target target;
  const char* name;     // as --format spells it
  const char* tool;     // as messages and files name the tool: "PX4", "ROS (imu_calib)"
  const char* summary;  // one line for --help
  bool reads_back;      // `calbench apply` reads the file back
};
const std::vector<TargetInfo>& targets();
std::optional<Target> parse_target(const std::string& name);
const char* to_string(Target target);
const char* tool_name(Target target);

inline constexpr double kStandardGravity = 9.80665;  // m/s², PX4's and ArduPilot's GRAVITY_MSS
inline constexpr const char* kTargetAxes = "XYZ";    // the tools' axis letters

struct ProjectionOptions {
  double gravity = kStandardGravity;  // m/s² per g of calbench's accelerometer unit
  int imu_index = -1;                 // the flight controller's IMU slot; -1: its first (PX4 0, ArduPilot 1)
  bool clamp = false;                 // write a value beyond the target's limit at the limit (the loss shows it)
  // The node's datasheet (counts per g or °/s, counts): the input conversion. None: calbench's own fit.
  std::optional<Datasheet> accel_datasheet, gyro_datasheet;
  std::string datasheet_source;  // where the datasheet came from, for the notes
  // Why the options cannot be used, or "".
  std::string validate(Target target) const;
};

// m_i = (V_i − zero_i) · si_per_unit / counts_per_unit_i
struct InputConversion {
  Eigen::Vector3d zero = Eigen::Vector3d::Zero();
  Eigen::Vector3d counts_per_unit = Eigen::Vector3d::Ones();
  double si_per_unit = 1;
  std::string unit;    // "m/s^2", "rad/s" or "counts"
  std::string source;  // "the datasheet (…)", "calbench's per-axis fit", …
  Eigen::Vector3d to_si(const Eigen::Vector3d& counts) const;
  Eigen::Matrix3d scale() const;  // D = diag(si_per_unit / counts_per_unit)
};

// A bias polynomial on the target's input, SI: c_i(T) = Σ_k coefficients[i][k−1]·(clamp(T) − reference_c)^k
struct TargetThermal {
  double reference_c = 25, min_c = 25, max_c = 25;
  std::array<std::vector<double>, 3> coefficients;
  Eigen::Vector3d at(double temp_c) const;
};

// y_t = P·(m − c(T) − o), in SI, in the target's frame.
struct TargetSensor {
  Sensor sensor = Sensor::accel;
  InputConversion input;
  Eigen::Matrix3d P = Eigen::Matrix3d::Identity();
  Eigen::Vector3d o = Eigen::Vector3d::Zero();
  std::optional<TargetThermal> thermal;
  // Kalibr's and OpenVINS's gyroscope: C_gyro_i, the rotation in P = (M_g·C_gyro_i)⁻¹ (M_g lower-triangular).
  Eigen::Matrix3d axes = Eigen::Matrix3d::Identity();
  // The same model in calbench's units and frame (R·y_t / s on counts): scored, and what `apply` gives.
  SensorCalibration as_calbench;
  Eigen::Vector3d value(const Eigen::Vector3d& counts, double temp_c) const;  // y_t
};

// calbench's and the target's scores on the same segments.
struct SensorLoss {
  Sensor sensor = Sensor::accel;
  bool held_out = true;    // false: scored on the fitted segments (nothing was held out)
  bool synthetic = false;  // true: no captures; on points the calibration itself maps to known values
  std::size_t segments = 0;
  double calbench = 0, target = 0;              // tilt RMSE ° (accel), rate RMSE °/s (gyro)
  double calbench_other = 0, target_other = 0;  // |a| − 1 g RMS (accel), |ω − ω_ref| RMS °/s (gyro)
};

struct Projection {
  Target target = Target::ros;
  std::string serial, model, firmware, checksum;
  double gravity = kStandardGravity;
  int imu_index = 0;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  // R: calbench's frame = R · the target's
  std::optional<TargetSensor> accel, gyro;
  std::optional<double> reference_c;  // the temperature the calibration holds at
  std::string frame;                  // a sentence: which frame the file is in
  std::vector<std::string> lost;      // what the target cannot hold, one line each
  std::vector<std::string> notes;     // what the reader needs to know (input, bias, noise…)
  std::vector<std::string> clamped;   // values written at the target's limit (--clamp)
  std::vector<SensorLoss> loss;
  // Noise: per-sample standard deviation at rest, SI, of the target's output: from the file's noise
  // section (white noise N·√rate) or, without one, the captures' rests; none without either.
  std::optional<Eigen::Vector3d> accel_noise_sd, gyro_noise_sd;
  std::string noise_from;  // where the standard deviations came from
  // Kalibr's four fields (the largest axis's N and K in SI), from the file's noise section.
  struct KalibrNoise {
    double accelerometer_noise_density = 0, accelerometer_random_walk = 0, gyroscope_noise_density = 0,
           gyroscope_random_walk = 0;
    std::string recording;
  };
  std::optional<KalibrNoise> kalibr_noise;
  std::optional<double> rate_hz;  // the captures' sample rate
};

// A tool's y_t = P·(m − c(T) − o) as a calbench section on counts, R·y_t / s (s: g0 or π/180 per unit):
// how a projection is scored, and what `apply` reads an export back to.
SensorCalibration calbench_section(const TargetSensor& t, const Eigen::Matrix3d& R, double s,
                                   const std::string& method);

// Projects `file` onto `target`. `captures` (a session's, or a recording's) give
// the least-squares points, the loss and the noise; without them the loss is
// scored on points the calibration itself maps to 26 gravity directions and
// ±90 °/s about each axis, and the export says so. A value beyond the target's
// limits is refused, naming the parameter and its limit, unless options.clamp.
Expected<Projection> project(const CalibrationFile& file, Target target, const ProjectionOptions& options,
                             const Observations* captures);

// The one-line summary of a projection's loss: "accel tilt RMSE 0.021° (calbench 0.008°) …".
std::string loss_summary(const Projection& p);

}  // namespace calbench::calib
