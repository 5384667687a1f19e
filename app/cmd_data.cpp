// calbench procedures / calbench profiles: what is built in and found on the data path.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <iostream>
#include <nlohmann/json.hpp>

#include "app/commands.hpp"
#include "app/instrument_options.hpp"
#include "bench/data_files.hpp"
#include "bench/procedure/procedure.hpp"
#include "core/atomic_file.hpp"
#include "core/read_file.hpp"

namespace calbench::cli {
namespace {

struct ListArgs {
  bool json = false, names = false;
};

Runner add_list_command(CLI::App& app, DataKind kind) {
  auto a = std::make_shared<ListArgs>();
  const bool procs = kind == DataKind::procedures;
  auto* cmd = app.add_subcommand(to_string(kind),
                                 procs ? "list the procedures calbench finds (`calbench run NAME`)"
                                       : "list the instrument profiles (`--profile NAME`) and serial node profiles "
                                         "(a bench file's `nodes: {serial: …}`) calbench finds");
  cmd->add_flag("--json", a->json, "print one JSON object");
  cmd->add_flag("--names", a->names, "print the names only, one a line");
  std::string where;
  for (const auto& d : data_dirs(kind)) where += (where.empty() ? "" : ", ") + d.string();
  cmd->footer(
      fmt::format("Searched in this order (the first NAME.yaml wins): next to the installed binary "
                  "(BIN/../share/calbench/{0}), $CALBENCH_DATA/{0}, the source tree's fixtures/{0}.",
                  to_string(kind)));
  return [a, kind, procs] {
    nlohmann::json out = nlohmann::json::array();
    for (const auto& name : list_data(kind)) {
      auto path = find_data_file(kind, name);
      if (!path) continue;
      nlohmann::json e = {{"name", name}, {"file", path->string()}};
      if (procs) {
        auto text = core::read_text_file(*path);
        auto p = text ? parse_procedure(*text, path->string()) : Expected<Procedure>(tl::unexpected(text.error()));
        if (p) {
          e["description"] = p->description;
          e["steps"] = p->steps.size();
        } else {
          e["error"] = p.error().message;
        }
      } else if (auto text = core::read_text_file(*path); text && devices::nodes::serial::is_node_profile(*text)) {
        // A serial node's profile: its kind says the format.
        auto p = devices::nodes::serial::parse_node_profile(*text, path->string());
        if (p) {
          e["kind"] = fmt::format("node ({})", devices::nodes::serial::to_string(p->format));
          e["model"] = p->model;
          e["source"] = p->source;
          e["rate_hz"] = p->rate_hz;
          e["baud"] = p->line.baud;
        } else {
          e["error"] = p.error().message;
        }
      } else {
        auto p = load_profile(name);
        if (p) {
          e["kind"] = devices::modbus::to_string(p->instrument);
          e["model"] = p->model;
          e["source"] = p->source;
        } else {
          e["error"] = p.error().message;
        }
      }
      out.push_back(e);
    }
    if (a->json) {
      std::cout << nlohmann::json{{to_string(kind), out}}.dump(2) << "\n";
      return 0;
    }
    for (const auto& e : out) {
      if (a->names) {
        std::cout << e["name"].get<std::string>() << "\n";
        continue;
      }
      const std::string what =
          e.contains("error") ? "unreadable: " + e["error"].get<std::string>()
          : procs ? fmt::format("{} steps — {}", e["steps"].get<std::size_t>(), e["description"].get<std::string>())
                  : fmt::format("{} {}", e["kind"].get<std::string>(), e["model"].get<std::string>());
      std::cout << fmt::format("{:<24} {}\n{:<24} {}\n", e["name"].get<std::string>(), what, "",
                               e["file"].get<std::string>());
    }
    return 0;
  };
}

}  // namespace

Runner add_procedures_command(CLI::App& app) {
  return add_list_command(app, DataKind::procedures);
}
Runner add_profiles_command(CLI::App& app) {
  return add_list_command(app, DataKind::profiles);
}

}  // namespace calbench::cli
