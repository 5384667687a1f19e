#pragma once
// A session's swing steps (the paper's Figure 3 on the bench, docs/noise.md): every node's lag
// behind the first node's, by cross-correlation of their gyroscopes about the swing's axis on the
// host times the clock translation gave their samples, and the curve of the RMS angle between the
// two nodes against an applied lag (calib/sync_lag.hpp) — what the translation could not see, and
// what a lag costs for this motion. Rates in °/s through the nodes' calibrations when the session
// has them, else counts.
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "bench/session/session.hpp"
#include "calib/calibration_file.hpp"
#include "calib/sync_lag.hpp"

namespace calbench::bench {

struct NodeSync {
  std::string serial;
  calib::SyncPair pair;                  // this node (b) against the first (a)
  std::optional<double> timing_error_s;  // the clock translation's own estimate of its error
};

struct StepSync {
  std::string step, reference;  // the first node's serial
  SwingRecord motion;
  std::vector<NodeSync> nodes;  // the others, in the bracket's order
};

// Every swing step done; `calibrations` by serial (none: counts).
Expected<std::vector<StepSync>> session_sync(const Session& session,
                                             const std::map<std::string, calib::CalibrationFile>& calibrations);

// sync/STEP.json: the motion, and per node its lag, correlation, the curve (every 1 ms of applied lag),
// its minimum and the lag that keeps the angle under 1°.
nlohmann::json to_json(const StepSync& sync);

}  // namespace calbench::bench
