#pragma once
// Fitting one node with a list of methods, scoring each on the held-out
// segments, and choosing the one to recommend per sensor.
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "calib/methods.hpp"
#include "calib/metrics.hpp"

namespace calbench::calib {

struct SensorOutcome {
  std::optional<FitResult> fit;  // absent: not fitted, see `skipped`
  std::string skipped;           // why not
  Scores scores;                 // held out if the recording has verification segments
};

struct MethodOutcome {
  MethodSpec method;
  SensorOutcome accel, gyro;
  bool fitted_any() const { return accel.fit || gyro.fit; }
};

struct Recommendation {
  std::string method;  // empty: nothing could be recommended
  std::string reason;
};

// A fit whose residual RMS on its own references is beyond these is not a
// calibration: the references or the recording are wrong (a good fit leaves
// milli-g and hundredths of °/s). It is kept, and warned about by name.
inline constexpr double kSaneAccelResidualG = 0.05;
inline constexpr double kSaneGyroResidualDps = 5.0;

struct NodeFit {
  NodeInfo node;
  std::vector<MethodOutcome> methods;
  Recommendation accel, gyro;
  std::vector<std::string> warnings;  // fits beyond a sane residual
  std::vector<std::string> notes;     // how the fit went, for the comparison (a recording at several temperatures)
};

// Fits each method to each sensor it supports. A method that cannot be fitted
// is recorded as skipped with the reason; the caller decides whether that is an
// error (a method the user asked for by name) or a note (`all`).
NodeFit fit_node(const Observations& obs, const NodeInfo& node, const std::vector<MethodSpec>& methods);

}  // namespace calbench::calib
