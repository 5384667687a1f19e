#pragma once
// Elapsed time and ETA of a run. Each step's nominal duration is its bench
// time in the plan (engine/plan.hpp: captures, turns at their rate, settling
// holds, the table's ramps); the ETA is the nominal time left scaled by this
// run's pace so far (measured over the steps it did itself), so prompts that
// wait for a technician and captures that stop early both show up in it.
#include <cstddef>
#include <vector>

#include "bench/procedure/procedure.hpp"

namespace calbench::bench {

class Progress {
 public:
  Progress(const Procedure& procedure, double now_s);
  void skip(std::size_t index);  // finished before (resume)
  void done(std::size_t index);  // finished now
  double elapsed_s(double now_s) const { return now_s - start_s_; }
  double eta_s(double now_s) const;

 private:
  std::vector<double> nominal_;
  std::vector<bool> finished_;
  double start_s_ = 0, nominal_done_here_ = 0;
};

}  // namespace calbench::bench
