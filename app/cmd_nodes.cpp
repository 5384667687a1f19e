// calbench nodes / calbench stream
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>

#include "app/commands.hpp"
#include "app/options.hpp"
#include "bench/benchfile/bench_file.hpp"
#include "bench/node_calibrations.hpp"
#include "bench/node_sources.hpp"
#include "bench/serial_nodes.hpp"
#include "bench/stop_signals.hpp"
#include "bench/store_use.hpp"
#include "bench/stream.hpp"
#include "calib/recording.hpp"
#include "core/atomic_file.hpp"
#include "core/read_file.hpp"
#include "devices/nodes/capture.hpp"

namespace calbench::cli {
namespace fs = std::filesystem;

namespace {
// What `calbench nodes --json` says of the calibration a node carries.
nlohmann::json carried_json(const bench::CarriedCalibration& c) {
  return {
      {"can_hold", c.can_hold},     {"checksum", c.checksum ? nlohmann::json(*c.checksum) : nlohmann::json(nullptr)},
      {"for_serial", c.for_serial}, {"session", c.session_id},
      {"current", c.current},       {"against_store", c.against_store}};
}
// The store the nodes' calibrations are compared with: opened when the first node that can hold
// one asks, once for all of them; one that cannot be opened is said once.
class StoreForNodes {
 public:
  explicit StoreForNodes(const bench::StoreOptions& o) : options_(o) {}
  store::Store* get() {
    if (!tried_) {
      tried_ = true;
      auto s = bench::open_store(options_);
      if (!s)
        spdlog::warn("{} (the nodes' calibrations are shown without it)", s.error().message);
      else
        opened_ = std::move(*s);
    }
    return opened_ ? opened_->store.get() : nullptr;
  }

 private:
  bench::StoreOptions options_;
  bool tried_ = false;
  std::optional<bench::OpenedStore> opened_;
};

// The calibration a node carries, into its JSON entry; its text for the node's line, or none when it
// could not be read (said, and the status is 1).
std::optional<std::string> add_carried(devices::nodes::NodeLink& link, const devices::nodes::Identity& id,
                                       StoreForNodes& store, nlohmann::json& entry, int& rc) {
  auto c = bench::carried_calibration(link, id, id.holds_calibrations() ? store.get() : nullptr);
  if (!c) {
    spdlog::error("{}", c.error().message);
    rc = 1;
    return std::nullopt;
  }
  entry["calibration"] = carried_json(*c);
  return c->line();
}
}  // namespace

Runner add_nodes_command(CLI::App& app) {
  auto src = std::make_shared<NodeSourceOptions>();
  auto json = std::make_shared<bool>(false);
  auto rate = std::make_shared<int>(kDefaultNodeRateHz);
  auto* cmd = app.add_subcommand("nodes", "list the sensor nodes (USB, simulated with --sim N, or a bench file's)");
  add_node_source_options(*cmd, *src);
  auto bench_file = std::make_shared<std::string>();
  auto seconds = std::make_shared<double>(1.0);
  cmd->add_option(
      "--bench", *bench_file,
      "a bench file: its serial nodes, each read for --seconds and its real rate measured, and its USB nodes");
  cmd->add_option("--seconds", *seconds, "how long each serial node is read")
      ->default_val(1.0)
      ->check(CLI::Range(0.1, 60.0));
  cmd->add_flag("--json", *json,
                "print {\"nodes\":[{serial, model, firmware, stream_rate_hz, calibration: {checksum, for_serial, "
                "session, current, against_store}}]}");
  auto store = std::make_shared<bench::StoreOptions>();
  add_store_options(cmd, *store, false);
  cmd->add_option("--rate", *rate,
                  "the rate to ask each node to stream at, Hz (shown as asked: a node does not report its rate)")
      ->default_val(kDefaultNodeRateHz);
  return [src, json, rate, bench_file, seconds, store] {
    nlohmann::json j = {{"nodes", nlohmann::json::array()}};
    int rc = 0;
    StoreForNodes stores(*store);
    if (!bench_file->empty()) {
      auto text = core::read_text_file(*bench_file);
      if (!text) {
        spdlog::error("{}", text.error().message);
        return 1;
      }
      auto file = parse_bench_file_nodes(*text, *bench_file);
      if (!file) {
        spdlog::error("{}", file.error().message);
        return 1;
      }
      for (const auto& sn : file->serial_nodes) {
        const auto p = probe_serial_node(sn, *seconds);
        nlohmann::json e = {{"serial", p.serial},
                            {"model", p.model},
                            {"format", p.format},
                            {"port", p.port},
                            {"profile_rate_hz", p.profile_rate_hz},
                            {"stream_rate_hz", p.rate_hz ? nlohmann::json(*p.rate_hz) : nlohmann::json(nullptr)},
                            {"samples", p.samples},
                            {"device_time", p.device_time},
                            {"frames", p.stats.frames},
                            {"bad_checksums", p.stats.bad_checksums},
                            {"unparsable_lines", p.stats.unparsable_lines},
                            {"skipped_bytes", p.stats.skipped_bytes},
                            {"missing", p.stats.missing},
                            {"problem", p.problem ? nlohmann::json(*p.problem) : nlohmann::json(nullptr)}};
        // A node kit over a UART: the calibration it carries too.
        std::string carried_line;
        if (p.ok() && sn.profile.format == devices::nodes::serial::SerialFormat::calbench_uart) {
          auto l = bench::open_uart_link(*bench_file, sn);
          auto id = l ? l->link->identity() : Expected<devices::nodes::Identity>(tl::unexpected(l.error()));
          if (!id) {
            spdlog::error("{}", id.error().message);
            rc = 1;
          } else if (auto line = add_carried(*l->link, *id, stores, e, rc)) {
            carried_line = "; " + *line;
          }
        }
        j["nodes"].push_back(e);
        if (!p.ok()) rc = 1;
        if (!*json) std::cout << p.line() << carried_line << "\n";
      }
      // Its USB nodes too, if it wants any.
      if (!file->wants_usb_nodes()) {
        if (*json) std::cout << j.dump() << "\n";
        return rc;
      }
      src->vid_pid = fmt::format("{:04x}:{:04x}", file->vid, file->pid);
      src->serials = file->serials;
    }
    auto nodes = open_nodes(*src);
    if (!nodes) {
      spdlog::error("{}", nodes.error().message);
      return 1;
    }
    // The calibration each node carries, against the store's current.
    std::map<std::string, devices::nodes::NodeLink*> link_of;
    for (auto& l : nodes->links)
      if (auto id = l->identity()) link_of[id->serial] = l.get();
    for (auto* n : nodes->streams()) {
      auto id = n->identity();
      if (!id) {
        spdlog::error("{}", id.error().message);
        rc = 1;
        continue;
      }
      const double at = n->rate_hz(*rate);
      nlohmann::json e = {
          {"serial", id->serial}, {"model", id->model}, {"firmware", id->firmware}, {"stream_rate_hz", at}};
      std::string carried_line;
      if (auto it = link_of.find(id->serial); it != link_of.end())
        if (auto line = add_carried(*it->second, *id, stores, e, rc)) carried_line = "  " + *line;
      j["nodes"].push_back(e);
      if (!*json)
        std::cout << fmt::format("{}  {}  firmware {}  {}{}\n", id->serial, id->model, id->firmware,
                                 at == *rate ? fmt::format("would stream at {} Hz (--rate)", *rate)
                                             : fmt::format("streams at {:g} Hz (its profile)", at),
                                 carried_line);
    }
    if (*json)
      std::cout << j.dump() << "\n";
    else if (nodes->owned.empty())
      std::cout << fmt::format(
          "no nodes found with USB id {}: check the cables, that the node is powered, and the udev rule that "
          "lets this user open it (docs/node-protocol.md); `lsusb` should list it\n",
          src->vid_pid);
    return rc;
  };
}

Runner add_stream_command(CLI::App& app) {
  struct Args {
    NodeSourceOptions src;
    double seconds = 2;
    int rate = kDefaultNodeRateHz;
    std::string out;
    bool json = false;
  };
  auto a = std::make_shared<Args>();
  auto* cmd = app.add_subcommand("stream", "record every node to DIR/<serial>.csv (the recording import format)");
  add_node_source_options(*cmd, a->src);
  cmd->add_option("--bench", a->src.bench_file,
                  "a bench file: its serial nodes (each at its profile's rate), and its USB nodes when it names some "
                  "or has no serial ones");
  cmd->add_option("--seconds", a->seconds,
                  "how long to record (at most a week; Ctrl-C ends it early and keeps what arrived)")
      ->required()
      ->check(CLI::PositiveNumber);
  cmd->add_option("--rate", a->rate, "node sample rate, Hz")
      ->default_val(kDefaultNodeRateHz)
      ->check(CLI::Range(1, 10000));
  cmd->add_option("--out", a->out, "folder for the recordings (created)")->required();
  cmd->add_flag("--json", a->json, "print one JSON object: per node its file, counts and clock");
  cmd->footer(
      "Each node records its rate × seconds samples (a USB node streams at --rate, a serial node at its profile's). "
      "Times are host seconds from the first node's first sample, on the host's clock per node: a USB node's by "
      "round trips (offset and drift), a serial node's stamps by a one-way translation, an unstamped sample by its "
      "arrival less the line's carry. Samples are journaled to "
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
    if (nodes->owned.empty()) {
      spdlog::error("no nodes to stream from");
      return 1;
    }
    const auto links = nodes->streams();
    // Ctrl-C (or SIGTERM) ends the stream and keeps what arrived.
    auto streamed = [&] {
      StopSignals signals;
      so.stop = [&] { return signals.requested(); };
      return stream_to_folder(links, so, core::real_clock());
    }();
    if (!streamed) {
      spdlog::error("{}", streamed.error().message);
      return 1;
    }
    int rc = 0;
    if (a->json) {
      nlohmann::json nodes = nlohmann::json::array();
      for (const auto& n : *streamed) {
        nlohmann::json j = {{"serial", n.serial},
                            {"node", n.describe},
                            {"samples", n.samples},
                            {"wanted", n.wanted},
                            {"frames", n.stats.frames},
                            {"gaps", n.stats.gaps},
                            {"missing", n.stats.missing},
                            {"crc_errors", n.stats.bad_checksums},
                            {"unparsable_lines", n.stats.unparsable_lines},
                            {"skipped_bytes", n.stats.skipped_bytes},
                            {"ignored_frames", n.stats.ignored_frames},
                            {"stale_dropped", n.stats.stale_dropped},
                            {"time_source", devices::nodes::to_string(n.timing.source)},
                            {"timing_error_ms", n.timing.error_s * 1e3},
                            {"stopped_early", n.stopped_early}};
        if (n.error) {
          j["error"] = n.error->message;
          j["journal"] = n.journal.string();
          rc = 1;
        } else {
          j["csv"] = n.csv.string();
          j["node_clock_ppm"] = n.clock.node_rate_error_ppm();
          j["node_clock_ppm_uncertainty"] = n.clock.ratio_uncertainty * 1e6;
          j["sync_ms"] = n.clock.uncertainty_s * 1e3;
        }
        nodes.push_back(j);
      }
      std::cout << nlohmann::json{{"nodes", nodes}}.dump() << "\n";
      return rc;
    }
    for (const auto& n : *streamed) {
      if (n.error) {
        spdlog::error("{} (its {} samples stay in {})", n.error->message, n.samples, n.journal.string());
        rc = 1;
        continue;
      }
      if (n.timing.source == devices::nodes::TimeSource::round_trip) {
        std::cout << fmt::format(
            "wrote {} ({} samples; {} gaps missing {} samples, {} CRC errors, {} stale frames dropped; node clock "
            "{:.1f} ± {:.1f} ppm {}, synchronised to ±{:.3f} ms){}\n",
            n.csv.string(), n.samples, n.stats.gaps, n.stats.missing, n.stats.bad_checksums, n.stats.stale_dropped,
            std::abs(n.clock.node_rate_error_ppm()), n.clock.ratio_uncertainty * 1e6,
            n.clock.node_rate_error_ppm() >= 0 ? "fast" : "slow", n.clock.uncertainty_s * 1e3,
            n.stopped_early ? "; stopped early by a signal" : "");
        continue;
      }
      std::cout << fmt::format(
          "wrote {} ({} samples; {} bad checksums, {} unparsable lines, {} bytes skipped, {} frames ignored, {} gaps "
          "missing {} samples; {}){}\n",
          n.csv.string(), n.samples, n.stats.bad_checksums, n.stats.unparsable_lines, n.stats.skipped_bytes,
          n.stats.ignored_frames, n.stats.gaps, n.stats.missing,
          n.timing.source == devices::nodes::TimeSource::device_stamps
              ? fmt::format("its stamps on the host clock, node clock {:+.1f} ppm, timing error ±{:.3f} ms",
                            -n.timing.drift_ppm, n.timing.error_s * 1e3)
              : fmt::format("timed on arrival, timing error ±{:.3f} ms", n.timing.error_s * 1e3),
          n.stopped_early ? "; stopped early by a signal" : "");
    }
    return rc;
  };
}

}  // namespace calbench::cli
