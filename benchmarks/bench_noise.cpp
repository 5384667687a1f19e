// `calbench noise` without its load: a 3 h, 1 kHz, 6-axis still capture
// (10.8 M samples a channel, made once by the simulated node's noise
// processes) through the still search, the overlapping Allan deviation of each
// axis at 10 τ per decade up to 1080 s, and the IEEE Std 952 terms.
//   build/benchmarks/bench_noise
// Prints the CPU time of one analysis and, as counters, the samples a channel
// and the bytes a sample the samples and the analysis's prefix sums take.
#include <benchmark/benchmark.h>

#include "calib/noise_analysis.hpp"
#include "devices/sim/noise_truth.hpp"

using namespace calbench;

namespace {

const calib::NoiseSamples& capture() {
  static const calib::NoiseSamples s = [] {
    const auto node = devices::sim::paper_node(11);
    devices::sim::NoiseTruth a, g;
    a.white = Eigen::Vector3d::Constant(1.55e-4), a.instability = Eigen::Vector3d::Constant(1.35e-4);
    a.random_walk = Eigen::Vector3d::Constant(1.55e-5), a.flicker_low_hz = 1e-4;
    g.white = Eigen::Vector3d::Constant(0.023), g.instability = Eigen::Vector3d::Constant(0.02);
    g.random_walk = Eigen::Vector3d::Constant(2.3e-3), g.flicker_low_hz = 1e-4;
    constexpr double rate = 1000, seconds = 3 * 3600;
    const auto acc = devices::sim::still_capture(node.accel, a, Eigen::Vector3d(0, 0, 1), rate, seconds, 1);
    const auto gyr = devices::sim::still_capture(node.gyro, g, Eigen::Vector3d::Zero(), rate, seconds, 2);
    calib::NoiseSamples n;
    n.source = "simulated 3 h at 1 kHz";
    n.has_gyro = true;
    n.size = acc[0].size();
    n.rate_hz = rate;
    n.t_last = static_cast<double>(n.size - 1) / rate;
    for (std::size_t c = 0; c < 3; ++c) {
      n.channels[c].assign(acc[c].begin(), acc[c].end());
      n.channels[3 + c].assign(gyr[c].begin(), gyr[c].end());
    }
    return n;
  }();
  return s;
}

void noise_3h_1khz_6_axes(benchmark::State& state) {
  const auto& s = capture();
  const auto node = devices::sim::paper_node(11);
  calib::NoiseUnits units = calib::units_from_datasheet(node.info(), "datasheet");
  for (auto _ : state) {
    auto a = calib::analyse_noise(s, units);
    if (!a) state.SkipWithError(a.error().message.c_str());
    benchmark::DoNotOptimize(a);
  }
  state.counters["samples_per_channel"] = static_cast<double>(s.size);
  // What the analysis holds beside the samples (6 float columns, 24 bytes a sample): one array of prefix
  // sums, 8 bytes a sample, reused axis after axis.
  state.counters["sample_bytes"] = 24;
  state.counters["prefix_bytes"] = 8;
}
BENCHMARK(noise_3h_1khz_6_axes)->Unit(benchmark::kMillisecond)->Iterations(3);

}  // namespace

BENCHMARK_MAIN();
