#pragma once
// The calbench subcommands. Each registers itself on the CLI11 app and returns
// a runner that yields the process exit code; messages go to stderr through
// spdlog, results to stdout.
#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <functional>
#include <string>
#include <utility>
#include <vector>

namespace calbench::bench {}
namespace calbench::cli {
// The command line is a thin layer over bench's services: its files name them unqualified.
using namespace calbench::bench;

using Runner = std::function<int()>;

// Exit codes: 0 success, 1 an error the user can act on (named in the
// message), 2 and CLI11's 1xx a command line it refused, 70 an internal error
// (EX_SOFTWARE), 75 a run interrupted on request (EX_TEMPFAIL: resume it).
inline constexpr int kInternalErrorExit = 70;
// A run interrupted on request (Ctrl-C, SIGTERM): nothing failed, `resume` goes on (EX_TEMPFAIL).
inline constexpr int kInterruptedExit = 75;

// The node sample rate wherever a command asks nodes to stream (run, stream, nodes).
inline constexpr int kDefaultNodeRateHz = 200;

// An option's old spelling, kept for one release: hidden from --help, it sets
// the same value as the new one and says it is going.
template <class T>
void add_deprecated_option(CLI::App* cmd, const std::string& old_name, const std::string& new_name, T& target) {
  cmd->add_option_function<T>(
         old_name,
         [&target, old_name, new_name](const T& value) {
           spdlog::warn("{} is now {}; the old spelling goes in the next release", old_name, new_name);
           target = value;
         },
         "deprecated: " + new_name)
      ->group("");
}

Runner add_fit_command(CLI::App& app);
Runner add_compare_command(CLI::App& app);
Runner add_apply_command(CLI::App& app);
Runner add_synth_command(CLI::App& app);
Runner add_read_command(CLI::App& app);
Runner add_turntable_command(CLI::App& app);
Runner add_chamber_command(CLI::App& app);
Runner add_sim_command(CLI::App& app);
Runner add_nodes_command(CLI::App& app);
Runner add_stream_command(CLI::App& app);
Runner add_flash_command(CLI::App& app);
Runner add_run_command(CLI::App& app);
Runner add_resume_command(CLI::App& app);
Runner add_export_recording_command(CLI::App& app);
Runner add_report_command(CLI::App& app);
Runner add_export_command(CLI::App& app);
Runner add_noise_command(CLI::App& app);
Runner add_sync_command(CLI::App& app);
Runner add_procedures_command(CLI::App& app);
Runner add_profiles_command(CLI::App& app);
Runner add_check_command(CLI::App& app);
Runner add_store_command(CLI::App& app);
Runner add_history_command(CLI::App& app);
Runner add_calibration_command(CLI::App& app);
Runner add_fleet_command(CLI::App& app);
Runner add_serve_command(CLI::App& app);

// Runs one command behind the top-level guard: an exception that escapes it
// becomes "error: internal error in `calbench COMMAND`: ..." and exit 70.
int run_guarded(const std::string& command, const Runner& runner);
int run_cli(int argc, char** argv);

}  // namespace calbench::cli
