// calbench serve: its options; the station itself is a module (serve/station_api.hpp).
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <memory>

#include "app/commands.hpp"
#include "app/options.hpp"
#include "core/module.hpp"
#include "serve/station_api.hpp"

namespace calbench::cli {

Runner add_serve_command(CLI::App& app) {
  auto a = std::make_shared<serve::ServeCommand>();
  auto* cmd = app.add_subcommand("serve", "the station page: start, watch and answer runs of one bench in a browser");
  cmd->add_option("--bench", a->bench_file,
                  "bench file (docs/bench-file.md) the Start page offers first (a run may name another); without it, "
                  "the simulated bench");
  cmd->add_option("--benches", a->benches,
                  "a folder whose bench files and procedure files a run from the page may name (repeatable); the "
                  "page may name no other file but --bench and the built-in procedures")
      ->check(CLI::ExistingDirectory);
  cmd->add_option("--bind", a->bind, "HOST:PORT to listen on; port 0 takes a free one")->default_val("127.0.0.1:8470");
  cmd->add_option("--sessions", a->sessions, "the folder new sessions go to and the page lists")
      ->default_val("sessions");
  cmd->add_option("--token", a->token,
                  "required on every request (needed to listen on a non-loopback address); `auto` makes one and "
                  "prints it once");
  auto& l = a->limits;
  cmd->add_option("--max-streams", l.max_streams, "open event streams (live pages) in all; beyond it 503")
      ->default_val(l.max_streams)
      ->check(CLI::Range(1, 100000));
  cmd->add_option("--max-streams-per-peer", l.max_streams_per_peer, "open event streams from one address")
      ->default_val(l.max_streams_per_peer)
      ->check(CLI::Range(1, 100000));
  cmd->add_option("--max-connections-per-peer", l.max_connections_per_peer,
                  "connections from one address; beyond it a new one is closed at once")
      ->default_val(l.max_connections_per_peer)
      ->check(CLI::Range(4, 1000000));
  cmd->add_option("--header-timeout", l.header_timeout_s,
                  "seconds a request's headers (and, after them, its body) may take to arrive; a slower "
                  "connection is cut")
      ->default_val(l.header_timeout_s)
      ->check(CLI::Range(0.1, 3600.0));
  cmd->add_flag("--json", a->json, "print the address as one JSON line ({\"url\", \"port\"}) for programs");
  add_store_options(cmd, a->store, true);
  cmd->footer(
      "One run at a time: a second Start, from another tab or browser, is refused while a run holds the bench, and "
      "every tab shows the same run live. Closing or reloading a page never stops a run; Ctrl-C here stops the "
      "table, ends the run as `calbench run` does (resume it from the page or with `calbench resume`), then the "
      "server. Listens on 127.0.0.1 unless told otherwise; any other address needs --token. The page loads nothing "
      "from outside (docs/station.md).");
  return [a] {
    auto api = core::module_api("station", "the station");
    if (!api) {
      spdlog::error("{}", api.error().message);
      return 1;
    }
    const auto* station = static_cast<const serve::StationApi*>(*api);
    if (station->abi != serve::StationApi::kAbi || station->command_size != sizeof(serve::ServeCommand)) {
      spdlog::error("the station (libcalbench_station.so) is from another build of calbench; reinstall calbench");
      return 1;
    }
    return station->serve(*a);
  };
}

}  // namespace calbench::cli
