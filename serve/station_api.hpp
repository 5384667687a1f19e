#pragma once
// `calbench serve` as the module `station` exports it (core/module.hpp): the
// HTTP server (libmicrohttpd, OpenSSL) and the station, built into
// libcalbench_station.so, so that only `serve` loads them. The command line
// (app/cmd_serve.cpp) parses the options into a ServeCommand and calls serve().
#include <cstddef>
#include <string>
#include <vector>

#include "bench/store_use.hpp"
#include "serve/event_loop_server.hpp"

namespace calbench::serve {

struct ServeCommand {
  std::string bench_file;            // --bench: the Start page's first bench ("": the simulated bench)
  std::vector<std::string> benches;  // --benches: folders of bench and procedure files a page may name
  std::string bind = "127.0.0.1:8470";
  std::string sessions = "sessions";
  std::string token;  // "", a token, or "auto" (one made and printed)
  bench::StoreOptions store;
  bool json = false;  // the address as one JSON line
  HttpLimits limits;
};

// Serves until Ctrl-C or SIGTERM; the process's exit code (2: the options
// cannot be used, 1: the address cannot be bound).
int serve_station(const ServeCommand& command);

struct StationApi {
  static constexpr int kAbi = 2;
  int abi = kAbi;
  std::size_t command_size = sizeof(ServeCommand);
  int (*serve)(const ServeCommand&);
};

}  // namespace calbench::serve
