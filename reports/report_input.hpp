#pragma once
// What a report is made of, as typed records it is handed (bench/report_folder.hpp
// reads them from a finished session or a `calbench fit` folder): per node the
// comparison (every method's scores, each segment's reference and mean counts,
// the recommendation and, for sessions, the verdicts) and the calibration files
// (parameters with uncertainty, checked by their checksum); for a session, what
// ran. Nothing is recomputed, so the report's numbers are the ones `calbench
// compare` prints for the same data.
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "calib/calibration_file.hpp"
#include "calib/comparison.hpp"

namespace calbench::reports {

struct NodeReport {
  std::string serial, model, firmware;
  calib::Comparison comparison;
  std::map<std::string, calib::CalibrationFile> calibrations;  // by method name ("piecewise:5")
  std::optional<calib::Datasheet> accel_datasheet, gyro_datasheet;
  std::string comparison_file;

  // The recommended method of "accel" or "gyro" ("" when none), and its
  // calibration of that sensor when the folder holds it.
  std::string recommended(const std::string& sensor) const;
  const calib::SensorCalibration* recommended_calibration(const std::string& sensor) const;
};

// What a session ran, from its manifest.
struct SessionFacts {
  std::string procedure, bench_kind, bench_name, created, software_version;
  std::uint64_t seed = 0;
};

struct ReportInput {
  std::filesystem::path dir;
  std::optional<SessionFacts> session;  // empty for a fit folder
  std::vector<NodeReport> nodes;        // ordered by serial
};

// A node's report from its comparison and the calibration files of its serial
// (older comparisons carry no datasheet: the datasheet method's file gives it).
NodeReport node_report(calib::Comparison comparison, std::string comparison_file,
                       std::map<std::string, calib::CalibrationFile> calibrations);

}  // namespace calbench::reports
