// calbench nodes / calbench stream
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <csignal>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>

#include "bench/commands.hpp"
#include "bench/node_sources.hpp"
#include "bench/stream.hpp"
#include "calib/recording.hpp"
#include "core/atomic_file.hpp"
#include "devices/nodes/capture.hpp"

namespace calbench::bench {
namespace fs = std::filesystem;

namespace {
volatile std::sig_atomic_t g_stream_stop = 0;
extern "C" void on_stream_signal(int) {
  g_stream_stop = 1;
}
}  // namespace

Runner add_nodes_command(CLI::App& app) {
  auto src = std::make_shared<NodeSourceOptions>();
  auto json = std::make_shared<bool>(false);
  auto rate = std::make_shared<int>(1000);
  auto* cmd = app.add_subcommand("nodes", "list the sensor nodes (USB, or simulated with --sim N)");
  src->add_to(*cmd);
  cmd->add_flag("--json", *json, "print {\"nodes\":[{serial, model, firmware, rate_hz}]}");
  cmd->add_option("--rate", *rate, "the rate each node would stream at, Hz")->default_val(1000);
  return [src, json, rate] {
    auto nodes = open_nodes(*src);
    if (!nodes) {
      spdlog::error("{}", nodes.error().message);
      return 1;
    }
    nlohmann::json j = {{"nodes", nlohmann::json::array()}};
    int rc = 0;
    for (auto& n : nodes->links) {
      auto id = n->identity();
      if (!id) {
        spdlog::error("{}", id.error().message);
        rc = 1;
        continue;
      }
      j["nodes"].push_back(
          {{"serial", id->serial}, {"model", id->model}, {"firmware", id->firmware}, {"rate_hz", *rate}});
      if (!*json) std::cout << fmt::format("{}  {}  firmware {}  {} Hz\n", id->serial, id->model, id->firmware, *rate);
    }
    if (*json)
      std::cout << j.dump() << "\n";
    else if (nodes->links.empty())
      std::cout << "no nodes found\n";
    return rc;
  };
}

Runner add_stream_command(CLI::App& app) {
  struct Args {
    NodeSourceOptions src;
    double seconds = 2;
    int rate = 1000;
    std::string out;
  };
  auto a = std::make_shared<Args>();
  auto* cmd = app.add_subcommand("stream", "record every node to DIR/<serial>.csv (the recording import format)");
  a->src.add_to(*cmd);
  cmd->add_option("--seconds", a->seconds,
                  "how long to record (at most a week; Ctrl-C ends it early and keeps what arrived)")
      ->required()
      ->check(CLI::PositiveNumber);
  cmd->add_option("--rate", a->rate, "sample rate, Hz")->default_val(1000)->check(CLI::Range(1, 10000));
  cmd->add_option("--out", a->out, "folder for the recordings (created)")->required();
  cmd->footer(
      "Each node records rate × seconds samples. Times are host seconds from the first node's first "
      "sample, synchronised per node (clock offset and drift). Samples are journaled to "
      "DIR/.<serial>.journal as they arrive, so a stream of any length runs in constant memory; the CSV is written "
      "atomically at the end and the journal removed.");
  return [a] {
    StreamOptions so;
    so.rate_hz = a->rate;
    so.seconds = a->seconds;
    so.out = a->out;
    if (auto bad = so.validate()) {
      spdlog::error("{}", *bad);
      return 1;
    }
    auto nodes = open_nodes(a->src);
    if (!nodes) {
      spdlog::error("{}", nodes.error().message);
      return 1;
    }
    if (nodes->links.empty()) {
      spdlog::error("no nodes to stream from");
      return 1;
    }
    std::vector<devices::nodes::NodeLink*> links;
    for (auto& l : nodes->links) links.push_back(l.get());
    // Ctrl-C (or SIGTERM) ends the stream and keeps what arrived.
    g_stream_stop = 0;
    struct sigaction sa {
    }, old_int{}, old_term{};
    sa.sa_handler = on_stream_signal;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, &old_int);
    sigaction(SIGTERM, &sa, &old_term);
    so.stop = [] { return g_stream_stop != 0; };
    auto streamed = stream_to_folder(links, so, core::real_clock());
    sigaction(SIGINT, &old_int, nullptr);
    sigaction(SIGTERM, &old_term, nullptr);
    if (!streamed) {
      spdlog::error("{}", streamed.error().message);
      return 1;
    }
    int rc = 0;
    for (const auto& n : *streamed) {
      if (n.error) {
        spdlog::error("{} (its {} samples stay in {})", n.error->message, n.samples, n.journal.string());
        rc = 1;
        continue;
      }
      std::cout << fmt::format("wrote {} ({} samples, {} gaps, {} CRC errors; clock drift {:+.1f} ppm, ±{:.3f} ms){}\n",
                               n.csv.string(), n.samples, n.stats.gaps, n.stats.crc_errors, n.clock.drift_ppm(),
                               n.clock.uncertainty_s * 1e3, n.stopped_early ? "; stopped early by a signal" : "");
    }
    return rc;
  };
}

}  // namespace calbench::bench
