#include "tests/short_procedure.hpp"

#include <fmt/format.h>

namespace calbench::test {

std::string short_procedure_yaml(const ShortProcedure& p) {
  std::string y = fmt::format(
      "procedure: {}\n"
      "defaults:\n"
      "  settle: {{rate_tolerance_dps: 0.5, hold_s: 0.3, still_std_deg: 0.02, still_hold_s: 0.2, timeout_s: 10}}\n"
      "  capture: {{seconds: {}}}\n"
      "steps:\n",
      p.name, p.capture_s);
  const auto step = [&y](const std::string& s, bool capture = true) {
    y += "  - " + s + "\n";
    if (capture) y += "  - capture: {}\n";
  };
  if (!p.clamp_prompt.empty()) step(fmt::format("prompt: \"{}\"", p.clamp_prompt), false);
  for (const auto& [name, g] : {std::pair{"x_up", "1, 0, 0"},
                                {"x_down", "-1, 0, 0"},
                                {"y_up", "0, 1, 0"},
                                {"y_down", "0, -1, 0"},
                                {"z_up", "0, 0, 1"},
                                {"z_down", "0, 0, -1"}})
    step(fmt::format("pose: {{name: {}, gravity: [{}]}}", name, g));
  if (p.free_pose) step("pose: {name: free_1, gravity: unknown}");
  if (p.quiet_check)
    step(
        "verify: {name: quiet, text: \"quiet at rest\", limits: {noise_counts: {max: 10}, temperature_c: {min: 10, "
        "max: 40}}}",
        false);
  if (p.held_out_tilt)
    step(
        "pose: {name: check_30, tilt_deg: 30, axis: x, toward: z, use: verify, limits: {tilt_error_deg: {min: -0.5, "
        "max: 0.5}}}");
  step("spin: {name: spin_z_p120, rate_dps: 120, axis: z}");
  step("spin: {name: spin_z_m120, rate_dps: -120, axis: z}");
  if (!p.remount_prompt.empty()) step(fmt::format("prompt: \"{}\"", p.remount_prompt), false);
  for (const char* axis : {"x", "y"}) {
    step(fmt::format("spin: {{name: spin_{}_p120, rate_dps: 120, axis: {}}}", axis, axis));
    if (p.both_signs) step(fmt::format("spin: {{name: spin_{}_m120, rate_dps: -120, axis: {}}}", axis, axis));
  }
  if (p.held_out_spin) step("spin: {name: spin_z_p60, rate_dps: 60, axis: z, use: verify}");
  if (p.held_out_turn)
    step(
        "rotate: {name: turn_y, turns: 1, rate_dps: 180, axis: y, use: verify, limits: {drift_deg: {min: -5, max: "
        "5}}}",
        false);
  return y;
}

}  // namespace calbench::test
