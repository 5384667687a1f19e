// calbench noise: the Allan deviation of a still recording and the IEEE Std 952
// noise terms of each axis, in IEEE's units and Kalibr's.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>

#include "app/commands.hpp"
#include "app/options.hpp"
#include "app/output.hpp"
#include "bench/export_sources.hpp"
#include "bench/inputs.hpp"
#include "bench/session/manifest.hpp"
#include "bench/session/session.hpp"
#include "bench/session_noise.hpp"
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
    if (ax.datasheet_white) {
      const auto d = calib::noise_figures(ax.sensor, ax.unit, *ax.datasheet_white, 0, 0, gravity);
      out += fmt::format("  datasheet          N {:.4g} {} ({:.4g} {}/sqrt(Hz)): measured {:.2f}× it\n",
                         d.white_ieee.value, d.white_ieee.unit, *ax.datasheet_white, ax.unit,
                         ax.terms.N / *ax.datasheet_white);
    }
    out += fmt::format("  read off the curve N {}, B {}, K {}\n", r(ax.terms.white, rf.white_ieee),
                       r(ax.terms.instability, rf.instability_ieee), r(ax.terms.random_walk, rf.random_walk_ieee));
  }
  return out;
}

// `calbench noise SESSION`: every node's still capture of every noise step, in the units of the
// session's calibration of the node (else its datasheet), as the run's finish analysed them.
int session_noise(const NoiseArgs& a, const std::string& node) {
  if (!a.into.empty() || !a.calibration.empty() || !a.refs.empty()) {
    spdlog::error(
        "{} is a session: its nodes' units come from its own calibration files (else their datasheets), and its "
        "finish wrote the noise into them; --into, --calibration and --refs take a recording",
        a.recording.path);
    return 2;
  }
  auto s = bench::Session::open(a.recording.path);
  if (!s) {
    spdlog::error("{}", s.error().message);
    return 1;
  }
  auto manifest = bench::manifest_from_json(s->manifest(), (s->dir() / "manifest.json").string());
  if (!manifest) {
    spdlog::error("{}", manifest.error().message);
    return 1;
  }
  std::vector<bench::SessionStill> stills;
  for (auto& st : bench::session_still_captures(*s))
    if (node.empty() || st.serial == node) stills.push_back(std::move(st));
  if (stills.empty()) {
    if (node.empty())
      spdlog::error(
          "{} has no noise step done: a noise procedure (`calbench run noise`) captures the nodes still for hours; or "
          "give a still recording",
          a.recording.path);
    else
      spdlog::error("{} has no noise capture of node {}", a.recording.path, node);
    return 1;
  }
  nlohmann::json all = {{"session", a.recording.path}, {"nodes", nlohmann::json::array()}};
  std::string text;
  int status = 0;
  for (const auto& st : stills) {
    const bench::ManifestNode* id = nullptr;
    for (const auto& n : manifest->nodes)
      if (n.serial == st.serial) id = &n;
    if (!id) {
      spdlog::error("{}: step {} names node {}, which its manifest does not list", a.recording.path, st.step,
                    st.serial);
      return 1;
    }
    std::optional<calib::CalibrationFile> cal;
    if (const auto path = s->dir() / (st.serial + ".calib.json"); std::filesystem::exists(path)) {
      auto parsed = bench::read_any_calibration(path);
      if (!parsed) {
        spdlog::error("{}", parsed.error().message);
        return 1;
      }
      cal = std::move(*parsed);
    }
    auto analysis = bench::analyse_still(st, *id, cal ? &*cal : nullptr, a.options);
    if (!analysis) {  // one node's capture that cannot be analysed does not hide the others'
      spdlog::error("{} ({}, step {}): {}", st.csv.string(), st.serial, st.step, analysis.error().message);
      status = 1;
      continue;
    }
    nlohmann::json j = calib::to_json(*analysis, a.gravity);
    j["serial"] = st.serial;
    j["step"] = st.step;
    all["nodes"].push_back(j);
    text += fmt::format("{}{}, step {}: ", text.empty() ? "" : "\n", st.serial, st.step) +
            analysis_text(*analysis, a.gravity);
  }
  if (auto w = write_output(a.out.empty() ? "-" : a.out, a.json ? all.dump() + "\n" : text); !w) {
    spdlog::error("{}", w.error().message);
    return 1;
  }
  return status;
}

}  // namespace

Runner add_noise_command(CLI::App& app) {
  auto a = std::make_shared<NoiseArgs>();
  auto* cmd = app.add_subcommand(
      "noise",
      "the Allan deviation of a still recording and its noise terms (white noise, bias instability, random "
      "walk) per axis, in IEEE Std 952's units and Kalibr's");
  cmd->add_option("recording", a->recording.path,
                  "a still recording (any format calbench reads), or a session whose noise steps are done")
      ->required();
  auto node = std::make_shared<std::string>();
  cmd->add_option("--node", *node, "a session: only this node's captures");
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
  return [a, node] {
    if (auto bad = a->options.validate(); !bad.empty()) {
      spdlog::error("{}", bad);
      return 2;
    }
    if (std::error_code ec; std::filesystem::is_directory(a->recording.path, ec) &&
                            std::filesystem::exists(std::filesystem::path(a->recording.path) / "manifest.json", ec))
      return session_noise(*a, *node);
    if (!node->empty()) {
      spdlog::error("--node picks a node of a session; {} is a recording", a->recording.path);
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
    struct {
      std::optional<Eigen::Vector3d> accel, gyro;
    } datasheet_density;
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
      datasheet_density = {refs->node.accel_noise_density, refs->node.gyro_noise_density};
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
    // The datasheet's noise density beside the measured one (the references' node.datasheet).
    if (!a->refs.empty())
      for (auto& ax : analysis->axes) {
        const auto& d = ax.sensor == calib::Sensor::accel ? datasheet_density.accel : datasheet_density.gyro;
        if (d && ax.unit != "counts") ax.datasheet_white = (*d)[ax.axis];
      }
    if (into) {
      auto rec = calib::noise_record(*analysis, a->recording.path);
      if (!rec) {
        spdlog::error("{} in {} (give --calibration or --refs)", rec.error().message, a->into);
        return 1;
      }
      into->noise = *rec;
      into->schema_version = std::max(into->schema_version, calib::kNoiseCalibrationSchema);
      if (auto w = core::write_file_atomically(a->into, calib::to_text(*into)); !w) {
        spdlog::error("{}", w.error().message);
        return 1;
      }
      std::cerr << fmt::format("wrote the noise section into {} (schema {})\n", a->into,
                               calib::calibration_schema(into->schema_version));
    }
    const std::string text =
        a->json ? calib::to_json(*analysis, a->gravity).dump() + "\n" : analysis_text(*analysis, a->gravity);
    if (auto w = write_output(a->out.empty() ? "-" : a->out, text); !w) {
      spdlog::error("{}", w.error().message);
      return 1;
    }
    return 0;
  };
}

}  // namespace calbench::cli
