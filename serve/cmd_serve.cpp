#include "serve/cmd_serve.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <atomic>
#include <iostream>
#include <memory>
#include <thread>

#include "bench/stop_signals.hpp"
#include "bench/store_use.hpp"
#include "serve/http_server.hpp"

namespace calbench::serve {

bench::Runner add_serve_command(CLI::App& app) {
  struct Args {
    std::string bench_file, bind = "127.0.0.1:8470", sessions = "sessions", token;
    bench::StoreOptions store;
    bool json = false;
  };
  auto a = std::make_shared<Args>();
  auto* cmd = app.add_subcommand("serve", "the station page: start, watch and answer runs of one bench in a browser");
  cmd->add_option("--bench", a->bench_file,
                  "bench file (docs/bench-file.md) the Start page offers first (a run may name another); without it, "
                  "the simulated bench");
  cmd->add_option("--bind", a->bind, "HOST:PORT to listen on; port 0 takes a free one")->default_val("127.0.0.1:8470");
  cmd->add_option("--sessions", a->sessions, "the folder new sessions go to and the page lists")
      ->default_val("sessions");
  cmd->add_option("--token", a->token,
                  "required on every request (needed to listen on a non-loopback address); `auto` makes one and "
                  "prints it once");
  cmd->add_flag("--json", a->json, "print the address as one JSON line ({\"url\", \"port\"}) for programs");
  bench::add_store_options(cmd, a->store, true);
  cmd->footer(
      "One run at a time: a second Start, from another tab or browser, is refused while a run holds the bench, and "
      "every tab shows the same run live. Closing or reloading a page never stops a run; Ctrl-C here stops the "
      "table, ends the run as `calbench run` does (resume it from the page or with `calbench resume`), then the "
      "server. Listens on 127.0.0.1 unless told otherwise; any other address needs --token. The page loads nothing "
      "from outside (docs/station.md).");
  return [a] {
    ServeOptions o;
    auto bind = parse_bind(a->bind);
    if (!bind) {
      spdlog::error("{}", bind.error().message);
      return 2;
    }
    o.bind = *bind;
    if (a->token == "auto")
      o.token = random_token();
    else if (!a->token.empty())
      o.token = a->token;
    o.station.bench_file = a->bench_file;
    o.station.sessions = a->sessions;
    o.station.store = a->store;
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
    if (a->json)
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
  };
}

}  // namespace calbench::serve
