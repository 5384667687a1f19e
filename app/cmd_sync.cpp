// calbench sync: the lag between two nodes turned by one motion, and the angle
// error a lag costs (the paper's Figure 3).
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <nlohmann/json.hpp>

#include "app/commands.hpp"
#include "app/output.hpp"
#include "bench/export_sources.hpp"
#include "bench/inputs.hpp"
#include "calib/calibration_file.hpp"
#include "calib/sync_lag.hpp"

namespace calbench::cli {

namespace {

struct SyncArgs {
  std::string a, b, cal_a, cal_b, axis, out;
  double max_lag_s = 2, span_s = 2, step_s = 0.001;
  bool json = false;
};

}  // namespace

Runner add_sync_command(CLI::App& app) {
  auto a = std::make_shared<SyncArgs>();
  auto* cmd =
      app.add_subcommand("sync",
                         "the lag between two nodes' gyroscopes turned by one motion, and the angle error a lag costs "
                         "(the paper's Figure 3)");
  cmd->add_option("a", a->a, "node A's recording (t on the clock both share: a session's captures of one step)")
      ->required();
  cmd->add_option("b", a->b, "node B's recording, of the same motion")->required();
  cmd->add_option("--calibration-a", a->cal_a, "A's calibration: its rates in °/s (default: counts)");
  cmd->add_option("--calibration-b", a->cal_b, "B's calibration");
  cmd->add_option("--axis", a->axis, "the gyroscope axis the motion turns about: x, y or z (default: A's busiest)")
      ->check(CLI::IsMember({"x", "y", "z"}));
  cmd->add_option("--max-lag", a->max_lag_s, "seconds: the largest lag searched, either way")->default_val(2);
  cmd->add_option("--span", a->span_s, "seconds: the applied lags of the angle curve, either way")->default_val(2);
  cmd->add_option("--step", a->step_s, "seconds: the curve's step")->default_val(0.001);
  cmd->add_flag("--json", a->json, "the lag and the curve as one JSON object");
  cmd->add_option("-o,--output", a->out, "write to FILE (atomically) instead of standard output");
  cmd->footer(
      "The two recordings are put on one time grid (their t, at the slower one's rate, over their overlap). The lag "
      "is the peak of the normalised cross-correlation of the two rates (demeaned), refined by a parabola through "
      "it; positive: B sees the motion later than A. The curve is the RMS angle between the nodes (each rate "
      "integrated and detrended) when B's time is shifted by each applied lag; the figure names the lag that keeps "
      "it under 1°. docs/noise.md.");
  return [a] {
    if (a->cal_a.empty() != a->cal_b.empty()) {
      spdlog::error(
          "give both calibrations (--calibration-a and --calibration-b) or neither: the angles compared "
          "must be in one unit");
      return 2;
    }
    bench::RecordingOptions ra, rb;
    ra.path = a->a;
    rb.path = a->b;
    auto A = bench::load_recording(ra);
    if (!A) {
      spdlog::error("{}", A.error().message);
      return 1;
    }
    auto B = bench::load_recording(rb);
    if (!B) {
      spdlog::error("{}", B.error().message);
      return 1;
    }
    std::optional<calib::CalibrationFile> ca, cb;
    for (auto [path, into] : {std::pair{a->cal_a, &ca}, std::pair{a->cal_b, &cb}}) {
      if (path.empty()) continue;
      auto c = bench::read_any_calibration(path);
      if (!c) {
        spdlog::error("{}", c.error().message);
        return 1;
      }
      if (!c->gyro) {
        spdlog::error("{} has no gyroscope section", path);
        return 1;
      }
      *into = std::move(*c);
    }
    calib::SyncOptions so;
    if (!a->axis.empty()) so.axis = a->axis == "y" ? 1 : a->axis == "z" ? 2 : 0;
    so.max_lag_s = a->max_lag_s;
    so.span_s = a->span_s;
    so.step_s = a->step_s;
    auto pair = calib::sync_pair(*A, *B, ca ? &*ca : nullptr, cb ? &*cb : nullptr, so);
    if (!pair) {
      spdlog::error("{}", pair.error().message);
      return 1;
    }
    const auto* lag = &pair->lag;
    const auto* cost = &pair->cost;
    const int axis = pair->axis;
    const double rate = pair->rate_hz, t0 = 0, t1 = pair->seconds;
    const char* unit = ca ? "deg" : "counts*s";
    const char* axis_name = axis == 0 ? "x" : axis == 1 ? "y" : "z";
    std::string text;
    if (a->json) {
      nlohmann::json j = {{"a", a->a},
                          {"b", a->b},
                          {"axis", axis_name},
                          {"rate_hz", rate},
                          {"seconds", (t1 - t0)},
                          {"lag_s", lag->lag_s},
                          {"correlation", lag->correlation},
                          {"angle_unit", unit},
                          {"minimum_at_s", cost->minimum_at_s},
                          {"under_1deg_s", cost->under_1deg_s ? nlohmann::json(*cost->under_1deg_s) : nullptr},
                          {"curve", nlohmann::json::array()}};
      for (const auto& p : cost->curve) j["curve"].push_back({p.applied_lag_s, p.rms_angle_deg});
      text = j.dump() + "\n";
    } else {
      text = fmt::format("{} lags {} by {:+.2f} ms (correlation {:.4f}; gyro {}, {:.1f} s of motion at {:.1f} Hz)\n",
                         a->b, a->a, lag->lag_s * 1e3, lag->correlation, axis_name, t1 - t0, rate);
      text +=
          fmt::format("RMS angle between them against an applied lag: minimum at {:+.1f} ms", cost->minimum_at_s * 1e3);
      if (!ca)
        text += " (in counts·s: give both calibrations for degrees)\n";
      else if (cost->under_1deg_s)
        text += fmt::format("; under 1° for ±{:.1f} ms around it, for this motion\n", *cost->under_1deg_s * 1e3);
      else
        text += "; never under 1° for this motion\n";
    }
    if (auto w = write_output(a->out.empty() ? "-" : a->out, text); !w) {
      spdlog::error("{}", w.error().message);
      return 1;
    }
    return 0;
  };
}

}  // namespace calbench::cli
