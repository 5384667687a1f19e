#pragma once
// The calibration file: one per node and method, schema
// "calbench.calibration/1" (docs/calibration-file.md). It carries the node's
// identity, per sensor the method, model parameters, references used, residual
// statistics, uncertainty and verification scores, the software version, the
// creation time and a SHA-256 checksum over the canonical JSON of everything
// else, so a file edited by hand or cut short is refused on load.
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "calib/node_fit.hpp"
#include "core/error.hpp"

namespace calbench::calib {

inline constexpr const char* kCalibrationSchema = "calbench.calibration/1";

struct SensorCalibration {
  std::string method;
  SensorModel model;
  nlohmann::json details;  // references, solver, residuals, uncertainty, verification, notes
};

struct CalibrationFile {
  std::string serial, model, firmware;
  std::string method;  // the method the file is named after
  std::optional<SensorCalibration> accel, gyro;
  nlohmann::json skipped = nlohmann::json::object();  // sensor -> why it has no section
  std::string created_utc;                            // ISO 8601
  std::string software_version;
  nlohmann::json source = nlohmann::json::object();  // recording and references it came from
};

// Builds the file content for one method of a node fit.
CalibrationFile make_calibration(const NodeFit& fit, const MethodOutcome& outcome, const std::string& created_utc,
                                 const nlohmann::json& source);

// The file's checksum ("sha256:<hex>"), as to_text writes it.
std::string checksum(const CalibrationFile& file);
// Serialises with the checksum; the text ends in a newline.
std::string to_text(const CalibrationFile& file);
// Parses and checks schema, checksum and every field; messages name `source`.
Expected<CalibrationFile> parse_calibration(const std::string& text, const std::string& source);

// "<serial>.<method-tag>.calib.json"; the serial has passed core::check_file_name.
std::string calibration_file_name(const std::string& serial, const MethodSpec& method);
// "<serial>.comparison.json": every method's scores for the node.
std::string comparison_file_name(const std::string& serial);

// Vectors and datasheets as the project's JSON files hold them: [x, y, z]
// (null for a value that is not finite) and {"sensitivity": [...], "offset": [...]}.
nlohmann::json vector_json(const Eigen::Vector3d& v);
Eigen::Vector3d vector_from_json(const nlohmann::json& j);  // throws json errors on a malformed array
nlohmann::json datasheet_json(const Datasheet& d);
std::optional<Datasheet> datasheet_from_json(const nlohmann::json& j);

// A method's verification scores as written in calibration files and comparisons:
// the summaries and, per segment, reference, measured value and error.
nlohmann::json scores_json(const Scores& scores, Sensor sensor);

}  // namespace calbench::calib
