// What the station page costs a run: the CPU time of one `streams` event of 8
// nodes (the event a capture sends twice a second) from the engine's sink to
// every open page's event stream, with 1 and 4 pages connected over HTTP on
// loopback. The process's CPU time (getrusage) over the events, the sending
// and the receiving threads together, divided by the events: an upper bound on
// what the server adds, since the pages' side is counted too.
//
//   build/benchmarks/bench_station
//
// docs/notes/station-overhead.md turns it into a share of one core.
#include <benchmark/benchmark.h>
#include <fmt/format.h>
#include <httplib.h>
// httplib.h brings <resolv.h>, whose `_res` macro breaks Eigen's headers.
#undef _res
#include <sys/resource.h>

#include <atomic>
#include <filesystem>
#include <thread>

#include "bench/engine/run_events.hpp"
#include "serve/http_server.hpp"

using namespace calbench;

namespace {

double cpu_s() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

bench::NodeStreams eight_nodes(int k) {
  bench::NodeStreams e;
  e.step = "spin_x_p120";
  for (int i = 0; i < 8; ++i)
    e.nodes.push_back({fmt::format("SIM{:04}", i + 1), 199.5 + 0.01 * i, static_cast<std::size_t>(100 * k), 0});
  e.clock_s = 0.5 * k;
  return e;
}

void BM_StreamsEventToOpenPages(benchmark::State& state) {
  const int pages = static_cast<int>(state.range(0));
  serve::ServeOptions o;
  o.bind = *serve::parse_bind("127.0.0.1:0");
  o.station.sessions = std::filesystem::temp_directory_path() / "calbench-bench-station";
  o.station.store.store = "none";
  auto server = serve::HttpServer::create(o);
  if (!server) {
    state.SkipWithError(server.error().message.c_str());
    return;
  }
  const int port = *(*server)->bind();
  std::thread http([&] { (*server)->serve(); });
  std::atomic<long> received{0};
  std::atomic<bool> done{false};
  std::vector<std::thread> readers;
  for (int p = 0; p < pages; ++p)
    readers.emplace_back([&] {
      httplib::Client c("127.0.0.1", port);
      c.set_read_timeout(std::chrono::seconds(5));
      c.Get("/api/events", [&](const char* data, std::size_t n) {
        for (std::size_t i = 0; i + 5 < n; ++i)
          if (data[i] == '\n' && std::string_view(data + i + 1, 5) == "data:") ++received;
        return !done.load();
      });
    });
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  int k = 0;
  const double cpu0 = cpu_s();
  for (auto _ : state) (*server)->hub().publish(bench::to_json(eight_nodes(++k)));
  // Until every page has had every event (or 2 s): their side is in the CPU time too.
  const long want = static_cast<long>(k) * pages;
  for (int i = 0; i < 200 && received.load() < want; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  const double cpu = cpu_s() - cpu0;
  state.counters["cpu_us_per_event"] = 1e6 * cpu / std::max(1, k);
  state.counters["delivered"] = static_cast<double>(received.load()) / static_cast<double>(std::max(1L, want));
  done = true;
  (*server)->stop();
  http.join();
  for (auto& r : readers) r.join();
}
BENCHMARK(BM_StreamsEventToOpenPages)->Arg(1)->Arg(4)->Iterations(20000)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
