// libcalbench_full.so's entry (core/module.hpp): the full model's solver.
#include "calib/full_api.hpp"

extern "C" __attribute__((visibility("default"))) const void* calbench_full_api() {
  static const calbench::calib::FullSolverApi api{
      .fit = calbench::calib::full_solver::fit_full,
      .fit_gyro = calbench::calib::full_solver::fit_full_gyro,
  };
  return &api;
}
