// Builds the report's tables and plots from the comparisons and calibration files.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include "calib/target_projection.hpp"
#include "reports/cells.hpp"
#include "reports/report.hpp"

namespace calbench::reports {
using nlohmann::json;

namespace {

// How a node's samples got host times, as a technician reads it.
std::string timing_words(const std::string& source) {
  if (source == "round-trip") return "host times by clock round trips (offset and drift)";
  if (source == "device-stamps") return "the node's own stamps on the host clock (one-way translation)";
  if (source == "arrival") return "host times on arrival, less the line's carry (the node sends no time)";
  return source;
}
// As `calbench compare` prints it: the value when something was scored, else "-".
Cell scored(std::size_t count, double v, int precision) {
  if (count == 0 || std::isnan(v)) return text("-");
  return number(v, precision);
}

// Per method: the held-out segment scores of `sensor` (from the comparison, or
// the calibration file's verification for older comparisons).
calib::Scores segments_of(const NodeReport& n, const calib::MethodComparison& m, calib::Sensor sensor) {
  const auto& s = m.of(sensor);
  if (s.has_segments) return s.scores;
  auto it = n.calibrations.find(m.method);
  if (it == n.calibrations.end()) return {};
  const auto& cal = sensor == calib::Sensor::accel ? it->second.accel : it->second.gyro;
  if (!cal || !cal->details) return {};
  return cal->details->verification;
}

// Methods whose errors dwarf the rest are left off a plot (and named under
// it) so that the others stay readable.
void drop_off_scale(Plot& p) {
  std::vector<double> peaks;
  for (const auto& s : p.series) {
    double m = 0;
    for (const auto& pt : s.points) m = std::max(m, std::abs(pt.second));
    peaks.push_back(m);
  }
  if (peaks.size() < 2) return;
  auto sorted = peaks;
  std::sort(sorted.begin(), sorted.end());
  const double typical = sorted[sorted.size() / 2];
  std::vector<std::string> off;
  std::vector<PlotSeries> kept;
  for (std::size_t k = 0; k < p.series.size(); ++k) {
    if (typical > 0 && peaks[k] > 10 * typical)
      off.push_back(fmt::format("{} (max |error| {:.3g})", p.series[k].name, peaks[k]));
    else
      kept.push_back(p.series[k]);
  }
  if (off.empty()) return;
  p.series = kept;
  std::string list;
  for (const auto& o : off) list += (list.empty() ? "" : ", ") + o;
  p.note = "off scale, not drawn: " + list;
}

// The methods a sensor's table leaves out, and why, so none is dropped silently.
std::string not_fitted(const NodeReport& n, calib::Sensor sensor) {
  std::string out;
  for (const auto& m : n.comparison.methods) {
    const auto& c = m.of(sensor);
    if (c.fitted) continue;
    out += fmt::format("{}{} ({})", out.empty() ? "" : "; ", m.method, c.skipped.empty() ? "not fitted" : c.skipped);
  }
  return out.empty() ? "" : ". Not fitted: " + out;
}

void accel_part(const NodeReport& n, NodeSection& sec) {
  Table t{"accel_methods",
          "Accelerometer — every method (the paper's Table 1)",
          {"method", "tilt RMSE°", "mean error°", "max |err|°", "|a|-1 RMS g", "fit RMS g", "solver", "recommended"},
          {},
          ""};
  Table seg{"accel_segments",
            "Accelerometer — each verification pose",
            {"method", "segment", "reference tilt°", "measured tilt°", "tilt error°", "|a|-1 g"},
            {},
            ""};
  // x: the pose's angle from the tilted axis, as procedures name and place their poses (tilt_deg,
  // verify_000…verify_180); eq. 1's tilt, which the error is of, is 90° minus that angle.
  Plot plot{"Angle error against the pose angle",
            "pose: angle of gravity from the tilted axis (°), as in verify_000…verify_180",
            "tilt error by eq. 1 (°)",
            {},
            "",
            640,
            300};
  plot.x_tick_step = 30;
  bool held_out = true, any = false;
  for (const auto& m : n.comparison.methods) {
    const auto& c = m.accel;
    if (!c.fitted) continue;
    any = true;
    const auto& s = c.scores;
    held_out = s.held_out;
    std::string solver = c.solver;
    if (c.iterations > 0) solver += fmt::format(", {} iterations", c.iterations);
    t.rows.push_back({method_cell(m.method), scored(s.tilt_count, s.tilt_rmse_deg, 3),
                      scored(s.tilt_count, s.tilt_mean_deg, 3), scored(s.tilt_count, s.tilt_max_abs_deg, 3),
                      scored(s.norm_count, s.norm_rms_g, 5), number(c.fit_residual_rms, 5), text(solver),
                      text(m.method == n.recommended("accel") ? "yes" : "")});
    auto series = PlotSeries::line_with_markers(m.method, method_style(m.method));
    for (const auto& g : segments_of(n, m, calib::Sensor::accel).accel) {
      if (!g.known) continue;
      series.points.emplace_back(90.0 - g.reference_tilt_deg, g.tilt_error_deg);
      seg.rows.push_back({method_cell(m.method), text(g.segment), general(g.reference_tilt_deg),
                          general(g.measured_tilt_deg), number(g.tilt_error_deg, 4), number(g.norm_error_g, 5)});
    }
    plot.series.push_back(std::move(series));
  }
  if (!any) return;
  t.caption = held_out ? "errors on the held-out verification poses (tilt by eq. 1)"
                       : "nothing was held out: errors on the fitted poses, which favour flexible models";
  t.caption += not_fitted(n, calib::Sensor::accel);
  drop_off_scale(plot);
  sec.tables.push_back(std::move(t));
  sec.plots.push_back(std::move(plot));
  sec.tables.push_back(std::move(seg));
}

void gyro_part(const NodeReport& n, NodeSection& sec) {
  Table t{"gyro_methods",
          "Gyroscope — every method (the paper's Figure 5)",
          {"method", "rate RMSE°/s", "max |err|°/s", "RMS err %", "3-axis °/s", "zero-rate °/s", "fit RMS °/s",
           "recommended"},
          {},
          ""};
  Table seg{"gyro_segments",
            "Gyroscope — each verification rate",
            {"method", "segment", "axis", "reference °/s", "rate error °/s", "rate error %", "3-axis error °/s"},
            {},
            ""};
  Table drift{"drift",
              "Integration drift of each rotation run (the paper's Figure 6)",
              {"method", "segment", "duration s", "turns", "angle error°"},
              {},
              ""};
  Plot fig5{"Rate error at the held-out rates", "reference rate (°/s)", "rate error (°/s)", {}, "", 640, 300};
  Plot fig6{
      "Integration drift against time", "duration of the run (s)", "integrated angle error (°)", {}, "", 640, 300};
  std::map<std::string, const calib::ObservedSegment*> obs;
  if (n.comparison.observations)
    for (const auto& o : *n.comparison.observations) obs[o.segment] = &o;
  bool held_out = true, any = false;
  for (const auto& m : n.comparison.methods) {
    const auto& c = m.gyro;
    if (!c.fitted) continue;
    any = true;
    const auto& s = c.scores;
    held_out = s.held_out;
    const std::string& name = m.method;
    t.rows.push_back({method_cell(name), scored(s.rate_count, s.rate_rmse_dps, 3),
                      scored(s.rate_count, s.rate_max_abs_dps, 3), scored(s.rate_count, s.rate_rms_pct, 3),
                      scored(s.rate_count, s.rate_vector_rmse_dps, 3),
                      scored(s.zero_rate_count, s.zero_rate_rms_dps, 3), number(c.fit_residual_rms, 4),
                      text(name == n.recommended("gyro") ? "yes" : "")});
    // The method's style throughout; its runs turning backwards are dashed.
    auto dashed = method_style(name);
    dashed.dashed = true;
    auto rates = PlotSeries::markers_only(name, method_style(name)),
         plus = PlotSeries::line_with_markers(name + " +", method_style(name)),
         minus = PlotSeries::line_with_markers(name + " −", dashed);
    for (const auto& g : segments_of(n, m, calib::Sensor::gyro).gyro) {
      if (g.axis < 0) continue;
      const double ref = g.reference_dps[g.axis];
      if (g.rotation) {
        const auto it = obs.find(g.segment);
        const double duration = it != obs.end() ? it->second->duration_s : NAN;
        const double turns = duration * ref / 360.0;
        (ref >= 0 ? plus : minus).points.emplace_back(duration, g.angle_error_deg);
        drift.rows.push_back(
            {method_cell(name), text(g.segment), number(duration, 3), number(turns, 2), number(g.angle_error_deg, 3)});
        continue;
      }
      rates.points.emplace_back(ref, g.rate_error_dps);
      seg.rows.push_back({method_cell(name), text(g.segment), text(std::string(1, static_cast<char>('x' + g.axis))),
                          general(ref), number(g.rate_error_dps, 4), number(g.rate_error_pct, 4),
                          number(g.vector_error_dps, 4)});
    }
    fig5.series.push_back(std::move(rates));
    for (auto* s2 : {&plus, &minus})
      if (!s2->points.empty()) fig6.series.push_back(std::move(*s2));
  }
  if (!any) return;
  t.caption =
      std::string(held_out ? "errors at the held-out rates" : "nothing was held out: errors at the fitted rates") +
      "; error on the axis turned about, 3-axis: on and across it (what the recommendation ranks by)" +
      not_fitted(n, calib::Sensor::gyro);
  drop_off_scale(fig5);
  sec.tables.push_back(std::move(t));
  sec.plots.push_back(std::move(fig5));
  sec.tables.push_back(std::move(seg));
  // Counts against rate per axis: the segments' mean counts and each method's line.
  Table counts{"gyro_counts",
               "Gyroscope — mean counts at each reference rate",
               {"segment", "axis", "rate °/s", "counts"},
               {},
               ""};
  for (int axis = 0; axis < 3; ++axis) {
    Plot p{fmt::format("Gyroscope {}: counts against rate", "xyz"[axis]), "rate (°/s)", "counts", {}, "", 420, 260};
    // The segments are grey rings, apart from every method's style.
    auto pts = PlotSeries::markers_only("segments", SeriesStyle{"#444444", Marker::ring, false});
    double cmin = INFINITY, cmax = -INFINITY;
    for (const auto& [name, o] : obs) {
      if (!o->gyr_mean_counts || !o->mean_rate_dps) continue;
      // (Segments of unknown orientation turn at 0 °/s and are kept, as before.)
      if (o->kind == "transition") continue;
      const Eigen::Vector3d w = *o->mean_rate_dps;
      Eigen::Index major = 0;
      w.cwiseAbs().maxCoeff(&major);
      if (w.norm() > 0 && major != axis) continue;
      const double c = (*o->gyr_mean_counts)[axis];
      pts.points.emplace_back(w[axis], c);
      counts.rows.push_back({text(name), text(std::string(1, "xyz"[axis])), general(w[axis]), general(c)});
      cmin = std::min(cmin, c);
      cmax = std::max(cmax, c);
    }
    if (pts.points.empty() || !n.gyro_datasheet) continue;
    for (const auto& [method, cal] : n.calibrations) {
      if (!cal.gyro || method == "datasheet") continue;
      auto line = PlotSeries::line_with_markers(method, method_style(method), 6);
      for (int k = 0; k <= 24; ++k) {
        Eigen::Vector3d raw = n.gyro_datasheet->offset;
        raw[axis] = cmin + (cmax - cmin) * k / 24.0;
        line.points.emplace_back(calib::calibrate(cal.gyro->model, raw)[axis], raw[axis]);
      }
      p.series.push_back(std::move(line));
    }
    p.series.insert(p.series.begin(), std::move(pts));
    sec.plots.push_back(std::move(p));
  }
  sec.tables.push_back(std::move(counts));
  if (!fig6.series.empty()) {
    drop_off_scale(fig6);
    sec.plots.push_back(std::move(fig6));
    sec.tables.push_back(std::move(drift));
  }
}

// The recommended models' parameters, with the fit's uncertainty where it has one.
void parameters_part(const NodeReport& n, NodeSection& sec) {
  Table t{"parameters",
          "Parameters of the recommended calibrations",
          {"sensor", "method", "parameter", "value", "± (1 σ)"},
          {},
          ""};
  for (const char* sensor : {"accel", "gyro"}) {
    const auto* cal = n.recommended_calibration(sensor);
    if (!cal) continue;
    const std::string method = n.recommended(sensor);
    const std::map<std::string, double> none;
    const auto& unc = cal->details ? cal->details->uncertainty : none;
    auto row = [&](const std::string& name, double v) {
      const auto u = unc.find(name);
      t.rows.push_back({text(sensor), method_cell(method), text(name), general(v),
                        u != unc.end() && std::isfinite(u->second) ? general(u->second) : text("-")});
    };
    if (const auto* m = std::get_if<calib::PerAxisLinear>(&cal->model)) {
      for (int i = 0; i < 3; ++i) row(fmt::format("sensitivity[{}]", i), m->sensitivity[i]);
      for (int i = 0; i < 3; ++i) row(fmt::format("offset[{}]", i), m->offset[i]);
    } else if (const auto* pw = std::get_if<calib::Piecewise>(&cal->model)) {
      for (int i = 0; i < 3; ++i)
        for (std::size_t k = 0; k < pw->axes[static_cast<std::size_t>(i)].counts.size(); ++k) {
          row(fmt::format("axis {} knot {} counts", "xyz"[i], k), pw->axes[static_cast<std::size_t>(i)].counts[k]);
          row(fmt::format("axis {} knot {} value", "xyz"[i], k), pw->axes[static_cast<std::size_t>(i)].values[k]);
        }
    } else {
      const auto& x = std::get<calib::MatrixModel>(cal->model);
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) row(fmt::format("matrix[{}][{}]", r, c), x.matrix(r, c));
      for (int i = 0; i < 3; ++i) row(fmt::format("bias[{}]", i), x.bias[i]);
      for (int i = 0; i < 3; ++i) row(fmt::format("normaliser[{}]", i), x.normaliser[i]);
      for (int i = 0; i < 3; ++i) row(fmt::format("quadratic[{}]", i), x.quadratic[i]);
      for (int i = 0; i < 3; ++i) row(fmt::format("cubic[{}]", i), x.cubic[i]);
    }
  }
  if (!t.rows.empty()) sec.tables.push_back(std::move(t));
}

void verdicts_part(const NodeReport& n, NodeSection& sec) {
  if (!n.comparison.verdicts) return;
  Table t{"verdicts",
          "The procedure's limits, measured with the recommended methods",
          {"step", "measurement", "value", "min", "max", "verdict"},
          {},
          ""};
  auto opt = [](const std::optional<double>& v) { return v ? general(*v) : text("-"); };
  for (const auto& v : *n.comparison.verdicts)
    t.rows.push_back({text(v.step), text(v.measurement), opt(v.value), opt(v.min), opt(v.max),
                      text(v.verdict, v.verdict != "PASS" && v.verdict != "NOT APPLICABLE")});
  if (!t.rows.empty()) sec.tables.push_back(std::move(t));
}

std::string node_verdict(const NodeReport& n) {
  if (!n.comparison.verdicts || n.comparison.verdicts->empty()) return "-";
  for (const auto& v : *n.comparison.verdicts)
    if (v.verdict == "FAIL") return "FAIL";
  return "PASS";
}

}  // namespace

Report build_report(const ReportInput& in, const Fleet& fleet) {
  Report r;
  r.source = in.dir.string();
  if (in.session) {
    const auto& m = *in.session;
    r.title = fmt::format("Calibration report — session {}", in.dir.filename().string());
    r.facts.push_back(fmt::format("procedure: {}", m.procedure));
    r.facts.push_back(m.bench_kind == "simulated" ? fmt::format("bench: simulated (seed {})", m.seed)
                                                  : fmt::format("bench: {}", m.bench_name));
    r.facts.push_back(fmt::format("started: {}", m.created));
    r.facts.push_back(fmt::format("software: calbench {}", m.software_version));
  } else {
    r.title = fmt::format("Calibration report — {}", in.dir.filename().string());
    if (!in.nodes.empty() && in.nodes.front().comparison.source.is_object() &&
        in.nodes.front().comparison.source.contains("recording") &&
        in.nodes.front().comparison.source["recording"].is_string())
      r.facts.push_back(
          fmt::format("recording: {}", in.nodes.front().comparison.source["recording"].get<std::string>()));
  }
  std::set<std::string> serials;  // a node with a noise step only counts too
  for (const auto& n : in.nodes) serials.insert(n.serial);
  for (const auto& n : in.noise) serials.insert(n.serial);
  r.facts.push_back(fmt::format("nodes: {}", serials.size()));
  // The fleet.
  Table all{"fleet",
            "Every node",
            {"serial", "model", "firmware", "accel method", "tilt RMSE°", "gyro method", "rate RMSE°/s", "verdict",
             "to do", "calibration to flash", "flags"},
            {},
            ""};
  for (std::size_t k = 0; k < in.nodes.size(); ++k) {
    const auto& n = in.nodes[k];
    auto score = [&](calib::Sensor sensor) {
      const auto* m = n.comparison.method(n.recommended(sensor == calib::Sensor::accel ? "accel" : "gyro"));
      if (!m || !m->of(sensor).fitted) return text("-");
      const auto& s = m->of(sensor).scores;
      return sensor == calib::Sensor::accel ? scored(s.tilt_count, s.tilt_rmse_deg, 3)
                                            : scored(s.rate_count, s.rate_rmse_dps, 3);
    };
    std::string flags;
    for (const auto& f : fleet.nodes[k].flags) flags += (flags.empty() ? "" : "; ") + f;
    const std::string verdict = node_verdict(n);
    const auto decision = n.decision();
    const std::string action = decision ? calib::action_name(decision->action) : "-";
    all.rows.push_back({text(n.serial), text(n.model), text(n.firmware), method_cell(n.recommended("accel")),
                        score(calib::Sensor::accel), method_cell(n.recommended("gyro")), score(calib::Sensor::gyro),
                        text(verdict, verdict == "FAIL"), text(action, decision && action != "flash"),
                        text(n.node_calibration ? n.node_calibration_file : "-"),
                        // A FAIL needs action; advisories on a node that passed are to be read.
                        text(flags.empty() ? "-" : flags, flags.empty()       ? CellTone::plain
                                                          : verdict == "FAIL" ? CellTone::action
                                                                              : CellTone::advisory)});
    r.to_do.push_back(fmt::format("{}: {}", n.serial, n.to_do()));
  }
  all.caption =
      "to do: flash the node's calibration, recalibrate (the data cannot vouch for it) or reject (a limit FAILed); "
      "flags: FAILs, and advisories — a parameter off the datasheet beyond (or at) its tolerance, or an outlier among "
      "the nodes: not limits, the calibration corrects them, but a node this far off may have been dropped or "
      "damaged: inspect it before flashing";
  r.fleet_tables.push_back(std::move(all));
  Table spread{"fleet_parameters",
               "Parameter spread against the datasheet (recommended calibrations, as S and O of eq. 6)",
               {"sensor", "parameter", "datasheet", "median", "min", "max", "median vs datasheet"},
               {},
               ""};
  Table values{
      "fleet_values", "Each node's parameters", {"serial", "sensor", "parameter", "value", "datasheet"}, {}, ""};
  Plot dev{"Sensitivity against the datasheet, per node",
           "node (in table order)",
           "S / S_datasheet − 1 (%)",
           {},
           "",
           640,
           300};
  for (const auto& p : fleet.parameters) {
    std::string vs = "-";
    if (p.datasheet && !p.values.empty())
      vs = p.name[0] == 'S' ? fmt::format("{:+.2f} %", 100 * (p.median / *p.datasheet - 1))
                            : fmt::format("{:+.2f} counts", p.median - *p.datasheet);
    spread.rows.push_back({text(p.sensor), text(p.name), p.datasheet ? general(*p.datasheet) : text("-"),
                           general(p.median), general(p.min), general(p.max), text(vs)});
    auto s = PlotSeries::markers_only(p.sensor + " " + p.name);
    for (std::size_t k = 0; k < p.values.size(); ++k) {
      if (!p.values[k]) continue;
      values.rows.push_back({text(in.nodes[k].serial), text(p.sensor), text(p.name), general(*p.values[k]),
                             p.datasheet ? general(*p.datasheet) : text("-")});
      if (p.name[0] == 'S' && p.datasheet)
        s.points.emplace_back(static_cast<double>(k + 1), 100 * (*p.values[k] / *p.datasheet - 1));
    }
    if (!s.points.empty()) dev.series.push_back(std::move(s));
  }
  r.fleet_tables.push_back(std::move(spread));
  r.fleet_plots.push_back(std::move(dev));
  r.fleet_tables.push_back(std::move(values));
  // Per node.
  for (const auto& n : in.nodes) {
    NodeSection sec;
    sec.serial = n.serial;
    sec.model = n.model;
    sec.firmware = n.firmware;
    for (const auto sensor : {calib::Sensor::accel, calib::Sensor::gyro}) {
      const auto& rec = n.comparison.recommended(sensor);
      if (rec.method.empty()) continue;
      sec.summary.push_back(fmt::format("{}: recommended {} — {}",
                                        sensor == calib::Sensor::accel ? "accelerometer" : "gyroscope", rec.method,
                                        rec.reason));
    }
    sec.summary.push_back(fmt::format("verdict: {}", node_verdict(n)));
    sec.summary.push_back("to do: " + n.to_do());
    if (n.node_calibration) {
      // The forms the tools downstream read, each saying what it cannot hold (calib/target_projection.hpp).
      std::string names;
      for (const auto& t : calib::targets()) names += std::string(names.empty() ? "" : "|") + t.name;
      sec.summary.push_back(
          fmt::format("exports: `calbench export {}/{} --format {}` (each prints what its tool "
                      "cannot hold and the loss measured on this session's held-out captures)",
                      in.dir.string(), n.node_calibration_file, names));
    }
    if (n.timing_error_s)
      sec.summary.push_back(
          fmt::format("timing: {}, estimated error ±{:.3f} ms", timing_words(n.time_source), *n.timing_error_s * 1e3));
    // Fits beyond a sane residual (calib/node_fit.hpp), said where the technician looks.
    for (const auto& w : n.comparison.warnings) sec.summary.push_back("warning: " + w);
    accel_part(n, sec);
    gyro_part(n, sec);
    thermal_part(n, sec);
    parameters_part(n, sec);
    verdicts_part(n, sec);
    r.nodes.push_back(std::move(sec));
  }
  // A session that calibrated nothing (a noise procedure) has no calibration fleet to show.
  if (in.nodes.empty()) {
    r.fleet_tables.clear();
    r.fleet_plots.clear();
  }
  noise_part(in, r);
  sync_part(in, r);
  return r;
}

Expected<Report> build_report_checked(const ReportInput& input, const FleetOptions& options) {
  try {
    return build_report(input, analyse_fleet(input, options));
  } catch (const nlohmann::json::exception& e) {
    // Records are typed; only a comparison's free-form `source` (provenance) is JSON still.
    return fail(ErrorKind::integrity,
                fmt::format("{}: a calibration file there is not one calbench wrote ({}); refit the "
                            "recording or rerun the session",
                            input.dir.string(), e.what()));
  }
}

}  // namespace calbench::reports
