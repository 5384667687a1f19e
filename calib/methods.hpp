#pragma once
// The calibration methods. Each takes the observations of one recording and
// returns a FitResult for one sensor, or an Error that says what the data lacks.
//
//   datasheet    eq. 6 with the datasheet S and O                       (accel, gyro)
//   linear       eq. 7; least-squares line with more than two references (accel, gyro)
//   newton       eq. 8-9: S, O from >= 6 static orientations, |a| = 1 g  (accel)
//   piecewise:N  eq. 10 through N references per axis                   (accel, gyro)
//   full         a = T·K·(V - b) (+ per-axis non-linearity), Ceres      (accel, gyro)
//   thermal-linear, thermal-full   linear / full at the reference temperature, bias and scale per
//                axis polynomials in ΔT of order 0-3 by BIC (thermal_model.hpp)  (accel, gyro)
//   thermal-bias full with the bias alone a cubic in ΔT, as ArduPilot (INS_TCALn) and PX4 (TC_*)
//                learn it: the scale stays the reference temperature's       (accel, gyro)
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "calib/fit_result.hpp"
#include "calib/observations.hpp"
#include "core/error.hpp"

namespace calbench::calib {

struct MethodSpec {
  enum class Kind {
    datasheet,
    linear,
    newton,
    piecewise,
    full,
    thermal_linear,
    thermal_full,
    thermal_bias
  } kind = Kind::linear;
  int pieces = 0;  // piecewise: number of references per axis

  std::string name() const;      // "piecewise:5"
  std::string file_tag() const;  // "piecewise5", safe in a file name
  bool supports(Sensor s) const;
  bool thermal() const {
    return kind == Kind::thermal_linear || kind == Kind::thermal_full || kind == Kind::thermal_bias;
  }
};

// Parses "linear", "piecewise:5", ...; the error lists the valid names.
Expected<MethodSpec> parse_method(const std::string& text);
// The methods `--method all` runs, in the order of the paper's Table 1.
std::vector<MethodSpec> all_methods();
// The thermal methods, which `all` adds for a recording made at several
// temperatures (spans_temperatures, thermal_model.hpp).
std::vector<MethodSpec> thermal_methods();
// all_methods(), and the thermal ones when the observations span temperatures.
std::vector<MethodSpec> methods_for(const Observations& obs);

struct NewtonOptions {
  int max_iterations = 50;
  double step_tolerance = 1e-12;  // relative parameter change that counts as converged
  std::optional<std::string> validate() const;
};

struct FullOptions {
  double accel_huber_g = 0.01;  // residuals beyond this are down-weighted (robust loss)
  double gyro_huber_dps = 1.0;
  int max_iterations = 100;
  // Per-axis quadratic and cubic terms are fitted when every axis has at least
  // this many distinct known reference levels; below it the model stays linear.
  int nonlinear_min_levels = 5;
  std::optional<std::string> validate() const;
};

Expected<FitResult> fit_datasheet(const Observations& obs, Sensor sensor, const NodeInfo& node);
Expected<FitResult> fit_linear(const Observations& obs, Sensor sensor);
Expected<FitResult> fit_newton(const Observations& obs, const NodeInfo& node, const NewtonOptions& options = {});
Expected<FitResult> fit_piecewise(const Observations& obs, Sensor sensor, int pieces);
// The gyroscope's full fit needs the accelerometer's (its moves between rests
// are predicted from the gravity directions the accelerometer measures): given
// Sensor::gyro, fit_full fits the accelerometer first when there are moves.
Expected<FitResult> fit_full(const Observations& obs, Sensor sensor, const NodeInfo& node,
                             const FullOptions& options = {});
// The same with the accelerometer's full fit of `obs` that the caller has
// already made (or why it failed), so it is not fitted twice.
Expected<FitResult> fit_full_gyro(const Observations& obs, const NodeInfo& node, const Expected<FitResult>& accel_full,
                                  const FullOptions& options = {});

enum class ThermalTerms { bias_and_scale, bias_only };
// A thermal model named `name`: `fit_base` (linear or full) at the reference
// temperature, and the correction of thermal_model.hpp. An error names the
// method when the recording has no temperatures or they span less than
// kMinThermalSpanC.
Expected<FitResult> fit_thermal(const Observations& obs, Sensor sensor, ThermalTerms terms, const std::string& name,
                                const std::function<Expected<FitResult>(const Observations&)>& fit_base);

// Runs one method for one sensor and fills in its residual statistics.
// `accel_full`: for the full method's gyroscope, the accelerometer's full fit
// of the same observations when the caller has it (fit_full_gyro).
Expected<FitResult> fit_method(const MethodSpec& method, Sensor sensor, const Observations& obs, const NodeInfo& node,
                               const Expected<FitResult>* accel_full = nullptr);

}  // namespace calbench::calib
