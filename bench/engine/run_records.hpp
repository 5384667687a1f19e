#pragma once
// The files a session's finish writes beside the calibrations, as typed
// records (one to_json / from_json each):
//
//   summary.json  {"schema": 1, "nodes": [{"serial", "accel", "gyro", "verdict"}]}
//                 the recommended method per sensor and PASS / FAIL per node
//   truth.json    {"schema": 1, "nodes": {SERIAL: {STEP: {"acc_g", "rate_dps"}}}}
//                 what each node truly felt at each step (simulated benches only)
//
// Sessions of calbench 0.1.0 wrote summary.json without "schema" and
// truth.json as {SERIAL: {STEP: ...}}; both still read.
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "bench/session/journal_records.hpp"
#include "core/error.hpp"

namespace calbench::bench {

inline constexpr int kRunSummarySchema = 1;
inline constexpr int kSessionTruthSchema = 1;

struct NodeOutcome {
  std::string serial;
  std::string accel, gyro;  // recommended methods
  std::string verdict;      // PASS or FAIL
};

struct RunSummary {
  int schema = kRunSummarySchema;
  std::vector<NodeOutcome> nodes;
};

struct SessionTruth {
  int schema = kSessionTruthSchema;
  std::map<std::string, std::map<std::string, StepTruth>> nodes;  // serial -> step -> truth
};

nlohmann::json to_json(const NodeOutcome& n);
nlohmann::json to_json(const RunSummary& s);
nlohmann::json to_json(const SessionTruth& t);
Expected<RunSummary> run_summary_from_json(const nlohmann::json& j, const std::string& source);
Expected<SessionTruth> session_truth_from_json(const nlohmann::json& j, const std::string& source);

}  // namespace calbench::bench
