#pragma once
// The noise of a session's still captures (its noise steps, docs/noise.md):
// each node's SESSION/noise/STEP/SERIAL.csv analysed (calib/noise_analysis.hpp)
// in the units of the node's calibration when the session has one (its slope
// at the rest), else its datasheet from the manifest. The finish of a run
// writes each analysis beside its capture (SERIAL.noise.json) and the longest
// capture's terms into SERIAL.calib.json; `calbench noise SESSION` prints them.
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "bench/session/manifest.hpp"
#include "bench/session/session.hpp"
#include "calib/calibration_file.hpp"
#include "calib/noise_analysis.hpp"

namespace calbench::bench {

struct SessionStill {
  std::string step, serial;
  std::filesystem::path csv;            // SESSION/noise/STEP/SERIAL.csv
  double seconds = 0;                   // its span, as the step recorded it
  std::optional<NodeNoiseTruth> truth;  // a simulated bench's, as the step recorded it
  // Its analysis beside it, relative to the session: noise/STEP/SERIAL.noise.json.
  std::filesystem::path analysis_file() const;
};

// Every node's still capture of every noise step done, in the journal's order.
std::vector<SessionStill> session_still_captures(const Session& session);

// One still capture analysed; `calibration` (the node's file) gives the units, else `node`'s datasheet.
Expected<calib::NoiseAnalysis> analyse_still(const SessionStill& still, const ManifestNode& node,
                                             const calib::CalibrationFile* calibration,
                                             const calib::NoiseOptions& options = {});

}  // namespace calbench::bench
