#pragma once
// The comparison of one node (SERIAL.comparison.json) as a typed record: every
// method's scores per sensor (paper Table 1 and Figure 5, summaries and per
// segment), the recommendation and why, each segment's reference and mean
// counts, and — for a session — the verdicts of the procedure's limits.
//
// `calbench fit` and a session's finish write it (make_comparison + to_json);
// reports read it (comparison_from_json) and never refit. Reading checks every
// field it uses, so an edited or damaged file is an error naming the field.
// Files without a `schema` field (calbench 0.1.0) are schema 1, and older ones
// without per-segment scores or observations still read (those parts empty).
#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "calib/metrics.hpp"
#include "calib/node_fit.hpp"
#include "core/error.hpp"
#include "core/json_fields.hpp"

namespace calbench::calib {

inline constexpr int kComparisonSchema = 1;

// One sensor of one method: not fitted (why), or its solver and scores.
struct SensorComparison {
  bool fitted = false;
  std::string skipped;
  double fit_residual_rms = 0;
  bool converged = true;
  int iterations = 0;
  std::string solver;
  Scores scores;              // summaries always; per segment when `has_segments`
  bool has_segments = false;  // comparisons of sessions before per-segment scores lack them
};

struct MethodComparison {
  std::string method;
  SensorComparison accel, gyro;
  const SensorComparison& of(Sensor s) const { return s == Sensor::accel ? accel : gyro; }
};

// What a segment was and what the node read on average (what reports plot).
struct ObservedSegment {
  std::string segment, kind, use;
  Eigen::Vector3d reference = Eigen::Vector3d::Zero();
  std::size_t samples = 0;
  double duration_s = 0;
  Eigen::Vector3d acc_mean_counts = Eigen::Vector3d::Zero();
  std::optional<Eigen::Vector3d> gyr_mean_counts, mean_rate_dps;
  std::optional<double> temp_c;  // the node's mean temperature, when the recording has one
};

// One limit of a procedure measured on one node (OpenHTF style: the engine decides).
struct Verdict {
  std::string step, measurement;
  std::optional<double> value, min, max;  // value empty: not measured
  std::string verdict;                    // PASS, FAIL, NOT MEASURED, NOT APPLICABLE (the node has no such sensor)
};

struct Comparison {
  int schema = kComparisonSchema;
  std::string serial, model, firmware;
  std::optional<Datasheet> accel_datasheet, gyro_datasheet;
  std::vector<MethodComparison> methods;
  Recommendation accel, gyro;
  std::vector<std::string> warnings;
  std::vector<std::string> notes;  // how the fit went (NodeFit::notes)
  std::optional<std::vector<ObservedSegment>> observations;
  std::optional<std::vector<Verdict>> verdicts;  // sessions only
  nlohmann::json source;                         // `calbench fit`: the recording and references (null otherwise)

  const Recommendation& recommended(Sensor s) const { return s == Sensor::accel ? accel : gyro; }
  const MethodComparison* method(const std::string& name) const;
};

Comparison make_comparison(const NodeFit& fit, const Observations* observations);
nlohmann::json to_json(const Comparison& c);
Expected<Comparison> comparison_from_json(const nlohmann::json& j, const std::string& source);

nlohmann::json to_json(const Verdict& v);
// One verdict read back (the comparison's verdicts, a verify step's checks);
// `path` names its fields in errors. Throws core::JsonFieldError.
Verdict verdict_from_json(const core::JsonFields& f, const nlohmann::json& j, const std::string& path);

}  // namespace calbench::calib
