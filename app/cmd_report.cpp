// calbench report: a session's or a fit folder's comparison as HTML, Markdown or CSV.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <filesystem>
#include <iostream>

#include "app/commands.hpp"
#include "app/output.hpp"
#include "bench/report_folder.hpp"
#include "core/atomic_file.hpp"
#include "reports/report.hpp"

namespace calbench::cli {
namespace fs = std::filesystem;

Runner add_report_command(CLI::App& app) {
  struct Args {
    std::string dir, html, csv;
    bool markdown = false, json = false;
    reports::FleetOptions fleet;
  };
  auto a = std::make_shared<Args>();
  auto* cmd = app.add_subcommand("report", "report a session or a fit folder: methods per node, plots, the fleet");
  cmd->add_option("folder", a->dir, "a finished session (calbench run) or the --out folder of calbench fit")
      ->required();
  cmd->add_option("--html", a->html, "write one self-contained HTML page (inline SVG plots, printable) to this file");
  auto* md =
      cmd->add_flag("--markdown", a->markdown, "print the tables as Markdown (the default when no output is named)");
  cmd->add_flag("--json", a->json, "print the tables, summaries and what to do per node as one JSON object")
      ->excludes(md);
  cmd->add_option("--csv", a->csv, "write every table as CSV into this folder (created), full precision");
  cmd->add_option("--outlier-z", a->fleet.robust_z, "fleet: robust z-score above which a parameter is an outlier")
      ->default_val(3.5);
  cmd->add_option("--sensitivity-tolerance", a->fleet.sensitivity_tolerance_pct,
                  "fleet: flag a sensitivity this far (%) off the datasheet")
      ->default_val(10);
  cmd->add_option("--accel-offset-tolerance", a->fleet.accel_offset_tolerance_g,
                  "fleet: flag an accelerometer offset this far (g) off the datasheet")
      ->default_val(0.1);
  cmd->add_option("--gyro-offset-tolerance", a->fleet.gyro_offset_tolerance_dps,
                  "fleet: flag a gyroscope offset this far (deg/s) off the datasheet")
      ->default_val(10);
  cmd->footer(
      "The numbers are the ones `calbench compare` prints for the same data: they come from the folder's "
      "SERIAL.comparison.json and calibration files (checked by their checksums), nothing is refitted. "
      "A finished session is read-only: write the report elsewhere.");
  return [a] {
    if (auto bad = a->fleet.validate()) {
      spdlog::error("{}", *bad);
      return 1;
    }
    auto in = load_report_input(a->dir);
    if (!in) {
      spdlog::error("{}", in.error().message);
      return 1;
    }
    // A finished session stays as the run left it.
    if (in->session) {
      const auto session = fs::weakly_canonical(a->dir);
      for (const auto& target : {a->html, a->csv}) {
        if (target.empty() || is_stdout(target)) continue;
        const auto t = fs::weakly_canonical(fs::absolute(target));
        const auto [end, rest] = std::mismatch(session.begin(), session.end(), t.begin(), t.end());
        if (end == session.end()) {
          spdlog::error("{} is a finished session and read-only: write the report elsewhere (not {})", a->dir, target);
          return 1;
        }
      }
    }
    if (is_stdout(a->csv)) {
      spdlog::error("--csv names a folder (one CSV file per table), not -");
      return 1;
    }
    auto report = reports::build_report_checked(*in, a->fleet);
    if (!report) {
      spdlog::error("{}", report.error().message);
      return 1;
    }
    if (!a->html.empty()) {
      if (auto w = write_output(a->html, reports::render_html(*report)); !w) {
        spdlog::error("{}", w.error().message);
        return 1;
      }
      if (!is_stdout(a->html)) std::cerr << "wrote " << a->html << "\n";
    }
    if (!a->csv.empty()) {
      std::error_code ec;
      fs::create_directories(a->csv, ec);
      if (ec) {
        spdlog::error("cannot create {}: {}", a->csv, ec.message());
        return 1;
      }
      for (const auto& [name, text] : reports::render_csv(*report)) {
        if (auto w = core::write_file_atomically(fs::path(a->csv) / name, text); !w) {
          spdlog::error("{}", w.error().message);
          return 1;
        }
        std::cerr << "wrote " << (fs::path(a->csv) / name).string() << "\n";
      }
    }
    if (a->json)
      std::cout << reports::render_json(*report);
    else if (a->markdown || (a->html.empty() && a->csv.empty()))
      std::cout << reports::render_markdown(*report);
    return 0;
  };
}

}  // namespace calbench::cli
