// What serial nodes cost the host.
//
// DecodeOneSecond: decoding alone, per format: 1 s of a node at its profile's rate decoded per
// iteration, pushed in the pieces a serial port hands over (64 bytes); "items_per_second" is
// samples a second one core decodes.
//
// EightNodesStreaming: the whole of it, as `calbench stream` and a run take them — 8 MAVLink
// RAW_IMU nodes at 1 kHz and 921600 baud, each simulated on its own pseudo-terminal in real time,
// read through the termios driver, decoded and timed by capture() for 2 s. The counter
// "core_fraction" is the capturing thread's CPU time over the wall time (the simulated nodes'
// writer threads are not counted: on a bench they are the nodes). Issue 28 asks for ≤ 0.05.
// docs/notes/serial-nodes.md has the figures.
#include <benchmark/benchmark.h>
#include <time.h>

#include <chrono>

#include "bench/profiles.hpp"
#include "core/clock.hpp"
#include "devices/nodes/capture.hpp"
#include "devices/nodes/serial/node_profile.hpp"
#include "devices/nodes/serial/serial_node_stream.hpp"
#include "devices/nodes/serial/serial_port.hpp"
#include "devices/sim/pty_serial_node.hpp"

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
namespace {
double thread_cpu_s() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + static_cast<double>(t.tv_nsec) * 1e-9;
}
}  // namespace

static void EightNodesStreaming(benchmark::State& state) {
  auto p = bench::load_node_profile("mavlink-raw-imu");
  if (!p) {
    state.SkipWithError(p.error().message.c_str());
    return;
  }
  double cpu = 0, wall = 0;
  std::size_t samples = 0;
  for (auto _ : state) {
    state.PauseTiming();
    std::vector<std::unique_ptr<devices::sim::PtySerialNode>> ptys;
    std::vector<std::unique_ptr<devices::nodes::NodeStream>> streams;
    std::vector<devices::nodes::NodeStream*> nodes;
    for (int i = 0; i < 8; ++i) {
      devices::sim::SimSerialNodeOptions o = devices::sim::bench_serial_node(*p, i, 3);
      auto n = devices::sim::PtySerialNode::open(o);
      if (!n) {
        state.SkipWithError(n.error().message.c_str());
        return;
      }
      auto port = SerialPort::open((*n)->port(), p->line);
      if (!port) {
        state.SkipWithError(port.error().message.c_str());
        return;
      }
      (*n)->start();
      streams.push_back(std::make_unique<SerialNodeStream>(*p, port_source(std::move(*port)),
                                                           devices::sim::steady_host_clock(), o.truth.serial));
      nodes.push_back(streams.back().get());
      ptys.push_back(std::move(*n));
    }
    devices::nodes::CaptureOptions co;
    co.rate_hz = 1000;
    co.samples = 2000;  // 2 s
    state.ResumeTiming();
    const double c0 = thread_cpu_s();
    const auto w0 = std::chrono::steady_clock::now();
    const auto caps = devices::nodes::capture(nodes, co, {}, core::real_clock());
    wall += std::chrono::duration<double>(std::chrono::steady_clock::now() - w0).count();
    cpu += thread_cpu_s() - c0;
    for (const auto& c : caps) {
      if (c.error) {
        state.SkipWithError(c.error->message.c_str());
        return;
      }
      samples += c.received;
    }
    state.PauseTiming();
    for (auto& n : ptys) n->stop();
    ptys.clear();
    state.ResumeTiming();
  }
  state.counters["core_fraction"] = wall > 0 ? cpu / wall : 0;
  state.counters["samples_per_s"] = wall > 0 ? static_cast<double>(samples) / wall : 0;
}
BENCHMARK(EightNodesStreaming)->Unit(benchmark::kMillisecond)->Iterations(1)->UseRealTime();
BENCHMARK_MAIN();
