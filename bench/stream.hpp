#pragma once
// `calbench stream`: every node recorded into DIR/<serial>.csv, in constant
// memory however long it runs.
//
// USB and serial nodes alike (devices/nodes/node_stream.hpp), each at its own
// rate for the same time. Samples go to DIR/.<serial>.journal as they arrive
// (a line each: the node's time and the counts; nothing received is lost if
// the process dies); at the end each journal is read back a line at a time,
// given host times from the node's clock relation and written as the recording
// CSV (atomically), and the journal is removed. Ctrl-C ends the stream early
// and still writes what arrived.
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "core/clock.hpp"
#include "core/error.hpp"
#include "devices/nodes/capture.hpp"
#include "devices/nodes/link.hpp"

namespace calbench::bench {

struct StreamOptions {
  int rate_hz = 1000;
  double seconds = 2;
  std::filesystem::path out;
  std::function<bool()> stop;  // Ctrl-C
  // Each sample as it arrives, after its journal line (a noise step's live curve).
  devices::nodes::SampleSink on_sample;
  std::optional<std::string> validate() const;
};

struct StreamedNode {
  std::string serial, describe;
  std::filesystem::path csv, journal;
  std::size_t samples = 0, wanted = 0;
  devices::nodes::StreamHealth stats;
  devices::nodes::StreamTiming timing;
  devices::nodes::ClockFit clock;
  bool stopped_early = false;
  std::optional<Error> error;  // this node failed; its journal is kept
};

// The nodes' serials must be usable as file names (they are checked where
// they enter); the folder is created.
Expected<std::vector<StreamedNode>> stream_to_folder(const std::vector<devices::nodes::NodeStream*>& nodes,
                                                     const StreamOptions& options,
                                                     std::shared_ptr<core::BenchClock> clock);

}  // namespace calbench::bench
