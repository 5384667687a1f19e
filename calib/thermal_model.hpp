#pragma once
// Temperature compensation: a sensor's counts at temperature T brought to what
// they would read at the reference temperature T_ref, before the sensor's own
// model (linear or full, sensor_model.hpp) applies:
//
//   V_ref,i = o_i + (V_i − o_i − β_i(ΔT)) / (1 + σ_i(ΔT)),   ΔT = clamp(T, T_min, T_max) − T_ref
//   β_i(ΔT) = Σ_{k=1..p_i} β_ik ΔT^k     bias, counts
//   σ_i(ΔT) = Σ_{k=1..q_i} σ_ik ΔT^k     scale, relative
//
// o is the pivot of the scale change (the model's offset when it was fitted),
// so the bias and the scale of each axis move with temperature while the
// model's misalignment and cross-axis terms stay constant. [T_min, T_max] is
// the range the coefficients were fitted on: outside it the temperature is
// clamped (a polynomial extrapolated is a guess), and callers count the rows.
//
// The fit (calib/thermal.cpp, fit_thermal in methods.hpp) and the helpers
// below that split a recording by temperature live with it.
#include <Eigen/Core>
#include <array>
#include <optional>
#include <string>
#include <vector>

#include "calib/observations.hpp"
#include "calib/sensor_model.hpp"

namespace calbench::calib {

// A temperature span below this gives coefficients that are noise (dRonin
// shipped NaN coefficients that way): a thermal model refuses it by name.
inline constexpr double kMinThermalSpanC = 10;
// A recording's reference temperature is its soak nearest this.
inline constexpr double kPreferredReferenceC = 25;
// Segments within this of the reference temperature are "at" it.
inline constexpr double kSoakBandC = 2.5;

// Σ_{k=1..n} c_k ΔT^k; `uncertainty` holds the standard uncertainty of each c_k.
struct ThermalPolynomial {
  std::vector<double> coefficients, uncertainty;
  int order() const { return static_cast<int>(coefficients.size()); }
  double at(double delta_c) const;
};

struct ThermalAxis {
  ThermalPolynomial bias;   // counts / °C^k
  ThermalPolynomial scale;  // 1 / °C^k
};

struct ThermalCorrection {
  double reference_c = kPreferredReferenceC;
  double min_c = kPreferredReferenceC, max_c = kPreferredReferenceC;  // the fitted range
  Eigen::Vector3d pivot = Eigen::Vector3d::Zero();                    // o, counts
  std::array<ThermalAxis, 3> axes;

  // Counts at the reference temperature (the temperature clamped into the range).
  Eigen::Vector3d at_reference(const Eigen::Vector3d& raw, double temp_c) const;
  bool outside(double temp_c) const { return temp_c < min_c || temp_c > max_c; }
  // Why it cannot be applied, or "": every number finite, a range that holds
  // the reference, a scale that stays away from −1 over the range.
  std::string problem() const;
};

struct TemperatureSpan {
  double min_c = 0, max_c = 0;
  double width() const { return max_c - min_c; }
};
// Of the segments of `use` with a temperature; none when none has one.
std::optional<TemperatureSpan> temperature_span(const Observations& obs, SegmentUse use = SegmentUse::fit);
// Whether the fit segments span kMinThermalSpanC or more: a recording made at several temperatures.
bool spans_temperatures(const Observations& obs);
// The mean temperature of the fit segments at the soak nearest kPreferredReferenceC.
std::optional<double> reference_temperature(const Observations& obs);
// The fit segments within kSoakBandC of `reference_c`, and every held-out segment.
Observations at_one_temperature(const Observations& obs, double reference_c);
// The counts a linear or matrix model gives a physical vector (its inverse); none for piecewise.
std::optional<Eigen::Vector3d> counts_for(const SensorModel& model, const Eigen::Vector3d& physical);

// Every sample of one sensor brought to the reference temperature (each with its own temperature).
Observations corrected(const Observations& obs, Sensor sensor, const ThermalCorrection& correction);

}  // namespace calbench::calib
