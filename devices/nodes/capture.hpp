#pragma once
// Capturing several nodes at once: identity, clock synchronisation before,
// during and after the stream, a fixed number of samples per node, each
// node's failure kept to that node. Samples are handed to a sink as they
// arrive (the caller journals them), and given host times at the end from the
// fitted clock relation.
#include <functional>
#include <memory>
#include <optional>
#include <vector>

#include "core/clock.hpp"
#include "devices/nodes/link.hpp"

namespace calbench::devices::nodes {

struct CaptureOptions {
  int rate_hz = 1000;
  std::size_t samples = 1000;                 // per node
  int sync_exchanges = 16;                    // before and after the stream
  std::chrono::milliseconds sync_every{500};  // one exchange this often while streaming
  std::chrono::milliseconds timeout{2000};    // no data for this long: the node has failed
  // A pass over the links that brought nothing waits this long before the
  // next: at 1 kHz a sample or two per node per pass, and no core spun idle.
  std::chrono::microseconds idle_wait{500};
  // false: samples go only to the sink (which journals them) and are not kept,
  // so a stream of any length runs in constant memory; the caller gives them
  // host times with NodeCapture::host_time afterwards.
  bool keep_samples = true;
  // Asked while streaming: true (Ctrl-C) ends the stream early, the nodes
  // stopped and their clocks fitted as at a normal end.
  std::function<bool()> stop;
  std::optional<std::string> validate() const;
};

struct NodeCapture {
  Identity identity;
  std::vector<Sample> samples;  // empty with keep_samples = false
  std::vector<double> host_s;   // per kept sample, from the clock fit
  std::size_t received = 0;     // samples delivered (to the sink, and kept if asked)
  bool stopped_early = false;   // options.stop ended the stream
  double ref_node_s = 0;        // node time of the first clock exchange: where tick counts start
  ClockFit clock;
  StreamStats stats;
  std::optional<Error> error;       // this node failed; the others went on
  std::uint64_t stale_dropped = 0;  // frames from before this stream started, not kept

  // Host seconds of a sample stamped `node_ticks` (µs, wrapping at 2^32).
  double host_time(std::uint32_t node_ticks) const;
};

using SampleSink = std::function<void(std::size_t node, const Sample&)>;

// Time (timeouts, the sync cadence, idle waits) comes from `clock`: with the
// simulated bench's virtual clock, waiting for data advances simulated time.
std::vector<NodeCapture> capture(std::vector<NodeLink*> links, const CaptureOptions& options, const SampleSink& sink,
                                 const std::shared_ptr<core::BenchClock>& clock);

}  // namespace calbench::devices::nodes
