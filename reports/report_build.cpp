// Builds the report's tables and plots from the comparisons and calibration files.
#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include <fmt/format.h>

#include "reports/report.hpp"

namespace calbench::reports {
using nlohmann::json;

namespace {

Cell text(std::string s, bool flag = false) { return Cell{std::move(s), std::nullopt, flag}; }
Cell number(double v, int precision) { return Cell{fmt::format("{:.{}f}", v, precision), v, false}; }
Cell general(double v) { return Cell{fmt::format("{:.6g}", v), v, false}; }
// As `calbench compare` prints it: the value when something was scored, else "-".
Cell scored(const json& s, const char* count, const char* key, int precision) {
  if (!s.contains(key) || s[key].is_null() || (s.contains(count) && s[count].get<double>() == 0)) return text("-");
  return number(s[key].get<double>(), precision);
}
double get(const json& j, const char* key, double fallback = NAN) {
  return j.contains(key) && j[key].is_number() ? j[key].get<double>() : fallback;
}

// Per method: the held-out segment scores of `sensor` (from the comparison, or
// the calibration file's verification for older comparisons).
json segments_of(const NodeReport& n, const json& method_entry, const std::string& sensor) {
  const auto& s = method_entry[sensor];
  if (s.contains("segments")) return s["segments"];
  auto it = n.calibrations.find(method_entry.value("method", ""));
  if (it == n.calibrations.end()) return json::array();
  const auto& cal = sensor == "accel" ? it->second.accel : it->second.gyro;
  if (!cal || !cal->details.contains("verification")) return json::array();
  return cal->details["verification"].value("segments", json::array());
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
    p.series[k].colour = static_cast<int>(k);
    if (typical > 0 && peaks[k] > 10 * typical) off.push_back(fmt::format("{} (max |error| {:.3g})", p.series[k].name, peaks[k]));
    else kept.push_back(p.series[k]);
  }
  if (off.empty()) return;
  p.series = kept;
  std::string list;
  for (const auto& o : off) list += (list.empty() ? "" : ", ") + o;
  p.note = "off scale, not drawn: " + list;
}


void accel_part(const NodeReport& n, NodeSection& sec) {
  Table t{"accel_methods", "Accelerometer — every method (the paper's Table 1)",
          {"method", "tilt RMSE°", "mean error°", "max |err|°", "|a|-1 RMS g", "fit RMS g", "solver", "recommended"}, {}, ""};
  Table seg{"accel_segments", "Accelerometer — each verification pose",
            {"method", "segment", "reference tilt°", "measured tilt°", "tilt error°", "|a|-1 g"}, {}, ""};
  Plot plot{"Angle error against the reference angle", "reference tilt (°)", "tilt error (°)", {}, "", 640, 300};
  bool held_out = true, any = false;
  for (const auto& m : n.comparison["methods"]) {
    const auto& s = m["accel"];
    if (!s.contains("held_out")) continue;
    any = true;
    held_out = s["held_out"].get<bool>();
    const std::string name = m.value("method", "");
    std::string solver = s.value("solver", "");
    if (s.value("iterations", 0) > 0) solver += fmt::format(", {} iterations", s["iterations"].get<int>());
    t.rows.push_back({text(name), scored(s, "tilt_count", "tilt_rmse_deg", 3), scored(s, "tilt_count", "tilt_mean_error_deg", 3),
                      scored(s, "tilt_count", "tilt_max_abs_error_deg", 3), scored(s, "norm_count", "norm_rms_g", 5),
                      number(get(s, "fit_residual_rms"), 5), text(solver), text(name == n.recommended("accel") ? "yes" : "")});
    PlotSeries series{name, {}, true, true, -1};
    for (const auto& g : segments_of(n, m, "accel")) {
      if (!g.value("known", true)) continue;
      series.points.emplace_back(get(g, "reference_tilt_deg"), get(g, "tilt_error_deg"));
      seg.rows.push_back({text(name), text(g.value("segment", "")), general(get(g, "reference_tilt_deg")),
                          general(get(g, "measured_tilt_deg")), number(get(g, "tilt_error_deg"), 4), number(get(g, "norm_error_g"), 5)});
    }
    plot.series.push_back(std::move(series));
  }
  if (!any) return;
  t.caption = held_out ? "errors on the held-out verification poses (tilt by eq. 1)"
                       : "nothing was held out: errors on the fitted poses, which favour flexible models";
  drop_off_scale(plot);
  sec.tables.push_back(std::move(t));
  sec.plots.push_back(std::move(plot));
  sec.tables.push_back(std::move(seg));
}

void gyro_part(const NodeReport& n, NodeSection& sec) {
  Table t{"gyro_methods", "Gyroscope — every method (the paper's Figure 5)",
          {"method", "rate RMSE°/s", "max |err|°/s", "RMS err %", "3-axis °/s", "zero-rate °/s", "fit RMS °/s", "recommended"}, {}, ""};
  Table seg{"gyro_segments", "Gyroscope — each verification rate",
            {"method", "segment", "axis", "reference °/s", "rate error °/s", "rate error %", "3-axis error °/s"}, {}, ""};
  Table drift{"drift", "Integration drift of each rotation run (the paper's Figure 6)",
              {"method", "segment", "duration s", "turns", "angle error°"}, {}, ""};
  Plot fig5{"Rate error at the held-out rates", "reference rate (°/s)", "rate error (°/s)", {}, "", 640, 300};
  Plot fig6{"Integration drift against time", "duration of the run (s)", "integrated angle error (°)", {}, "", 640, 300};
  std::map<std::string, const json*> obs;
  static const json kNone = json::array();
  const json& observations = n.comparison.contains("observations") ? n.comparison["observations"] : kNone;
  for (const auto& o : observations) obs[o.value("segment", "")] = &o;
  bool held_out = true, any = false;
  for (const auto& m : n.comparison["methods"]) {
    const auto& s = m["gyro"];
    if (!s.contains("held_out")) continue;
    any = true;
    held_out = s["held_out"].get<bool>();
    const std::string name = m.value("method", "");
    t.rows.push_back({text(name), scored(s, "rate_count", "rate_rmse_dps", 3), scored(s, "rate_count", "rate_max_abs_error_dps", 3),
                      scored(s, "rate_count", "rate_rms_error_pct", 3), scored(s, "rate_count", "rate_vector_rmse_dps", 3),
                      scored(s, "zero_rate_count", "zero_rate_rms_dps", 3), number(get(s, "fit_residual_rms"), 4),
                      text(name == n.recommended("gyro") ? "yes" : "")});
    PlotSeries rates{name, {}, true, true, -1}, plus{name + " +", {}, true, true, -1}, minus{name + " −", {}, true, true, -1};
    for (const auto& g : segments_of(n, m, "gyro")) {
      if (!g.contains("axis")) continue;
      const int axis = g["axis"].get<std::string>()[0] - 'x';
      const double ref = g["reference_dps"][static_cast<std::size_t>(axis)].get<double>();
      if (g.contains("angle_error_deg")) {
        const auto it = obs.find(g.value("segment", ""));
        const double duration = it != obs.end() ? get(*it->second, "duration_s") : NAN;
        const double turns = duration * ref / 360.0;
        (ref >= 0 ? plus : minus).points.emplace_back(duration, get(g, "angle_error_deg"));
        drift.rows.push_back({text(name), text(g.value("segment", "")), number(duration, 3), number(turns, 2),
                              number(get(g, "angle_error_deg"), 3)});
        continue;
      }
      rates.points.emplace_back(ref, get(g, "rate_error_dps"));
      seg.rows.push_back({text(name), text(g.value("segment", "")), text(g["axis"].get<std::string>()), general(ref),
                          number(get(g, "rate_error_dps"), 4), number(get(g, "rate_error_pct", 0), 4),
                          number(get(g, "vector_error_dps", 0), 4)});
    }
    rates.line = false;
    fig5.series.push_back(std::move(rates));
    for (auto* s2 : {&plus, &minus})
      if (!s2->points.empty()) fig6.series.push_back(std::move(*s2));
  }
  if (!any) return;
  t.caption = std::string(held_out ? "errors at the held-out rates" : "nothing was held out: errors at the fitted rates") +
              "; error on the axis turned about, 3-axis: on and across it (what the recommendation ranks by)";
  drop_off_scale(fig5);
  sec.tables.push_back(std::move(t));
  sec.plots.push_back(std::move(fig5));
  sec.tables.push_back(std::move(seg));
  // Counts against rate per axis: the segments' mean counts and each method's line.
  Table counts{"gyro_counts", "Gyroscope — mean counts at each reference rate", {"segment", "axis", "rate °/s", "counts"}, {}, ""};
  for (int axis = 0; axis < 3; ++axis) {
    Plot p{fmt::format("Gyroscope {}: counts against rate", "xyz"[axis]), "rate (°/s)", "counts", {}, "", 420, 260};
    PlotSeries pts{"segments", {}, false, true, 6};
    double cmin = INFINITY, cmax = -INFINITY;
    for (const auto& [name, o] : obs) {
      if (!o->contains("gyr_mean_counts") || !o->contains("mean_rate_dps")) continue;
      const std::string kind = o->value("kind", "");
      if (kind == "transition" || kind == "static_unknown") continue;
      Eigen::Vector3d w;
      for (int k = 0; k < 3; ++k) w[k] = (*o)["mean_rate_dps"][static_cast<std::size_t>(k)].get<double>();
      Eigen::Index major = 0;
      w.cwiseAbs().maxCoeff(&major);
      if (w.norm() > 0 && major != axis) continue;
      const double c = (*o)["gyr_mean_counts"][static_cast<std::size_t>(axis)].get<double>();
      pts.points.emplace_back(w[axis], c);
      counts.rows.push_back({text(name), text(std::string(1, "xyz"[axis])), general(w[axis]), general(c)});
      cmin = std::min(cmin, c);
      cmax = std::max(cmax, c);
    }
    if (pts.points.empty() || !n.gyro_datasheet) continue;
    int colour = 0;
    for (const auto& [method, cal] : n.calibrations) {
      ++colour;
      if (!cal.gyro || method == "datasheet") continue;
      PlotSeries line{method, {}, true, false, colour};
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
  Table t{"parameters", "Parameters of the recommended calibrations", {"sensor", "method", "parameter", "value", "± (1 σ)"}, {}, ""};
  for (const char* sensor : {"accel", "gyro"}) {
    const auto* cal = n.recommended_calibration(sensor);
    if (!cal) continue;
    const std::string method = n.recommended(sensor);
    const json unc = cal->details.value("uncertainty", json::object());
    auto row = [&](const std::string& name, double v) {
      t.rows.push_back({text(sensor), text(method), text(name), general(v),
                        unc.contains(name) && unc[name].is_number() ? general(unc[name].get<double>()) : text("-")});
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
  if (!n.comparison.contains("verdicts")) return;
  Table t{"verdicts", "The procedure's limits, measured with the recommended methods",
          {"step", "measurement", "value", "min", "max", "verdict"}, {}, ""};
  auto opt = [](const json& v) { return v.is_number() ? general(v.get<double>()) : text("-"); };
  for (const auto& v : n.comparison["verdicts"]) {
    const std::string verdict = v.value("verdict", "");
    t.rows.push_back({text(v.value("step", "")), text(v.value("measurement", "")), opt(v["value"]), opt(v["min"]), opt(v["max"]),
                      text(verdict, verdict != "PASS")});
  }
  if (!t.rows.empty()) sec.tables.push_back(std::move(t));
}

std::string node_verdict(const NodeReport& n) {
  if (!n.comparison.contains("verdicts") || n.comparison["verdicts"].empty()) return "-";
  for (const auto& v : n.comparison["verdicts"])
    if (v.value("verdict", "") == "FAIL") return "FAIL";
  return "PASS";
}

}  // namespace

Report build_report(const ReportInput& in, const Fleet& fleet) {
  Report r;
  r.source = in.dir.string();
  if (in.session) {
    const auto& m = in.manifest;
    r.title = fmt::format("Calibration report — session {}", in.dir.filename().string());
    if (m.contains("procedure")) r.facts.push_back(fmt::format("procedure: {}", m["procedure"].value("name", "")));
    if (m.contains("bench"))
      r.facts.push_back(m["bench"].value("kind", "") == "simulated"
                            ? fmt::format("bench: simulated (seed {})", m["bench"].value("seed", 0))
                            : fmt::format("bench: {}", m["bench"].value("name", m["bench"].value("file", ""))));
    if (m.contains("created")) r.facts.push_back(fmt::format("started: {}", m.value("created", "")));
    if (m.contains("software")) r.facts.push_back(fmt::format("software: calbench {}", m["software"].value("version", "")));
  } else {
    r.title = fmt::format("Calibration report — {}", in.dir.filename().string());
    if (!in.nodes.empty() && in.nodes.front().comparison.contains("source"))
      r.facts.push_back(fmt::format("recording: {}", in.nodes.front().comparison["source"].value("recording", "")));
  }
  r.facts.push_back(fmt::format("nodes: {}", in.nodes.size()));
  // The fleet.
  Table all{"fleet", "Every node",
            {"serial", "model", "firmware", "accel method", "tilt RMSE°", "gyro method", "rate RMSE°/s", "verdict", "flags"}, {}, ""};
  for (std::size_t k = 0; k < in.nodes.size(); ++k) {
    const auto& n = in.nodes[k];
    auto score = [&](const char* sensor, const char* count, const char* key, int prec) {
      for (const auto& m : n.comparison["methods"])
        if (m.value("method", "") == n.recommended(sensor)) return scored(m[sensor], count, key, prec);
      return text("-");
    };
    std::string flags;
    for (const auto& f : fleet.nodes[k].flags) flags += (flags.empty() ? "" : "; ") + f;
    const std::string verdict = node_verdict(n);
    all.rows.push_back({text(n.serial), text(n.model), text(n.firmware), text(n.recommended("accel")),
                        score("accel", "tilt_count", "tilt_rmse_deg", 3), text(n.recommended("gyro")),
                        score("gyro", "rate_count", "rate_rmse_dps", 3), text(verdict, verdict == "FAIL"),
                        text(flags.empty() ? "-" : flags, !flags.empty())});
  }
  all.caption = "flags: a parameter off the datasheet beyond its tolerance, an outlier among the nodes, or a FAIL";
  r.fleet_tables.push_back(std::move(all));
  Table spread{"fleet_parameters", "Parameter spread against the datasheet (recommended calibrations, as S and O of eq. 6)",
               {"sensor", "parameter", "datasheet", "median", "min", "max", "median vs datasheet"}, {}, ""};
  Table values{"fleet_values", "Each node's parameters", {"serial", "sensor", "parameter", "value", "datasheet"}, {}, ""};
  Plot dev{"Sensitivity against the datasheet, per node", "node (in table order)", "S / S_datasheet − 1 (%)", {}, "", 640, 300};
  for (const auto& p : fleet.parameters) {
    std::string vs = "-";
    if (p.datasheet && !p.values.empty())
      vs = p.name[0] == 'S' ? fmt::format("{:+.2f} %", 100 * (p.median / *p.datasheet - 1)) : fmt::format("{:+.2f} counts", p.median - *p.datasheet);
    spread.rows.push_back({text(p.sensor), text(p.name), p.datasheet ? general(*p.datasheet) : text("-"), general(p.median),
                           general(p.min), general(p.max), text(vs)});
    PlotSeries s{p.sensor + " " + p.name, {}, false, true, -1};
    for (std::size_t k = 0; k < p.values.size(); ++k) {
      if (!p.values[k]) continue;
      values.rows.push_back({text(in.nodes[k].serial), text(p.sensor), text(p.name), general(*p.values[k]),
                             p.datasheet ? general(*p.datasheet) : text("-")});
      if (p.name[0] == 'S' && p.datasheet) s.points.emplace_back(static_cast<double>(k + 1), 100 * (*p.values[k] / *p.datasheet - 1));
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
    for (const char* sensor : {"accel", "gyro"}) {
      const auto& rec = n.comparison["recommended"][sensor];
      if (rec.value("method", "").empty()) continue;
      sec.summary.push_back(fmt::format("{}: recommended {} — {}", std::string(sensor) == "accel" ? "accelerometer" : "gyroscope",
                                        rec.value("method", ""), rec.value("reason", "")));
    }
    sec.summary.push_back(fmt::format("verdict: {}", node_verdict(n)));
    // Fits beyond a sane residual (calib/node_fit.hpp), said where the technician looks.
    if (n.comparison.contains("warnings"))
      for (const auto& w : n.comparison["warnings"]) sec.summary.push_back("warning: " + w.get<std::string>());
    accel_part(n, sec);
    gyro_part(n, sec);
    parameters_part(n, sec);
    verdicts_part(n, sec);
    r.nodes.push_back(std::move(sec));
  }
  return r;
}

Expected<Report> build_report_checked(const ReportInput& input, const FleetOptions& options) {
  try {
    return build_report(input, analyse_fleet(input, options));
  } catch (const nlohmann::json::exception& e) {
    return fail(ErrorKind::integrity, fmt::format("{}: a comparison there is not one calbench wrote ({}); refit the "
                                                  "recording or rerun the session", input.dir.string(), e.what()));
  }
}

}  // namespace calbench::reports
