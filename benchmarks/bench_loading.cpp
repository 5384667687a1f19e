// Loading a recording as `calbench fit` does (bench::load_recording: the file
// read in blocks and parsed as it comes): the paper's protocol (70 segments)
// at 1 000 and 10 000 samples per segment, 3.4 MB and 34 MB of CSV.
//   build/benchmarks/bench_loading
// Counters: bytes_per_second (of the file) and peak_rss_x_file: how much the
// process's resident memory rose at most during one load (the kernel's VmHWM,
// reset before each load through /proc/self/clear_refs), divided by the file's
// size. The loaded rows are part of it.
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "bench/inputs.hpp"
#include "devices/sim/node_truth.hpp"
#include "devices/sim/synthetic_recording.hpp"

using namespace calbench;
namespace fs = std::filesystem;

namespace {

// VmRSS or VmHWM of this process, bytes.
std::size_t status_bytes(const std::string& field) {
  std::ifstream in("/proc/self/status");
  for (std::string line; std::getline(in, line);)
    if (line.rfind(field + ":", 0) == 0) return std::stoull(line.substr(field.size() + 1)) * 1024;
  return 0;
}

// Makes VmHWM start again from the current resident size (Linux ≥ 4.0).
bool reset_peak_rss() {
  std::ofstream out("/proc/self/clear_refs");
  out << "5";
  out.flush();
  return static_cast<bool>(out);
}

// A synthetic recording written once per size, removed at exit.
struct RecordingFile {
  fs::path path;
  std::size_t bytes = 0;
  explicit RecordingFile(int samples_per_segment) {
    path = fs::temp_directory_path() / ("calbench-bench-loading-" + std::to_string(::getpid()) + "-" +
                                        std::to_string(samples_per_segment) + ".csv");
    devices::sim::SynthesisOptions o;
    o.sample_rate_hz = 100;
    const auto syn = devices::sim::synthesize(devices::sim::paper_node(7),
                                              devices::sim::paper_protocol(samples_per_segment / 100.0), o);
    std::ofstream out(path);
    calib::write_recording_csv(out, syn.recording);
    out.close();
    bytes = fs::file_size(path);
  }
  ~RecordingFile() { fs::remove(path); }
};

void load(benchmark::State& state) {
  static RecordingFile small(1000), large(10000);
  const RecordingFile& file = state.range(0) == 1000 ? small : large;
  bench::RecordingOptions opt;
  opt.path = file.path.string();
  double peak_ratio = 0;
  for (auto _ : state) {
    state.PauseTiming();
    const bool peak_known = reset_peak_rss();
    const std::size_t before = status_bytes("VmRSS");
    state.ResumeTiming();
    std::string sha;
    auto rec = bench::load_recording(opt, &sha);
    if (!rec) {
      state.SkipWithError(rec.error().message.c_str());
      return;
    }
    benchmark::DoNotOptimize(rec->rows.data());
    state.PauseTiming();
    peak_ratio = peak_known ? static_cast<double>(status_bytes("VmHWM") - before) / static_cast<double>(file.bytes) : 0;
    rec = calib::Recording();  // freed outside the timing
    state.ResumeTiming();
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * file.bytes));
  state.counters["file_MB"] = static_cast<double>(file.bytes) / 1e6;
  state.counters["peak_rss_x_file"] = peak_ratio;
}

}  // namespace

BENCHMARK(load)->ArgName("samples_per_segment")->Arg(1000)->Arg(10000)->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
