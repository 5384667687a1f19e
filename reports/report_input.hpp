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
#include "calib/node_decision.hpp"
#include "calib/noise_analysis.hpp"

namespace calbench::reports {

struct NodeReport {
  std::string serial, model, firmware;
  calib::Comparison comparison;
  std::map<std::string, calib::CalibrationFile> calibrations;  // per method, by method name ("piecewise:5")
  std::optional<calib::CalibrationFile> node_calibration;      // SERIAL.calib.json: the one to flash
  std::string node_calibration_file;                           // its file name
  std::optional<calib::Datasheet> accel_datasheet, gyro_datasheet;
  std::string comparison_file;
  // How a session's capture timed the node's samples (devices/nodes/node_stream.hpp: round-trip,
  // device-stamps, arrival) and the largest estimated error of those times; none for a fit folder
  // and sessions from before serial nodes.
  std::string time_source;
  std::optional<double> timing_error_s;

  // The recommended method of "accel" or "gyro" ("" when none), and its
  // calibration of that sensor when the folder holds it.
  std::string recommended(const std::string& sensor) const;
  const calib::SensorCalibration* recommended_calibration(const std::string& sensor) const;
  // flash / recalibrate / reject (calib/node_decision.hpp); none for a folder an
  // older calbench wrote, which has no SERIAL.calib.json.
  std::optional<calib::NodeDecision> decision() const;
  // "flash SIM0006.calib.json (accel newton, gyro full)", "reject: …", or what an older folder lacks.
  std::string to_do() const;
};

// A node's noise step (docs/noise.md): SESSION/noise/STEP/SERIAL.noise.json, or why it has none.
struct NoiseReport {
  std::string serial, step, file;
  std::optional<calib::NoiseAnalysis> analysis;
  std::string error;  // the finish could not analyse the capture (too short, not still)
};

// A swing step's sync of one node against the first (SESSION/sync/STEP.json, docs/noise.md).
struct SyncReport {
  std::string step, reference, serial, axis, angle_unit;
  double rate_hz = 0, lag_s = 0, correlation = 0, minimum_at_s = 0;
  std::optional<double> under_1deg_s, timing_error_s;
  std::vector<std::pair<double, double>> curve;  // applied lag (s), RMS angle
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
  std::vector<NoiseReport> noise;       // a session's noise steps, per node (journal order)
  std::vector<SyncReport> sync;         // a session's swing steps, per node but the first
};

// A node's report from its comparison and the calibration files of its serial
// (older comparisons carry no datasheet: the datasheet method's file gives it).
NodeReport node_report(calib::Comparison comparison, std::string comparison_file,
                       std::map<std::string, calib::CalibrationFile> calibrations,
                       std::optional<std::pair<calib::CalibrationFile, std::string>> node_calibration = std::nullopt);

}  // namespace calbench::reports
