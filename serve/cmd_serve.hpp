#pragma once
// calbench serve: the station page for one bench.
#include "bench/commands.hpp"

namespace calbench::serve {

bench::Runner add_serve_command(CLI::App& app);

}  // namespace calbench::serve
