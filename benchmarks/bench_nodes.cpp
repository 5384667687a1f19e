// Node streaming speed.
//   build/benchmarks/bench_nodes                          frame decoding, 16 in-process simulated nodes
//   umockdev-wrapper build/benchmarks/bench_nodes         also 16 emulated USB nodes through libusb
#include <benchmark/benchmark.h>

#include "devices/nodes/capture.hpp"
#include "devices/nodes/protocol.hpp"
#include "devices/nodes/usb_link.hpp"
#include "devices/sim/sim_node.hpp"
#include "tests/usb_mock.hpp"

using namespace calbench::devices;

static void decode_frames(benchmark::State& state) {
  std::vector<std::uint8_t> stream;
  nodes::Sample s;
  for (int i = 0; i < 10000; ++i) {
    s.seq = static_cast<std::uint16_t>(i);
    s.node_ticks = static_cast<std::uint32_t>(i * 1000);
    const auto f = nodes::encode_frame(s);
    stream.insert(stream.end(), f.begin(), f.end());
  }
  for (auto _ : state) {
    nodes::StreamParser p;
    std::size_t n = 0;
    for (std::size_t off = 0; off < stream.size(); off += 4096)
      n += p.push(std::span(stream).subspan(off, std::min<std::size_t>(4096, stream.size() - off))).size();
    benchmark::DoNotOptimize(n);
  }
  state.SetItemsProcessed(state.iterations() * 10000);
}
BENCHMARK(decode_frames)->Unit(benchmark::kMicrosecond);

namespace {
void stream_16(benchmark::State& state, std::vector<nodes::NodeLink*> links) {
  nodes::CaptureOptions o;
  o.rate_hz = 1000;
  o.samples = 10000;  // 10 s
  std::uint64_t lost = 0, frames = 0, failed = 0;
  for (auto _ : state) {
    auto caps = nodes::capture(links, o, {}, calbench::core::real_clock());
    for (const auto& c : caps) {
      lost += c.stats.missing;
      frames += c.samples.size();
      failed += c.error ? 1 : 0;
    }
  }
  state.counters["nodes"] = static_cast<double>(links.size());
  state.counters["frames"] = static_cast<double>(frames);
  state.counters["lost"] = static_cast<double>(lost);
  state.counters["failed_nodes"] = static_cast<double>(failed);
}
}  // namespace

static void stream_16_nodes_in_process(benchmark::State& state) {
  auto sims = sim::make_sim_nodes(16, 3, sim::steady_host_clock());
  std::vector<std::unique_ptr<nodes::NodeLink>> owned;
  std::vector<nodes::NodeLink*> links;
  for (auto& s : sims) {
    owned.push_back(s->link());
    links.push_back(owned.back().get());
  }
  stream_16(state, links);
}
BENCHMARK(stream_16_nodes_in_process)->Iterations(1)->Unit(benchmark::kSecond);

static void stream_16_nodes_usb(benchmark::State& state) {
  if (!calbench::test::MockUsbBus::in_mock_environment()) {
    state.SkipWithError("run under umockdev-wrapper for the USB path");
    for (auto _ : state) {
    }
    return;
  }
  calbench::test::MockUsbBus bus;
  auto sims = sim::make_sim_nodes(
      16, 3, [] { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); });
  for (auto& s : sims) bus.add_node(s);
  auto usb = nodes::open_usb_nodes({});
  if (!usb) {
    state.SkipWithError(usb.error().message.c_str());
    for (auto _ : state) {
    }
    return;
  }
  std::vector<nodes::NodeLink*> links;
  for (auto& l : usb->links) links.push_back(l.get());
  stream_16(state, links);
}
BENCHMARK(stream_16_nodes_usb)->Iterations(1)->Unit(benchmark::kSecond);

BENCHMARK_MAIN();
