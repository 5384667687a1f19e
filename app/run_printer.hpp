#pragma once
// A run's events for people — a status line on a terminal, plain lines
// otherwise — or one JSON line each (`--json`).
#include <iosfwd>

#include "bench/engine/run_events.hpp"

namespace calbench::cli {

// `simulated`: times are simulated time, and the simulated operator places
// the bracket. `out` must outlive the sink.
bench::EventSink run_printer(std::ostream& out, bool as_json, bool simulated);

}  // namespace calbench::cli
