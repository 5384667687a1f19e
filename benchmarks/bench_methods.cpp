// Every method on one node: 13 segments × 1000 samples (six faces, six spins
// at ±200 deg/s, one 360° rotation), as `calbench fit` sees them.
//   build/benchmarks/bench_methods
#include <benchmark/benchmark.h>

#include "calib/methods.hpp"
#include "calib/node_fit.hpp"
#include "devices/sim/synthetic_recording.hpp"

using namespace calbench;
using namespace calbench::calib;

namespace {

struct Node {
  devices::sim::NodeTruth truth = devices::sim::paper_node(42);
  devices::sim::SyntheticRecording syn;
  Observations obs;
  Node() {
    auto plan = devices::sim::six_faces(10.0);
    for (auto s : devices::sim::paper_protocol(10.0)) {
      if (s.kind == ReferenceKind::rate && std::abs(s.rate.norm() - 200) < 1e-9) plan.push_back(s);
      if (s.kind == ReferenceKind::rotation && s.name == "rot_z") {
        s.rate = s.rate.normalized() * (360.0 / 9.75);  // a 10 s turn: 1000 samples like the others
        plan.push_back(s);
      }
    }
    devices::sim::SynthesisOptions o;
    o.sample_rate_hz = 100;
    syn = devices::sim::synthesize(truth, plan, o);
    obs = *observe(syn.recording, syn.references);
  }
};

const Node& node() {
  static const Node n;
  return n;
}

void fit(benchmark::State& state, const char* method, Sensor sensor) {
  const auto& n = node();
  const auto spec = *parse_method(method);
  for (auto _ : state) {
    auto r = fit_method(spec, sensor, n.obs, n.truth.info());
    if (!r) state.SkipWithError(r.error().message.c_str());
    benchmark::DoNotOptimize(r);
  }
  state.counters["segments"] = static_cast<double>(n.obs.segments.size());
  state.counters["samples"] = static_cast<double>(n.syn.recording.rows.size());
}

}  // namespace

BENCHMARK_CAPTURE(fit, datasheet_accel, "datasheet", Sensor::accel)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(fit, linear_accel, "linear", Sensor::accel)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(fit, newton_accel, "newton", Sensor::accel)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(fit, piecewise3_accel, "piecewise:3", Sensor::accel)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(fit, full_accel, "full", Sensor::accel)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(fit, datasheet_gyro, "datasheet", Sensor::gyro)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(fit, linear_gyro, "linear", Sensor::gyro)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(fit, piecewise3_gyro, "piecewise:3", Sensor::gyro)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(fit, full_gyro, "full", Sensor::gyro)->Unit(benchmark::kMicrosecond);

// Joining recording and references: means, integrals, saturation checks.
static void observe_node(benchmark::State& state) {
  const auto& n = node();
  for (auto _ : state) benchmark::DoNotOptimize(observe(n.syn.recording, n.syn.references));
}
BENCHMARK(observe_node)->Unit(benchmark::kMicrosecond);

// Everything `calbench fit --method all` computes for one node.
static void fit_all_methods(benchmark::State& state) {
  const auto& n = node();
  for (auto _ : state) benchmark::DoNotOptimize(fit_node(n.obs, n.truth.info(), all_methods()));
}
BENCHMARK(fit_all_methods)->Unit(benchmark::kMillisecond);

// The paper's whole protocol (73 segments, 200 samples each): the full model
// with non-linearity terms and per-sample rotation integrals.
static void full_paper_protocol(benchmark::State& state) {
  static const auto truth = devices::sim::paper_node(42);
  static const auto syn = devices::sim::synthesize(truth, devices::sim::paper_protocol(2.0));
  static const auto obs = *observe(syn.recording, syn.references);
  for (auto _ : state) {
    benchmark::DoNotOptimize(fit_full(obs, Sensor::accel, truth.info()));
    benchmark::DoNotOptimize(fit_full(obs, Sensor::gyro, truth.info()));
  }
}
BENCHMARK(full_paper_protocol)->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
