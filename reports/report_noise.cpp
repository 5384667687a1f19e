// The report's noise (docs/noise.md): what each node's noise step measured, as
// IEEE Std 952 reads it. In the fleet, every node's terms per sensor and axis
// in IEEE's units and Kalibr's, and each term's spread over the fleet; per
// node, each axis's overlapping Allan deviation on log–log axes with its
// confidence band (one standard error from the number of clusters), the
// five-term fit, the slope lines of the fitted terms (white noise N/√τ at −½,
// bias instability 0.664·B flat, random walk K·√(τ/3) at +½) and the points
// read off the curve the standard way (N at τ = 1 s, B at the minimum, K at
// τ = 3 s).
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <map>

#include "calib/target_projection.hpp"
#include "reports/cells.hpp"

namespace calbench::reports {

namespace {

Cell term(const calib::TermInUnits& t) {
  return Cell{fmt::format("{:.4g} {}", t.value, t.unit), t.value, CellTone::plain, {}};
}

// τ from lo to hi, 20 a decade.
std::vector<double> tau_grid(double lo, double hi) {
  std::vector<double> out;
  if (!(lo > 0) || !(hi > lo)) return out;
  for (double l = std::log10(lo); l <= std::log10(hi) + 1e-9; l += 0.05) out.push_back(std::pow(10.0, l));
  return out;
}

Plot axis_plot(const NoiseReport& n, const calib::AxisNoise& ax) {
  const auto& a = *n.analysis;
  const char* xyz = "xyz";
  Plot p;
  p.title = fmt::format("{} {} {}: σ(τ), {} ({:.0f} s, {:.0f} Hz)", n.serial, calib::to_string(ax.sensor), xyz[ax.axis],
                        n.step, a.still_seconds, a.rate_hz);
  p.x_label = "τ (s)";
  p.y_label = fmt::format("σ(τ) ({})", ax.unit);
  p.log_x = p.log_y = true;
  p.width = 520;
  p.height = 300;
  const SeriesStyle curve_style = axis_style(ax.axis);
  SeriesStyle band = curve_style;
  band.dashed = true;
  auto curve = PlotSeries::line_only("σ(τ)", curve_style);
  auto low = PlotSeries::line_only("± one standard error", band), high = PlotSeries::line_only("", band);
  for (const auto& pt : ax.curve) {
    curve.points.emplace_back(pt.tau_s, pt.adev);
    low.points.emplace_back(pt.tau_s, pt.low);
    high.points.emplace_back(pt.tau_s, pt.high);
  }
  const auto& t = ax.terms;
  const auto grid = tau_grid(t.tau_min_s, t.tau_max_s);
  // The slope lines where they come near the curve: a third of its lowest point and up.
  double floor = INFINITY;
  for (const auto& pt : ax.curve) floor = std::min(floor, pt.low > 0 ? pt.low : pt.adev);
  floor /= 3;
  const auto near = [&](PlotSeries& s, double tau, double v) {
    if (v >= floor) s.points.emplace_back(tau, v);
  };
  auto fit = PlotSeries::line_only("five-term fit", SeriesStyle{"#555555", Marker::circle, false});
  auto white = PlotSeries::line_only("N/√τ (−½)", SeriesStyle{"#7f7f7f", Marker::circle, true});
  auto flat = PlotSeries::line_only("0.664·B (flat)", SeriesStyle{"#bcbd22", Marker::circle, true});
  auto walk = PlotSeries::line_only("K·√(τ/3) (+½)", SeriesStyle{"#8c564b", Marker::circle, true});
  for (const double tau : grid) {
    fit.points.emplace_back(tau, calib::five_term_adev(t, tau));
    if (t.N > 0) near(white, tau, t.N / std::sqrt(tau));
    if (t.B > 0) near(flat, tau, 0.664 * t.B);
    if (t.K > 0) near(walk, tau, t.K * std::sqrt(tau / 3));
  }
  // The standard readings, at their τ: N on the −½ line at 1 s, B at the minimum (σ_min), K at 3 s.
  auto read = PlotSeries::markers_only("read off the curve", SeriesStyle{"#000000", Marker::diamond, false});
  if (t.white) read.points.emplace_back(1.0, t.white->value);
  if (t.instability) read.points.emplace_back(t.instability->tau_s, 0.664 * t.instability->value);
  if (t.random_walk) read.points.emplace_back(3.0, t.random_walk->value);
  for (auto* s : {&curve, &low, &high, &fit, &white, &flat, &walk, &read})
    if (!s->points.empty()) p.series.push_back(std::move(*s));
  p.note = fmt::format("{} points, τ {:g}–{:g} s; the fit within {:.1f} % RMS of σ²", ax.curve.size(), t.tau_min_s,
                       t.tau_max_s, 100 * t.fit_rms_relative);
  return p;
}

}  // namespace

void noise_part(const ReportInput& in, Report& r) {
  if (in.noise.empty()) return;
  const double g = calib::kStandardGravity;
  Table terms{"noise",
              "Noise: each node's still capture, IEEE Std 952 (the five-term fit)",
              {"serial", "step", "sensor", "axis", "white noise N", "datasheet N", "bias instability B",
               "random walk K", "Kalibr noise density", "Kalibr random walk", "τ range (s)"},
              {},
              "Read off each curve the standard way, too, in each node's section. The datasheet's N where the "
              "references gave a noise_density (calbench noise --refs; a session's nodes have none)."};
  // The fleet's spread of each term, over every node and axis of a sensor (IEEE units).
  std::map<std::pair<std::string, std::string>, std::pair<std::vector<double>, std::string>> spread;
  for (const auto& n : in.noise) {
    if (!n.analysis) {
      terms.rows.push_back({text(n.serial), text(n.step), text("-"), text("-"),
                            text("not analysed: " + n.error, CellTone::advisory), text("-"), text("-"), text("-"),
                            text("-"), text("-"), text("-")});
      continue;
    }
    for (const auto& ax : n.analysis->axes) {
      const auto f = calib::noise_figures(ax.sensor, ax.unit, ax.terms.N, ax.terms.B, ax.terms.K, g);
      const char* xyz = "xyz";
      terms.rows.push_back(
          {text(n.serial), text(n.step), text(calib::to_string(ax.sensor)), text(std::string(1, xyz[ax.axis])),
           term(f.white_ieee),
           ax.datasheet_white ? term(calib::noise_figures(ax.sensor, ax.unit, *ax.datasheet_white, 0, 0, g).white_ieee)
                              : text("-"),
           term(f.instability_ieee), term(f.random_walk_ieee), f.white_kalibr ? term(*f.white_kalibr) : text("-"),
           f.random_walk_kalibr ? term(*f.random_walk_kalibr) : text("-"),
           text(fmt::format("{:g}–{:g}", ax.terms.tau_min_s, ax.terms.tau_max_s))});
      const std::string sensor = calib::to_string(ax.sensor);
      for (const auto& [name, t] :
           {std::pair{"white noise N", f.white_ieee}, std::pair{"bias instability B", f.instability_ieee},
            std::pair{"random walk K", f.random_walk_ieee}}) {
        auto& e = spread[{sensor, name}];
        e.first.push_back(t.value);
        e.second = t.unit;
      }
    }
  }
  Table fleet{"noise_spread",
              "Noise: the fleet's spread of each term (every node and axis)",
              {"sensor", "term", "unit", "median", "min", "max", "values"},
              {},
              ""};
  for (auto& [key, e] : spread) {
    auto& v = e.first;
    std::sort(v.begin(), v.end());
    const double median = v.size() % 2 ? v[v.size() / 2] : (v[v.size() / 2 - 1] + v[v.size() / 2]) / 2;
    fleet.rows.push_back({text(key.first), text(key.second), text(e.second), general(median), general(v.front()),
                          general(v.back()),
                          Cell{std::to_string(v.size()), static_cast<double>(v.size()), CellTone::plain, {}}});
  }
  r.fleet_tables.push_back(std::move(terms));
  r.fleet_tables.push_back(std::move(fleet));
  // Per node: its section (a node with a noise step only gets one of its own).
  for (const auto& n : in.noise) {
    auto sec = std::find_if(r.nodes.begin(), r.nodes.end(), [&](const NodeSection& s) { return s.serial == n.serial; });
    if (sec == r.nodes.end()) {
      NodeSection fresh;
      fresh.serial = n.serial;
      fresh.summary.push_back("no calibration in this session: its noise only");
      r.nodes.push_back(std::move(fresh));
      sec = r.nodes.end() - 1;
    }
    if (!n.analysis) {
      sec->summary.push_back(fmt::format("noise ({}): not analysed: {}", n.step, n.error));
      continue;
    }
    const auto& a = *n.analysis;
    sec->summary.push_back(fmt::format(
        "noise ({}): {:.0f} s still at {:.0f} Hz{}, units {} ({})", n.step, a.still_seconds, a.rate_hz,
        a.temp_mean_c ? fmt::format(", {:.2f} °C (span {:.2f} °C)", *a.temp_mean_c, a.temp_span_c.value_or(0)) : "",
        a.units_from, n.file));
    // One CSV for every node's terms (its id); its plots follow it (by its title, which names the step).
    Table node_terms{"noise_read",
                     fmt::format("Noise terms ({}), fitted and read off the curve", n.step),
                     {"sensor", "axis", "N fitted", "N read (τ 1 s)", "B fitted", "B read (minimum)", "B's τ (s)",
                      "K fitted", "K read (τ 3 s)"},
                     {},
                     "In the samples' units: N u·√s, B u, K u/√s (u: g or °/s); IEEE's and Kalibr's units are in "
                     "the fleet's table."};
    for (const auto& ax : a.axes) {
      const auto read = [](const std::optional<calib::ReadTerm>& t) { return t ? general(t->value) : text("-"); };
      const char* xyz = "xyz";
      node_terms.rows.push_back({text(calib::to_string(ax.sensor)), text(std::string(1, xyz[ax.axis])),
                                 general(ax.terms.N), read(ax.terms.white), general(ax.terms.B),
                                 read(ax.terms.instability),
                                 ax.terms.instability ? general(ax.terms.instability->tau_s) : text("-"),
                                 general(ax.terms.K), read(ax.terms.random_walk)});
      sec->plots.push_back(axis_plot(n, ax));
      sec->plots.back().follows = node_terms.title;
    }
    sec->tables.push_back(std::move(node_terms));
  }
  std::sort(r.nodes.begin(), r.nodes.end(),
            [](const NodeSection& x, const NodeSection& y) { return x.serial < y.serial; });
}

void sync_part(const ReportInput& in, Report& r) {
  if (in.sync.empty()) return;
  Table t{"sync",
          "Sync: each node's lag behind the first node's on a swing (gyroscope cross-correlation)",
          {"step", "node", "behind", "axis", "lag (ms)", "correlation", "clock translation ± (ms)",
           "curve minimum (ms)", "under 1° within ± (ms)"},
          {},
          "The lag is what the clock translation could not see (a filter's group delay, a sample read late): "
          "positive, the node's samples are of the motion that long before their stamps. The angle curve is the "
          "paper's Figure 3 for this motion."};
  std::map<std::string, Plot> plots;  // per step
  for (const auto& s : in.sync) {
    t.rows.push_back({text(s.step), text(s.serial), text(s.reference), text(s.axis), number(s.lag_s * 1e3, 2),
                      number(s.correlation, 4), s.timing_error_s ? number(*s.timing_error_s * 1e3, 3) : text("-"),
                      number(s.minimum_at_s * 1e3, 1),
                      s.under_1deg_s ? number(*s.under_1deg_s * 1e3, 1)
                                     : text(s.angle_unit == "deg" ? "never under 1°" : "- (counts: no calibration)")});
    auto& p = plots[s.step];
    if (p.title.empty()) {
      p.title = fmt::format("The paper's Figure 3 on {}: RMS angle against an applied lag", s.step);
      p.x_label = "applied lag (ms)";
      p.y_label = s.angle_unit == "deg" ? "RMS angle between the nodes (°)" : "RMS angle (counts·s)";
      p.width = 640;
      p.height = 320;
    }
    auto line =
        PlotSeries::line_only(fmt::format("{} against {}", s.serial, s.reference), palette_style(p.series.size() / 2));
    for (const auto& [lag, angle] : s.curve) line.points.emplace_back(lag * 1e3, angle);
    auto mark = PlotSeries::markers_only(fmt::format("{} lag {:+.2f} ms", s.serial, s.lag_s * 1e3),
                                         palette_style(p.series.size() / 2));
    double at = 0, best = INFINITY;  // the curve at the measured lag
    for (const auto& [lag, angle] : s.curve)
      if (std::abs(lag - s.lag_s) < best) best = std::abs(lag - s.lag_s), at = angle;
    mark.points.emplace_back(s.lag_s * 1e3, at);
    p.series.push_back(std::move(line));
    p.series.push_back(std::move(mark));
    if (s.under_1deg_s)
      p.note += fmt::format("{}{}: under 1° within ±{:.1f} ms of its lag. ", p.note.empty() ? "" : " ", s.serial,
                            *s.under_1deg_s * 1e3);
  }
  r.fleet_tables.push_back(std::move(t));
  for (auto& [step, p] : plots) {
    if (p.y_label.find("°") != std::string::npos) {  // the 1° line
      auto one = PlotSeries::line_only("1°", SeriesStyle{"#7f7f7f", Marker::circle, true});
      const double lo = p.series.front().points.front().first, hi = p.series.front().points.back().first;
      one.points = {{lo, 1.0}, {hi, 1.0}};
      p.series.push_back(std::move(one));
    }
    r.fleet_plots.push_back(std::move(p));
  }
}

}  // namespace calbench::reports
