#pragma once
// The full model's solver as the module `full` exports it (core/module.hpp):
// full.cpp with Ceres, built into libcalbench_full.so, so that only a command
// that fits the full model loads Ceres. fit_full and fit_full_gyro
// (methods.hpp) call through this table.
#include "calib/fit_result.hpp"
#include "calib/methods.hpp"
#include "calib/observations.hpp"

namespace calbench::calib {

struct FullSolverApi {
  // Raised whenever a signature or a type crossing it changes; the binary and
  // the module must agree, and say so when they do not.
  static constexpr int kAbi = 1;
  int abi = kAbi;
  std::size_t fit_result_size = sizeof(FitResult), observations_size = sizeof(Observations);
  Expected<FitResult> (*fit)(const Observations&, Sensor, const NodeInfo&, const FullOptions&);
  Expected<FitResult> (*fit_gyro)(const Observations&, const NodeInfo&, const Expected<FitResult>&, const FullOptions&);
};

// The solver itself (full.cpp), for the module's entry and the tests that link it.
namespace full_solver {
Expected<FitResult> fit_full(const Observations& obs, Sensor sensor, const NodeInfo& node, const FullOptions& options);
Expected<FitResult> fit_full_gyro(const Observations& obs, const NodeInfo& node, const Expected<FitResult>& accel_full,
                                  const FullOptions& options);
}  // namespace full_solver

}  // namespace calbench::calib
