// Thermal models: a linear or full model at the reference temperature, and
// per axis the bias and scale as polynomials in ΔT (thermal_model.hpp has
// the maths), with each polynomial's order chosen by BIC.
#include <fmt/format.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>

#include "calib/fit_support.hpp"
#include "calib/methods.hpp"
#include "calib/thermal_model.hpp"

namespace calbench::calib {
using namespace detail;

double ThermalPolynomial::at(double delta_c) const {
  double v = 0, p = 1;
  for (const double c : coefficients) {
    p *= delta_c;
    v += c * p;
  }
  return v;
}

Eigen::Vector3d ThermalCorrection::at_reference(const Eigen::Vector3d& raw, double temp_c) const {
  const double d = std::clamp(temp_c, min_c, max_c) - reference_c;
  Eigen::Vector3d v;
  for (int i = 0; i < 3; ++i) {
    const auto& a = axes[static_cast<std::size_t>(i)];
    v[i] = pivot[i] + (raw[i] - pivot[i] - a.bias.at(d)) / (1 + a.scale.at(d));
  }
  return v;
}

std::string ThermalCorrection::problem() const {
  if (!std::isfinite(reference_c) || !std::isfinite(min_c) || !std::isfinite(max_c) || !pivot.allFinite())
    return "its reference temperature, range or pivot is not a finite number";
  if (!(min_c <= reference_c && reference_c <= max_c))
    return fmt::format("its reference temperature {} °C is outside its range {}..{} °C", reference_c, min_c, max_c);
  for (int i = 0; i < 3; ++i) {
    const auto& a = axes[static_cast<std::size_t>(i)];
    for (const auto* p : {&a.bias, &a.scale}) {
      if (p->order() > 3) return fmt::format("axis {}: a polynomial of order {} (at most 3)", kAxis[i], p->order());
      for (const double c : p->coefficients)
        if (!std::isfinite(c)) return fmt::format("axis {}: a coefficient is not a finite number", kAxis[i]);
    }
    // The scale may not pass through zero anywhere in the range (counts would divide by 0).
    for (int k = 0; k <= 100; ++k) {
      const double t = min_c + (max_c - min_c) * k / 100.0;
      if (!(1 + a.scale.at(t - reference_c) > 0.5))
        return fmt::format("axis {}: its scale falls to {:.3g} at {:.1f} °C", kAxis[i], 1 + a.scale.at(t - reference_c),
                           t);
    }
  }
  return "";
}

std::optional<TemperatureSpan> temperature_span(const Observations& obs, SegmentUse use) {
  std::optional<TemperatureSpan> span;
  for (const auto& s : obs.segments) {
    if (s.ref.use != use || !s.temp_mean) continue;
    if (!span) span = TemperatureSpan{*s.temp_mean, *s.temp_mean};
    span->min_c = std::min(span->min_c, *s.temp_mean);
    span->max_c = std::max(span->max_c, *s.temp_mean);
  }
  return span;
}

bool spans_temperatures(const Observations& obs) {
  const auto span = temperature_span(obs);
  return obs.has_temp && span && span->width() >= kMinThermalSpanC;
}

std::optional<double> reference_temperature(const Observations& obs) {
  std::optional<double> nearest;
  for (const auto& s : obs.segments)
    if (is_fit(s) && s.temp_mean &&
        (!nearest || std::abs(*s.temp_mean - kPreferredReferenceC) < std::abs(*nearest - kPreferredReferenceC)))
      nearest = *s.temp_mean;
  if (!nearest) return std::nullopt;
  double sum = 0;
  int n = 0;
  for (const auto& s : obs.segments)
    if (is_fit(s) && s.temp_mean && std::abs(*s.temp_mean - *nearest) <= kSoakBandC) {
      sum += *s.temp_mean;
      ++n;
    }
  return sum / n;
}

Observations at_one_temperature(const Observations& obs, double reference_c) {
  Observations out = obs;
  out.segments.clear();
  for (const auto& s : obs.segments)
    if (!is_fit(s) || (s.temp_mean && std::abs(*s.temp_mean - reference_c) <= kSoakBandC)) out.segments.push_back(s);
  return out;
}

Observations corrected(const Observations& obs, Sensor sensor, const ThermalCorrection& c) {
  Observations out = obs;
  for (auto& s : out.segments) {
    auto& counts = sensor == Sensor::accel ? s.acc : s.gyr;
    if (s.temp.size() != counts.size()) continue;  // no temperature: nothing to correct with
    for (std::size_t k = 0; k < counts.size(); ++k) counts[k] = c.at_reference(counts[k], s.temp[k]);
    s.summarise();
  }
  return out;
}

// The per-axis non-linearity w = u + q u² + c u³ is inverted by Newton's method from u = w.
std::optional<Eigen::Vector3d> counts_for(const SensorModel& model, const Eigen::Vector3d& physical) {
  if (const auto* l = std::get_if<PerAxisLinear>(&model))
    return Eigen::Vector3d(l->offset + l->sensitivity.cwiseProduct(physical));
  const auto* m = std::get_if<MatrixModel>(&model);
  if (!m) return std::nullopt;
  const Eigen::Vector3d w = m->matrix.fullPivLu().solve(physical);
  Eigen::Vector3d v;
  for (int i = 0; i < 3; ++i) {
    double u = w[i];
    for (int it = 0; it < 20; ++it) {
      const double f = u + m->quadratic[i] * u * u + m->cubic[i] * u * u * u - w[i];
      const double df = 1 + 2 * m->quadratic[i] * u + 3 * m->cubic[i] * u * u;
      if (df == 0) break;
      u -= f / df;
    }
    v[i] = m->bias[i] + m->normaliser[i] * u;
  }
  return v;
}

namespace {

Eigen::Vector3d model_offset(const SensorModel& model) {
  if (const auto* l = std::get_if<PerAxisLinear>(&model)) return l->offset;
  if (const auto* m = std::get_if<MatrixModel>(&model)) return m->bias;
  return Eigen::Vector3d::Zero();
}

// One segment's mean counts, temperature and the counts the model gives its reference.
struct ThermalPoint {
  double delta_c;
  Eigen::Vector3d counts, predicted;
};

std::vector<ThermalPoint> thermal_points(const Observations& obs, Sensor sensor, const SensorModel& model,
                                         double reference_c) {
  std::vector<ThermalPoint> pts;
  for (const auto& s : obs.segments) {
    if (!is_fit(s) || !s.temp_mean) continue;
    Eigen::Vector3d physical;
    if (sensor == Sensor::accel) {
      if (s.ref.kind != ReferenceKind::static_known) continue;
      physical = s.ref.value;
    } else {
      // A rotation's rate is not constant through it: spins and rests only.
      if (s.ref.kind != ReferenceKind::rate && !s.ref.is_static()) continue;
      physical = s.ref.kind == ReferenceKind::rate ? s.ref.value : Eigen::Vector3d::Zero();
    }
    const auto y = counts_for(model, physical);
    if (!y) continue;
    pts.push_back({*s.temp_mean - reference_c, sensor == Sensor::accel ? s.acc_mean : s.gyr_mean, *y});
  }
  return pts;
}

struct AxisFit {
  ThermalAxis axis;
  double bic = std::numeric_limits<double>::infinity();
  double rms = 0;
};

// counts − predicted = c₀ + Σ β_k ΔT^k + z (s₀ + Σ σ_k ΔT^k), z = predicted − pivot:
// least squares with columns scaled to one (ΔT in tens of °C, z by its RMS).
std::optional<AxisFit> fit_axis(const std::vector<ThermalPoint>& pts, int axis, double pivot, int p, int q) {
  const int k = 2 + p + q;
  const int n = static_cast<int>(pts.size());
  if (n <= k) return std::nullopt;
  double z_rms = 0;
  for (const auto& pt : pts) z_rms += std::pow(pt.predicted[axis] - pivot, 2);
  z_rms = std::max(std::sqrt(z_rms / n), 1.0);
  Eigen::MatrixXd x(n, k);
  Eigen::VectorXd r(n);
  for (int i = 0; i < n; ++i) {
    const double d = pts[static_cast<std::size_t>(i)].delta_c / 10,
                 z = (pts[static_cast<std::size_t>(i)].predicted[axis] - pivot) / z_rms;
    int c = 0;
    x(i, c++) = 1;
    for (int j = 1; j <= p; ++j) x(i, c++) = std::pow(d, j);
    x(i, c++) = z;
    for (int j = 1; j <= q; ++j) x(i, c++) = z * std::pow(d, j);
    r[i] = pts[static_cast<std::size_t>(i)].counts[axis] - pts[static_cast<std::size_t>(i)].predicted[axis];
  }
  const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(x);
  if (qr.rank() < k) return std::nullopt;
  const Eigen::VectorXd beta = qr.solve(r);
  const double rss = std::max((x * beta - r).squaredNorm(), 1e-300);
  const Eigen::MatrixXd cov = (x.transpose() * x).inverse() * (rss / (n - k));
  AxisFit f;
  f.bic = n * std::log(rss / n) + k * std::log(static_cast<double>(n));
  f.rms = std::sqrt(rss / n);
  int c = 1;
  for (int j = 1; j <= p; ++j, ++c) {
    const double unit = std::pow(10.0, j);
    f.axis.bias.coefficients.push_back(beta[c] / unit);
    f.axis.bias.uncertainty.push_back(std::sqrt(cov(c, c)) / unit);
  }
  ++c;  // s₀
  for (int j = 1; j <= q; ++j, ++c) {
    const double unit = std::pow(10.0, j) * z_rms;
    f.axis.scale.coefficients.push_back(beta[c] / unit);
    f.axis.scale.uncertainty.push_back(std::sqrt(cov(c, c)) / unit);
  }
  return f;
}

const char* kOrdinal[] = {"constant", "linear", "quadratic", "cubic"};

}  // namespace

Expected<FitResult> fit_thermal(const Observations& obs, Sensor sensor, ThermalTerms terms, const std::string& name,
                                const std::function<Expected<FitResult>(const Observations&)>& fit_base) {
  if (!obs.has_temp)
    return fail(ErrorKind::insufficient,
                fmt::format("{}: {} has no temperature column (temp_c); a thermal model needs each sample's "
                            "temperature",
                            name, obs.recording_source));
  const auto span = temperature_span(obs);
  if (!span || span->width() < kMinThermalSpanC)
    return fail(ErrorKind::insufficient,
                fmt::format("{}: the fitted segments' temperatures span {:.1f} °C ({:.1f}..{:.1f} °C); a thermal "
                            "model needs at least {:g} °C, or its coefficients are noise",
                            name, span ? span->width() : 0.0, span ? span->min_c : 0.0, span ? span->max_c : 0.0,
                            kMinThermalSpanC));
  const double reference_c = *reference_temperature(obs);
  auto base = fit_base(at_one_temperature(obs, reference_c));
  if (!base)
    return fail(base.error().kind,
                fmt::format("{}: at the reference temperature {:.1f} °C: {}", name, reference_c, base.error().message));
  ThermalCorrection correction;
  correction.reference_c = reference_c;
  correction.min_c = span->min_c;
  correction.max_c = span->max_c;
  correction.pivot = model_offset(base->model);
  std::array<int, 3> bias_order{}, scale_order{};
  std::array<double, 3> axis_rms{};
  // Alternate: the polynomials given the model, then the model given the
  // corrected counts of every temperature (bias only: of the reference
  // temperature). Three rounds settle both (the model's terms and the
  // per-axis bias and scale barely interact).
  for (int round = 0; round < 3; ++round) {
    const auto pts = thermal_points(obs, sensor, base->model, reference_c);
    for (int a = 0; a < 3; ++a) {
      std::optional<AxisFit> best;
      for (int p = 0; p <= 3; ++p)
        for (int q = 0; q <= 3; ++q) {
          if (terms == ThermalTerms::bias_only && (p != 3 || q != 0)) continue;
          auto f = fit_axis(pts, a, correction.pivot[a], p, q);
          if (f && (!best || f->bic < best->bic)) {
            best = f;
            bias_order[static_cast<std::size_t>(a)] = p;
            scale_order[static_cast<std::size_t>(a)] = q;
          }
        }
      if (!best)
        return fail(ErrorKind::insufficient,
                    fmt::format("{}: {} axis {}: {} segments with known references and temperatures are too few "
                                "to fit its bias{} against temperature",
                                name, to_string(sensor), kAxis[a], pts.size(),
                                terms == ThermalTerms::bias_only ? " (a cubic)" : " and scale"));
      correction.axes[static_cast<std::size_t>(a)] = best->axis;
      axis_rms[static_cast<std::size_t>(a)] = best->rms;
    }
    // Bias only (ArduPilot, PX4): the scale stays what the reference temperature gives.
    const Observations at_reference = corrected(obs, sensor, correction);
    auto refit =
        fit_base(terms == ThermalTerms::bias_only ? at_one_temperature(at_reference, reference_c) : at_reference);
    if (!refit)
      return fail(refit.error().kind,
                  fmt::format("{}: with the temperature corrected: {}", name, refit.error().message));
    base = std::move(refit);
  }
  FitResult r = std::move(*base);
  r.method = name;
  if (auto bad = correction.problem(); !bad.empty())
    return fail(ErrorKind::degenerate, fmt::format("{}: the fitted temperature correction is unusable: {}", name, bad));
  for (int a = 0; a < 3; ++a) {
    const auto& ax = correction.axes[static_cast<std::size_t>(a)];
    for (std::size_t k = 0; k < ax.bias.uncertainty.size(); ++k)
      r.uncertainty[fmt::format("thermal.bias_{}.c{}", kAxis[a], k + 1)] = ax.bias.uncertainty[k];
    for (std::size_t k = 0; k < ax.scale.uncertainty.size(); ++k)
      r.uncertainty[fmt::format("thermal.scale_{}.c{}", kAxis[a], k + 1)] = ax.scale.uncertainty[k];
    r.statistics[fmt::format("thermal_bias_order_{}", kAxis[a])] = bias_order[static_cast<std::size_t>(a)];
    r.statistics[fmt::format("thermal_scale_order_{}", kAxis[a])] = scale_order[static_cast<std::size_t>(a)];
    r.statistics[fmt::format("thermal_residual_rms_counts_{}", kAxis[a])] = axis_rms[static_cast<std::size_t>(a)];
  }
  r.statistics["thermal_reference_c"] = reference_c;
  r.notes.push_back(fmt::format(
      "temperature compensated from {:.1f} to {:.1f} °C about {:.1f} °C: bias {} / {} / {}, scale {} / {} / {} (x / y "
      "/ z{})",
      span->min_c, span->max_c, reference_c, kOrdinal[bias_order[0]], kOrdinal[bias_order[1]], kOrdinal[bias_order[2]],
      kOrdinal[scale_order[0]], kOrdinal[scale_order[1]], kOrdinal[scale_order[2]],
      terms == ThermalTerms::bias_only ? "; bias only, as ArduPilot and PX4: the scale is the reference temperature's"
                                       : "; orders by BIC"));
  r.thermal = correction;
  return r;
}

}  // namespace calbench::calib
