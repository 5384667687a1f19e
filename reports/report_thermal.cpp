// The report's temperature part: per sensor with a thermal calibration, the
// bias and scale of each axis against temperature — a point per soak (the
// soak's segments' residuals against the model at the reference temperature,
// fitted as bias + scale · signal), the fitted polynomial and its 1σ band —
// and what is left after the compensation, per soak and by how the soak was
// reached (warming or cooling), so a hysteresis stays visible.
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <map>

#include "calib/thermal_model.hpp"
#include "reports/cells.hpp"
#include "reports/series_style.hpp"

namespace calbench::reports {
namespace {

struct SegmentPoint {
  double temp_c;
  Eigen::Vector3d residual;  // raw mean − the model's counts for the reference
  Eigen::Vector3d signal;    // the model's counts − the pivot
  Eigen::Vector3d left;      // after the compensation: corrected mean − the model's counts
};

// Consecutive segments within kSoakBandC of each other's mean are one soak.
struct Soak {
  double temp_c = 0;
  std::string reached;  // "first", "warming", "cooling"
  std::vector<SegmentPoint> points;
  Eigen::Vector3d bias = Eigen::Vector3d::Zero(), scale = Eigen::Vector3d::Constant(NAN);
  Eigen::Vector3d left = Eigen::Vector3d::Zero();  // mean residual after the compensation
};

std::vector<Soak> soaks_of(const calib::Comparison& c, calib::Sensor sensor, const calib::SensorCalibration& cal) {
  std::vector<Soak> soaks;
  if (!c.observations) return soaks;
  const auto& t = *cal.thermal;
  for (const auto& o : *c.observations) {
    if (!o.temp_c) continue;
    const bool accel = sensor == calib::Sensor::accel;
    if (accel ? o.kind != "static" : (o.kind != "rate" && o.kind.rfind("static", 0) != 0)) continue;
    if (!accel && !o.gyr_mean_counts) continue;
    const Eigen::Vector3d physical = accel || o.kind == "rate" ? o.reference : Eigen::Vector3d::Zero();
    const auto y = calib::counts_for(cal.model, physical);
    if (!y) continue;
    const Eigen::Vector3d raw = accel ? o.acc_mean_counts : *o.gyr_mean_counts;
    const SegmentPoint p{*o.temp_c, raw - *y, *y - t.pivot, t.at_reference(raw, *o.temp_c) - *y};
    if (soaks.empty() || std::abs(p.temp_c - soaks.back().temp_c) > calib::kSoakBandC) {
      Soak s;
      s.temp_c = p.temp_c;
      s.reached = soaks.empty() ? "first" : p.temp_c > soaks.back().temp_c ? "warming" : "cooling";
      soaks.push_back(std::move(s));
    }
    auto& s = soaks.back();
    s.points.push_back(p);
    double sum = 0;
    for (const auto& q : s.points) sum += q.temp_c;
    s.temp_c = sum / static_cast<double>(s.points.size());
  }
  // Per soak and axis: residual = bias + scale · signal (the scale only where the signal spans both signs).
  for (auto& s : soaks)
    for (int a = 0; a < 3; ++a) {
      const auto n = static_cast<Eigen::Index>(s.points.size());
      Eigen::MatrixXd x(n, 2);
      Eigen::VectorXd r(n);
      double lo = INFINITY, hi = -INFINITY, left = 0;
      for (Eigen::Index i = 0; i < n; ++i) {
        const auto& p = s.points[static_cast<std::size_t>(i)];
        x(i, 0) = 1;
        x(i, 1) = p.signal[a];
        r[i] = p.residual[a];
        lo = std::min(lo, p.signal[a]);
        hi = std::max(hi, p.signal[a]);
        left += p.left[a];
      }
      s.left[a] = left / static_cast<double>(n);
      if (n >= 3 && lo < 0 && hi > 0) {
        const Eigen::Vector2d b = x.colPivHouseholderQr().solve(r);
        s.bias[a] = b[0];
        s.scale[a] = b[1];
      } else {
        s.bias[a] = r.mean();
      }
    }
  return soaks;
}

// The polynomial and its 1σ band from the coefficients' standard uncertainties (correlations left out).
double band(const calib::ThermalPolynomial& p, double d) {
  double v = 0, power = 1;
  for (const double u : p.uncertainty) {
    power *= d;
    v += u * u * power * power;
  }
  return std::sqrt(v);
}

void sensor_part(const NodeReport& n, calib::Sensor sensor, NodeSection& sec) {
  const bool accel = sensor == calib::Sensor::accel;
  // The thermal model with bias and scale, else whichever thermal calibration the node has.
  const calib::SensorCalibration* cal = nullptr;
  std::string method;
  for (const char* m : {"thermal-full", "thermal-linear", "thermal-bias"}) {
    const auto it = n.calibrations.find(m);
    if (it == n.calibrations.end()) continue;
    const auto& s = accel ? it->second.accel : it->second.gyro;
    if (s && s->thermal) {
      cal = &*s;
      method = m;
      break;
    }
  }
  if (!cal) return;
  const auto soaks = soaks_of(n.comparison, sensor, *cal);
  if (soaks.empty()) return;
  const auto& t = *cal->thermal;
  const std::string name = accel ? "Accelerometer" : "Gyroscope";
  Plot bias{fmt::format("{}: bias against temperature ({})", name, method),
            "temperature (°C)",
            "bias (counts)",
            {},
            "",
            640,
            300};
  Plot scale{fmt::format("{}: scale against temperature ({})", name, method),
             "temperature (°C)",
             "scale change (%)",
             {},
             "",
             640,
             300};
  // What is left, one plot per axis, with the soaks reached by warming and by cooling in
  // distinct colours and markers: a hysteresis is the two on opposite sides of zero.
  std::vector<Plot> left;
  for (int a = 0; a < 3; ++a) {
    const char axis = static_cast<char>('x' + a);
    const auto& ax = t.axes[static_cast<std::size_t>(a)];
    auto point_style = axis_style(a);
    auto band_style = axis_style(a);
    band_style.dashed = true;
    auto bp = PlotSeries::markers_only(fmt::format("{} per soak", axis), point_style), sp = bp;
    for (const auto& s : soaks) {
      bp.points.emplace_back(s.temp_c, s.bias[a]);
      if (std::isfinite(s.scale[a])) sp.points.emplace_back(s.temp_c, 100 * s.scale[a]);
    }
    // The band's lower edge has no name: one legend entry for both edges.
    auto bc = PlotSeries::line_only(fmt::format("{} fitted", axis), point_style),
         bu = PlotSeries::line_only(fmt::format("{} ±1σ", axis), band_style),
         bl = PlotSeries::line_only("", band_style);
    auto sc = bc, su = bu, sl = bl;
    for (int k = 0; k <= 40; ++k) {
      const double temp = t.min_c + (t.max_c - t.min_c) * k / 40.0, d = temp - t.reference_c;
      bc.points.emplace_back(temp, ax.bias.at(d));
      bu.points.emplace_back(temp, ax.bias.at(d) + band(ax.bias, d));
      bl.points.emplace_back(temp, ax.bias.at(d) - band(ax.bias, d));
      sc.points.emplace_back(temp, 100 * ax.scale.at(d));
      su.points.emplace_back(temp, 100 * (ax.scale.at(d) + band(ax.scale, d)));
      sl.points.emplace_back(temp, 100 * (ax.scale.at(d) - band(ax.scale, d)));
    }
    for (auto* s : {&bp, &bc, &bu, &bl}) bias.series.push_back(std::move(*s));
    for (auto* s : {&sp, &sc, &su, &sl}) scale.series.push_back(std::move(*s));
    Plot lp{fmt::format("{} {}: left after compensation", name, axis),
            "temperature (°C)",
            "residual (counts)",
            {},
            "",
            420,
            260};
    for (const char* reached : {"first", "warming", "cooling"}) {
      auto ls = PlotSeries::markers_only(
          std::string(reached) == "first" ? "first soak" : "after " + std::string(reached), soak_style(reached));
      for (const auto& s : soaks)
        if (s.reached == reached)
          for (const auto& p : s.points) ls.points.emplace_back(p.temp_c, p.left[a]);
      if (!ls.points.empty()) lp.series.push_back(std::move(ls));
    }
    left.push_back(std::move(lp));
  }
  bias.note = fmt::format(
      "points: each soak's bias at the model's reference temperature {:.1f} °C; lines: the fitted "
      "polynomial and its 1σ band (the coefficients' uncertainties, correlations left out)",
      t.reference_c);
  left.back().note =
      "per segment; a hysteresis shows as the soaks reached by warming and by cooling on opposite "
      "sides of zero";
  sec.plots.push_back(std::move(bias));
  if (std::any_of(scale.series.begin(), scale.series.end(),
                  [](const PlotSeries& s) { return !s.line && !s.points.empty(); }))
    sec.plots.push_back(std::move(scale));
  for (auto& p : left) sec.plots.push_back(std::move(p));
  Table tab{accel ? "accel_thermal" : "gyro_thermal",
            fmt::format("{} against temperature ({}): each soak", name, method),
            {"soak °C", "reached by", "segments", "bias x", "bias y", "bias z", "scale x %", "scale y %", "scale z %",
             "left x", "left y", "left z"},
            {},
            fmt::format("bias and what is left in counts; fitted from {:.1f} to {:.1f} °C about {:.1f} °C", t.min_c,
                        t.max_c, t.reference_c)};
  for (const auto& s : soaks) {
    std::vector<Cell> row{number(s.temp_c, 2), text(s.reached), text(std::to_string(s.points.size()))};
    for (int a = 0; a < 3; ++a) row.push_back(number(s.bias[a], 3));
    for (int a = 0; a < 3; ++a) row.push_back(std::isfinite(s.scale[a]) ? number(100 * s.scale[a], 4) : text("-"));
    for (int a = 0; a < 3; ++a) row.push_back(number(s.left[a], 3));
    tab.rows.push_back(std::move(row));
  }
  sec.tables.push_back(std::move(tab));
}

}  // namespace

void thermal_part(const NodeReport& n, NodeSection& sec) {
  // Where the held-out segments were, when the recording has temperatures.
  if (n.comparison.observations) {
    double sum = 0;
    int count = 0;
    for (const auto& o : *n.comparison.observations)
      if (o.use == "verify" && o.temp_c) {
        sum += *o.temp_c;
        ++count;
      }
    if (count)
      sec.summary.push_back(fmt::format("held out at {:.1f} °C (the methods are compared there)", sum / count));
  }
  for (const auto& note : n.comparison.notes) sec.summary.push_back(note);
  sensor_part(n, calib::Sensor::accel, sec);
  sensor_part(n, calib::Sensor::gyro, sec);
}

}  // namespace calbench::reports
