// calbench apply: calibrated values for every row of a recording.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>

#include "app/commands.hpp"
#include "app/options.hpp"
#include "app/output.hpp"
#include "bench/export_sources.hpp"
#include "bench/inputs.hpp"
#include "calib/calibration_export.hpp"
#include "calib/calibration_file.hpp"
#include "core/atomic_file.hpp"
#include "core/read_file.hpp"

namespace calbench::cli {
namespace {

struct ApplyArgs {
  std::string calfile;
  RecordingOptions recording;
  std::string out;
  std::optional<double> temperature_c;
  bool json = false;
};

std::string cells(const calib::SensorCalibration& section, const Eigen::Vector3d& raw, double temp_c) {
  const Eigen::Vector3d v = calib::apply_section(section, raw, temp_c);
  return fmt::format("{:.9g},{:.9g},{:.9g}", v[0], v[1], v[2]);
}

// The thermal sections' methods, "accel thermal-full" and the like, for messages.
std::string thermal_sections(const calib::CalibrationFile& cal) {
  std::string out;
  if (cal.accel && cal.accel->thermal) out = "accel " + cal.accel->method;
  if (cal.gyro && cal.gyro->thermal) out += (out.empty() ? "gyro " : ", gyro ") + cal.gyro->method;
  return out;
}

}  // namespace

Runner add_apply_command(CLI::App& app) {
  auto args = std::make_shared<ApplyArgs>();
  auto* cmd = app.add_subcommand("apply", "apply a calibration file to a recording");
  cmd->add_option("calfile", args->calfile, "calibration file (*.calib.json, or its yaml/csv export)")->required();
  cmd->add_option("recording", args->recording.path, "recording to calibrate")->required();
  add_recording_options(*cmd, args->recording);
  cmd->add_option("-o,--output", args->out, "output CSV, written atomically (default, or -: standard output)");
  cmd->add_option("--temperature", args->temperature_c,
                  "°C: the temperature of every row, for a thermal calibration applied to a recording without a "
                  "temp_c column (or to override it)")
      ->check(CLI::Range(-100.0, 200.0));
  cmd->add_flag("--json", args->json, "with -o FILE: print one JSON object saying what was written");
  cmd->footer(
      "Writes segment,t,ax_g,ay_g,az_g,gx_dps,gy_dps,gz_dps, one row per input row in input order. "
      "Columns of a sensor the file or the recording lacks are left empty. A thermal calibration "
      "(thermal-linear, thermal-full, thermal-bias) uses each row's temperature (temp_c, or --temperature); "
      "outside the range it was fitted on, the temperature is clamped to it and the rows are counted.");
  return [args] {
    const std::string target = args->out.empty() ? "-" : args->out;
    if (args->json && is_stdout(target)) {
      spdlog::error("--json says what was written: give -o FILE (the values themselves are the CSV)");
      return 1;
    }
    auto cal = bench::read_any_calibration(args->calfile);
    if (!cal) {
      spdlog::error("{}", cal.error().message);
      return 1;
    }
    auto rec = load_recording(args->recording);
    if (!rec) {
      spdlog::error("{}", rec.error().message);
      return 1;
    }
    if (cal->gyro && !rec->has_gyro)
      spdlog::warn("{} has no gyroscope columns: gx_dps..gz_dps stay empty", rec->source);
    const bool thermal = calib::is_thermal(*cal);
    if (thermal && !rec->has_temp && !args->temperature_c) {
      spdlog::error(
          "{} is a thermal calibration ({}) and {} has no temperature column (temp_c): give --temperature C, the "
          "temperature the recording was made at",
          args->calfile, thermal_sections(*cal), rec->source);
      return 1;
    }
    std::size_t clamped = 0;
    std::optional<std::pair<double, double>> range;  // the narrowest of the thermal sections'
    for (const auto* s : {&cal->accel, &cal->gyro})
      if (*s && (*s)->thermal)
        range = range ? std::pair{std::max(range->first, (*s)->thermal->min_c),
                                  std::min(range->second, (*s)->thermal->max_c)}
                      : std::pair{(*s)->thermal->min_c, (*s)->thermal->max_c};
    std::ostringstream out;
    out << "segment,t,ax_g,ay_g,az_g,gx_dps,gy_dps,gz_dps\n";
    for (const auto& r : rec->rows) {
      const double temp = args->temperature_c.value_or(r.temp_c);
      if (range && (temp < range->first || temp > range->second)) ++clamped;
      out << rec->segment_name(r) << ',' << fmt::format("{}", r.t) << ',';
      out << (cal->accel ? cells(*cal->accel, r.acc, temp) : ",,") << ',';
      out << (cal->gyro && rec->has_gyro ? cells(*cal->gyro, r.gyr, temp) : ",,") << '\n';
    }
    if (clamped)
      spdlog::warn(
          "{} of {} rows are outside {:.1f}..{:.1f} °C, the range {} was fitted on: their temperature was clamped "
          "to it",
          clamped, rec->rows.size(), range->first, range->second, thermal_sections(*cal));
    if (auto w = write_output(target, out.str()); !w) {
      spdlog::error("{}", w.error().message);
      return 1;
    }
    if (args->json)
      std::cout << nlohmann::json{{"wrote", target},
                                  {"rows", rec->rows.size()},
                                  {"clamped_rows", clamped},
                                  {"calibration", args->calfile},
                                  {"serial", cal->serial},
                                  {"accel", cal->accel ? nlohmann::json(cal->accel->method) : nlohmann::json(nullptr)},
                                  {"gyro", cal->gyro && rec->has_gyro ? nlohmann::json(cal->gyro->method)
                                                                      : nlohmann::json(nullptr)}}
                       .dump()
                << "\n";
    else if (!is_stdout(target))
      std::cerr << fmt::format("wrote {} ({} rows)\n", target, rec->rows.size());
    return 0;
  };
}

}  // namespace calbench::cli
