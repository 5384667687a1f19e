// The station under load: a running `calbench serve` (its own process, on
// 127.0.0.1) while this program holds, all at once,
//   - N idle connections (opened, nothing sent; reopened when the server cuts them),
//   - N slow senders (a request whose headers come one line every 2 s; reopened when cut),
//   - N open event streams (read and thrown away),
// and one page: an event stream that answers every question "done" and
// checks that each run's events arrive with no id missing. Runs started from
// the page follow one another for the whole time; GET /api/state is timed on
// a fresh connection every 20 ms. Printed: the answer times (p50, p99, max),
// the runs finished and whether every event reached the page, the server's
// memory (VmRSS now, VmHWM its peak, /proc/PID/status) and how many
// connections it cut or refused.
//
//   bench_station_load [--idle 1000] [--slow 200] [--streams 100] [--seconds 20] [--procedure quick]
#include <arpa/inet.h>
#include <fmt/format.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <fstream>
#include <iostream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <numeric>
#include <set>
#include <thread>
#include <vector>

#include "tests/rehearsal.hpp"
#include "tests/support.hpp"

using namespace calbench;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

namespace {

int connect_to(int port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

// Content-Length of a response head (0 when absent).
std::size_t content_length(const std::string& head) {
  std::string h = head;
  for (auto& c : h) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  const auto at = h.find("content-length:");
  return at == std::string::npos ? 0 : std::stoul(h.substr(at + 15));
}

bool send_all(int fd, const std::string& text) {
  return ::send(fd, text.data(), text.size(), MSG_NOSIGNAL) == static_cast<ssize_t>(text.size());
}

// One HTTP exchange on a fresh connection: the status and body (Content-Length framed).
struct Answer {
  int status = 0;
  std::string head, body;
};
Answer http_exchange(int port, const std::string& request) {
  Answer a;
  const int fd = connect_to(port);
  if (fd < 0 || !send_all(fd, request)) {
    if (fd >= 0) ::close(fd);
    return a;
  }
  std::string in;
  char buf[8192];
  std::size_t need = std::string::npos;
  while (true) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 10000) <= 0) break;
    const auto n = ::recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    in.append(buf, static_cast<std::size_t>(n));
    const auto end = in.find("\r\n\r\n");
    if (end != std::string::npos && need == std::string::npos) {
      a.head = in.substr(0, end);
      need = end + 4 + content_length(a.head);
    }
    if (need != std::string::npos && in.size() >= need) break;
  }
  ::close(fd);
  if (a.head.size() > 12) a.status = std::atoi(a.head.c_str() + 9);
  if (need != std::string::npos && in.size() >= need) a.body = in.substr(in.find("\r\n\r\n") + 4);
  return a;
}

struct Held {
  enum class Kind { idle, slow, stream } kind = Kind::idle;
  int fd = -1;
  Clock::time_point next_line{};
  int lines = 0;
};

struct Load {
  int port = 0;
  std::atomic<bool> stop{false};
  std::atomic<long> reopened{0}, stream_bytes{0};
  std::vector<Held> held;

  void open(Held& h) {
    h.fd = connect_to(port);
    h.lines = 0;
    h.next_line = Clock::now() + std::chrono::seconds(2);
    if (h.fd < 0) return;
    if (h.kind == Held::Kind::stream)
      send_all(h.fd, fmt::format("GET /api/events HTTP/1.1\r\nHost: 127.0.0.1:{}\r\n\r\n", port));
    if (h.kind == Held::Kind::slow) send_all(h.fd, "GET /api/state HTTP/1.1\r\n");
  }

  // Keeps every connection open (reopening what the server cut), slow senders sending, streams read.
  void run() {
    for (auto& h : held) open(h);
    std::vector<pollfd> fds;
    while (!stop) {
      fds.clear();
      for (auto& h : held) fds.push_back({h.fd, POLLIN, 0});
      ::poll(fds.data(), fds.size(), 100);
      const auto now = Clock::now();
      for (std::size_t i = 0; i < held.size(); ++i) {
        auto& h = held[i];
        bool gone = h.fd < 0;
        if (!gone && (fds[i].revents & (POLLIN | POLLHUP | POLLERR))) {
          char buf[16384];
          const auto n = ::recv(h.fd, buf, sizeof buf, MSG_DONTWAIT);
          if (n <= 0)
            gone = true;
          else
            stream_bytes += n;
        }
        if (!gone && h.kind == Held::Kind::slow && now >= h.next_line) {
          gone = !send_all(h.fd, fmt::format("X-Slow-{}: 1\r\n", h.lines++));
          h.next_line = now + std::chrono::seconds(2);
        }
        if (gone) {
          if (h.fd >= 0) ::close(h.fd);
          ++reopened;
          open(h);
        }
      }
    }
    for (auto& h : held)
      if (h.fd >= 0) ::close(h.fd);
  }
};

// The technician's page: its stream read as the page reads it, questions answered.
struct Page {
  int port = 0;
  std::string token;
  std::atomic<bool> stop{false};
  std::mutex m;
  int runs_finished = 0, runs_with_gaps = 0, runs_other = 0;
  long events = 0;
  std::vector<double> run_s;  // run_started to run_ended, as the page saw them
  Clock::time_point run_t0{};

  void run() {
    const int fd = connect_to(port);
    send_all(fd, fmt::format("GET /api/events HTTP/1.1\r\nHost: 127.0.0.1:{}\r\n\r\n", port));
    std::string raw, pending;  // as received (chunked); the stream's text
    bool headers_done = false;
    std::uint64_t last_id = 0;
    bool in_run = false, gap = false;
    std::string last_kind;
    char buf[65536];
    while (!stop) {
      pollfd p{fd, POLLIN, 0};
      if (::poll(&p, 1, 100) <= 0) continue;
      const auto n = ::recv(fd, buf, sizeof buf, 0);
      if (n <= 0) break;
      raw.append(buf, static_cast<std::size_t>(n));
      if (!headers_done) {
        const auto end = raw.find("\r\n\r\n");
        if (end == std::string::npos) continue;
        raw.erase(0, end + 4);
        headers_done = true;
      }
      // Chunked transfer coding: SIZE\r\nDATA\r\n, a chunk may end mid-event.
      while (true) {
        const auto eol = raw.find("\r\n");
        if (eol == std::string::npos) break;
        const auto size = std::stoul(raw.substr(0, eol), nullptr, 16);
        if (raw.size() < eol + 2 + size + 2) break;
        pending.append(raw, eol + 2, size);
        raw.erase(0, eol + 2 + size + 2);
      }
      for (auto end = pending.find("\n\n"); end != std::string::npos; end = pending.find("\n\n")) {
        const auto block = pending.substr(0, end);
        pending.erase(0, end + 2);
        const auto id_at = block.find("id: "), data_at = block.find("data: ");
        if (id_at == std::string::npos || data_at == std::string::npos) continue;
        const auto id = std::stoull(block.substr(id_at + 4));
        const auto e = json::parse(block.substr(data_at + 6, block.find('\n', data_at) - data_at - 6), nullptr, false);
        if (e.is_discarded()) continue;
        const auto kind = e.value("event", "");
        std::lock_guard lock(m);
        ++events;
        if (kind == "run_started") {
          in_run = true;
          gap = false;
          run_t0 = Clock::now();
        } else if (in_run && id != last_id + 1) {
          if (!gap) std::cerr << fmt::format("page: after event {} ({}) came {} ({})\n", last_id, last_kind, id, kind);
          gap = true;
        }
        last_id = id;
        last_kind = kind;
        if (kind == "operator")
          http_exchange(port, post("/api/answer", json{{"step", e["step"]}, {"answer", "done"}}.dump()));
        if (kind == "run_ended" && in_run) {
          in_run = false;
          run_s.push_back(std::chrono::duration<double>(Clock::now() - run_t0).count());
          if (e.value("end", "") != "finished")
            ++runs_other;
          else if (gap)
            ++runs_with_gaps;
          else
            ++runs_finished;
        }
      }
    }
    ::close(fd);
  }

  std::string post(const std::string& path, const std::string& body) const {
    return fmt::format(
        "POST {} HTTP/1.1\r\nHost: 127.0.0.1:{}\r\nOrigin: http://127.0.0.1:{}\r\nX-Calbench-Token: {}\r\n"
        "Content-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{}",
        path, port, port, token, body.size(), body);
  }
};

std::string status_field(pid_t pid, const std::string& field) {
  std::ifstream in(fmt::format("/proc/{}/status", pid));
  for (std::string line; std::getline(in, line);)
    if (line.rfind(field + ":", 0) == 0) return line.substr(field.size() + 1);
  return "?";
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(p * static_cast<double>(v.size())))];
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("calbench serve under load: idle connections, slow senders and event streams");
  int idle = 1000, slow = 200, streams = 100;
  double seconds = 20;
  std::string procedure = "quick";
  app.add_option("--idle", idle, "idle connections held")->default_val(idle);
  app.add_option("--slow", slow, "slow senders held (a header line every 2 s)")->default_val(slow);
  app.add_option("--streams", streams, "event streams held open")->default_val(streams);
  app.add_option("--seconds", seconds, "how long runs follow one another under the load")->default_val(seconds);
  app.add_option("--procedure", procedure, "the procedure each run from the page runs")->default_val(procedure);
  CLI11_PARSE(app, argc, argv);

  rlimit files{};
  ::getrlimit(RLIMIT_NOFILE, &files);
  files.rlim_cur = files.rlim_max;
  ::setrlimit(RLIMIT_NOFILE, &files);
  ::signal(SIGPIPE, SIG_IGN);

  test::TempDir tmp;
  test::Child serve({"serve", "--bind", "127.0.0.1:0", "--json", "--sessions", (tmp.path() / "sessions").string(),
                     "--store", "none"});
  std::string line;
  if (!serve.line(line)) {
    std::cerr << "calbench serve did not start\n";
    return 1;
  }
  const int port = json::parse(line)["port"];
  const auto home =
      http_exchange(port, fmt::format("GET / HTTP/1.1\r\nHost: 127.0.0.1:{}\r\nConnection: close\r\n\r\n", port));
  const std::string mark = "name=\"calbench-token\" content=\"";
  const auto at = home.body.find(mark);
  if (at == std::string::npos) {
    std::cerr << "the station's page has no token\n";
    return 1;
  }
  const auto rss_before = status_field(serve.pid(), "VmRSS");

  Load load;
  load.port = port;
  const auto hold = [&](Held::Kind kind, int n) {
    for (int i = 0; i < n; ++i) {
      Held h;
      h.kind = kind;
      load.held.push_back(h);
    }
  };
  hold(Held::Kind::idle, idle);
  hold(Held::Kind::slow, slow);
  hold(Held::Kind::stream, streams);
  std::thread load_thread([&] { load.run(); });
  Page page;
  page.port = port;
  page.token = home.body.substr(at + mark.size(), 64);
  std::thread page_thread([&] { page.run(); });
  std::this_thread::sleep_for(std::chrono::seconds(3));  // everything connected, slow senders part-way

  std::vector<double> state_ms;
  std::atomic<bool> timing{true};
  int unanswered = 0;
  std::thread prober([&] {
    const auto request =
        fmt::format("GET /api/state HTTP/1.1\r\nHost: 127.0.0.1:{}\r\nConnection: close\r\n\r\n", port);
    while (timing) {
      const auto t0 = Clock::now();
      const auto a = http_exchange(port, request);
      const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
      if (a.status == 200)
        state_ms.push_back(ms);
      else
        ++unanswered;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  });
  const auto until = Clock::now() + std::chrono::duration<double>(seconds);
  int started = 0, refused = 0;
  std::string peak_rss = "?";
  while (Clock::now() < until) {
    const auto state = http_exchange(
        port, fmt::format("GET /api/state HTTP/1.1\r\nHost: 127.0.0.1:{}\r\nConnection: close\r\n\r\n", port));
    if (state.status == 200 && !json::parse(state.body, nullptr, false).value("running", true)) {
      const auto r = http_exchange(port, page.post("/api/start", json{{"procedure", procedure}, {"nodes", 4}}.dump()));
      (r.status == 200 ? started : refused)++;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  // The last run ends before the figures are taken.
  for (int i = 0; i < 600; ++i) {
    const auto state = http_exchange(
        port, fmt::format("GET /api/state HTTP/1.1\r\nHost: 127.0.0.1:{}\r\nConnection: close\r\n\r\n", port));
    if (state.status == 200 && !json::parse(state.body, nullptr, false).value("running", true)) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  timing = false;
  prober.join();
  const auto rss = status_field(serve.pid(), "VmRSS"), hwm = status_field(serve.pid(), "VmHWM");
  page.stop = true;
  load.stop = true;
  page_thread.join();
  load_thread.join();
  serve.signal(SIGINT);
  serve.wait();

  std::cout << fmt::format(
      "calbench serve with {} idle connections, {} slow senders and {} event streams held, "
      "{} s of `{}` runs from the page:\n",
      idle, slow, streams, seconds, procedure);
  std::cout << fmt::format("  GET /api/state: {} answers, p50 {:.2f} ms, p99 {:.2f} ms, max {:.2f} ms; {} unanswered\n",
                           state_ms.size(), percentile(state_ms, 0.5), percentile(state_ms, 0.99),
                           state_ms.empty() ? 0.0 : *std::max_element(state_ms.begin(), state_ms.end()), unanswered);
  std::cout << fmt::format(
      "  runs: {} started, {} finished with every event at the page ({} events), {} with an "
      "event missing, {} not finished, {} starts refused\n",
      started, page.runs_finished, page.events, page.runs_with_gaps, page.runs_other, refused);
  std::cout << fmt::format("  each run's events at the page, first to last: mean {:.2f} s, max {:.2f} s\n",
                           page.run_s.empty() ? 0.0
                                              : std::accumulate(page.run_s.begin(), page.run_s.end(), 0.0) /
                                                    static_cast<double>(page.run_s.size()),
                           page.run_s.empty() ? 0.0 : *std::max_element(page.run_s.begin(), page.run_s.end()));
  std::cout << fmt::format("  server memory: VmRSS {} before the load,{} at the end, VmHWM{}\n", rss_before, rss, hwm);
  std::cout << fmt::format("  connections the server cut or refused (the load reopened them): {}\n",
                           load.reopened.load());
  const bool ok = unanswered == 0 && page.runs_with_gaps == 0 && page.runs_other == 0 && page.runs_finished > 0;
  return ok ? 0 : 1;
}
