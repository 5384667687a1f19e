#pragma once
// What a procedure needs of the bench before anything moves, checked the same
// way by `run` (which refuses the first) and `check` (which lists them all):
// a chamber for every soak and ramp, and each temperature they ask within the
// range the bench file allows its chamber.
#include <string>
#include <vector>

#include "bench/procedure/procedure.hpp"
#include "devices/instruments/chamber.hpp"

namespace calbench::bench {

// `chamber`: the bench's chamber limits, or null when it has none.
std::vector<std::string> procedure_needs(const Procedure& p, const devices::ChamberLimits* chamber);

}  // namespace calbench::bench
