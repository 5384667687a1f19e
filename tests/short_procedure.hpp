#pragma once
// The short real-time procedure that the rehearsal tests, the real-bench test
// and the station benchmark run, each with what it checks beyond it: the six
// faces, then spins about z at ±120 °/s and about x and y at +120 °/s, settled
// with a real bench's tolerances and captured for `capture_s` each.
#include <string>

namespace calbench::test {

struct ShortProcedure {
  std::string name = "short";
  double capture_s = 0.4;
  std::string clamp_prompt;    // asked first, when not empty
  bool free_pose = false;      // + a rest of unknown gravity after the faces
  bool quiet_check = false;    // + a verify of the noise (≤ 10 counts) and temperature (10..40 °C) at rest
  bool held_out_tilt = false;  // + a held-out 30° tilt about x (±0.5°)
  std::string remount_prompt;  // asked before the spins about x and y, when not empty
  bool both_signs = false;     // x and y spun at -120 °/s too
  bool held_out_spin = false;  // + a held-out 60 °/s about z
  bool held_out_turn = false;  // + one held-out turn about y at 180 °/s (drift ±5°)
};

std::string short_procedure_yaml(const ShortProcedure& p);

}  // namespace calbench::test
