// calbench synth-recording: a recording of the paper's protocol made by a
// simulated node with known error sources, plus its references file.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>

#include "app/commands.hpp"
#include "core/atomic_file.hpp"
#include "core/file_name.hpp"
#include "devices/sim/synthetic_recording.hpp"

namespace calbench::cli {
namespace {
struct SynthArgs {
  std::uint64_t seed = 1;
  std::string serial = "SIM0001";
  std::string out;
  double seconds = 1.0;
  double rate = 100;
  double placement_deg = 0;
  bool json = false;
};
}  // namespace

Runner add_synth_command(CLI::App& app) {
  auto args = std::make_shared<SynthArgs>();
  auto* cmd = app.add_subcommand("synth-recording",
                                 "write a synthetic recording of the paper's protocol from a simulated node");
  cmd->add_option("--seed", args->seed, "seed of the simulated node and its noise")->default_val(1);
  cmd->add_option("--serial", args->serial, "serial of the simulated node")->default_val("SIM0001");
  cmd->add_option("--out", args->out, "folder for <serial>.csv and <serial>.refs.yaml (created)")->required();
  cmd->add_flag("--json", args->json, "print one JSON object: the files written");
  // Bounded so the recording (held in memory, then written) stays a file a fit can read.
  cmd->add_option("--seconds", args->seconds, "seconds per segment (above 0, at most 600)")
      ->default_val(1.0)
      ->check(CLI::Range(1e-3, 600.0));
  cmd->add_option("--rate", args->rate,
                  "sample rate of the synthetic recording, Hz (1-10000; 100 as the bundled recordings)")
      ->default_val(100)
      ->check(CLI::Range(1.0, 10000.0));
  cmd->add_option("--placement-error", args->placement_deg, "degrees: random error of each placed pose (0-45)")
      ->default_val(0.0)
      ->check(CLI::Range(0.0, 45.0));
  return [args] {
    if (auto ok = core::check_file_name(args->serial, "--serial"); !ok) {
      spdlog::error("{}", ok.error().message);
      return 1;
    }
    // The recording is made in memory: at most 20 M rows (~2 GB of CSV).
    const auto plan = devices::sim::paper_protocol(args->seconds);
    double rows = 0;
    for (const auto& seg : plan) rows += seg.seconds * args->rate;
    if (rows > 20e6) {
      spdlog::error("--seconds {} at --rate {} Hz makes {:.3g} rows over the protocol's {} segments; at most 2e+07",
                    args->seconds, args->rate, rows, plan.size());
      return 1;
    }
    const auto node = devices::sim::paper_node(args->seed, args->serial);
    devices::sim::SynthesisOptions opt;
    opt.seed = args->seed;
    opt.sample_rate_hz = args->rate;
    opt.placement_error_deg = args->placement_deg;
    const auto syn = devices::sim::synthesize(node, plan, opt);
    std::error_code ec;
    std::filesystem::create_directories(args->out, ec);
    if (ec) {
      spdlog::error("cannot create {}: {}", args->out, ec.message());
      return 1;
    }
    std::ostringstream csv;
    calib::write_recording_csv(csv, syn.recording);
    const auto dir = std::filesystem::path(args->out);
    const auto csv_path = dir / (args->serial + ".csv");
    const auto refs_path = dir / (args->serial + ".refs.yaml");
    const std::string header =
        fmt::format("# Synthetic references: `calbench synth-recording --seed {} --serial {} --seconds {} --rate {}`\n",
                    args->seed, args->serial, args->seconds, args->rate);
    std::vector<std::string> wrote;
    for (const auto& [path, content] :
         {std::pair{csv_path, csv.str()}, std::pair{refs_path, header + calib::to_yaml(syn.references)}}) {
      if (auto w = core::write_file_atomically(path, content); !w) {
        spdlog::error("{}", w.error().message);
        return 1;
      }
      wrote.push_back(path.string());
      if (!args->json) std::cout << "wrote " << path.string() << "\n";
    }
    if (args->json) std::cout << nlohmann::json{{"wrote", wrote}}.dump() << "\n";
    return 0;
  };
}

}  // namespace calbench::cli
