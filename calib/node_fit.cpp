#include "calib/node_fit.hpp"

#include <fmt/format.h>

namespace calbench::calib {
namespace {

// `obs` is what a method is scored on; `at_one` what a method without a
// thermal model is fitted on (a recording made at several temperatures: the
// reference soak's segments, as a bench without a chamber would calibrate).
// `accel`: for the gyroscope, the same method's accelerometer outcome (the
// full model's gyroscope uses that fit instead of making it again).
SensorOutcome run(const MethodSpec& m, Sensor sensor, const Observations& obs, const Observations& at_one,
                  const NodeInfo& node, const SensorOutcome* accel = nullptr) {
  SensorOutcome out;
  if (!m.supports(sensor)) {
    out.skipped = fmt::format("{} calibrates only the accelerometer", m.name());
    return out;
  }
  if (sensor == Sensor::gyro && !obs.has_gyro) {
    out.skipped = "the recording has no gyroscope columns";
    return out;
  }
  std::optional<Expected<FitResult>> accel_full;
  if (accel && m.kind == MethodSpec::Kind::full)
    accel_full = accel->fit ? Expected<FitResult>(*accel->fit)
                            : Expected<FitResult>(tl::unexpected(Error{ErrorKind::insufficient, accel->skipped}));
  auto r = fit_method(m, sensor, m.thermal() ? obs : at_one, node, accel_full ? &*accel_full : nullptr);
  if (!r) {
    out.skipped = r.error().message;
    return out;
  }
  const bool held_out = has_segments(obs, SegmentUse::verify, sensor);
  out.scores = score(*r, obs, held_out ? SegmentUse::verify : SegmentUse::fit);
  out.fit = std::move(*r);
  return out;
}

Recommendation recommend(const std::vector<MethodOutcome>& methods, Sensor sensor) {
  const MethodOutcome* best = nullptr;
  double best_err = 0;
  bool held_out = true;
  std::string metric;
  for (const auto& m : methods) {
    const auto& o = sensor == Sensor::accel ? m.accel : m.gyro;
    if (!o.fit) continue;
    double e = 0;
    if (sensor == Sensor::accel) {
      if (o.scores.tilt_count) {
        e = o.scores.tilt_rmse_deg;
        metric = "tilt RMSE";
      } else if (o.scores.norm_count) {
        e = o.scores.norm_rms_g;
        metric = "|a| - 1 g RMS";
      } else
        continue;
    } else {
      // On-axis and cross-axis error together: a per-axis model can match
      // the turned axis and still report rate on the others.
      if (o.scores.rate_count) {
        e = o.scores.rate_vector_rmse_dps;
        metric = "3-axis rate error RMS";
      } else if (o.scores.zero_rate_count) {
        e = o.scores.zero_rate_rms_dps;
        metric = "zero-rate error RMS";
      } else
        continue;
    }
    held_out = o.scores.held_out;
    if (!best || e < best_err) {
      best = &m;
      best_err = e;
    }
  }
  Recommendation r;
  if (!best) {
    r.reason = "no method could be fitted and scored";
    return r;
  }
  r.method = best->method.name();
  const char* unit = sensor == Sensor::accel ? (metric == "tilt RMSE" ? "°" : " g") : " °/s";
  r.reason = held_out ? fmt::format("lowest {} on the held-out segments ({:.4g}{})", metric, best_err, unit)
                      : fmt::format(
                            "lowest {} on the fitted segments ({:.4g}{}); the recording holds nothing out, "
                            "so this favours flexible models — add `use: verify` segments to be sure",
                            metric, best_err, unit);
  return r;
}

}  // namespace

NodeFit fit_node(const Observations& obs, const NodeInfo& node, const std::vector<MethodSpec>& methods) {
  NodeFit nf;
  nf.node = node;
  std::optional<Observations> at_one;
  if (spans_temperatures(obs)) {
    const double reference_c = *reference_temperature(obs);
    at_one = at_one_temperature(obs, reference_c);
    const auto span = *temperature_span(obs);
    std::size_t fitted = 0;
    for (const auto& s : at_one->segments) fitted += s.ref.use == SegmentUse::fit;
    nf.notes.push_back(fmt::format(
        "the recording spans {:.1f}..{:.1f} °C: methods without a thermal model are fitted at {:.1f} °C (the {} "
        "fit segments within {:g} °C of it), as at a bench without a chamber, and scored like the others",
        span.min_c, span.max_c, reference_c, fitted, kSoakBandC));
  }
  for (const auto& m : methods) {
    MethodOutcome o;
    o.method = m;
    o.accel = run(m, Sensor::accel, obs, at_one ? *at_one : obs, node);
    o.gyro = run(m, Sensor::gyro, obs, at_one ? *at_one : obs, node, &o.accel);
    nf.methods.push_back(std::move(o));
  }
  for (const auto& m : nf.methods)
    for (const auto* o : {&m.accel, &m.gyro}) {
      // The datasheet's S and O are not fitted: they are the baseline that is expected to be off.
      if (!o->fit || m.method.kind == MethodSpec::Kind::datasheet) continue;
      const bool accel = o == &m.accel;
      const double bound = accel ? kSaneAccelResidualG : kSaneGyroResidualDps;
      if (o->fit->residuals.rms > bound)
        nf.warnings.push_back(
            fmt::format("{} {}: the fit leaves {:.3g} {} RMS on its own references (a calibration leaves "
                        "below {} {}); check the references and the recording",
                        m.method.name(), accel ? "accelerometer" : "gyroscope", o->fit->residuals.rms,
                        accel ? "g" : "°/s", bound, accel ? "g" : "°/s"));
    }
  nf.accel = recommend(nf.methods, Sensor::accel);
  nf.gyro = recommend(nf.methods, Sensor::gyro);
  return nf;
}

}  // namespace calbench::calib
