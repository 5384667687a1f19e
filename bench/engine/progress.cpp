#include "bench/engine/progress.hpp"

#include <cmath>
#include <variant>

#include "bench/engine/plan.hpp"

namespace calbench::bench {

Progress::Progress(const Procedure& p, double now_s) : finished_(p.steps.size(), false), start_s_(now_s) {
  for (const auto& s : plan_procedure(p).steps) nominal_.push_back(s.seconds);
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
