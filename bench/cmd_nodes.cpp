// calbench nodes / calbench stream
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "core/atomic_file.hpp"
#include "bench/commands.hpp"
#include "bench/node_sources.hpp"
#include "calib/recording.hpp"
#include "devices/nodes/capture.hpp"

namespace calbench::bench {
namespace fs = std::filesystem;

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
    if (!nodes) { spdlog::error("{}", nodes.error().message); return 1; }
    nlohmann::json j = {{"nodes", nlohmann::json::array()}};
    int rc = 0;
    for (auto& n : nodes->links) {
      auto id = n->identity();
      if (!id) { spdlog::error("{}", id.error().message); rc = 1; continue; }
      j["nodes"].push_back({{"serial", id->serial}, {"model", id->model}, {"firmware", id->firmware}, {"rate_hz", *rate}});
      if (!*json) std::cout << fmt::format("{}  {}  firmware {}  {} Hz\n", id->serial, id->model, id->firmware, *rate);
    }
    if (*json) std::cout << j.dump() << "\n";
    else if (nodes->links.empty()) std::cout << "no nodes found\n";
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
  cmd->add_option("--seconds", a->seconds, "how long to record")->required()->check(CLI::PositiveNumber);
  cmd->add_option("--rate", a->rate, "sample rate, Hz")->default_val(1000)->check(CLI::Range(1, 10000));
  cmd->add_option("--out", a->out, "folder for the recordings (created)")->required();
  cmd->footer("Each node records rate × seconds samples. Times are host seconds from the first node's first "
              "sample, synchronised per node (clock offset and drift). Samples are journaled to "
              "DIR/.<serial>.journal as they arrive; the CSV is written atomically at the end.");
  return [a] {
    auto nodes = open_nodes(a->src);
    if (!nodes) { spdlog::error("{}", nodes.error().message); return 1; }
    if (nodes->links.empty()) { spdlog::error("no nodes to stream from"); return 1; }
    std::error_code ec;
    fs::create_directories(a->out, ec);
    if (ec) { spdlog::error("cannot create {}: {}", a->out, ec.message()); return 1; }
    devices::nodes::CaptureOptions o;
    o.rate_hz = a->rate;
    o.samples = static_cast<std::size_t>(std::llround(a->seconds * a->rate));
    if (auto bad = o.validate()) { spdlog::error("{}", *bad); return 1; }
    // Journals: raw frames as they arrive, so a crash loses nothing received.
    std::vector<std::ofstream> journals;
    std::vector<fs::path> journal_paths;
    std::vector<devices::nodes::NodeLink*> links;
    for (std::size_t i = 0; i < nodes->links.size(); ++i) {
      links.push_back(nodes->links[i].get());
      journal_paths.push_back(fs::path(a->out) / fmt::format(".node{}.journal", i + 1));
      journals.emplace_back(journal_paths.back(), std::ios::binary | std::ios::trunc);
    }
    std::vector<std::size_t> since_flush(links.size(), 0);
    auto caps = devices::nodes::capture(links, o, [&](std::size_t i, const devices::nodes::Sample& s) {
      const auto f = devices::nodes::encode_frame(s);
      journals[i].write(reinterpret_cast<const char*>(f.data()), static_cast<std::streamsize>(f.size()));
      if (++since_flush[i] >= 100) { journals[i].flush(); since_flush[i] = 0; }
    });
    double t0 = INFINITY;
    for (const auto& c : caps)
      if (!c.error && !c.host_s.empty()) t0 = std::min(t0, c.host_s.front());
    int rc = 0;
    for (std::size_t i = 0; i < caps.size(); ++i) {
      journals[i].flush();
      const auto& c = caps[i];
      if (c.error) {
        spdlog::error("{} (its {} samples stay in {})", c.error->message, c.samples.size(), journal_paths[i].string());
        rc = 1;
        continue;
      }
      calib::Recording rec;
      rec.has_gyro = rec.has_temp = true;
      for (std::size_t k = 0; k < c.samples.size(); ++k) {
        calib::RecordingRow row;
        row.t = c.host_s[k] - t0;
        for (int ax = 0; ax < 3; ++ax) {
          row.acc[ax] = c.samples[k].raw[static_cast<std::size_t>(ax)];
          row.gyr[ax] = c.samples[k].raw[static_cast<std::size_t>(3 + ax)];
        }
        row.temp_c = c.samples[k].temp_centi_c / 100.0;
        rec.rows.push_back(row);
      }
      std::ostringstream csv;
      calib::write_recording_csv(csv, rec);
      const auto path = fs::path(a->out) / (c.identity.serial + ".csv");
      if (auto w = core::write_file_atomically(path, csv.str()); !w) { spdlog::error("{}", w.error().message); rc = 1; continue; }
      journals[i].close();
      fs::remove(journal_paths[i], ec);
      std::cout << fmt::format("wrote {} ({} samples, {} gaps, {} CRC errors; clock drift {:+.1f} ppm, ±{:.3f} ms)\n",
                               path.string(), c.samples.size(), c.stats.gaps, c.stats.crc_errors, c.clock.drift_ppm(),
                               c.clock.uncertainty_s * 1e3);
    }
    return rc;
  };
}

}  // namespace calbench::bench
