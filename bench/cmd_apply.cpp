// calbench apply: calibrated values for every row of a recording.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>

#include "bench/commands.hpp"
#include "bench/inputs.hpp"
#include "bench/output.hpp"
#include "calib/calibration_export.hpp"
#include "calib/calibration_file.hpp"
#include "core/atomic_file.hpp"

namespace calbench::bench {
namespace {

struct ApplyArgs {
  std::string calfile;
  RecordingOptions recording;
  std::string out;
  bool json = false;
};

std::string cells(const calib::SensorModel& model, const Eigen::Vector3d& raw) {
  const Eigen::Vector3d v = calib::calibrate(model, raw);
  return fmt::format("{:.9g},{:.9g},{:.9g}", v[0], v[1], v[2]);
}

}  // namespace

Runner add_apply_command(CLI::App& app) {
  auto args = std::make_shared<ApplyArgs>();
  auto* cmd = app.add_subcommand("apply", "apply a calibration file to a recording");
  cmd->add_option("calfile", args->calfile, "calibration file (*.calib.json, or its yaml/csv export)")->required();
  cmd->add_option("recording", args->recording.path, "recording to calibrate")->required();
  args->recording.add_to(*cmd);
  cmd->add_option("-o,--output", args->out, "output CSV, written atomically (default, or -: standard output)");
  cmd->add_flag("--json", args->json, "with -o FILE: print one JSON object saying what was written");
  cmd->footer(
      "Writes segment,t,ax_g,ay_g,az_g,gx_dps,gy_dps,gz_dps, one row per input row in input order. "
      "Columns of a sensor the file or the recording lacks are left empty.");
  return [args] {
    const std::string target = args->out.empty() ? "-" : args->out;
    if (args->json && is_stdout(target)) {
      spdlog::error("--json says what was written: give -o FILE (the values themselves are the CSV)");
      return 1;
    }
    auto text = core::read_text_file(args->calfile);
    if (!text) {
      spdlog::error("{}", text.error().message);
      return 1;
    }
    auto cal = calib::read_calibration(*text, args->calfile);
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
    std::ostringstream out;
    out << "segment,t,ax_g,ay_g,az_g,gx_dps,gy_dps,gz_dps\n";
    for (const auto& r : rec->rows) {
      out << rec->segment_name(r) << ',' << fmt::format("{}", r.t) << ',';
      out << (cal->accel ? cells(cal->accel->model, r.acc) : ",,") << ',';
      out << (cal->gyro && rec->has_gyro ? cells(cal->gyro->model, r.gyr) : ",,") << '\n';
    }
    if (auto w = write_output(target, out.str()); !w) {
      spdlog::error("{}", w.error().message);
      return 1;
    }
    if (args->json)
      std::cout << nlohmann::json{{"wrote", target},
                                  {"rows", rec->rows.size()},
                                  {"calibration", args->calfile},
                                  {"serial", cal->serial},
                                  {"accel", cal->accel ? nlohmann::json(cal->accel->method) : nlohmann::json(nullptr)},
                                  {"gyro", cal->gyro && rec->has_gyro ? nlohmann::json(cal->gyro->method)
                                                                      : nlohmann::json(nullptr)}}
                       .dump()
                << "\n";
    return 0;
  };
}

}  // namespace calbench::bench
