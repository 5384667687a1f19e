// calbench fit / calbench compare
#include <fmt/chrono.h>
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <iostream>
#include <memory>

#include "app/commands.hpp"
#include "app/options.hpp"
#include "bench/fit_outputs.hpp"
#include "bench/inputs.hpp"
#include "bench/store_use.hpp"
#include "calib/calibration_file.hpp"
#include "calib/comparison.hpp"
#include "core/atomic_file.hpp"
#include "reports/comparison.hpp"

namespace calbench::cli {
namespace {

struct FitArgs {
  InputOptions input;
  std::vector<std::string> methods;
  std::string out;
  bool json = false;
  bool force = false;
  StoreOptions store;
};

// `all` (or nothing) is every method, and the thermal ones for a recording made at several temperatures.
Expected<std::vector<calib::MethodSpec>> methods_of(const std::vector<std::string>& names,
                                                    const calib::Observations& obs, bool& explicit_methods) {
  explicit_methods = false;
  if (names.empty()) return calib::methods_for(obs);
  std::vector<calib::MethodSpec> out;
  for (const auto& n : names) {
    if (n == "all") {
      for (const auto& m : calib::methods_for(obs)) out.push_back(m);
      continue;
    }
    auto m = calib::parse_method(n);
    if (!m) return tl::unexpected(m.error());
    out.push_back(*m);
    explicit_methods = true;
  }
  // One file per method: drop repeats, keep the order given.
  std::vector<calib::MethodSpec> unique;
  for (const auto& m : out) {
    bool seen = false;
    for (const auto& u : unique) seen |= u.name() == m.name();
    if (!seen) unique.push_back(m);
  }
  return unique;
}

std::string now_utc() {
  const auto now = std::chrono::system_clock::now();
  return fmt::format("{:%Y-%m-%dT%H:%M:%SZ}", fmt::gmtime(std::chrono::system_clock::to_time_t(now)));
}

int report_error(const Error& e) {
  spdlog::error("{}", e.message);
  return 1;
}

// Fits and, where the user named methods, turns "could not fit" into an error.
// `warn`: the fit's warnings on stderr too (not where the printed comparison carries them).
Expected<calib::NodeFit> fit(const FitArgs& args, LoadedInput& in, bool warn = true) {
  bool explicit_methods = false;
  auto methods = methods_of(args.methods, in.observations, explicit_methods);
  if (!methods) return tl::unexpected(methods.error());
  for (const auto& note : in.observations.notes)
    spdlog::warn("{}", note.rfind("warning: ", 0) == 0 ? note.substr(9) : note);
  auto nf = calib::fit_node(in.observations, in.references.node, *methods);
  if (warn)
    for (const auto& w : nf.warnings) spdlog::warn("{}", w);
  for (const auto& n : nf.notes) spdlog::info("{}", n);
  for (const auto& m : nf.methods) {
    if (explicit_methods && !m.fitted_any())
      return fail(ErrorKind::insufficient, m.accel.skipped.empty() ? m.gyro.skipped : m.accel.skipped);
  }
  return nf;
}

}  // namespace

Runner add_fit_command(CLI::App& app) {
  auto args = std::make_shared<FitArgs>();
  auto* cmd = app.add_subcommand("fit", "fit calibrations to a recording and write one calibration file per method");
  cmd->add_option("recording", args->input.recording.path, "recording (CSV import format, or xyz)")->required();
  add_input_options(*cmd, args->input);
  cmd->add_option("--method", args->methods,
                  "datasheet, linear, newton, piecewise:N, full, thermal-linear, thermal-full, thermal-bias, or all "
                  "(the default; the thermal ones for a recording at several temperatures); repeat for several");
  cmd->add_option("--out", args->out, "folder for the calibration files (created)")->required();
  cmd->add_flag("--force", args->force, "replace calibration files and the comparison already in --out");
  cmd->add_flag("--json", args->json,
                "print one JSON object: the files written, the recommended methods, what to do with the node");
  add_store_options(cmd, args->store, true);
  cmd->footer(
      "Writes OUT/<serial>.calib.json (the node's calibration to flash: each sensor from its recommended method), "
      "OUT/<serial>.<method>.calib.json for every method that could be fitted, and "
      "OUT/<serial>.comparison.json. Methods asked for by name must fit; with 'all', methods the "
      "recording cannot support are listed and skipped.");
  return [args] {
    auto in = load_input(args->input);
    if (!in) return report_error(in.error());
    auto nf = fit(*args, *in);
    if (!nf) return report_error(nf.error());
    std::error_code ec;
    if (std::filesystem::exists(args->out, ec) && !std::filesystem::is_directory(args->out, ec))
      return report_error({ErrorKind::invalid_input, fmt::format("--out {} is not a folder", args->out)});
    std::filesystem::create_directories(args->out, ec);
    if (ec) return report_error({ErrorKind::io, fmt::format("cannot create {}: {}", args->out, ec.message())});
    // A calibration already written is never replaced by accident.
    if (!args->force) {
      std::vector<std::string> names = {calib::comparison_file_name(nf->node.serial),
                                        calib::node_calibration_file_name(nf->node.serial)};
      for (const auto& m : nf->methods)
        if (m.fitted_any()) names.push_back(calib::calibration_file_name(nf->node.serial, m.method));
      for (const auto& n : names)
        if (const auto p = std::filesystem::path(args->out) / n; std::filesystem::exists(p, ec))
          return report_error(
              {ErrorKind::invalid_input, fmt::format("{} exists; give --force to replace the calibration "
                                                     "files in {}, or choose another --out",
                                                     p.string(), args->out)});
    }
    const nlohmann::json source = {{"recording", args->input.recording.path},
                                   {"recording_sha256", in->recording_sha256},
                                   {"references", args->input.refs.empty() ? "--detect-static" : args->input.refs}};
    bool any = false;
    for (const auto& m : nf->methods) {
      any |= m.fitted_any();
      if (!m.fitted_any()) {
        spdlog::warn("{}: not fitted: {}", m.method.name(), m.accel.skipped.empty() ? m.gyro.skipped : m.accel.skipped);
        continue;
      }
      if (!m.accel.fit && m.method.supports(calib::Sensor::accel))
        spdlog::warn("{} accelerometer: not fitted: {}", m.method.name(), m.accel.skipped);
      if (!m.gyro.fit && m.method.supports(calib::Sensor::gyro) && in->recording.has_gyro)
        spdlog::warn("{} gyroscope: not fitted: {}", m.method.name(), m.gyro.skipped);
    }
    if (!any) return report_error({ErrorKind::insufficient, "no method could be fitted to this recording"});
    const std::filesystem::path out_dir(args->out);
    auto written = write_fit_outputs(*nf, in->observations, {now_utc(), source, source, std::nullopt},
                                     [&](const std::filesystem::path& name, const std::string& content) {
                                       return core::write_file_atomically(out_dir / name, content);
                                     });
    if (!written) return report_error(written.error());
    record_folder(args->store, out_dir);
    const auto& d = written->decision;
    if (args->json) {
      nlohmann::json files = nlohmann::json::array();
      for (const auto& name : written->calibrations) files.push_back((out_dir / name).string());
      std::cout << nlohmann::json{{"node", nf->node.serial},
                                  {"calibration", written->node_calibration
                                                      ? nlohmann::json((out_dir / *written->node_calibration).string())
                                                      : nlohmann::json(nullptr)},
                                  {"recommended", {{"accel", nf->accel.method}, {"gyro", nf->gyro.method}}},
                                  {"method_files", files},
                                  {"comparison", (out_dir / written->comparison).string()},
                                  {"action", calib::action_name(d.action)},
                                  {"why", d.why}}
                       .dump()
                << "\n";
      return 0;
    }
    for (const auto& name : written->calibrations) std::cout << "wrote " << (out_dir / name).string() << "\n";
    std::cout << "wrote " << (out_dir / written->comparison).string() << "\n";
    if (written->node_calibration)
      std::cout << "wrote " << (out_dir / *written->node_calibration).string() << " (the node's calibration)\n";
    std::cout << fmt::format("recommended: accelerometer {}, gyroscope {}\n",
                             nf->accel.method.empty() ? "-" : nf->accel.method,
                             nf->gyro.method.empty() ? "-" : nf->gyro.method);
    if (d.action == calib::NodeAction::flash)
      std::cout << fmt::format("node {}: flash {} ({})\n", nf->node.serial,
                               (out_dir / *written->node_calibration).string(), written->node_methods);
    else
      std::cout << fmt::format("node {}: {}: {}\n", nf->node.serial, calib::action_name(d.action), d.why);
    return 0;
  };
}

Runner add_compare_command(CLI::App& app) {
  auto args = std::make_shared<FitArgs>();
  args->input.recording_sha256 = false;  // compare writes no file that records it
  auto* cmd = app.add_subcommand("compare", "fit every method and print, per method, the verification errors");
  cmd->add_option("recording", args->input.recording.path, "recording (CSV import format, or xyz)")->required();
  add_input_options(*cmd, args->input);
  cmd->add_option("--method", args->methods,
                  "methods to compare: datasheet, linear, newton, piecewise:N, full, thermal-linear, thermal-full, "
                  "thermal-bias (default: all)");
  cmd->add_flag("--json", args->json, "print one JSON object instead of the table");
  cmd->footer(
      "Errors are scored on the segments marked `use: verify`; without any, on the fitted segments "
      "(and the table says so).");
  return [args] {
    auto in = load_input(args->input);
    if (!in) return report_error(in.error());
    // The comparison text ends with the warnings; --json carries them and says them on stderr too.
    auto nf = fit(*args, *in, args->json);
    if (!nf) return report_error(nf.error());
    if (args->json)
      std::cout << to_json(calib::make_comparison(*nf, &in->observations)).dump(2) << "\n";
    else
      std::cout << reports::comparison_text(*nf, args->input.recording.path,
                                            args->input.refs.empty() ? "--detect-static" : args->input.refs);
    // The table says why each method was not fitted; a comparison of nothing is still a failure, as in `fit`.
    if (std::none_of(nf->methods.begin(), nf->methods.end(), [](const auto& m) { return m.fitted_any(); }))
      return report_error({ErrorKind::insufficient, "no method could be fitted to this recording"});
    return 0;
  };
}

}  // namespace calbench::cli
