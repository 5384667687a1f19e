// datasheet (eq. 6) and linear (eq. 7 / least-squares line) methods.
#include <fmt/format.h>

#include <cmath>

#include "calib/fit_support.hpp"
#include "calib/methods.hpp"

namespace calbench::calib {
using namespace detail;

Expected<FitResult> fit_datasheet(const Observations& obs, Sensor sensor, const NodeInfo& node) {
  const auto& ds = sensor == Sensor::accel ? node.accel_datasheet : node.gyro_datasheet;
  if (!ds)
    return fail(ErrorKind::insufficient,
                fmt::format("datasheet: {} gives no node.datasheet.{} (sensitivity and offset)", obs.references_source,
                            to_string(sensor)));
  if (sensor == Sensor::gyro && !obs.has_gyro)
    return fail(ErrorKind::insufficient, fmt::format("datasheet: {} has no gyroscope columns", obs.recording_source));
  FitResult r;
  r.method = "datasheet";
  r.sensor = sensor;
  r.model = PerAxisLinear{ds->sensitivity, ds->offset};
  r.solver = SolverSummary{"none", true, "datasheet values, nothing fitted", 0, 0, 0};
  return r;
}

Expected<FitResult> fit_linear(const Observations& obs, Sensor sensor) {
  if (sensor == Sensor::gyro && !obs.has_gyro)
    return fail(ErrorKind::insufficient, fmt::format("linear: {} has no gyroscope columns", obs.recording_source));
  PerAxisLinear m;
  FitResult r;
  r.method = "linear";
  r.sensor = sensor;
  for (int a = 0; a < 3; ++a) {
    const auto pts = principal_axis_points(obs, sensor, a);
    double lo = INFINITY, hi = -INFINITY;
    std::vector<std::string> names;
    for (const auto& p : pts) {
      lo = std::min(lo, p.value);
      hi = std::max(hi, p.value);
      names.push_back(fmt::format("{} ({:+.3g})", p.segment, p.value));
    }
    const std::string found = names.empty() ? "none" : fmt::format("{}", fmt::join(names, ", "));
    if (sensor == Sensor::accel && (pts.size() < 2 || hi - lo < 1.0))
      return fail(ErrorKind::insufficient,
                  fmt::format("linear: accelerometer axis {} needs static references with {} along +g and along "
                              "-g (|expected {}| >= 0.9 g); found: {}",
                              kAxis[a], kAxis[a], kAxis[a], found));
    if (sensor == Sensor::gyro && (pts.size() < 2 || hi - lo < 1.0))
      return fail(ErrorKind::insufficient,
                  fmt::format("linear: gyroscope axis {} needs two rates about {} (spins or rotations), or one and "
                              "a static segment; found: {}",
                              kAxis[a], kAxis[a], found));
    const Line l = fit_line(pts);
    const double unit_span = sensor == Sensor::accel ? 1.0 : 100.0;  // 1 g or 100 deg/s
    if (!(std::abs(l.sensitivity) * unit_span > 1e-3 * std::max(1.0, std::abs(l.offset))) ||
        !std::isfinite(l.sensitivity))
      return fail(ErrorKind::degenerate,
                  fmt::format("linear: {} axis {} does not respond: its counts barely change between the "
                              "references ({})",
                              to_string(sensor), kAxis[a], found));
    m.sensitivity[a] = l.sensitivity;
    m.offset[a] = l.offset;
    for (const auto& p : pts) r.references.push_back(p.segment);
  }
  sort_unique(r.references);
  r.model = m;
  r.solver = SolverSummary{"closed form", true, "least-squares line per axis (eq. 7 for two references)", 0, 0, 0};
  return r;
}

}  // namespace calbench::calib
