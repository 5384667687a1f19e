#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <iostream>
#include <map>

#include "bench/commands.hpp"
#include "core/did_you_mean.hpp"
#include "core/version.hpp"

namespace calbench::bench {

int run_guarded(const std::string& command, const Runner& runner) {
  // The last resort: whatever escapes a command is a bug in calbench, not a
  // bad input (every parser returns its own error). Say so, and which command.
  try {
    return runner();
  } catch (const std::bad_alloc&) {
    spdlog::error("internal error in `calbench {}`: out of memory", command);
  } catch (const std::exception& e) {
    spdlog::error("internal error in `calbench {}`: {}; this is a bug in calbench, please report it with the command",
                  command, e.what());
  } catch (...) {
    spdlog::error("internal error in `calbench {}`: unknown exception; this is a bug in calbench, please report it",
                  command);
  }
  return kInternalErrorExit;
}

int run_cli(int argc, char** argv, const std::vector<std::pair<std::string, CommandAdder>>& more) {
  // Messages for the technician go to stderr; stdout carries results only.
  auto logger = spdlog::stderr_color_mt("calbench");
  logger->set_pattern("%^%l%$: %v");
  spdlog::set_default_logger(logger);

  CLI::App app{"calbench — calibration bench for inertial sensor nodes"};
  app.set_version_flag("--version", core::software_version());
  app.require_subcommand(1);
  app.footer("Each command's --help says what it does; the formats and the bench are in docs/ (README.md lists them).");
  std::map<std::string, Runner> runners;
  runners["fit"] = add_fit_command(app);
  runners["compare"] = add_compare_command(app);
  runners["apply"] = add_apply_command(app);
  runners["synth-recording"] = add_synth_command(app);
  runners["read"] = add_read_command(app);
  runners["turntable"] = add_turntable_command(app);
  runners["chamber"] = add_chamber_command(app);
  runners["sim"] = add_sim_command(app);
  runners["nodes"] = add_nodes_command(app);
  runners["stream"] = add_stream_command(app);
  runners["run"] = add_run_command(app);
  runners["resume"] = add_resume_command(app);
  runners["export-recording"] = add_export_recording_command(app);
  runners["report"] = add_report_command(app);
  runners["export"] = add_export_command(app);
  runners["procedures"] = add_procedures_command(app);
  runners["profiles"] = add_profiles_command(app);
  runners["check"] = add_check_command(app);
  runners["store"] = add_store_command(app);
  runners["history"] = add_history_command(app);
  runners["calibration"] = add_calibration_command(app);
  runners["fleet"] = add_fleet_command(app);
  for (const auto& [name, add] : more) runners[name] = add(app);
  // A mistyped command is named with the nearest one, not "A subcommand is required".
  if (argc > 1 && argv[1][0] != '-') {
    std::vector<std::string> names;
    for (const auto* sub : app.get_subcommands({})) names.push_back(sub->get_name());
    if (std::find(names.begin(), names.end(), argv[1]) == names.end()) {
      const auto near = core::nearest_name(argv[1], names);
      spdlog::error("there is no command '{}'{}; `calbench --help` lists them", argv[1],
                    near ? fmt::format(" — did you mean `calbench {}`?", *near) : "");
      return 2;
    }
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  for (auto* sub : app.get_subcommands()) return run_guarded(sub->get_name(), runners.at(sub->get_name()));
  return 2;
}

}  // namespace calbench::bench
