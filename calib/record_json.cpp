#include "calib/record_json.hpp"

#include <fmt/format.h>

#include <cmath>
#include <limits>

namespace calbench::calib {
using core::JsonFields;
using nlohmann::json;

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

int axis_of(const JsonFields& f, const json& j, const std::string& path) {
  const std::string a = f.string(j, path);
  if (a != "x" && a != "y" && a != "z") f.fail(path, "must be x, y or z");
  return a[0] - 'x';
}

std::string axis_name(int axis) {
  return std::string(1, static_cast<char>('x' + axis));
}

json accel_segment_json(const AccelScore& a) {
  return {{"segment", a.segment},
          {"tilt_axis", axis_name(a.tilt_axis)},
          {"known", a.known},
          {"reference_tilt_deg", number_json(a.reference_tilt_deg)},
          {"measured_tilt_deg", number_json(a.measured_tilt_deg)},
          {"tilt_error_deg", number_json(a.tilt_error_deg)},
          {"direction_error_deg", number_json(a.direction_error_deg)},
          {"norm_error_g", number_json(a.norm_error_g)}};
}

json gyro_segment_json(const GyroScore& g) {
  json e = {{"segment", g.segment},
            {"reference_dps", vector_json(g.reference_dps)},
            {"measured_dps", vector_json(g.measured_dps)},
            {"rate_error_dps", number_json(g.rate_error_dps)},
            {"vector_error_dps", number_json(g.vector_error_dps)}};
  if (g.axis >= 0) {
    e["axis"] = axis_name(g.axis);
    e["rate_error_pct"] = number_json(g.rate_error_pct);
  }
  if (g.rotation) e["angle_error_deg"] = number_json(g.angle_error_deg);
  return e;
}

AccelScore accel_segment_from(const JsonFields& f, const json& g, const std::string& p) {
  AccelScore a;
  a.segment = f.has(g, "segment") ? f.string(g["segment"], p + "segment") : "";
  a.tilt_axis = f.has(g, "tilt_axis") ? axis_of(f, g["tilt_axis"], p + "tilt_axis") : 0;
  a.known = f.has(g, "known") ? f.boolean(g["known"], p + "known") : true;
  a.reference_tilt_deg = number_or_nan(f, g, "reference_tilt_deg", p);
  a.measured_tilt_deg = number_or_nan(f, g, "measured_tilt_deg", p);
  a.tilt_error_deg = number_or_nan(f, g, "tilt_error_deg", p);
  a.direction_error_deg = number_or_nan(f, g, "direction_error_deg", p);
  a.norm_error_g = number_or_nan(f, g, "norm_error_g", p);
  return a;
}

GyroScore gyro_segment_from(const JsonFields& f, const json& g, const std::string& p) {
  GyroScore r;
  r.segment = f.has(g, "segment") ? f.string(g["segment"], p + "segment") : "";
  r.axis = f.has(g, "axis") ? axis_of(f, g["axis"], p + "axis") : -1;
  r.reference_dps = f.has(g, "reference_dps") ? vector_from(f, g["reference_dps"], p + "reference_dps")
                                              : Eigen::Vector3d::Constant(kNaN);
  r.measured_dps = f.has(g, "measured_dps") ? vector_from(f, g["measured_dps"], p + "measured_dps")
                                            : Eigen::Vector3d::Constant(kNaN);
  r.rate_error_dps = number_or_nan(f, g, "rate_error_dps", p);
  // Written only for a segment turning about an axis (0 when absent); the
  // vector error is absent in files older than it (0).
  r.rate_error_pct = f.has(g, "rate_error_pct") ? number_or_nan(f, g, "rate_error_pct", p) : 0;
  r.vector_error_dps = f.has(g, "vector_error_dps") ? number_or_nan(f, g, "vector_error_dps", p) : 0;
  r.rotation = f.has(g, "angle_error_deg");
  r.angle_error_deg = r.rotation ? number_or_nan(f, g, "angle_error_deg", p) : 0;
  return r;
}

}  // namespace

json number_json(double v) {
  return std::isfinite(v) ? json(v) : json(nullptr);
}

json vector_json(const Eigen::Vector3d& v) {
  return json::array({number_json(v[0]), number_json(v[1]), number_json(v[2])});
}

json datasheet_json(const Datasheet& d) {
  return {{"sensitivity", vector_json(d.sensitivity)}, {"offset", vector_json(d.offset)}};
}

json scores_json(const Scores& s, Sensor sensor) {
  json j;
  j["held_out"] = s.held_out;
  j["segments"] = json::array();
  if (sensor == Sensor::accel) {
    j["tilt_count"] = s.tilt_count;
    j["tilt_rmse_deg"] = number_json(s.tilt_rmse_deg);
    j["tilt_mean_error_deg"] = number_json(s.tilt_mean_deg);
    j["tilt_max_abs_error_deg"] = number_json(s.tilt_max_abs_deg);
    j["norm_count"] = s.norm_count;
    j["norm_rms_g"] = number_json(s.norm_rms_g);
    for (const auto& a : s.accel) j["segments"].push_back(accel_segment_json(a));
  } else {
    j["rate_count"] = s.rate_count;
    j["rate_rmse_dps"] = number_json(s.rate_rmse_dps);
    j["rate_max_abs_error_dps"] = number_json(s.rate_max_abs_dps);
    j["rate_rms_error_pct"] = number_json(s.rate_rms_pct);
    j["rate_vector_rmse_dps"] = number_json(s.rate_vector_rmse_dps);
    j["zero_rate_count"] = s.zero_rate_count;
    j["zero_rate_rms_dps"] = number_json(s.zero_rate_rms_dps);
    for (const auto& g : s.gyro) j["segments"].push_back(gyro_segment_json(g));
  }
  return j;
}

Eigen::Vector3d vector_from(const JsonFields& f, const json& j, const std::string& path, NonFinite null) {
  f.array(j, path);
  if (j.size() != 3) f.fail(path, "must be [x, y, z]");
  Eigen::Vector3d v;
  for (int i = 0; i < 3; ++i) {
    const auto& e = j[static_cast<std::size_t>(i)];
    const std::string p = fmt::format("{}[{}]", path, i);
    v[i] = null == NonFinite::as_nan ? f.number_or_null(e, p) : f.number(e, p);
  }
  return v;
}

double number_or_nan(const JsonFields& f, const json& j, const char* key, const std::string& path) {
  if (!f.has(j, key)) return kNaN;
  return f.number_or_null(j[key], path + key);
}

std::optional<double> optional_number(const JsonFields& f, const json& j, const char* key, const std::string& path) {
  if (!f.has(j, key) || j[key].is_null()) return std::nullopt;
  return f.number(j[key], path + key);
}

std::size_t count_or_zero(const JsonFields& f, const json& j, const char* key, const std::string& path) {
  if (!f.has(j, key)) return 0;
  return static_cast<std::size_t>(f.integer(j[key], path + key, 0, std::numeric_limits<std::int32_t>::max()));
}

Datasheet datasheet_from(const JsonFields& f, const json& j, const std::string& path) {
  Datasheet d;
  d.sensitivity = vector_from(f, f.at(j, "sensitivity", path + "."), path + ".sensitivity");
  d.offset = vector_from(f, f.at(j, "offset", path + "."), path + ".offset");
  return d;
}

Scores scores_from(const JsonFields& f, const json& j, Sensor sensor, const std::string& path) {
  Scores s;
  s.held_out = f.boolean(f.at(j, "held_out", path), path + "held_out");
  if (sensor == Sensor::accel) {
    s.tilt_count = count_or_zero(f, j, "tilt_count", path);
    s.tilt_rmse_deg = number_or_nan(f, j, "tilt_rmse_deg", path);
    s.tilt_mean_deg = number_or_nan(f, j, "tilt_mean_error_deg", path);
    s.tilt_max_abs_deg = number_or_nan(f, j, "tilt_max_abs_error_deg", path);
    s.norm_count = count_or_zero(f, j, "norm_count", path);
    s.norm_rms_g = number_or_nan(f, j, "norm_rms_g", path);
  } else {
    s.rate_count = count_or_zero(f, j, "rate_count", path);
    s.rate_rmse_dps = number_or_nan(f, j, "rate_rmse_dps", path);
    s.rate_max_abs_dps = number_or_nan(f, j, "rate_max_abs_error_dps", path);
    s.rate_rms_pct = number_or_nan(f, j, "rate_rms_error_pct", path);
    s.rate_vector_rmse_dps = number_or_nan(f, j, "rate_vector_rmse_dps", path);
    s.zero_rate_count = count_or_zero(f, j, "zero_rate_count", path);
    s.zero_rate_rms_dps = number_or_nan(f, j, "zero_rate_rms_dps", path);
  }
  if (!f.has(j, "segments")) return s;
  const std::string sp = path + "segments";
  const auto& segs = f.array(j["segments"], sp);
  for (std::size_t i = 0; i < segs.size(); ++i) {
    const std::string p = fmt::format("{}[{}]", sp, i);
    const auto& g = f.object(segs[i], p);
    if (sensor == Sensor::accel)
      s.accel.push_back(accel_segment_from(f, g, p + "."));
    else
      s.gyro.push_back(gyro_segment_from(f, g, p + "."));
  }
  return s;
}

}  // namespace calbench::calib
