// fit_full and fit_full_gyro (methods.hpp) through the module that holds the
// solver (full_api.hpp): Ceres is loaded by the first full fit, not at start-up.
#include <fmt/format.h>

#include "calib/full_api.hpp"
#include "core/module.hpp"

namespace calbench::calib {
namespace {

Expected<const FullSolverApi*> solver() {
  auto api = core::module_api("full", "the full model's solver");
  if (!api) return tl::unexpected(api.error());
  const auto* s = static_cast<const FullSolverApi*>(*api);
  if (s->abi != FullSolverApi::kAbi || s->fit_result_size != sizeof(FitResult) ||
      s->observations_size != sizeof(Observations))
    return fail(ErrorKind::integrity,
                fmt::format("the full model's solver (libcalbench_full.so) is from another build of calbench (ABI {}, "
                            "this one {}); reinstall calbench",
                            s->abi, FullSolverApi::kAbi));
  return s;
}

}  // namespace

Expected<FitResult> fit_full(const Observations& obs, Sensor sensor, const NodeInfo& node, const FullOptions& options) {
  auto s = solver();
  if (!s) return tl::unexpected(s.error());
  return (*s)->fit(obs, sensor, node, options);
}

Expected<FitResult> fit_full_gyro(const Observations& obs, const NodeInfo& node, const Expected<FitResult>& accel_full,
                                  const FullOptions& options) {
  auto s = solver();
  if (!s) return tl::unexpected(s.error());
  return (*s)->fit_gyro(obs, node, accel_full, options);
}

}  // namespace calbench::calib
