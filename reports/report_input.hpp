#pragma once
// What a report is made of, read from a folder: a finished session
// (`calbench run`) or the output folder of `calbench fit`. Per node the
// comparison (SERIAL.comparison.json: every method's scores, each segment's
// reference and mean counts, the recommendation and, for sessions, the
// verdicts) and the calibration files (parameters with uncertainty, checked
// by their checksum). Nothing is recomputed, so the report's numbers are the
// ones `calbench compare` prints for the same data.
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "calib/calibration_file.hpp"
#include "core/error.hpp"

namespace calbench::reports {

struct NodeReport {
  std::string serial, model, firmware;
  nlohmann::json comparison;
  std::map<std::string, calib::CalibrationFile> calibrations;  // by method name ("piecewise:5")
  std::optional<calib::Datasheet> accel_datasheet, gyro_datasheet;
  std::string comparison_file;

  // The recommended method of "accel" or "gyro" ("" when none), and its
  // calibration of that sensor when the folder holds it.
  std::string recommended(const std::string& sensor) const;
  const calib::SensorCalibration* recommended_calibration(const std::string& sensor) const;
};

struct ReportInput {
  std::filesystem::path dir;
  bool session = false;
  nlohmann::json manifest;  // a session's; empty for a fit folder
  std::vector<NodeReport> nodes;  // ordered by serial
};

Expected<ReportInput> load_report_input(const std::filesystem::path& dir);

}  // namespace calbench::reports
