// What `calbench serve` adds to a real-time run, measured end to end: the
// same procedure on the same rehearsal bench (`calbench sim --control`'s
// inclinometer and turntable on Modbus TCP at 127.0.0.1, N simulated nodes
// streaming in real time) run twice,
//   1. by `calbench run --json`, this program answering its questions on stdin;
//   2. from the station, `calbench serve --bench`: Start and every Done are the
//      page's POSTs, and P pages (event streams) watch it;
// and in each the technician's hands tilt the simulator's inclinometer to each
// pose asked. Printed per run: its wall time, the CPU the calbench process
// used from the first event to the last (/proc/PID/stat), and how often each
// node's stream reached the reader while the nodes streamed (the gaps between
// `streams` events within a capture). The server's cost is the CPU difference
// over the wall time, in % of one core.
//
// With --browser the station's own page is open in Debian's headless
// Chromium too, and the gaps between its updates of the node stream table
// are measured in the page itself (a MutationObserver), the browser's CPU
// being its own and not the server's.
//
//   bench_station_run [--nodes 8] [--capture-s 3] [--pages 1] [--repeat 1] [--browser]
#include <fmt/format.h>
#include <httplib.h>
// httplib.h brings <resolv.h>, whose `_res` macro breaks Eigen's headers (a parameter of that name).
#undef _res
#include <signal.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <iostream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <thread>

#include "bench/engine/bench.hpp"
#include "tests/browser.hpp"
#include "tests/rehearsal.hpp"
#include "tests/short_procedure.hpp"
#include "tests/support.hpp"

using namespace calbench;
using nlohmann::json;
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {

std::string procedure_yaml(double capture_s) {
  return test::short_procedure_yaml({.name = "station-overhead", .capture_s = capture_s});
}

// One run's figures.
struct Measured {
  double wall_s = 0, cpu_s = 0;
  int questions = 0, streams = 0;
  double max_gap_s = 0;   // the longest wait for a `streams` event within one capture
  double streamed_s = 0;  // the time between a capture's first and last `streams` event, summed
  int gaps = 0;           // the number of in-capture gaps
  std::string end;        // finished / interrupted / error
  // In the browser's page, when one was open: its updates of the stream table.
  int page_updates = 0, page_gaps = 0;
  double page_max_gap_s = 0, page_streamed_s = 0;
};

// The station page's updates of the node stream table, as a MutationObserver
// in the page sees them: [ms, frames of the first node]. Within a capture the
// frames grow; a new capture starts them again.
const char* kObserveStreams =
    "window.__updates = []; new MutationObserver(() => { const r = document.querySelector('#streams tbody tr');"
    " if (r) window.__updates.push([performance.now(), Number(r.cells[2].textContent)]); })"
    ".observe(document.getElementById('streams'), {subtree: true, childList: true, characterData: true}); true";

void page_figures(const json& updates, Measured& m) {
  m.page_updates = static_cast<int>(updates.size());
  for (std::size_t i = 1; i < updates.size(); ++i) {
    if (updates[i][1].get<double>() <= updates[i - 1][1].get<double>()) continue;  // a new capture
    const double gap = (updates[i][0].get<double>() - updates[i - 1][0].get<double>()) / 1000;
    m.page_max_gap_s = std::max(m.page_max_gap_s, gap);
    m.page_streamed_s += gap;
    ++m.page_gaps;
  }
}

// The stream events' arrival times, step by step.
struct StreamClock {
  std::string step;
  Clock::time_point last{};
  void seen(const std::string& at_step, Measured& m) {
    const auto now = Clock::now();
    ++m.streams;
    if (at_step == step) {
      const double gap = std::chrono::duration<double>(now - last).count();
      m.max_gap_s = std::max(m.max_gap_s, gap);
      m.streamed_s += gap;
      ++m.gaps;
    }
    step = at_step;
    last = now;
  }
};

// Where the technician tilts the bracket for a question, if it is a pose.
void hands(test::Simulator& sim, const json& question) {
  if (!question.contains("placement")) return;
  const auto& p = question["placement"];
  if (p.value("unknown", false) || p["spin_axis"] != json::parse("[0.0, 0.0, 0.0]")) return;
  const auto& g = p["gravity"];
  double x = 0, y = 0;
  bench::gravity_to_tilt(Eigen::Vector3d(g[0].get<double>(), g[1].get<double>(), g[2].get<double>()), x, y);
  sim.tilt(x, y);
}

Measured with_run(test::Simulator& sim, const fs::path& bench, const fs::path& proc, const fs::path& out) {
  test::Child run(
      {"run", proc.string(), "--bench", bench.string(), "--json", "--out", out.string(), "--store", "none"});
  Measured m;
  StreamClock streams;
  Clock::time_point t0{};
  double cpu0 = 0;
  bool first = true;
  for (std::string l; run.line(l);) {
    const auto e = json::parse(l, nullptr, false);
    if (e.is_discarded() || !e.contains("event")) continue;
    if (first) {
      t0 = Clock::now();
      cpu0 = test::cpu_seconds(run.pid());
      first = false;
    }
    const std::string kind = e["event"];
    if (kind == "operator") {
      ++m.questions;
      hands(sim, e);
      run.write_line("");
    } else if (kind == "streams") {
      streams.seen(e.value("step", ""), m);
    } else if (kind == "finished" || kind == "interrupted" || kind == "error") {
      m.cpu_s = test::cpu_seconds(run.pid()) - cpu0;
      m.wall_s = std::chrono::duration<double>(Clock::now() - t0).count();
      m.end = kind;
    }
  }
  run.wait();
  return m;
}

// One page's event stream, read as the page reads it.
class Page {
 public:
  Page(int port, std::function<void(const json&)> on_event) : port_(port), on_event_(std::move(on_event)) {
    thread_ = std::thread([this] { read(); });
  }
  ~Page() {
    stop_ = true;
    thread_.join();
  }

 private:
  void read() {
    httplib::Client c("127.0.0.1", port_);
    c.set_read_timeout(std::chrono::seconds(30));  // the station says it is idle every 10 s
    std::string pending;
    while (!stop_) {
      c.Get("/api/events", [&](const char* data, std::size_t n) {
        pending.append(data, n);
        for (auto end = pending.find("\n\n"); end != std::string::npos; end = pending.find("\n\n")) {
          const std::string block = pending.substr(0, end);
          pending.erase(0, end + 2);
          const auto at = block.find("data: ");
          if (at == std::string::npos) continue;
          const auto e = json::parse(block.substr(at + 6, block.find('\n', at) - at - 6), nullptr, false);
          if (!e.is_discarded()) on_event_(e);
        }
        return !stop_;
      });
    }
  }
  int port_;
  std::function<void(const json&)> on_event_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

Measured with_station(test::Simulator& sim, const fs::path& bench, const fs::path& proc, const fs::path& dir, int pages,
                      bool browser) {
  // The procedure file beside the bench file: a folder the page may name files from.
  test::Child serve({"serve", "--bench", bench.string(), "--benches", proc.parent_path().string(), "--bind",
                     "127.0.0.1:0", "--json", "--sessions", (dir / "sessions").string(), "--store", "none"});
  std::string l;
  if (!serve.line(l)) throw std::runtime_error("calbench serve did not start");
  const auto address = json::parse(l);
  const int port = address["port"];
  const std::string origin = fmt::format("http://127.0.0.1:{}", port);
  httplib::Client api("127.0.0.1", port);
  api.set_read_timeout(std::chrono::seconds(30));
  const auto home = api.Get("/");
  const std::string mark = "name=\"calbench-token\" content=\"";
  const std::string token = home->body.substr(home->body.find(mark) + mark.size(), 64);
  const httplib::Headers page_headers{{"Origin", origin}, {"X-Calbench-Token", token}};

  Measured m;
  std::mutex mu;
  std::condition_variable cv;
  bool ended = false;
  StreamClock streams;
  Clock::time_point t0{};
  double cpu0 = 0;
  // The first page is the technician's: it answers and times the streams. The others only read, as watchers do.
  std::vector<std::unique_ptr<Page>> open;
  for (int i = 0; i < pages; ++i)
    open.push_back(std::make_unique<Page>(port, [&, i](const json& e) {
      if (i != 0) return;
      const std::string kind = e.value("event", "");
      if (kind == "run_started") {
        t0 = Clock::now();
        cpu0 = test::cpu_seconds(serve.pid());
      } else if (kind == "operator") {
        ++m.questions;
        hands(sim, e);
        httplib::Client c("127.0.0.1", port);
        c.Post("/api/answer", page_headers, json{{"step", e["step"]}, {"answer", "done"}}.dump(), "application/json");
      } else if (kind == "streams") {
        streams.seen(e.value("step", ""), m);
      } else if (kind == "run_ended") {
        std::lock_guard lock(mu);
        m.cpu_s = test::cpu_seconds(serve.pid()) - cpu0;
        m.wall_s = std::chrono::duration<double>(Clock::now() - t0).count();
        m.end = e.value("end", "");
        ended = true;
        cv.notify_all();
      }
    }));
  std::optional<test::Browser> chromium;
  std::string tab;
  if (browser) {
    chromium.emplace(dir / "profile", dir);
    tab = chromium->open_tab(address["url"].get<std::string>() + "#live");
    if (!chromium->wait_for(tab, "document.getElementById('streams') && document.readyState === 'complete'") ||
        chromium->eval(tab, kObserveStreams) != true)
      throw std::runtime_error("the station page did not load in Chromium");
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // the pages connected
  const auto started = api.Post(
      "/api/start", page_headers,
      json{{"procedure", proc.string()}, {"nodes", 0}, {"seed", 1}, {"operator", "bench"}}.dump(), "application/json");
  if (!started || started->status != 200)
    throw std::runtime_error("the station refused Start: " + (started ? started->body : std::string("no answer")));
  {
    std::unique_lock lock(mu);
    cv.wait_for(lock, std::chrono::minutes(15), [&] { return ended; });
  }
  if (chromium) page_figures(chromium->eval(tab, "window.__updates"), m);
  open.clear();
  serve.signal(SIGINT);
  serve.wait();
  return m;
}

void print(const std::string& what, const Measured& m) {
  fmt::print("{:<34} {:>7.1f} s {:>7.2f} s {:>6.1f} % {:>4} {:>8} {:>9.2f}/s {:>8.3f} s  {}\n", what, m.wall_s, m.cpu_s,
             100 * m.cpu_s / m.wall_s, m.questions, m.streams, m.gaps > 0 ? m.gaps / m.streamed_s : 0.0, m.max_gap_s,
             m.end);
  if (m.page_updates > 0)
    fmt::print("{:<34} {:>54} {:>9.2f}/s {:>8.3f} s  (the page in Chromium: {} updates)\n", "", "",
               m.page_gaps > 0 ? m.page_gaps / m.page_streamed_s : 0.0, m.page_max_gap_s, m.page_updates);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"what `calbench serve` adds to a real-time rehearsal run with simulated nodes streaming"};
  int nodes = 8, pages = 1, repeat = 1;
  double capture_s = 3;
  app.add_option("--nodes", nodes, "simulated nodes in the bracket")->check(CLI::Range(1, 64));
  app.add_option("--capture-s", capture_s, "seconds of each capture")->check(CLI::Range(0.5, 60.0));
  app.add_option("--pages", pages, "open pages watching the station's run")->check(CLI::Range(1, 16));
  app.add_option("--repeat", repeat, "runs of each kind, alternating")->check(CLI::Range(1, 10));
  bool browser = false;
  app.add_flag("--browser", browser, "also open the station's page in headless Chromium and time its updates there");
  CLI11_PARSE(app, argc, argv);

  test::TempDir tmp;
  test::Simulator sim;
  if (!sim.endpoints.is_object()) {
    std::cerr << "calbench sim --control did not start\n";
    return 1;
  }
  const auto bench = tmp.path() / "bench.yaml", proc = tmp.path() / "procedure.yaml";
  test::write_file(bench, sim.bench_yaml(fmt::format("nodes: {{simulated: {}}}\n", nodes)));
  test::write_file(proc, procedure_yaml(capture_s));
  fmt::print("{} simulated nodes streaming, captures of {} s, {} page(s) open on the station\n", nodes, capture_s,
             pages);
  fmt::print("{:<34} {:>9} {:>9} {:>8} {:>4} {:>8} {:>11} {:>10}  {}\n", "run", "wall", "CPU", "of a core", "asked",
             "streams", "in capture", "max gap", "end");
  double run_cpu = 0, run_wall = 0, station_cpu = 0, station_wall = 0;
  double worst_gap = 0;
  for (int r = 0; r < repeat; ++r) {
    const auto a = with_run(sim, bench, proc, tmp.path() / fmt::format("run-{}", r));
    print("calbench run --json", a);
    if (browser && test::chromium().empty()) {
      std::cerr << "--browser: no chromium installed (`apt-get install chromium`)\n";
      return 1;
    }
    const auto b = with_station(sim, bench, proc, tmp.path() / fmt::format("station-{}", r), pages, browser);
    print(fmt::format("calbench serve, {} page(s)", pages), b);
    if (a.end != "finished" || b.end != "finished") {
      std::cerr << "a run did not finish: the figures mean nothing\n";
      return 1;
    }
    run_cpu += a.cpu_s;
    run_wall += a.wall_s;
    station_cpu += b.cpu_s;
    station_wall += b.wall_s;
    worst_gap = std::max({worst_gap, b.max_gap_s, b.page_max_gap_s});
  }
  fmt::print(
      "the station adds {:.2f} % of one core ({:.1f} % with it, {:.1f} % without); the page's longest wait for a "
      "node stream update within a capture: {:.3f} s\n",
      100 * (station_cpu / station_wall - run_cpu / run_wall), 100 * station_cpu / station_wall,
      100 * run_cpu / run_wall, worst_gap);
  return 0;
}
