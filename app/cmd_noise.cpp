// calbench noise: the Allan deviation of a still recording and the IEEE Std 952
// noise terms of each axis, in IEEE's units and Kalibr's.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <iostream>
#include <nlohmann/json.hpp>

#include "app/commands.hpp"
#include "app/options.hpp"
#include "app/output.hpp"
#include "bench/export_sources.hpp"
#include "bench/inputs.hpp"
#include "calib/calibration_file.hpp"
#include "calib/noise_analysis.hpp"
#include "calib/target_projection.hpp"
#include "core/atomic_file.hpp"
#include "core/read_file.hpp"

namespace calbench::cli {

namespace {

struct NoiseArgs {
  RecordingOptions recording;
  std::string refs, calibration, out, into;
  bool json = false;
  calib::NoiseOptions options;
  double gravity = calib::kStandardGravity;
};

const char* axis_name(int a) {
  return a == 0 ? "x" : a == 1 ? "y" : "z";
}

nlohmann::json term_json(const calib::TermInUnits& t) {
  return {{"value", t.value}, {"unit", t.unit}};
}

nlohmann::json analysis_json(const calib::NoiseAnalysis& a, double gravity) {
  nlohmann::json j = {
      {"source", a.source},
      {"rate_hz", a.rate_hz},
      {"seconds", a.seconds},
      {"still",
       {{"first_row", a.first_row}, {"last_row", a.last_row}, {"seconds", a.still_seconds}, {"whole", a.whole}}},
      {"units_from", a.units_from},
      {"axes", nlohmann::json::array()}};
  if (a.temp_mean_c) j["temperature_c"] = {{"mean", *a.temp_mean_c}, {"span", *a.temp_span_c}};
  nlohmann::json kalibr = nlohmann::json::object();
  for (const auto& ax : a.axes) {
    nlohmann::json x = {{"sensor", calib::to_string(ax.sensor)},
                        {"axis", axis_name(ax.axis)},
                        {"unit", ax.unit},
                        {"tau_s", {{"min", ax.terms.tau_min_s}, {"max", ax.terms.tau_max_s}}},
                        {"curve", nlohmann::json::array()}};
    for (const auto& p : ax.curve)
      x["curve"].push_back(
          {{"tau_s", p.tau_s}, {"adev", p.adev}, {"low", p.low}, {"high", p.high}, {"clusters", p.clusters}});
    nlohmann::json read = nlohmann::json::object();
    auto put = [&](const char* key, const std::optional<calib::ReadTerm>& t) {
      if (t) read[key] = {{"value", t->value}, {"tau_s", t->tau_s}};
    };
    put("N", ax.terms.white);
    put("B", ax.terms.instability);
    put("K", ax.terms.random_walk);
    x["read"] = read;
    x["fit"] = {{"Q", ax.terms.Q}, {"N", ax.terms.N}, {"B", ax.terms.B},
                {"K", ax.terms.K}, {"R", ax.terms.R}, {"rms_relative", ax.terms.fit_rms_relative}};
    const auto f = calib::noise_figures(ax.sensor, ax.unit, ax.terms.N, ax.terms.B, ax.terms.K, gravity);
    x["ieee"] = {{"white_noise", term_json(f.white_ieee)},
                 {"bias_instability", term_json(f.instability_ieee)},
                 {"random_walk", term_json(f.random_walk_ieee)}};
    if (f.white_kalibr) {
      x["kalibr"] = {{"noise_density", term_json(*f.white_kalibr)}, {"random_walk", term_json(*f.random_walk_kalibr)}};
      // Kalibr takes one figure per sensor: the largest axis's (its filter then trusts no axis more than it should).
      const std::string s = ax.sensor == calib::Sensor::accel ? "accelerometer" : "gyroscope";
      for (const auto& [key, v] : {std::pair{s + "_noise_density", f.white_kalibr->value},
                                   std::pair{s + "_random_walk", f.random_walk_kalibr->value}})
        kalibr[key] = std::max(kalibr.value(key, 0.0), v);
    }
    j["axes"].push_back(x);
  }
  if (!kalibr.empty()) j["kalibr"] = kalibr;
  return j;
}

std::string analysis_text(const calib::NoiseAnalysis& a, double gravity) {
  std::string out = fmt::format("noise of {}: {} at {:.1f} Hz, units {}\n", a.source,
                                a.whole ? fmt::format("the whole recording, {:.1f} s, still", a.seconds)
                                        : fmt::format("its longest still stretch, {:.1f} s of {:.1f} s (rows {}–{})",
                                                      a.still_seconds, a.seconds, a.first_row + 1, a.last_row + 1),
                                a.rate_hz, a.units_from);
  if (a.temp_mean_c) out += fmt::format("temperature {:.2f} °C (span {:.2f} °C)\n", *a.temp_mean_c, *a.temp_span_c);
  for (const auto& ax : a.axes) {
    const auto f = calib::noise_figures(ax.sensor, ax.unit, ax.terms.N, ax.terms.B, ax.terms.K, gravity);
    out += fmt::format("{} {} (τ {:g}–{:g} s, {} points, fit within {:.1f} % RMS):\n", calib::to_string(ax.sensor),
                       axis_name(ax.axis), ax.terms.tau_min_s, ax.terms.tau_max_s, ax.curve.size(),
                       100 * ax.terms.fit_rms_relative);
    auto kal = [](const std::optional<calib::TermInUnits>& t) {
      return t ? fmt::format(" = {:.4g} {} (Kalibr)", t->value, t->unit) : std::string();
    };
    out +=
        fmt::format("  white noise        N {:.4g} {}{}\n", f.white_ieee.value, f.white_ieee.unit, kal(f.white_kalibr));
    out += fmt::format("  bias instability   B {:.4g} {}\n", f.instability_ieee.value, f.instability_ieee.unit);
    out += fmt::format("  random walk        K {:.4g} {}{}\n", f.random_walk_ieee.value, f.random_walk_ieee.unit,
                       kal(f.random_walk_kalibr));
    // The standard readings, in the same units as the fit's.
    auto value = [](const std::optional<calib::ReadTerm>& t) { return t ? t->value : 0.0; };
    const auto rf = calib::noise_figures(ax.sensor, ax.unit, value(ax.terms.white), value(ax.terms.instability),
                                         value(ax.terms.random_walk), gravity);
    const auto r = [](const std::optional<calib::ReadTerm>& t, const calib::TermInUnits& in_units) {
      return t ? fmt::format("{:.4g} at τ {:g} s", in_units.value, t->tau_s) : std::string("not reached");
    };
    out += fmt::format("  read off the curve N {}, B {}, K {}\n", r(ax.terms.white, rf.white_ieee),
                       r(ax.terms.instability, rf.instability_ieee), r(ax.terms.random_walk, rf.random_walk_ieee));
  }
  return out;
}

}  // namespace

Runner add_noise_command(CLI::App& app) {
  auto a = std::make_shared<NoiseArgs>();
  auto* cmd = app.add_subcommand(
      "noise",
      "the Allan deviation of a still recording and its noise terms (white noise, bias instability, random "
      "walk) per axis, in IEEE Std 952's units and Kalibr's");
  cmd->add_option("recording", a->recording.path, "a still recording (any format calbench reads)")->required();
  add_recording_options(*cmd, a->recording);
  cmd->add_option("--calibration", a->calibration,
                  "a calibration file (or an export apply reads): the units, from its slope at the rest (default: "
                  "the references' datasheet, else counts)");
  cmd->add_option("--refs", a->refs, "a references file whose node.datasheet gives the units");
  cmd->add_option("--per-decade", a->options.allan.per_decade, "τ values per decade (10–100)")->default_val(10);
  cmd->add_option("--min-still", a->options.min_still_s, "seconds: the shortest still stretch analysed")
      ->default_val(4);
  cmd->add_option("--gravity", a->gravity, "m/s² per g for the accelerometer's SI figures")
      ->default_val(calib::kStandardGravity);
  cmd->add_option("--into", a->into,
                  "a node's calibration file (SERIAL.calib.json): write the fitted terms into it as its `noise` "
                  "section (schema 3), which the kalibr, openvins and ros exports carry; its sections give the units "
                  "unless --calibration or --refs does");
  cmd->add_flag("--json", a->json, "the curves and the terms as one JSON object");
  cmd->add_option("-o,--output", a->out, "write to FILE (atomically) instead of standard output");
  cmd->footer(
      "The longest still stretch of the recording (1 s blocks no noisier than 4× the median block) is analysed: "
      "the overlapping Allan deviation of each axis at ≥ 10 τ per decade up to a tenth of the stretch, with the "
      "confidence of its clusters; white noise N read on the −½ slope at τ = 1 s, random walk K on the +½ slope at "
      "τ = 3 s, bias instability B at the flat minimum (÷ 0.664), and the five-term model (Q, N, B, K, R) fitted. "
      "Figures: gyroscope deg/sqrt(h), deg/h, deg/h/sqrt(h); accelerometer m/s/sqrt(h), mg, m/s/h^1.5; Kalibr's "
      "rad/s/sqrt(Hz), rad/s^2/sqrt(Hz), m/s^2/sqrt(Hz), m/s^3/sqrt(Hz). docs/noise.md.");
  return [a] {
    if (auto bad = a->options.validate(); !bad.empty()) {
      spdlog::error("{}", bad);
      return 2;
    }
    if (!a->calibration.empty() && !a->refs.empty()) {
      spdlog::error("give the units once: --calibration FILE or --refs FILE (its datasheet), not both");
      return 2;
    }
    auto rec = bench::load_recording(a->recording);
    if (!rec) {
      spdlog::error("{}", rec.error().message);
      return 1;
    }
    const auto samples = calib::noise_samples(std::move(*rec));
    calib::NoiseUnits units;
    units.from = "counts (no calibration or datasheet given)";
    if (!a->calibration.empty()) {
      auto cal = bench::read_any_calibration(a->calibration);
      if (!cal) {
        spdlog::error("{}", cal.error().message);
        return 1;
      }
      units = calib::units_from_calibration(*cal, samples, fmt::format("{} (its slope at the rest)", a->calibration));
    } else if (!a->refs.empty()) {
      auto text = core::read_text_file(a->refs);
      if (!text) {
        spdlog::error("{}", text.error().message);
        return 1;
      }
      auto refs = calib::parse_references(*text, a->refs);
      if (!refs) {
        spdlog::error("{}", refs.error().message);
        return 1;
      }
      if (!refs->node.accel_datasheet && !refs->node.gyro_datasheet) {
        spdlog::error("{} has no node.datasheet: give --calibration FILE for the units, or neither for counts",
                      a->refs);
        return 1;
      }
      units = calib::units_from_datasheet(refs->node, fmt::format("the datasheet in {}", a->refs));
    }
    std::optional<calib::CalibrationFile> into;
    if (!a->into.empty()) {
      auto text = core::read_text_file(a->into);
      if (!text) {
        spdlog::error("{}", text.error().message);
        return 1;
      }
      auto cal = calib::parse_calibration(*text, a->into);
      if (!cal) {
        spdlog::error("{} (--into takes the calibration file itself, JSON)", cal.error().message);
        return 1;
      }
      into = std::move(*cal);
      if (a->calibration.empty() && a->refs.empty())
        units = calib::units_from_calibration(*into, samples, fmt::format("{} (its slope at the rest)", a->into));
    }
    auto analysis = calib::analyse_noise(samples, units, a->options);
    if (!analysis) {
      spdlog::error("{}", analysis.error().message);
      return 1;
    }
    if (into) {
      calib::NoiseRecord rec;
      rec.recording = a->recording.path;
      rec.seconds = analysis->still_seconds;
      rec.rate_hz = analysis->rate_hz;
      for (const auto& ax : analysis->axes) {
        if (ax.unit == "counts") {
          spdlog::error(
              "--into needs the noise in g and deg/s, and the {} has no units here: {} has no {} section "
              "(give --calibration or --refs)",
              ax.sensor == calib::Sensor::accel ? "accelerometer" : "gyroscope", a->into, calib::to_string(ax.sensor));
          return 1;
        }
        auto& sn = ax.sensor == calib::Sensor::accel ? rec.accel : rec.gyro;
        if (!sn) {
          sn.emplace();
          sn->unit = ax.unit;
        }
        sn->white[ax.axis] = ax.terms.N;
        sn->instability[ax.axis] = ax.terms.B;
        sn->random_walk[ax.axis] = ax.terms.K;
      }
      into->noise = rec;
      into->schema_version = std::max(into->schema_version, calib::kNoiseCalibrationSchema);
      if (auto w = core::write_file_atomically(a->into, calib::to_text(*into)); !w) {
        spdlog::error("{}", w.error().message);
        return 1;
      }
      std::cerr << fmt::format("wrote the noise section into {} (schema {})\n", a->into,
                               calib::calibration_schema(into->schema_version));
    }
    const std::string text =
        a->json ? analysis_json(*analysis, a->gravity).dump() + "\n" : analysis_text(*analysis, a->gravity);
    if (auto w = write_output(a->out.empty() ? "-" : a->out, text); !w) {
      spdlog::error("{}", w.error().message);
      return 1;
    }
    return 0;
  };
}

}  // namespace calbench::cli
