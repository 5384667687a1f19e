// calbench export: a calibration file, or every node of a session or fit
// folder, as JSON, YAML, CSV or a C header for firmware, or in the form a
// downstream tool reads (Kalibr, OpenVINS, PX4, ArduPilot, imu_tk, ROS), with
// what that tool cannot hold said and measured.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>
#include <tuple>

#include "app/commands.hpp"
#include "app/output.hpp"
#include "bench/export_sources.hpp"
#include "calib/c_header.hpp"
#include "calib/calibration_export.hpp"
#include "calib/target_files.hpp"
#include "core/atomic_file.hpp"
#include "core/file_name.hpp"

namespace calbench::cli {
namespace fs = std::filesystem;

namespace {

struct Args {
  std::string calfile, format = "json", out, out_dir, symbol;
  bool json = false, clamp = false;
  int imu_index = -1;
  double gravity = calib::kStandardGravity;
  std::string accel_datasheet, gyro_datasheet;
  long accel_id = 0, gyro_id = 0;
  bench::InputOptions recording;
};

// "SENS,OFFSET" (one for every axis) or "SX,SY,SZ,OX,OY,OZ".
Expected<calib::Datasheet> parse_datasheet(const std::string& text, const std::string& option) {
  std::vector<double> v;
  std::size_t at = 0;
  while (at <= text.size()) {
    const auto comma = text.find(',', at);
    const std::string part = text.substr(at, comma == std::string::npos ? std::string::npos : comma - at);
    try {
      std::size_t used = 0;
      v.push_back(std::stod(part, &used));
      if (used != part.size()) throw std::invalid_argument(part);
    } catch (const std::exception&) {
      return fail(
          ErrorKind::invalid_input,
          fmt::format("{} {}: '{}' is not a number (SENSITIVITY,OFFSET: counts per unit, counts)", option, text, part));
    }
    if (comma == std::string::npos) break;
    at = comma + 1;
  }
  calib::Datasheet ds;
  if (v.size() == 2) {
    ds.sensitivity.setConstant(v[0]);
    ds.offset.setConstant(v[1]);
  } else if (v.size() == 6) {
    ds.sensitivity << v[0], v[1], v[2];
    ds.offset << v[3], v[4], v[5];
  } else {
    return fail(ErrorKind::invalid_input,
                fmt::format("{} {}: give SENSITIVITY,OFFSET (2 numbers) or SX,SY,SZ,OX,OY,OZ (6)", option, text));
  }
  return ds;
}

nlohmann::json loss_json(const calib::SensorLoss& l) {
  const bool acc = l.sensor == calib::Sensor::accel;
  nlohmann::json j = {{"sensor", calib::to_string(l.sensor)},
                      {"held_out", l.held_out},
                      {"synthetic", l.synthetic},
                      {"segments", l.segments}};
  j[acc ? "calbench_tilt_rmse_deg" : "calbench_rate_rmse_dps"] = l.calbench;
  j[acc ? "target_tilt_rmse_deg" : "target_rate_rmse_dps"] = l.target;
  j[acc ? "calbench_norm_rms_g" : "calbench_rate_vector_rmse_dps"] = l.calbench_other;
  j[acc ? "target_norm_rms_g" : "target_rate_vector_rmse_dps"] = l.target_other;
  return j;
}

nlohmann::json input_json(const calib::InputConversion& in) {
  return {{"zero", {in.zero[0], in.zero[1], in.zero[2]}},
          {"counts_per_unit", {in.counts_per_unit[0], in.counts_per_unit[1], in.counts_per_unit[2]}},
          {"si_per_unit", in.si_per_unit},
          {"unit", in.unit},
          {"source", in.source}};
}

// One node to a downstream tool's files: where they go, and what the command says about them.
int export_to_target(const Args& a, calib::Target target, const std::vector<bench::ExportSource>& nodes,
                     bool from_folder) {
  const bool many_files = target == calib::Target::imu_tk;
  if (from_folder && a.out_dir.empty()) {
    spdlog::error("a folder's nodes go one set of files per node: give --out DIR (they are named by serial)");
    return 2;
  }
  if (!a.out_dir.empty() && !a.out.empty()) {
    spdlog::error("give -o FILE (one node) or --out DIR (files named by serial), not both");
    return 2;
  }
  if (a.out_dir.empty() && (a.out.empty() || is_stdout(a.out)) && many_files) {
    spdlog::error(
        "imu-tk writes two .calib files and their notes: give -o PREFIX (PREFIX_acc.calib, "
        "PREFIX_gyro.calib, PREFIX.imu-tk.yaml) or --out DIR");
    return 2;
  }
  if (a.json && a.out_dir.empty() && (a.out.empty() || is_stdout(a.out))) {
    spdlog::error(
        "--json says what was written: give -o FILE or --out DIR (the export itself goes to standard "
        "output)");
    return 1;
  }
  // The datasheets given on the command line, read once for every node (and before anything is written).
  std::optional<calib::Datasheet> accel_ds, gyro_ds;
  for (auto [text, option, into] : {std::tuple{&a.accel_datasheet, "--accel-datasheet", &accel_ds},
                                    std::tuple{&a.gyro_datasheet, "--gyro-datasheet", &gyro_ds}}) {
    if (text->empty()) continue;
    auto ds = parse_datasheet(*text, option);
    if (!ds) {
      spdlog::error("{}", ds.error().message);
      return 2;
    }
    *into = *ds;
  }
  if (!a.out_dir.empty()) {
    std::error_code ec;
    fs::create_directories(a.out_dir, ec);
    if (ec) {
      spdlog::error("cannot create {}: {}", a.out_dir, ec.message());
      return 1;
    }
  }
  calib::ProjectionOptions opt;
  opt.gravity = a.gravity;
  opt.imu_index = a.imu_index;
  opt.clamp = a.clamp;
  nlohmann::json report = {{"format", calib::to_string(target)}, {"nodes", nlohmann::json::array()}};
  for (const auto& src : nodes) {
    calib::ProjectionOptions o = bench::projection_options(src, opt);
    if (accel_ds) o.accel_datasheet = accel_ds, o.datasheet_source = "--accel-datasheet";
    if (gyro_ds) {
      o.gyro_datasheet = gyro_ds;
      o.datasheet_source = accel_ds ? "--accel-datasheet, --gyro-datasheet" : "--gyro-datasheet";
    }
    if (auto bad = o.validate(target); !bad.empty()) {
      spdlog::error("{}", bad);
      return 2;
    }
    auto p = calib::project(src.file, target, o, src.captures ? &*src.captures : nullptr);
    if (!p) {
      spdlog::error("{}", p.error().message);
      return 1;
    }
    auto files = calib::target_files(*p, a.accel_id, a.gyro_id);
    std::vector<std::string> written;
    for (const auto& f : files) {
      std::string path;
      if (!a.out_dir.empty()) {
        path = (fs::path(a.out_dir) / f.name).string();
      } else if (a.out.empty() || is_stdout(a.out)) {
        path = "-";
      } else if (many_files) {
        path = a.out + f.name.substr(src.file.serial.size());  // PREFIX_acc.calib …
      } else {
        path = a.out;
      }
      if (auto w = write_output(path, f.text); !w) {
        spdlog::error("{}", w.error().message);
        return 1;
      }
      written.push_back(path);
    }
    nlohmann::json node = {
        {"serial", p->serial},
        {"files", written},
        {"frame", p->frame},
        {"gravity", p->gravity},
        {"lost", p->lost},
        {"clamped", p->clamped},
        {"notes", p->notes},
        {"captures", src.captures_from.empty() ? nlohmann::json(nullptr) : nlohmann::json(src.captures_from)},
        {"loss", nlohmann::json::array()}};
    if (p->target == calib::Target::px4 || p->target == calib::Target::ardupilot) node["imu_index"] = p->imu_index;
    if (p->reference_c) node["reference_c"] = *p->reference_c;
    for (const auto* t : {&p->accel, &p->gyro})
      if (*t) node[std::string(calib::to_string((*t)->sensor)) + "_input"] = input_json((*t)->input);
    for (const auto& l : p->loss) node["loss"].push_back(loss_json(l));
    report["nodes"].push_back(node);
    if (!a.json) {
      std::string where;
      for (const auto& w : written) where += (where.empty() ? "" : ", ") + (is_stdout(w) ? "standard output" : w);
      std::cerr << fmt::format("{}: {} → {}\n", p->serial, calib::to_string(target), where);
      for (const auto& l : p->lost) std::cerr << "  lost: " << l << "\n";
      for (const auto& c : p->clamped) std::cerr << "  clamped: " << c << "\n";
      std::cerr << "  loss: " << calib::loss_summary(*p) << "\n";
    }
  }
  if (a.json) std::cout << report.dump() << "\n";
  return 0;
}

}  // namespace

Runner add_export_command(CLI::App& app) {
  auto a = std::make_shared<Args>();
  auto* cmd = app.add_subcommand("export",
                                 "write a calibration (a file, or every node of a session) as json, yaml, csv, a C "
                                 "header, or for Kalibr, OpenVINS, PX4, ArduPilot, imu_tk or ROS");
  cmd->add_option("calfile", a->calfile,
                  "calibration file (*.calib.json, or an export apply reads), or a session or `fit --out` folder: "
                  "every node's SERIAL.calib.json")
      ->required();
  std::string formats = "json | yaml | csv | c-header";
  for (const auto& t : calib::targets()) formats += std::string(" | ") + t.name;
  cmd->add_option("--format", a->format, formats)->default_val("json");
  cmd->add_option("-o,--output", a->out,
                  "output file, written atomically (default, or -: standard output); imu-tk: a prefix");
  cmd->add_option("--out", a->out_dir,
                  "kalibr … ros: a folder for the files, named by serial (SERIAL.imu.yaml, …); a session's nodes "
                  "need it");
  cmd->add_flag("--json", a->json, "print one JSON object saying what was written (and, for a tool, what was lost)");
  cmd->add_option("--symbol", a->symbol,
                  "c-header: the C name of the node's calibration (default calbench_<serial>) or of a folder's "
                  "array (default calbench_fleet)");
  cmd->add_option("--imu-index", a->imu_index,
                  "px4, ardupilot: the flight controller's IMU slot in its own numbering (PX4 0–3: CAL_ACC0…, "
                  "default 0; ArduPilot 1–3: INS_ACCOFFS, INS_ACC2OFFS…, default 1)");
  cmd->add_flag("--clamp", a->clamp,
                "write a value beyond the tool's limit (ArduPilot's scale 0.8–1.2, offsets ±3.5 m/s²) at the limit "
                "instead of refusing; the loss printed shows what that costs");
  cmd->add_option("--gravity", a->gravity,
                  "m/s² per g for the tools' SI units (default standard gravity 9.80665; imu_tk's own sample used "
                  "9.81744, its local g)")
      ->default_val(calib::kStandardGravity);
  cmd->add_option("--accel-datasheet", a->accel_datasheet,
                  "SENSITIVITY,OFFSET (counts per g, counts; or SX,SY,SZ,OX,OY,OZ): the conversion the node's driver "
                  "applies before the tool's calibration (default: the session's datasheet, else calbench's fit)");
  cmd->add_option("--gyro-datasheet", a->gyro_datasheet,
                  "SENSITIVITY,OFFSET (counts per °/s, counts): as --accel-datasheet, for the gyroscope");
  cmd->add_option("--accel-id", a->accel_id, "px4: the accelerometer's device id (CAL_ACCn_ID, TC_An_ID)");
  cmd->add_option("--gyro-id", a->gyro_id, "px4: the gyroscope's device id (CAL_GYROn_ID, TC_Gn_ID)");
  cmd->add_option("--recording", a->recording.recording.path,
                  "the captures to measure the loss on, when the file is not in its session folder (with --refs, "
                  "or --detect-static)");
  cmd->add_option("--refs", a->recording.refs, "--recording's references file");
  cmd->add_option("--gyro-file", a->recording.recording.gyro_file, "--recording's gyroscope file (xyz format)");
  cmd->add_flag("--detect-static", a->recording.detect_static, "--recording is unlabelled: find its rests");
  std::string tools;
  for (const auto& t : calib::targets()) tools += fmt::format("  {:<10} {}\n", t.name, t.summary);
  cmd->footer(
      "Formats:\n"
      "  json       the calibration file itself\n"
      "  yaml, csv  the same, readable back by `calbench apply`\n"
      "  c-header   `static const calbench_calibration_t calbench_<serial>` and calbench_apply() (C99)\n" +
      tools +
      "A tool's export projects calbench's model onto the tool's: what it cannot hold (PX4's diagonal-only "
      "accelerometer scale and missing gyroscope scale, Kalibr's triangular matrices, temperature where the tool has "
      "none) is listed, and the tool's model is scored against calbench's on the session's held-out captures (tilt "
      "RMSE, rate error) — printed, in --json and as comments in the file. kalibr, openvins, imu-tk and ros read back "
      "with `calbench apply`, giving what the tool computes (in its frame, in g and °/s). Formats and their sources: "
      "docs/calibration-file.md.");
  return [a] {
    // A format or symbol that cannot be used is a command line refused: exit 2, as for CLI11's own checks.
    const auto target = calib::parse_target(a->format);
    auto format =
        target ? Expected<calib::ExportFormat>(calib::ExportFormat::json) : calib::parse_export_format(a->format);
    if (!format) {
      std::string all = "json, yaml, csv, c-header";
      for (const auto& t : calib::targets()) all += std::string(", ") + t.name;
      spdlog::error("unknown export format '{}' ({})", a->format, all);
      return 2;
    }
    const bool tool_options = a->imu_index >= 0 || a->clamp || a->gravity != calib::kStandardGravity ||
                              !a->accel_datasheet.empty() || !a->gyro_datasheet.empty() || a->accel_id || a->gyro_id ||
                              !a->recording.recording.path.empty() || !a->out_dir.empty();
    if (!target && tool_options) {
      spdlog::error(
          "--out, --imu-index, --clamp, --gravity, the datasheets, the ids and --recording are for a tool's "
          "export (kalibr, openvins, px4, ardupilot, imu-tk, ros), not {}",
          a->format);
      return 2;
    }
    if (!a->symbol.empty()) {
      if (target || *format != calib::ExportFormat::c_header) {
        spdlog::error("--symbol names the C header's symbol: give it with --format c-header");
        return 2;
      }
      if (const auto bad = calib::c_symbol_problem(a->symbol); !bad.empty()) {
        spdlog::error("--symbol {} cannot be a C symbol: {}", a->symbol, bad);
        return 2;
      }
    }
    if ((a->accel_id || a->gyro_id) && target != calib::Target::px4) {
      spdlog::error("--accel-id and --gyro-id are PX4's device ids: give them with --format px4");
      return 2;
    }
    if (!a->recording.recording.path.empty() && a->recording.refs.empty() && !a->recording.detect_static) {
      spdlog::error("--recording needs its references: give --refs FILE, or --detect-static for an unlabelled one");
      return 2;
    }
    std::error_code ec;
    const bool folder = fs::is_directory(a->calfile, ec);
    if (target) {
      if (folder && !a->recording.recording.path.empty()) {
        spdlog::error("--recording gives one node's captures: export one calibration file with it, not a folder");
        return 2;
      }
      auto nodes = folder ? bench::export_sources_for_folder(a->calfile)
                          : bench::export_source_for_file(a->calfile,
                                                          a->recording.recording.path.empty() ? nullptr : &a->recording)
                                .map([](bench::ExportSource s) { return std::vector<bench::ExportSource>{s}; });
      if (!nodes) {
        spdlog::error("{}", nodes.error().message);
        return 1;
      }
      return export_to_target(*a, *target, *nodes, folder);
    }
    const std::string out_path = a->out.empty() ? "-" : a->out;
    if (a->json && is_stdout(out_path)) {
      spdlog::error("--json says what was written: give -o FILE (the export itself goes to standard output)");
      return 1;
    }
    std::vector<std::string> serials;
    Expected<std::string> out = "";
    if (folder) {
      auto nodes = bench::export_sources_for_folder(a->calfile, true);
      if (!nodes) {
        spdlog::error("{}", nodes.error().message);
        return 1;
      }
      std::vector<calib::CalibrationFile> files;
      for (const auto& n : *nodes) serials.push_back(n.file.serial), files.push_back(n.file);
      const fs::path dir = core::folder_path(a->calfile);
      out = calib::export_fleet(files, dir.filename().string(), *format, a->symbol);
    } else {
      auto cal = bench::read_any_calibration(a->calfile);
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
    if (auto w = write_output(out_path, *out); !w) {
      spdlog::error("{}", w.error().message);
      return 1;
    }
    if (a->json)
      std::cout << nlohmann::json{{"wrote", out_path}, {"format", a->format}, {"nodes", serials}}.dump() << "\n";
    else if (!is_stdout(out_path))
      std::cerr << "wrote " << a->out << "\n";
    return 0;
  };
}

}  // namespace calbench::cli
