#pragma once
// The calibration file, schema "calbench.calibration/2" (/1 files still read;
// /2 added a sensor's `thermal` section)
// (docs/calibration-file.md): one per node and method (SERIAL.METHOD.calib.json,
// for comparison) and the node's own (SERIAL.calib.json, the one to flash),
// which holds the recommended accelerometer model and the recommended gyroscope
// model, each from its own best method, with the choice and its reason. It carries the node's
// identity, per sensor the method, model parameters, references used, residual
// statistics, uncertainty and verification scores, the software version, the
// creation time and a SHA-256 checksum over the canonical JSON of everything
// else, so a file edited by hand or cut short is refused on load.
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "calib/node_fit.hpp"
#include "calib/record_json.hpp"
#include "core/error.hpp"

namespace calbench::calib {

inline constexpr const char* kCalibrationSchemaPrefix = "calbench.calibration/";
inline constexpr int kCalibrationSchemaVersion = 2;  // what this calbench writes
inline constexpr int kNoiseCalibrationSchema = 3;    // a file with a `noise` section (calbench noise --into)
inline constexpr int kNewestCalibrationSchema = 3;   // the newest it reads
inline constexpr int kOldestCalibrationSchema = 1;   // and the oldest

// What a sensor's section records beside its model: how the fit went and how
// it scored on the verification segments.
struct SensorDetails {
  std::string unit;                     // "g" or "deg/s"
  std::vector<std::string> references;  // segments the fit used
  SolverSummary solver;
  ResidualStats residuals;
  std::map<std::string, double> uncertainty;  // parameter -> standard uncertainty
  std::map<std::string, double> statistics;   // method-specific figures
  Scores verification;
  std::vector<std::string> notes;
};

struct SensorCalibration {
  std::string method;
  SensorModel model;
  std::optional<ThermalCorrection> thermal;  // a thermal method's: counts brought to its reference temperature
  std::optional<SensorDetails> details;      // none in a file read back from a CSV export
};

// The noise of one sensor, per axis, as `calbench noise` fitted it (IEEE Std 952's five-term model):
// white noise N (unit·√s), bias instability B (unit), random walk K (unit/√s).
struct SensorNoise {
  std::string unit;  // "g" or "deg/s"
  Eigen::Vector3d white = Eigen::Vector3d::Zero(), instability = Eigen::Vector3d::Zero(),
                  random_walk = Eigen::Vector3d::Zero();
};
// A file's `noise` section (schema 3): what the exports for Kalibr, OpenVINS and ROS carry.
struct NoiseRecord {
  std::string recording;  // the still capture it came from
  double seconds = 0, rate_hz = 0;
  std::optional<SensorNoise> accel, gyro;
};

// Why a node's file holds a sensor's section from this method.
struct SensorChoice {
  std::string method;  // "newton", "piecewise:5", ...
  std::string reason;  // the recommendation's: "lowest tilt RMSE on the held-out segments (0.0123°)"
};

// The `method` of a node's file: its sections come from the recommended methods.
inline constexpr const char* kRecommendedMethod = "recommended";

struct CalibrationFile {
  int schema_version = kCalibrationSchemaVersion;  // a file read back keeps its own
  std::string serial, model, firmware;
  std::string method;                                  // the method the file is named after, or kRecommendedMethod
  std::map<std::string, SensorChoice> recommendation;  // a node's file only: sensor -> the choice
  std::optional<SensorCalibration> accel, gyro;
  std::map<std::string, std::string> skipped;  // sensor -> why it has no section
  std::string created_utc;                     // ISO 8601
  std::string software_version;
  nlohmann::json source = nlohmann::json::object();  // recording and references it came from
  std::optional<NoiseRecord> noise;                  // schema 3: the node's measured noise
};

// One sample through a section: for a thermal section the counts are first
// brought to its reference temperature (temp_c clamped into its fitted range).
Eigen::Vector3d apply_section(const SensorCalibration& section, const Eigen::Vector3d& raw, double temp_c);

// "calbench.calibration/2"
std::string calibration_schema(int version = kCalibrationSchemaVersion);
// Whether any section needs each row's temperature.
bool is_thermal(const CalibrationFile& file);

// Builds the file content for one method of a node fit.
CalibrationFile make_calibration(const NodeFit& fit, const MethodOutcome& outcome, const std::string& created_utc,
                                 const nlohmann::json& source);

// The node's file: the accel section of the recommended accel method and the
// gyro section of the recommended gyro method, `recommendation` saying which and
// why; a sensor with no recommendation is listed under `skipped` with the reason.
// None when neither sensor has one.
std::optional<CalibrationFile> make_node_calibration(const NodeFit& fit, const std::string& created_utc,
                                                     const nlohmann::json& source);
bool is_node_calibration(const CalibrationFile& file);
// "accel newton, gyro full" (a sensor without a section is left out).
std::string methods_summary(const CalibrationFile& file);
// The same from the two method names ("" for a sensor not calibrated).
std::string methods_summary(const std::string& accel_method, const std::string& gyro_method);

// The file's checksum ("sha256:<hex>"), as to_text writes it.
std::string checksum(const CalibrationFile& file);
// Serialises with the checksum; the text ends in a newline.
std::string to_text(const CalibrationFile& file);
// Parses and checks schema, checksum and every field; messages name `source`.
Expected<CalibrationFile> parse_calibration(const std::string& text, const std::string& source);

// "<serial>.<method-tag>.calib.json"; the serial has passed core::check_file_name.
std::string calibration_file_name(const std::string& serial, const MethodSpec& method);
// "<serial>.calib.json": the node's file, the one to flash.
std::string node_calibration_file_name(const std::string& serial);
// "<serial>.comparison.json": every method's scores for the node.
std::string comparison_file_name(const std::string& serial);

}  // namespace calbench::calib
