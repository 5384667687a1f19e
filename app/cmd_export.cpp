// calbench export: a calibration file, or every node of a session or fit
// folder, as JSON, YAML, CSV or a C header for firmware.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>

#include "app/commands.hpp"
#include "app/output.hpp"
#include "bench/inputs.hpp"
#include "calib/c_header.hpp"
#include "calib/calibration_export.hpp"
#include "core/atomic_file.hpp"
#include "core/file_name.hpp"
#include "core/read_file.hpp"

namespace calbench::cli {
namespace fs = std::filesystem;

namespace {

Expected<calib::CalibrationFile> read_calibration_file(const fs::path& p) {
  auto text = core::read_text_file(p);
  if (!text) return tl::unexpected(text.error());
  return calib::read_calibration(*text, p.string());
}

// The node calibrations (SERIAL.calib.json) of a session or fit folder, by serial.
Expected<std::vector<calib::CalibrationFile>> node_calibrations(const fs::path& dir) {
  std::vector<fs::path> files;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string name = e.path().filename().string();
    if (name.size() > 11 && name.compare(name.size() - 11, 11, ".calib.json") == 0) files.push_back(e.path());
  }
  if (ec) return fail(ErrorKind::io, fmt::format("cannot list {}: {}", dir.string(), ec.message()));
  std::sort(files.begin(), files.end());
  std::vector<calib::CalibrationFile> nodes;
  for (const auto& p : files) {
    auto c = read_calibration_file(p);
    if (!c) return tl::unexpected(c.error());
    if (calib::is_node_calibration(*c)) nodes.push_back(std::move(*c));
  }
  if (nodes.empty())
    return fail(ErrorKind::invalid_input,
                fmt::format("{} holds no node calibration (SERIAL.calib.json): give a finished session or the --out "
                            "folder of `calbench fit` (an older calbench did not write them: fit again)",
                            dir.string()));
  return nodes;
}

}  // namespace

Runner add_export_command(CLI::App& app) {
  struct Args {
    std::string calfile, format = "json", out, symbol;
    bool json = false;
  };
  auto a = std::make_shared<Args>();
  auto* cmd = app.add_subcommand(
      "export", "write a calibration file, or every node of a session, as json, yaml, csv or a C header");
  cmd->add_option("calfile", a->calfile,
                  "calibration file (*.calib.json, or a yaml/csv export), or a session or `fit --out` folder: "
                  "every node's SERIAL.calib.json in one document")
      ->required();
  cmd->add_option("--format", a->format, "json | yaml | csv | c-header")->default_val("json");
  cmd->add_option("-o,--output", a->out, "output file, written atomically (default, or -: standard output)");
  cmd->add_flag("--json", a->json, "with -o FILE: print one JSON object saying what was written");
  cmd->add_option("--symbol", a->symbol,
                  "c-header: the C name of the node's calibration (default calbench_<serial>) or of a folder's "
                  "array (default calbench_fleet)");
  cmd->footer(
      "yaml and csv read back (`calbench apply` takes them) to the same models. The C header of a node is a "
      "`static const calbench_calibration_t calbench_<serial>` (guard CALBENCH_<SERIAL>_H) with the serial, the "
      "file's checksum and the models, and `calbench_apply()` computing what `calbench apply` does "
      "(CALBENCH_REAL: float unless defined); headers of many nodes go into one build. A folder's header holds "
      "every node, `calbench_fleet[]`, `calbench_fleet_count` and `calbench_fleet_find(serial)`. "
      "Formats: docs/calibration-file.md.");
  return [a] {
    // A format or symbol that cannot be used is a command line refused: exit 2, as for CLI11's own checks.
    auto format = calib::parse_export_format(a->format);
    if (!format) {
      spdlog::error("{}", format.error().message);
      return 2;
    }
    if (!a->symbol.empty()) {
      if (*format != calib::ExportFormat::c_header) {
        spdlog::error("--symbol names the C header's symbol: give it with --format c-header");
        return 2;
      }
      if (const auto bad = calib::c_symbol_problem(a->symbol); !bad.empty()) {
        spdlog::error("--symbol {} cannot be a C symbol: {}", a->symbol, bad);
        return 2;
      }
    }
    const std::string target = a->out.empty() ? "-" : a->out;
    if (a->json && is_stdout(target)) {
      spdlog::error("--json says what was written: give -o FILE (the export itself goes to standard output)");
      return 1;
    }
    std::vector<std::string> serials;
    std::error_code ec;
    Expected<std::string> out = "";
    if (fs::is_directory(a->calfile, ec)) {
      auto nodes = node_calibrations(a->calfile);
      if (!nodes) {
        spdlog::error("{}", nodes.error().message);
        return 1;
      }
      const fs::path dir = core::folder_path(a->calfile);
      for (const auto& n : *nodes) serials.push_back(n.serial);
      out = calib::export_fleet(*nodes, dir.filename().string(), *format, a->symbol);
    } else {
      auto cal = read_calibration_file(a->calfile);
      if (!cal) {
        spdlog::error("{}", cal.error().message);
        return 1;
      }
      serials.push_back(cal->serial);
      out = calib::export_calibration(*cal, *format, a->symbol);
    }
    if (!out) {
      spdlog::error("{}", out.error().message);
      return 1;
    }
    if (auto w = write_output(target, *out); !w) {
      spdlog::error("{}", w.error().message);
      return 1;
    }
    if (a->json)
      std::cout << nlohmann::json{{"wrote", target}, {"format", a->format}, {"nodes", serials}}.dump() << "\n";
    else if (!is_stdout(target))
      std::cerr << "wrote " << a->out << "\n";
    return 0;
  };
}

}  // namespace calbench::cli
