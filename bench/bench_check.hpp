#pragma once
// `calbench check`: can this bench run this procedure? Every mistake of the
// bench file and the procedure at once (not the first only), then each
// instrument and the nodes probed with a short timeout, one line each:
//
//   answers        read once, a plausible value
//   not as MODEL   it answered with a Modbus exception or a malformed reply, or
//                  an impossible value: another model, or the wrong unit id
//   no answer      nothing within the timeout (cable, port, baud rate, unit)
//   in use         another calbench holds the port (its pid and command named)
//
// Nothing moves: the turntable is only read. The bench is ready when there is
// no mistake, both instruments answer and the nodes are there (USB ones, or
// the simulated ones of a rehearsal).
#include <chrono>
#include <string>
#include <vector>

namespace calbench::bench {

struct BenchCheckRequest {
  std::string procedure;  // built-in name or YAML file; empty: the bench file only
  std::string bench_file;
  int simulated_nodes = 0;   // a rehearsal's, as `run --sim N`
  std::string simulated_as;  // what they are, as `run --sim-as` (bench/simulated_nodes.hpp)
  std::chrono::milliseconds timeout{300};
};

struct ProbeLine {
  std::string what;  // "inclinometer", "turntable", "chamber", "nodes", "node N0001"
  bool ok = false;
  std::string detail;  // "witmotion-wt901c-485 at tcp://…: answers (x 0.01°, y -0.02°)"
};

struct BenchCheck {
  std::vector<std::string> mistakes;  // "file:line: what is wrong"
  std::vector<ProbeLine> probes;      // none when the bench file has mistakes
  bool ready() const;
};

BenchCheck check_bench(const BenchCheckRequest& request);

}  // namespace calbench::bench
