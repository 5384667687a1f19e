#include "bench/session_sync.hpp"

#include <fmt/format.h>

#include <cmath>

namespace calbench::bench {

Expected<std::vector<StepSync>> session_sync(const Session& s,
                                             const std::map<std::string, calib::CalibrationFile>& calibrations) {
  std::vector<StepSync> out;
  const auto& serials = s.serials();
  if (serials.size() < 2) return out;  // one node has nothing to be in sync with
  for (const auto& r : s.steps()) {
    if (!r.swing) continue;
    StepSync step{r.step, serials.front(), *r.swing, {}};
    auto a = s.capture(r.step, serials.front());
    if (!a) return tl::unexpected(a.error());
    const auto ca = calibrations.find(serials.front());
    calib::SyncOptions o;
    int axis = 0;
    for (int i = 1; i < 3; ++i)
      if (std::abs(r.swing->axis[i]) > std::abs(r.swing->axis[axis])) axis = i;
    o.axis = axis;
    o.step_s = 0.001;
    for (std::size_t k = 1; k < serials.size(); ++k) {
      auto b = s.capture(r.step, serials[k]);
      if (!b) return tl::unexpected(b.error());
      const auto cb = calibrations.find(serials[k]);
      const bool both = ca != calibrations.end() && cb != calibrations.end() && ca->second.gyro && cb->second.gyro;
      auto pair = calib::sync_pair(*a, *b, both ? &ca->second : nullptr, both ? &cb->second : nullptr, o);
      if (!pair)
        return fail(pair.error().kind, fmt::format("swing {}: {} against {}: {}", r.step, serials[k], serials.front(),
                                                   pair.error().message));
      NodeSync n{serials[k], std::move(*pair), std::nullopt};
      if (const auto st = r.stats.find(serials[k]); st != r.stats.end() && st->second.timing)
        n.timing_error_s = st->second.timing->error_s;
      step.nodes.push_back(std::move(n));
    }
    out.push_back(std::move(step));
  }
  return out;
}

nlohmann::json to_json(const StepSync& s) {
  const char* xyz = "xyz";
  nlohmann::json nodes = nlohmann::json::array();
  for (const auto& n : s.nodes) {
    nlohmann::json curve = nlohmann::json::array();
    for (const auto& p : n.pair.cost.curve) curve.push_back({p.applied_lag_s, p.rms_angle_deg});
    nodes.push_back({{"serial", n.serial},
                     {"axis", std::string(1, xyz[n.pair.axis])},
                     {"rate_hz", n.pair.rate_hz},
                     {"seconds", n.pair.seconds},
                     {"lag_s", n.pair.lag.lag_s},
                     {"correlation", n.pair.lag.correlation},
                     {"timing_error_s", n.timing_error_s ? nlohmann::json(*n.timing_error_s) : nullptr},
                     {"angle_unit", n.pair.degrees ? "deg" : "counts*s"},
                     {"minimum_at_s", n.pair.cost.minimum_at_s},
                     {"under_1deg_s", n.pair.cost.under_1deg_s ? nlohmann::json(*n.pair.cost.under_1deg_s) : nullptr},
                     {"curve", curve}});
  }
  return {{"step", s.step},
          {"reference", s.reference},
          {"motion",
           {{"axis", {s.motion.axis[0], s.motion.axis[1], s.motion.axis[2]}},
            {"amplitude_dps", s.motion.amplitude_dps},
            {"period_s", s.motion.period_s},
            {"seconds", s.motion.seconds}}},
          {"nodes", nodes}};
}

}  // namespace calbench::bench
