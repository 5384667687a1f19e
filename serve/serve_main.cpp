// `calbench serve`'s run (station_api.hpp): the server bound, its address
// printed, served until Ctrl-C or SIGTERM, the run ended with the table stopped.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <iostream>
#include <nlohmann/json.hpp>
#include <thread>

#include "bench/stop_signals.hpp"
#include "core/heap.hpp"
#include "serve/http_server.hpp"
#include "serve/station_api.hpp"

namespace calbench::serve {

int serve_station(const ServeCommand& c) {
  core::use_the_heap_of_a_server();
  ServeOptions o;
  auto bind = parse_bind(c.bind);
  if (!bind) {
    spdlog::error("{}", bind.error().message);
    return 2;
  }
  o.bind = *bind;
  if (c.token == "auto")
    o.token = random_token();
  else if (!c.token.empty())
    o.token = c.token;
  o.station.bench_file = c.bench_file;
  o.station.bench_folders = c.benches;
  o.limits = c.limits;
  o.limits.body_timeout_s = c.limits.header_timeout_s;  // --header-timeout bounds both
  o.station.sessions = c.sessions;
  o.station.store = c.store;
  auto server = HttpServer::create(o);
  if (!server) {
    spdlog::error("{}", server.error().message);
    return 2;
  }
  auto port = (*server)->bind();
  if (!port) {
    spdlog::error("{}", port.error().message);
    return 1;
  }
  const auto url = (*server)->address();
  if (c.json)
    std::cout << nlohmann::json{{"url", url}, {"port", *port}}.dump() << std::endl;
  else
    std::cout << fmt::format("calbench station on {}{}\n", url,
                             o.bind.loopback() ? "" : " (keep the token to yourself)")
              << std::flush;
  bool was_running = false;
  {
    bench::StopSignals signals;
    std::thread http([&] { (*server)->serve(); });
    while (!signals.requested()) std::this_thread::sleep_for(std::chrono::milliseconds(100));
    was_running = (*server)->station().running();
    (*server)->stop();  // the run first (table stopped), then the listener
    http.join();
  }
  spdlog::info("stopped{}", was_running ? "; the run was ended with the table stopped: resume it from the page "
                                          "or with `calbench resume`"
                                        : "");
  return 0;
}

}  // namespace calbench::serve
