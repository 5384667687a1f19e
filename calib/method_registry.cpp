#include <fmt/format.h>

#include <charconv>

#include "calib/fit_support.hpp"
#include "calib/methods.hpp"

namespace calbench::calib {

std::string MethodSpec::name() const {
  switch (kind) {
    case Kind::datasheet:
      return "datasheet";
    case Kind::linear:
      return "linear";
    case Kind::newton:
      return "newton";
    case Kind::piecewise:
      return fmt::format("piecewise:{}", pieces);
    case Kind::full:
      return "full";
    case Kind::thermal_linear:
      return "thermal-linear";
    case Kind::thermal_full:
      return "thermal-full";
    case Kind::thermal_bias:
      return "thermal-bias";
  }
  return "?";
}

std::string MethodSpec::file_tag() const {
  return kind == Kind::piecewise ? fmt::format("piecewise{}", pieces) : name();
}

bool MethodSpec::supports(Sensor s) const {
  return !(kind == Kind::newton && s == Sensor::gyro);
}

Expected<MethodSpec> parse_method(const std::string& text) {
  MethodSpec m;
  if (text == "datasheet")
    m.kind = MethodSpec::Kind::datasheet;
  else if (text == "linear")
    m.kind = MethodSpec::Kind::linear;
  else if (text == "newton")
    m.kind = MethodSpec::Kind::newton;
  else if (text == "full")
    m.kind = MethodSpec::Kind::full;
  else if (text == "thermal-linear")
    m.kind = MethodSpec::Kind::thermal_linear;
  else if (text == "thermal-full")
    m.kind = MethodSpec::Kind::thermal_full;
  else if (text == "thermal-bias")
    m.kind = MethodSpec::Kind::thermal_bias;
  else if (text.rfind("piecewise:", 0) == 0) {
    const std::string n = text.substr(10);
    int v = 0;
    auto [p, ec] = std::from_chars(n.data(), n.data() + n.size(), v);
    if (ec != std::errc() || p != n.data() + n.size() || v < 2 || v > 64)
      return fail(ErrorKind::invalid_input,
                  fmt::format("method '{}': piecewise needs a whole number of references from 2 to 64, "
                              "e.g. piecewise:5",
                              text));
    m.kind = MethodSpec::Kind::piecewise;
    m.pieces = v;
  } else {
    return fail(ErrorKind::invalid_input,
                fmt::format("unknown method '{}'; choose datasheet, linear, newton, piecewise:N, full, thermal-linear, "
                            "thermal-full, thermal-bias or all",
                            text));
  }
  return m;
}

std::vector<MethodSpec> all_methods() {
  using K = MethodSpec::Kind;
  return {{K::datasheet, 0}, {K::linear, 0},    {K::newton, 0}, {K::piecewise, 3},
          {K::piecewise, 5}, {K::piecewise, 7}, {K::full, 0}};
}

std::vector<MethodSpec> thermal_methods() {
  using K = MethodSpec::Kind;
  return {{K::thermal_linear, 0}, {K::thermal_full, 0}, {K::thermal_bias, 0}};
}

std::vector<MethodSpec> methods_for(const Observations& obs) {
  auto out = all_methods();
  if (spans_temperatures(obs))
    for (const auto& m : thermal_methods()) out.push_back(m);
  return out;
}

Expected<FitResult> fit_method(const MethodSpec& method, Sensor sensor, const Observations& obs, const NodeInfo& node,
                               const Expected<FitResult>* accel_full) {
  Expected<FitResult> r = fail(ErrorKind::invalid_input, "no method");
  if (!method.supports(sensor))
    return fail(ErrorKind::invalid_input,
                fmt::format("{} calibrates only the accelerometer (it relies on |a| = 1 g)", method.name()));
  switch (method.kind) {
    case MethodSpec::Kind::datasheet:
      r = fit_datasheet(obs, sensor, node);
      break;
    case MethodSpec::Kind::linear:
      r = fit_linear(obs, sensor);
      break;
    case MethodSpec::Kind::newton:
      r = fit_newton(obs, node);
      break;
    case MethodSpec::Kind::piecewise:
      r = fit_piecewise(obs, sensor, method.pieces);
      break;
    case MethodSpec::Kind::full:
      r = sensor == Sensor::gyro && accel_full ? fit_full_gyro(obs, node, *accel_full) : fit_full(obs, sensor, node);
      break;
    case MethodSpec::Kind::thermal_linear:
      r = fit_thermal(obs, sensor, ThermalTerms::bias_and_scale, method.name(),
                      [&](const Observations& o) { return fit_linear(o, sensor); });
      break;
    case MethodSpec::Kind::thermal_full:
    case MethodSpec::Kind::thermal_bias:
      r = fit_thermal(
          obs, sensor,
          method.kind == MethodSpec::Kind::thermal_bias ? ThermalTerms::bias_only : ThermalTerms::bias_and_scale,
          method.name(), [&](const Observations& o) { return fit_full(o, sensor, node); });
      break;
  }
  if (r) {
    r->method = method.name();
    // Two calls, not `thermal ? corrected(…) : obs`: that expression is a prvalue, a copy of every sample.
    r->residuals = r->thermal ? detail::fit_residuals(r->model, sensor, corrected(obs, sensor, *r->thermal))
                              : detail::fit_residuals(r->model, sensor, obs);
  }
  return r;
}

std::optional<std::string> NewtonOptions::validate() const {
  if (max_iterations < 1) return "newton: max_iterations must be at least 1";
  if (!(step_tolerance > 0)) return "newton: step_tolerance must be positive";
  return std::nullopt;
}

std::optional<std::string> FullOptions::validate() const {
  if (!(accel_huber_g > 0)) return "full: accel_huber_g must be positive";
  if (!(gyro_huber_dps > 0)) return "full: gyro_huber_dps must be positive";
  if (max_iterations < 1) return "full: max_iterations must be at least 1";
  if (nonlinear_min_levels < 3) return "full: nonlinear_min_levels must be at least 3";
  return std::nullopt;
}

}  // namespace calbench::calib
