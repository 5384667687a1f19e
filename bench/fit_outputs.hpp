#pragma once
// What a node's fit leaves on disk, the same for `calbench fit` and for a
// session's finish: the node's calibration (SERIAL.calib.json, the recommended
// model of each sensor: the file to flash), one calibration file per fitted
// method (SERIAL.METHOD.calib.json, for comparison) and the comparison
// (SERIAL.comparison.json), each through the caller's writer (an --out
// folder, or the session).
#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "calib/calibration_file.hpp"
#include "calib/comparison.hpp"
#include "calib/node_decision.hpp"
#include "calib/node_fit.hpp"
#include "calib/observations.hpp"
#include "core/error.hpp"

namespace calbench::bench {

struct FitOutputOptions {
  std::string created;                                  // ISO time stamped into the calibration files
  nlohmann::json calibration_source;                    // where the fit came from, in each calibration file
  nlohmann::json comparison_source;                     // the same in the comparison (null: none)
  std::optional<std::vector<calib::Verdict>> verdicts;  // a session's limits, per node
};

// Writes `relative` (a file name) with `content`.
using OutputWriter = std::function<Expected<void>(const std::filesystem::path& relative, const std::string& content)>;

struct FitOutputs {
  std::optional<std::filesystem::path> node_calibration;  // none when no sensor has a recommendation
  std::optional<calib::CalibrationFile> node_file;        // what it holds (for a caller that goes on with it)
  std::string node_methods;                               // "accel newton, gyro full"
  std::vector<std::filesystem::path> calibrations;        // per method, as given to the writer
  std::filesystem::path comparison;
  calib::NodeDecision decision;  // flash / recalibrate / reject, and why
};

Expected<FitOutputs> write_fit_outputs(const calib::NodeFit& fit, const calib::Observations& observations,
                                       const FitOutputOptions& options, const OutputWriter& write);

}  // namespace calbench::bench
