#include "bench/engine/operator.hpp"

#include <fmt/format.h>

#include <cmath>
#include <istream>
#include <ostream>

#include "bench/engine/bench.hpp"
#include "calib/calibration_file.hpp"

namespace calbench::bench {

namespace {
// "+X" when v is (nearly) a node axis.
std::optional<std::string> axis_name(const Eigen::Vector3d& v) {
  for (int a = 0; a < 3; ++a)
    if (std::abs(std::abs(v[a]) - v.norm()) < 1e-9 * std::max(1.0, v.norm()))
      return fmt::format("{}{}", v[a] > 0 ? '+' : '-', "XYZ"[a]);
  return std::nullopt;
}
}  // namespace

std::string describe_placement(const Placement& w, const Eigen::Matrix3d& r) {
  if (w.spin_axis.squaredNorm() > 0) {
    const auto a = axis_name(w.spin_axis);
    return a ? fmt::format("mount the bracket on the turntable with node {} pointing up", *a)
             : fmt::format(
                   "mount the bracket on the turntable with node direction [{:.3f}, {:.3f}, {:.3f}] pointing up",
                   w.spin_axis[0], w.spin_axis[1], w.spin_axis[2]);
  }
  if (w.unknown) return "put the bracket in a new orientation, unlike the ones before (any is fine)";
  double x = 0, y = 0;
  gravity_to_tilt(r * w.gravity, x, y);
  const auto a = axis_name(w.gravity);
  const std::string what =
      a ? fmt::format("node {} up", *a)
        : fmt::format("gravity along node [{:.3f}, {:.3f}, {:.3f}]", w.gravity[0], w.gravity[1], w.gravity[2]);
  return fmt::format("put the bracket with {}: the inclinometer should read x {:.2f}°, y {:.2f}°", what, x, y);
}

nlohmann::json operator_question(const std::string& step, const std::string& instruction, const Placement* where) {
  nlohmann::json q = {{"event", "operator"}, {"step", step}, {"instruction", instruction}};
  if (where) {
    const auto v = calib::vector_json;
    q["placement"] = {{"gravity", v(where->gravity)},
                      {"spin_axis", v(where->spin_axis)},
                      {"unknown", where->unknown},
                      {"correction", where->correction}};
  }
  return q;
}

Expected<void> TerminalOperator::confirm(const std::string& step, const std::string& instruction,
                                         const Placement* where) {
  if (json_) {
    out_ << operator_question(step, instruction, where).dump() << std::endl;
  } else {
    out_ << fmt::format("\n>>> [{}] {}\n", step, instruction);
    if (where && !where->correction.empty()) out_ << fmt::format("    ({})\n", where->correction);
    out_ << "    press Enter when done, or type a and Enter to abort: " << std::flush;
  }
  std::string line;
  if (!std::getline(in_, line))
    return fail(ErrorKind::bench, fmt::format("step '{}' needs the operator, but nobody answered (input closed); "
                                              "unattended motorised benches run with --yes",
                                              step));
  if (line == "a" || line == "abort")
    return fail(ErrorKind::bench, fmt::format("aborted by the operator at step '{}'", step));
  return {};
}

}  // namespace calbench::bench
