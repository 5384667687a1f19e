#include "calib/node_decision.hpp"

#include <fmt/format.h>

namespace calbench::calib {
namespace {

std::string limit_text(const Verdict& v) {
  const std::string range = v.min && v.max ? fmt::format("[{:.4g}, {:.4g}]", *v.min, *v.max)
                            : v.min        ? fmt::format("≥ {:.4g}", *v.min)
                            : v.max        ? fmt::format("≤ {:.4g}", *v.max)
                                           : std::string("(no bound)");
  return v.value ? fmt::format("{} {} = {:.4g}, limit {}", v.step, v.measurement, *v.value, range)
                 : fmt::format("{} {} (limit {})", v.step, v.measurement, range);
}

}  // namespace

NodeDecision decide_node(const Comparison& c, bool has_node_calibration) {
  const std::vector<Verdict> none;
  const auto& verdicts = c.verdicts ? *c.verdicts : none;
  for (const auto& v : verdicts)
    if (v.verdict == "FAIL") return {NodeAction::reject, "out of limits: " + limit_text(v)};
  if (!has_node_calibration) return {NodeAction::recalibrate, "no sensor could be calibrated from this data"};
  for (const auto& v : verdicts)
    if (v.verdict != "PASS" && v.verdict != "NOT APPLICABLE")
      return {NodeAction::recalibrate, "not measured: " + limit_text(v)};
  // Only the recommended fits matter: the datasheet "fit" of a good node is far off by nature.
  for (const auto sensor : {Sensor::accel, Sensor::gyro}) {
    const bool accel = sensor == Sensor::accel;
    const auto* m = c.method(c.recommended(sensor).method);
    if (!m || !m->of(sensor).fitted) continue;
    const double rms = m->of(sensor).fit_residual_rms, bound = accel ? kSaneAccelResidualG : kSaneGyroResidualDps;
    if (rms > bound)
      return {NodeAction::recalibrate,
              fmt::format("the recommended {} fit ({}) leaves {:.3g} {} RMS on its own references (a calibration "
                          "leaves below {:g}): check the references and the bracket",
                          accel ? "accelerometer" : "gyroscope", m->method, rms, accel ? "g" : "°/s", bound)};
  }
  return {NodeAction::flash, verdicts.empty() ? "calibrated; no limits were checked" : "every limit passed"};
}

std::optional<NodeAction> node_action(std::string_view name) {
  for (const auto a : {NodeAction::flash, NodeAction::recalibrate, NodeAction::reject})
    if (name == action_name(a)) return a;
  return std::nullopt;
}

std::string to_do_line(const NodeDecision& d, const std::string& calibration_file, const std::string& methods) {
  if (d.action == NodeAction::flash) return fmt::format("flash {} ({})", calibration_file, methods);
  return fmt::format("{}: {}", action_name(d.action), d.why);
}

const char* action_name(NodeAction a) {
  switch (a) {
    case NodeAction::flash:
      return "flash";
    case NodeAction::recalibrate:
      return "recalibrate";
    case NodeAction::reject:
      return "reject";
  }
  return "?";
}

}  // namespace calbench::calib
