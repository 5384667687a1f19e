// imu_tk's Xsens recording (../shared/datasets/imu_tk, or $CALBENCH_DATASETS)
// as `calbench compare xsens_acc.mat --gyro-file xsens_gyro.mat --detect-static`
// handles it, in process:
//   whole_compare  load both files, detect the rests, observe, fit every method
//   load           the two files alone
//   fit            detection excluded: every method on the observations
//   gyro_full      the move-based gyroscope fit alone (no datasheet, no rates)
//   build/benchmarks/bench_imu_tk
// imu_tk's own calibrateAccGyro on the same data: 0.38 s in process on this
// kind of machine (docs/notes/speed.md).
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>

#include "bench/inputs.hpp"
#include "calib/methods.hpp"
#include "calib/node_fit.hpp"

using namespace calbench;
namespace fs = std::filesystem;

namespace {

fs::path datasets() {
  if (const char* env = std::getenv("CALBENCH_DATASETS")) return env;
  return fs::path(CALBENCH_SOURCE_DIR) / ".." / "shared" / "datasets";
}

bench::InputOptions imu_tk_input() {
  bench::InputOptions in;
  in.recording.path = (datasets() / "imu_tk" / "xsens_acc.mat").string();
  in.recording.gyro_file = (datasets() / "imu_tk" / "xsens_gyro.mat").string();
  in.detect_static = true;
  return in;
}

bool present(benchmark::State& state) {
  if (fs::exists(imu_tk_input().recording.path)) return true;
  state.SkipWithError("imu_tk's recording is not here: set CALBENCH_DATASETS");
  return false;
}

const bench::LoadedInput& loaded() {
  static const bench::LoadedInput in = *bench::load_input(imu_tk_input());
  return in;
}

void whole_compare(benchmark::State& state) {
  if (!present(state)) return;
  const auto options = imu_tk_input();
  for (auto _ : state) {
    auto in = bench::load_input(options);
    if (!in) return state.SkipWithError(in.error().message.c_str());
    auto fit = calib::fit_node(in->observations, in->references.node, calib::all_methods());
    benchmark::DoNotOptimize(fit);
  }
}

void load(benchmark::State& state) {
  if (!present(state)) return;
  const auto options = imu_tk_input().recording;
  for (auto _ : state) {
    auto rec = bench::load_recording(options);
    if (!rec) return state.SkipWithError(rec.error().message.c_str());
    benchmark::DoNotOptimize(rec->rows.data());
  }
}

void fit(benchmark::State& state) {
  if (!present(state)) return;
  const auto& in = loaded();
  for (auto _ : state) {
    auto fit = calib::fit_node(in.observations, in.references.node, calib::all_methods());
    benchmark::DoNotOptimize(fit);
  }
}

void gyro_full(benchmark::State& state) {
  if (!present(state)) return;
  const auto& in = loaded();
  for (auto _ : state) {
    auto r = calib::fit_full(in.observations, calib::Sensor::gyro, in.references.node);
    if (!r) return state.SkipWithError(r.error().message.c_str());
    benchmark::DoNotOptimize(r->model);
  }
}

}  // namespace

BENCHMARK(whole_compare)->Unit(benchmark::kMillisecond);
BENCHMARK(load)->Unit(benchmark::kMillisecond);
BENCHMARK(fit)->Unit(benchmark::kMillisecond);
BENCHMARK(gyro_full)->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
