#include "bench/engine/progress.hpp"

#include <cmath>
#include <variant>

namespace calbench::bench {

double nominal_seconds(const Procedure& p, std::size_t i) {
  const Step& st = p.steps[i];
  const double spin_up_down = 4;  // a typical table's ramps; the pace corrects it
  double capture = 0;
  if (i + 1 < p.steps.size())
    if (const auto* c = std::get_if<CaptureStep>(&p.steps[i + 1].kind)) capture = c->capture.seconds;
  if (std::holds_alternative<PoseStep>(st.kind)) return 2 * st.settle.still_hold_s + capture;
  if (std::holds_alternative<SpinStep>(st.kind)) return st.settle.hold_s + spin_up_down + capture;
  if (const auto* r = std::get_if<RotateStep>(&st.kind))
    return st.settle.hold_s + spin_up_down + std::abs(r->turns) * 360.0 / r->rate_dps.norm();
  return 0;
}

Progress::Progress(const Procedure& p, double now_s) : finished_(p.steps.size(), false), start_s_(now_s) {
  for (std::size_t i = 0; i < p.steps.size(); ++i) nominal_.push_back(nominal_seconds(p, i));
}

void Progress::skip(std::size_t i) {
  finished_[i] = true;
}

void Progress::done(std::size_t i) {
  if (!finished_[i]) nominal_done_here_ += nominal_[i];
  finished_[i] = true;
}

double Progress::eta_s(double now_s) const {
  double left = 0;
  for (std::size_t i = 0; i < nominal_.size(); ++i)
    if (!finished_[i]) left += nominal_[i];
  const double pace = nominal_done_here_ > 0 ? elapsed_s(now_s) / nominal_done_here_ : 1.0;
  return left * pace;
}

}  // namespace calbench::bench
