#include <fmt/ranges.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <iostream>
#include <map>
#include <optional>

#include "app/commands.hpp"
#include "core/did_you_mean.hpp"
#include "core/version.hpp"

namespace calbench::cli {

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

namespace {

// A mistyped option or sub-command of `cmd`, answered with the nearest one
// (CLI11 would say "The following arguments were not expected" or "A
// subcommand is required"). argv[from…] are cmd's arguments; `path` names it.
std::optional<std::string> mistyped(CLI::App& cmd, int argc, char** argv, int from, const std::string& path,
                                    std::vector<std::string> options = {}) {
  // A sub-command also takes the options of the commands above it (given after it, they fall through).
  std::vector<std::string> subcommands;
  for (const auto* o : cmd.get_options())
    for (const auto& n : o->get_lnames()) options.push_back("--" + n);
  options.emplace_back("--help");
  for (const auto* sub : cmd.get_subcommands({})) subcommands.push_back(sub->get_name());
  for (int i = from; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--") break;
    if (std::find(subcommands.begin(), subcommands.end(), a) != subcommands.end())
      return mistyped(*cmd.get_subcommand(a), argc, argv, i + 1, path + " " + a, options);
    if (a.rfind("--", 0) == 0) {
      const std::string name = a.substr(0, a.find('='));
      if (std::find(options.begin(), options.end(), name) != options.end()) continue;
      // An option cut short is the likeliest slip, then the nearest by spelling.
      std::optional<std::string> near;
      int prefixed = 0;
      for (const auto& o : options)
        if (o.rfind(name, 0) == 0 && ++prefixed) near = o;
      if (prefixed != 1) near = core::nearest_name(name, options);
      return fmt::format("`{}` has no option {}{}; `{} --help` lists them", path, name,
                         near ? fmt::format(" — did you mean {}?", *near) : "", path);
    }
    // A word where only a sub-command can stand.
    if (!subcommands.empty() && cmd.get_require_subcommand_min() > 0 && a[0] != '-' && i == from) {
      const auto near = core::nearest_name(a, subcommands);
      return fmt::format("`{}` has no '{}'{}; it is one of: {}", path, a,
                         near ? fmt::format(" — did you mean `{} {}`?", path, *near) : "",
                         fmt::join(subcommands, ", "));
    }
  }
  return std::nullopt;
}

}  // namespace

int run_cli(int argc, char** argv) {
  // Messages for the technician go to stderr; stdout carries results only.
  spdlog::drop("calbench");  // run again in one process (the tests run commands in process)
  auto logger = spdlog::stderr_color_mt("calbench");
  logger->set_pattern("%^%l%$: %v");
  spdlog::set_default_logger(logger);

  // Named, so that usage lines say "calbench", not the path it was started by.
  CLI::App app{"calbench — calibration bench for inertial sensor nodes", "calbench"};
  app.set_version_flag("--version", core::software_version());
  app.require_subcommand(1);
  app.footer("Each command's --help says what it does; the formats and the bench are in docs/ (README.md lists them).");
  // Each command's options are built only when they can be used: the named
  // command's alone, none for --version, every command's only for the list
  // (--help, a mistyped name). Building all 25 costs more than the rest of a
  // start-up (docs/notes/start-up.md).
  static constexpr std::pair<const char*, Runner (*)(CLI::App&)> kCommands[] = {
      {"fit", add_fit_command},
      {"compare", add_compare_command},
      {"apply", add_apply_command},
      {"synth-recording", add_synth_command},
      {"read", add_read_command},
      {"turntable", add_turntable_command},
      {"chamber", add_chamber_command},
      {"sim", add_sim_command},
      {"nodes", add_nodes_command},
      {"stream", add_stream_command},
      {"flash", add_flash_command},
      {"run", add_run_command},
      {"resume", add_resume_command},
      {"export-recording", add_export_recording_command},
      {"report", add_report_command},
      {"export", add_export_command},
      {"noise", add_noise_command},
      {"sync", add_sync_command},
      {"procedures", add_procedures_command},
      {"profiles", add_profiles_command},
      {"check", add_check_command},
      {"store", add_store_command},
      {"history", add_history_command},
      {"calibration", add_calibration_command},
      {"fleet", add_fleet_command},
      {"serve", add_serve_command},
  };
  const std::string first = argc > 1 ? argv[1] : "";
  const bool named =
      std::any_of(std::begin(kCommands), std::end(kCommands), [&](const auto& c) { return first == c.first; });
  // A mistyped command is named with the nearest one, not "A subcommand is required".
  if (!first.empty() && first[0] != '-' && !named) {
    std::vector<std::string> names;
    for (const auto& c : kCommands) names.emplace_back(c.first);
    const auto near = core::nearest_name(first, names);
    spdlog::error("there is no command '{}'{}; `calbench --help` lists them", first,
                  near ? fmt::format(" — did you mean `calbench {}`?", *near) : "");
    return 2;
  }
  std::map<std::string, Runner> runners;
  for (const auto& [name, add] : kCommands)
    if (named ? first == name : first != "--version") runners[name] = add(app);
  if (named)
    if (auto slip = mistyped(*app.get_subcommand(first), argc, argv, 2, "calbench " + first)) {
      spdlog::error("{}", *slip);
      return 2;
    }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ExtrasError& e) {
    // CLI11 lists them backwards ("floor the on"); in the order given, and
    // the quoting that was likely meant when they follow an option's value.
    const auto extras = app.remaining(true);
    std::string hint;
    for (int k = 2; k < argc && !extras.empty(); ++k)
      if (argv[k] == extras.front() && std::string(argv[k - 2]).rfind("--", 0) == 0) {
        hint = fmt::format(" — a value with spaces needs quotes: {} \"{} {}\"", argv[k - 2], argv[k - 1],
                           fmt::join(extras, " "));
        break;
      }
    spdlog::error("unexpected argument{} '{}'{}", extras.size() == 1 ? "" : "s", fmt::join(extras, " "), hint);
    return 2;
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    // Every unreadable command line exits 2, as the README says (CLI11 has a code per kind: 106
    // for a missing argument), and says where the help is.
    if (e.get_exit_code() == 0) return app.exit(e);
    spdlog::error("{}; `calbench{}{} --help` says what it takes", e.what(), named ? " " : "", named ? first : "");
    return 2;
  }
  for (auto* sub : app.get_subcommands()) return run_guarded(sub->get_name(), runners.at(sub->get_name()));
  return 2;
}

}  // namespace calbench::cli
