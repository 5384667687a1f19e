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

// A node's gyroscope on a common time grid: °/s through its calibration, or counts.
std::vector<double> on_grid(const calib::Recording& rec, const std::optional<calib::CalibrationFile>& cal, int axis,
                            double t0, double rate, std::size_t n) {
  std::vector<double> out(n);
  std::size_t j = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const double t = t0 + static_cast<double>(k) / rate;
    while (j + 2 < rec.rows.size() && rec.rows[j + 1].t <= t) ++j;
    const auto& r0 = rec.rows[j];
    const auto& r1 = rec.rows[j + 1];
    const double f = r1.t > r0.t ? std::clamp((t - r0.t) / (r1.t - r0.t), 0.0, 1.0) : 0;
    auto value = [&](const calib::RecordingRow& r) {
      return cal && cal->gyro ? calib::apply_section(*cal->gyro, r.gyr, r.temp_c)[axis] : r.gyr[axis];
    };
    out[k] = value(r0) + f * (value(r1) - value(r0));
  }
  return out;
}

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
    for (const auto* r : {&*A, &*B})
      if (!r->has_gyro || r->rows.size() < 2) {
        spdlog::error("{} has no gyroscope columns (gx, gy, gz): the lag is read from the rates", r->source);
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
    const double t0 = std::max(A->rows.front().t, B->rows.front().t);
    const double t1 = std::min(A->rows.back().t, B->rows.back().t);
    const double rate_a = static_cast<double>(A->rows.size() - 1) / (A->rows.back().t - A->rows.front().t);
    const double rate_b = static_cast<double>(B->rows.size() - 1) / (B->rows.back().t - B->rows.front().t);
    const double rate = std::min(rate_a, rate_b);
    if (!(t1 > t0) || !std::isfinite(rate)) {
      spdlog::error("{} and {} do not overlap in time (their t): record them on one clock", a->a, a->b);
      return 1;
    }
    const auto n = static_cast<std::size_t>(std::floor((t1 - t0) * rate)) + 1;
    int axis = a->axis == "y" ? 1 : a->axis == "z" ? 2 : 0;
    if (a->axis.empty()) {  // the busiest axis of A
      double best = -1;
      for (int i = 0; i < 3; ++i) {
        double mean = 0, ss = 0;
        for (const auto& r : A->rows) mean += r.gyr[i] / static_cast<double>(A->rows.size());
        for (const auto& r : A->rows) ss += (r.gyr[i] - mean) * (r.gyr[i] - mean);
        if (ss > best) best = ss, axis = i;
      }
    }
    const auto ya = on_grid(*A, ca, axis, t0, rate, n);
    const auto yb = on_grid(*B, cb, axis, t0, rate, n);
    auto lag = calib::estimate_lag(ya, yb, rate, a->max_lag_s);
    if (!lag) {
      spdlog::error("{}", lag.error().message);
      return 1;
    }
    auto cost = calib::lag_cost(ya, yb, rate, a->span_s, a->step_s);
    if (!cost) {
      spdlog::error("{}", cost.error().message);
      return 1;
    }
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
