// A recording's still stretch and each axis's Allan deviation (noise_analysis.hpp).
#include "calib/noise_analysis.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "calib/calibration_file.hpp"
#include "core/json_fields.hpp"
#include "core/median.hpp"
#include "core/units.hpp"

namespace calbench::calib {

namespace {

constexpr double kStillFactor = 4;  // a still block's variance, at most this × the median block's

}  // namespace

std::string NoiseOptions::validate() const {
  if (auto bad = allan.validate(); !bad.empty()) return bad;
  if (!(min_still_s >= 1)) return fmt::format("the shortest still stretch must be 1 s or more, not {}", min_still_s);
  return "";
}

NoiseSamples noise_samples(Recording&& rec) {
  NoiseSamples s;
  s.source = rec.source;
  s.has_gyro = rec.has_gyro;
  s.has_temp = rec.has_temp;
  s.size = rec.rows.size();
  if (s.size) s.t_first = rec.rows.front().t, s.t_last = rec.rows.back().t;
  // The step: the median of (at most a million of) the steps of t; a row off it by half a step breaks the run.
  if (s.size > 1) {
    std::vector<double> dt;
    const std::size_t stride = std::max<std::size_t>(1, (s.size - 1) / 1000000);
    for (std::size_t k = 1; k < s.size; k += stride) dt.push_back(rec.rows[k].t - rec.rows[k - 1].t);
    const double step = core::median(dt);
    if (step > 0) {
      s.rate_hz = 1 / step;
      for (std::size_t k = 1; k < s.size; ++k) {
        const double d = rec.rows[k].t - rec.rows[k - 1].t;
        if (!(d > 0.5 * step && d < 1.5 * step)) s.breaks.push_back(k);
      }
    }
  }
  for (int c = 0; c < (s.has_gyro ? 6 : 3); ++c) s.channels[static_cast<std::size_t>(c)].resize(s.size);
  if (s.has_temp) s.temp_c.resize(s.size);
  for (std::size_t k = 0; k < s.size; ++k) {
    const auto& r = rec.rows[k];
    for (int a = 0; a < 3; ++a) s.channels[static_cast<std::size_t>(a)][k] = static_cast<float>(r.acc[a]);
    if (s.has_gyro)
      for (int a = 0; a < 3; ++a) s.channels[static_cast<std::size_t>(3 + a)][k] = static_cast<float>(r.gyr[a]);
    if (s.has_temp) s.temp_c[k] = static_cast<float>(r.temp_c);
  }
  rec.rows.clear();
  rec.rows.shrink_to_fit();
  return s;
}

Expected<NoiseAnalysis> analyse_noise(const NoiseSamples& rec, const NoiseUnits& units, const NoiseOptions& o) {
  if (auto bad = o.validate(); !bad.empty()) return fail(ErrorKind::invalid_input, bad);
  NoiseAnalysis out;
  out.source = rec.source;
  out.units_from = units.from;
  const std::size_t n = rec.size;
  if (n < 2) return fail(ErrorKind::insufficient, fmt::format("{}: fewer than 2 samples", rec.source));
  if (!(rec.rate_hz > 0))
    return fail(ErrorKind::invalid_input,
                fmt::format("{}: its time does not advance (t {} to {})", rec.source, rec.t_first, rec.t_last));
  out.rate_hz = rec.rate_hz;
  out.seconds = static_cast<double>(n - 1) / out.rate_hz;
  if (out.seconds < o.min_still_s)
    return fail(ErrorKind::insufficient,
                fmt::format("{} is too short for a noise analysis: {:.2f} s, and the Allan deviation needs a still "
                            "stretch of {:g} s or more (τ up to a tenth of it); record longer",
                            rec.source, out.seconds, o.min_still_s));
  // Blocks of 1 s within each unbroken run; each channel's variance in each block.
  const auto block = std::max<std::size_t>(2, static_cast<std::size_t>(std::llround(out.rate_hz)));
  std::vector<std::size_t> block_start;  // first row of each block
  std::vector<bool> run_start;           // the block opens a run (a break, or the recording's start, before it)
  {
    std::size_t from = 0;
    std::vector<std::size_t> ends = rec.breaks;
    ends.push_back(n);
    for (const std::size_t to : ends) {
      for (std::size_t b = from; b + block <= to; b += block) {
        block_start.push_back(b);
        run_start.push_back(b == from);
      }
      from = to;
    }
  }
  const std::size_t blocks = block_start.size();
  const int channels = rec.has_gyro ? 6 : 3;
  std::vector<bool> still(blocks, true);
  for (int c = 0; c < channels; ++c) {
    const auto& v = rec.channels[static_cast<std::size_t>(c)];
    std::vector<double> var(blocks);
    for (std::size_t b = 0; b < blocks; ++b) {
      const std::size_t k0 = block_start[b];
      const double ref = v[k0];  // relative to the block's first sample: no cancellation
      double sum = 0, ss = 0;
      for (std::size_t k = k0; k < k0 + block; ++k) {
        const double d = v[k] - ref;
        sum += d, ss += d * d;
      }
      const double bn = static_cast<double>(block);
      var[b] = (ss - sum * sum / bn) / (bn - 1);
    }
    // A quantised axis that never moves has zero variance: allow it a count's worth.
    const double limit = kStillFactor * std::max(core::median(var), 1.0 / 12);
    for (std::size_t b = 0; b < blocks; ++b)
      if (var[b] > limit) still[b] = false;
  }
  std::size_t best_first = 0, best_len = 0, run_first = 0, run_len = 0;
  for (std::size_t b = 0; b < blocks; ++b) {
    if (run_start[b]) run_len = 0;
    if (still[b]) {
      if (run_len == 0) run_first = b;
      if (++run_len > best_len) best_len = run_len, best_first = run_first;
    } else {
      run_len = 0;
    }
  }
  out.whole = best_len == blocks && rec.breaks.empty();
  out.first_row = best_len ? block_start[best_first] : 0;
  out.last_row = out.whole ? n - 1 : (best_len ? block_start[best_first + best_len - 1] + block - 1 : 0);
  out.still_seconds = static_cast<double>(out.last_row - out.first_row) / out.rate_hz;
  if (best_len == 0 || out.still_seconds < o.min_still_s)
    return fail(ErrorKind::insufficient,
                fmt::format("{} is not still: its longest still stretch is {:.2f} s of {:.2f} s (a stretch of {:g} s "
                            "or more at rest is needed; a move, knock or turn breaks it)",
                            rec.source, best_len == 0 ? 0.0 : out.still_seconds, out.seconds, o.min_still_s));
  if (rec.has_temp) {
    double lo = rec.temp_c[out.first_row], hi = lo, sum = 0;
    for (std::size_t k = out.first_row; k <= out.last_row; ++k) {
      lo = std::min<double>(lo, rec.temp_c[k]), hi = std::max<double>(hi, rec.temp_c[k]), sum += rec.temp_c[k];
    }
    out.temp_mean_c = sum / static_cast<double>(out.last_row - out.first_row + 1);
    out.temp_span_c = hi - lo;
  }
  // Each axis in its unit (value ≈ J·counts), one axis at a time into one array of prefix sums, reused:
  // 8 bytes a sample beside the samples' own, and no value array.
  const std::size_t m = out.last_row - out.first_row + 1;
  std::vector<double> P;
  for (const auto sensor : {Sensor::accel, Sensor::gyro}) {
    if (sensor == Sensor::gyro && !rec.has_gyro) continue;
    const auto& J = sensor == Sensor::accel ? units.accel : units.gyro;
    const std::size_t base = sensor == Sensor::accel ? 0 : 3;
    const float* c0 = rec.channels[base].data() + out.first_row;
    const float* c1 = rec.channels[base + 1].data() + out.first_row;
    const float* c2 = rec.channels[base + 2].data() + out.first_row;
    for (int a = 0; a < 3; ++a) {
      const double j0 = J ? (*J)(a, 0) : a == 0, j1 = J ? (*J)(a, 1) : a == 1, j2 = J ? (*J)(a, 2) : a == 2;
      // Counts (no J) keep an integer reference, so that their sums stay exact.
      fill_prefix_sums(
          P, m, [&](std::size_t k) { return j0 * c0[k] + j1 * c1[k] + j2 * c2[k]; }, !J);
      AxisNoise ax;
      ax.sensor = sensor;
      ax.axis = a;
      ax.unit = J ? (sensor == Sensor::accel ? "g" : "deg/s") : "counts";
      ax.curve = allan_deviation_of_sums(P, out.rate_hz, o.allan);
      ax.terms = noise_terms(ax.curve);
      out.axes.push_back(std::move(ax));
    }
  }
  return out;
}

NoiseUnits units_from_calibration(const CalibrationFile& file, const NoiseSamples& samples, const std::string& from) {
  NoiseUnits u;
  u.from = from;
  double temp = 25;
  if (samples.has_temp && samples.size) {
    double sum = 0;
    for (const float t : samples.temp_c) sum += t;
    temp = sum / static_cast<double>(samples.size);
  }
  for (const auto sensor : {Sensor::accel, Sensor::gyro}) {
    const auto& sec = sensor == Sensor::accel ? file.accel : file.gyro;
    if (!sec || (sensor == Sensor::gyro && !samples.has_gyro) || samples.size == 0) continue;
    const std::size_t base = sensor == Sensor::accel ? 0 : 3;
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (int a = 0; a < 3; ++a) {
      double sum = 0;
      for (const float v : samples.channels[base + static_cast<std::size_t>(a)]) sum += v;
      mean[a] = sum / static_cast<double>(samples.size);
    }
    Eigen::Matrix3d J;
    for (int j = 0; j < 3; ++j) {
      Eigen::Vector3d lo = mean, hi = mean;
      lo[j] -= 1, hi[j] += 1;  // ±1 count: the models are smooth on that scale
      J.col(j) = (apply_section(*sec, hi, temp) - apply_section(*sec, lo, temp)) / 2;
    }
    (sensor == Sensor::accel ? u.accel : u.gyro) = J;
  }
  return u;
}

NoiseUnits units_from_datasheet(const NodeInfo& node, const std::string& from) {
  NoiseUnits u;
  u.from = from;
  if (node.accel_datasheet) u.accel = Eigen::Matrix3d(node.accel_datasheet->sensitivity.cwiseInverse().asDiagonal());
  if (node.gyro_datasheet) u.gyro = Eigen::Matrix3d(node.gyro_datasheet->sensitivity.cwiseInverse().asDiagonal());
  return u;
}

NoiseFigures noise_figures(Sensor sensor, const std::string& unit, double N, double B, double K, double g) {
  NoiseFigures f;
  if (unit == "counts") {
    f.white_ieee = {N, "counts*sqrt(s)"};
    f.instability_ieee = {B, "counts"};
    f.random_walk_ieee = {K, "counts/sqrt(s)"};
    return f;
  }
  if (sensor == Sensor::gyro) {  // N °/s·√s, B °/s, K °/s/√s
    f.white_ieee = {N * 60, "deg/sqrt(h)"};
    f.instability_ieee = {B * 3600, "deg/h"};
    f.random_walk_ieee = {K * 3600 * 60, "deg/h/sqrt(h)"};
    f.white_kalibr = TermInUnits{N * core::kRad, "rad/s/sqrt(Hz)"};
    f.random_walk_kalibr = TermInUnits{K * core::kRad, "rad/s^2/sqrt(Hz)"};
  } else {  // N g·√s, B g, K g/√s
    f.white_ieee = {N * g * 60, "m/s/sqrt(h)"};
    f.instability_ieee = {B * 1000, "mg"};
    f.random_walk_ieee = {K * g * 3600 * 60, "m/s/h^1.5"};
    f.white_kalibr = TermInUnits{N * g, "m/s^2/sqrt(Hz)"};
    f.random_walk_kalibr = TermInUnits{K * g, "m/s^3/sqrt(Hz)"};
  }
  return f;
}

namespace {

const char* noise_axis_name(int a) {
  return a == 0 ? "x" : a == 1 ? "y" : "z";
}

nlohmann::json term_json(const TermInUnits& t) {
  return {{"value", t.value}, {"unit", t.unit}};
}

}  // namespace

nlohmann::json to_json(const NoiseAnalysis& a, double gravity) {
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
    nlohmann::json x = {{"sensor", to_string(ax.sensor)},
                        {"axis", noise_axis_name(ax.axis)},
                        {"unit", ax.unit},
                        {"tau_s", {{"min", ax.terms.tau_min_s}, {"max", ax.terms.tau_max_s}}},
                        {"curve", nlohmann::json::array()}};
    for (const auto& p : ax.curve)
      x["curve"].push_back(
          {{"tau_s", p.tau_s}, {"adev", p.adev}, {"low", p.low}, {"high", p.high}, {"clusters", p.clusters}});
    nlohmann::json read = nlohmann::json::object();
    auto put = [&](const char* key, const std::optional<ReadTerm>& t) {
      if (t) read[key] = {{"value", t->value}, {"tau_s", t->tau_s}};
    };
    put("N", ax.terms.white);
    put("B", ax.terms.instability);
    put("K", ax.terms.random_walk);
    x["read"] = read;
    x["fit"] = {{"Q", ax.terms.Q}, {"N", ax.terms.N}, {"B", ax.terms.B},
                {"K", ax.terms.K}, {"R", ax.terms.R}, {"rms_relative", ax.terms.fit_rms_relative}};
    const auto f = noise_figures(ax.sensor, ax.unit, ax.terms.N, ax.terms.B, ax.terms.K, gravity);
    x["ieee"] = {{"white_noise", term_json(f.white_ieee)},
                 {"bias_instability", term_json(f.instability_ieee)},
                 {"random_walk", term_json(f.random_walk_ieee)}};
    if (f.white_kalibr) {
      x["kalibr"] = {{"noise_density", term_json(*f.white_kalibr)}, {"random_walk", term_json(*f.random_walk_kalibr)}};
      // Kalibr takes one figure per sensor: the largest axis's (its filter then trusts no axis more than it should).
      const std::string s = ax.sensor == Sensor::accel ? "accelerometer" : "gyroscope";
      for (const auto& [key, v] : {std::pair{s + "_noise_density", f.white_kalibr->value},
                                   std::pair{s + "_random_walk", f.random_walk_kalibr->value}})
        kalibr[key] = std::max(kalibr.value(key, 0.0), v);
    }
    if (ax.datasheet_white) {
      const auto d = noise_figures(ax.sensor, ax.unit, *ax.datasheet_white, 0, 0, gravity);
      x["datasheet"] = {{"noise_density", *ax.datasheet_white}, {"white_noise", term_json(d.white_ieee)}};
    }
    j["axes"].push_back(x);
  }
  if (!kalibr.empty()) j["kalibr"] = kalibr;
  return j;
}

Expected<NoiseRecord> noise_record(const NoiseAnalysis& analysis, const std::string& recording) {
  NoiseRecord rec;
  rec.recording = recording;
  rec.seconds = analysis.still_seconds;
  rec.rate_hz = analysis.rate_hz;
  for (const auto& ax : analysis.axes) {
    if (ax.unit == "counts")
      return fail(ErrorKind::invalid_input,
                  fmt::format("a noise section needs the noise in g and deg/s, and the {} has no units (no {} section "
                              "or datasheet gave them)",
                              ax.sensor == Sensor::accel ? "accelerometer" : "gyroscope", to_string(ax.sensor)));
    auto& sn = ax.sensor == Sensor::accel ? rec.accel : rec.gyro;
    if (!sn) {
      sn.emplace();
      sn->unit = ax.unit;
    }
    sn->white[ax.axis] = ax.terms.N;
    sn->instability[ax.axis] = ax.terms.B;
    sn->random_walk[ax.axis] = ax.terms.K;
  }
  return rec;
}

Expected<NoiseAnalysis> noise_analysis_from_json(const nlohmann::json& j, const std::string& source) {
  return core::read_json_fields(source, ErrorKind::integrity, [&](const core::JsonFields& f) {
    NoiseAnalysis a;
    f.object(j, "");
    a.source = f.string(f.at(j, "source", ""), "source");
    a.rate_hz = f.number(f.at(j, "rate_hz", ""), "rate_hz");
    a.seconds = f.number(f.at(j, "seconds", ""), "seconds");
    const auto& still = f.object(f.at(j, "still", ""), "still");
    a.still_seconds = f.number(f.at(still, "seconds", "still."), "still.seconds");
    a.whole = f.boolean(f.at(still, "whole", "still."), "still.whole");
    a.units_from = f.string(f.at(j, "units_from", ""), "units_from");
    if (f.has(j, "temperature_c")) {
      const auto& t = f.object(j["temperature_c"], "temperature_c");
      a.temp_mean_c = f.number(f.at(t, "mean", "temperature_c."), "temperature_c.mean");
      a.temp_span_c = f.number(f.at(t, "span", "temperature_c."), "temperature_c.span");
    }
    const auto& axes = f.array(f.at(j, "axes", ""), "axes");
    for (std::size_t i = 0; i < axes.size(); ++i) {
      const std::string p = fmt::format("axes[{}]", i);
      const auto& e = f.object(axes[i], p);
      AxisNoise ax;
      const auto sensor = f.string(f.at(e, "sensor", p + "."), p + ".sensor");
      if (sensor != "accel" && sensor != "gyro") f.fail(p + ".sensor", "must be accel or gyro");
      ax.sensor = sensor == "accel" ? Sensor::accel : Sensor::gyro;
      const auto axis = f.string(f.at(e, "axis", p + "."), p + ".axis");
      if (axis != "x" && axis != "y" && axis != "z") f.fail(p + ".axis", "must be x, y or z");
      ax.axis = axis[0] - 'x';
      ax.unit = f.string(f.at(e, "unit", p + "."), p + ".unit");
      const auto& curve = f.array(f.at(e, "curve", p + "."), p + ".curve");
      for (std::size_t k = 0; k < curve.size(); ++k) {
        const std::string c = fmt::format("{}.curve[{}]", p, k);
        const auto& pt = f.object(curve[k], c);
        AllanPoint ap;
        ap.tau_s = f.number(f.at(pt, "tau_s", c + "."), c + ".tau_s");
        ap.adev = f.number(f.at(pt, "adev", c + "."), c + ".adev");
        ap.low = f.number(f.at(pt, "low", c + "."), c + ".low");
        ap.high = f.number(f.at(pt, "high", c + "."), c + ".high");
        ap.clusters = static_cast<std::size_t>(f.integer(f.at(pt, "clusters", c + "."), c + ".clusters", 0, 1LL << 40));
        ax.curve.push_back(ap);
      }
      const auto& fit = f.object(f.at(e, "fit", p + "."), p + ".fit");
      for (auto [key, v] : {std::pair{"Q", &ax.terms.Q}, std::pair{"N", &ax.terms.N}, std::pair{"B", &ax.terms.B},
                            std::pair{"K", &ax.terms.K}, std::pair{"R", &ax.terms.R}})
        *v = f.number(f.at(fit, key, p + ".fit."), p + ".fit." + key);
      if (f.has(fit, "rms_relative"))
        ax.terms.fit_rms_relative = f.number(fit["rms_relative"], p + ".fit.rms_relative");
      const auto& tau = f.object(f.at(e, "tau_s", p + "."), p + ".tau_s");
      ax.terms.tau_min_s = f.number(f.at(tau, "min", p + ".tau_s."), p + ".tau_s.min");
      ax.terms.tau_max_s = f.number(f.at(tau, "max", p + ".tau_s."), p + ".tau_s.max");
      if (f.has(e, "read")) {
        const auto& read = f.object(e["read"], p + ".read");
        for (auto [key, t] : {std::pair{"N", &ax.terms.white}, std::pair{"B", &ax.terms.instability},
                              std::pair{"K", &ax.terms.random_walk}})
          if (f.has(read, key)) {
            const std::string r = p + ".read." + key;
            const auto& o = f.object(read[key], r);
            *t = ReadTerm{f.number(f.at(o, "value", r + "."), r + ".value"),
                          f.number(f.at(o, "tau_s", r + "."), r + ".tau_s")};
          }
      }
      if (f.has(e, "datasheet")) {
        const auto& d = f.object(e["datasheet"], p + ".datasheet");
        ax.datasheet_white = f.number(f.at(d, "noise_density", p + ".datasheet."), p + ".datasheet.noise_density");
      }
      a.axes.push_back(std::move(ax));
    }
    return a;
  });
}

}  // namespace calbench::calib
