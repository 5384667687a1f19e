#pragma once
// What every method returns: the model, which references it used, how the
// solver ended, residuals and parameter uncertainty. Callers check
// `solver.converged` before trusting the model (Ceres style).
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "calib/references.hpp"
#include "calib/sensor_model.hpp"
#include "calib/thermal_model.hpp"

namespace calbench::calib {

struct SolverSummary {
  std::string solver;  // "closed form", "newton-raphson", "gauss-newton", "ceres"
  bool converged = true;
  std::string termination;  // a sentence: why it stopped
  int iterations = 0;
  double initial_cost = 0;  // 0.5·sum of squared residuals
  double final_cost = 0;
};

struct ResidualStats {
  std::string unit;       // "g" or "deg/s"
  std::size_t count = 0;  // residuals (segments × components)
  double rms = 0;
  double max_abs = 0;
};

struct FitResult {
  std::string method;  // "linear", "piecewise:5", ...
  Sensor sensor = Sensor::accel;
  SensorModel model;
  std::optional<ThermalCorrection> thermal;  // thermal methods: the counts corrected before `model`
  std::vector<std::string> references;       // segment names the fit used
  SolverSummary solver;
  ResidualStats residuals;                    // on the fitted references
  std::map<std::string, double> uncertainty;  // parameter -> standard uncertainty
  std::map<std::string, double> statistics;   // method-specific figures, e.g. transition_gravity_rms_deg
  std::vector<std::string> notes;
};

}  // namespace calbench::calib
