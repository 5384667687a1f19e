// What decoding a serial node's stream costs, per sample, for each format: 1 s of a node at its
// profile's rate is decoded per iteration, pushed in the pieces a serial port hands over (64
// bytes). The figure "items_per_second" is samples a second one core decodes; 8 nodes at 1 kHz
// take 8000 / that of a core (docs/notes/serial-nodes.md).
#include <benchmark/benchmark.h>

#include "bench/profiles.hpp"
#include "devices/nodes/serial/node_profile.hpp"

using namespace calbench;
using namespace calbench::devices::nodes::serial;

static void DecodeOneSecond(benchmark::State& state, const char* profile_name) {
  auto p = bench::load_node_profile(profile_name);
  if (!p) {
    state.SkipWithError(p.error().message.c_str());
    return;
  }
  std::vector<std::uint8_t> stream = stream_preamble(*p);
  const int count = static_cast<int>(p->rate_hz);
  for (int k = 0; k < count; ++k) {
    SerialSample s;
    for (std::size_t c = 0; c < 6; ++c)
      s.values[c] = static_cast<double>((k * 37 + static_cast<int>(c) * 11) % 4000 - 2000);
    s.device_time_s = k / p->rate_hz;
    s.temp_c = 25;
    const auto b = encode_sample(*p, s, static_cast<std::uint8_t>(k));
    stream.insert(stream.end(), b.begin(), b.end());
  }
  std::size_t samples = 0;
  for (auto _ : state) {
    auto d = make_decoder(*p);
    for (std::size_t at = 0; at < stream.size(); at += 64)
      samples += d->push(std::span(stream).subspan(at, std::min<std::size_t>(64, stream.size() - at))).size();
    benchmark::DoNotOptimize(samples);
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(samples));
  state.SetBytesProcessed(static_cast<std::int64_t>(stream.size()) * state.iterations());
}
BENCHMARK_CAPTURE(DecodeOneSecond, text_csv_100Hz, "csv-imu")->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(DecodeOneSecond, witmotion_200Hz, "witmotion-wt901-0x55")->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(DecodeOneSecond, mavlink_raw_imu_1kHz, "mavlink-raw-imu")->Unit(benchmark::kMicrosecond);
BENCHMARK_MAIN();
