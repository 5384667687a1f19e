#include "calib/calibration_file.hpp"

#include <fmt/format.h>

#include <cmath>

#include "core/file_name.hpp"
#include "core/json_fields.hpp"
#include "core/sha256.hpp"
#include "core/text.hpp"
#include "core/version.hpp"

namespace calbench::calib {
using nlohmann::json;
namespace {

std::string detail_axis(std::size_t a) {
  return std::string(1, static_cast<char>('x' + a));
}

json num(double v) {
  return number_json(v);
}
json vec(const Eigen::Vector3d& v) {
  return vector_json(v);
}

json model_json(const SensorModel& model) {
  json j;
  j["kind"] = model_kind(model);
  if (const auto* m = std::get_if<PerAxisLinear>(&model)) {
    j["equation"] = "value_i = (counts_i - offset_i) / sensitivity_i";
    j["sensitivity"] = vec(m->sensitivity);
    j["offset"] = vec(m->offset);
  } else if (const auto* p = std::get_if<Piecewise>(&model)) {
    j["equation"] = "value_i = linear interpolation of counts_i between knots; end segments extended";
    j["axes"] = json::array();
    for (const auto& a : p->axes) j["axes"].push_back({{"counts", a.counts}, {"values", a.values}});
  } else {
    const auto& x = std::get<MatrixModel>(model);
    j["equation"] =
        "u_i = (counts_i - bias_i) / normaliser_i; w_i = u_i + quadratic_i*u_i^2 + cubic_i*u_i^3; "
        "value = matrix * w";
    j["matrix"] = json::array();
    for (int r = 0; r < 3; ++r) j["matrix"].push_back(vec(x.matrix.row(r).transpose()));
    j["bias"] = vec(x.bias);
    j["normaliser"] = vec(x.normaliser);
    j["quadratic"] = vec(x.quadratic);
    j["cubic"] = vec(x.cubic);
  }
  return j;
}

json polynomials_json(const ThermalCorrection& t, bool scale, bool uncertainty) {
  json j = json::object();
  for (std::size_t a = 0; a < 3; ++a) {
    const auto& p = scale ? t.axes[a].scale : t.axes[a].bias;
    json v = json::array();
    for (const double c : uncertainty ? p.uncertainty : p.coefficients) v.push_back(num(c));
    j[detail_axis(a)] = v;
  }
  return j;
}

json thermal_json(const ThermalCorrection& t) {
  return {{"equation",
           "counts_ref_i = pivot_i + (counts_i - pivot_i - bias_i(dT)) / (1 + scale_i(dT)); dT = clamp(T, range_c) - "
           "reference_c; bias_i(dT) = sum over k of bias_i[k-1] * dT^k (scale_i likewise); the model applies to "
           "counts_ref"},
          {"reference_c", num(t.reference_c)},
          {"range_c", json::array({num(t.min_c), num(t.max_c)})},
          {"pivot", vec(t.pivot)},
          {"bias", polynomials_json(t, false, false)},
          {"bias_uncertainty", polynomials_json(t, false, true)},
          {"scale", polynomials_json(t, true, false)},
          {"scale_uncertainty", polynomials_json(t, true, true)}};
}

}  // namespace

namespace {

SensorCalibration section(const FitResult& f, const Scores& s) {
  SensorDetails d;
  d.unit = f.sensor == Sensor::accel ? "g" : "deg/s";
  d.references = f.references;
  d.solver = f.solver;
  d.residuals = f.residuals;
  d.uncertainty = f.uncertainty;
  d.statistics = f.statistics;
  d.verification = s;
  d.notes = f.notes;
  return SensorCalibration{f.method, f.model, f.thermal, std::move(d)};
}

json number_map_json(const std::map<std::string, double>& m) {
  json j = json::object();
  for (const auto& [k, v] : m) j[k] = num(v);
  return j;
}

json section_json(const SensorCalibration& s, Sensor sensor) {
  json j;
  j["method"] = s.method;
  j["model"] = model_json(s.model);
  if (s.thermal) j["thermal"] = thermal_json(*s.thermal);
  if (!s.details) return j;
  const auto& d = *s.details;
  j["unit"] = d.unit;
  j["references"] = d.references;
  j["solver"] = {{"solver", d.solver.solver},
                 {"converged", d.solver.converged},
                 {"termination", d.solver.termination},
                 {"iterations", d.solver.iterations},
                 {"initial_cost", num(d.solver.initial_cost)},
                 {"final_cost", num(d.solver.final_cost)}};
  j["residuals"] = {{"unit", d.residuals.unit},
                    {"count", d.residuals.count},
                    {"rms", num(d.residuals.rms)},
                    {"max_abs", num(d.residuals.max_abs)}};
  j["uncertainty"] = number_map_json(d.uncertainty);
  j["statistics"] = number_map_json(d.statistics);
  j["verification"] = scores_json(d.verification, sensor);
  j["notes"] = d.notes;
  return j;
}

json content_json(const CalibrationFile& f) {
  json j;
  j["schema"] = calibration_schema(f.schema_version);
  j["node"] = {{"serial", f.serial}, {"model", f.model}, {"firmware", f.firmware}};
  j["method"] = f.method;
  j["created"] = f.created_utc;
  j["software"] = {{"name", "calbench"}, {"version", f.software_version}};
  j["source"] = f.source;
  if (f.accel) j["accel"] = section_json(*f.accel, Sensor::accel);
  if (f.gyro) j["gyro"] = section_json(*f.gyro, Sensor::gyro);
  j["skipped"] = f.skipped;
  if (f.noise) {
    json n = {
        {"recording", f.noise->recording}, {"seconds", num(f.noise->seconds)}, {"rate_hz", num(f.noise->rate_hz)}};
    for (const auto* s : {&f.noise->accel, &f.noise->gyro}) {
      if (!*s) continue;
      auto v = [](const Eigen::Vector3d& x) { return json::array({num(x[0]), num(x[1]), num(x[2])}); };
      n[s == &f.noise->accel ? "accel" : "gyro"] = {{"unit", (*s)->unit},
                                                    {"white", v((*s)->white)},
                                                    {"instability", v((*s)->instability)},
                                                    {"random_walk", v((*s)->random_walk)}};
    }
    j["noise"] = n;
  }
  if (!f.recommendation.empty()) {
    json r = json::object();
    for (const auto& [sensor, c] : f.recommendation) r[sensor] = {{"method", c.method}, {"reason", c.reason}};
    j["recommendation"] = r;
  }
  return j;
}

// --- loading ---------------------------------------------------------------

struct Bad {
  std::string message;
};

const json& at(const json& j, const std::string& key, const std::string& path) {
  if (!j.is_object() || !j.contains(key)) throw Bad{fmt::format("missing field '{}{}'", path, key)};
  return j.at(key);
}

double get_num(const json& j, const std::string& path) {
  if (!j.is_number()) throw Bad{fmt::format("field '{}' must be a number", path)};
  return j.get<double>();
}

Eigen::Vector3d get_vec(const json& j, const std::string& path) {
  if (!j.is_array() || j.size() != 3) throw Bad{fmt::format("field '{}' must be an array of 3 numbers", path)};
  Eigen::Vector3d v;
  for (int i = 0; i < 3; ++i) v[i] = get_num(j[static_cast<std::size_t>(i)], fmt::format("{}[{}]", path, i));
  return v;
}

std::string get_str(const json& j, const std::string& path) {
  if (!j.is_string()) throw Bad{fmt::format("field '{}' must be a string", path)};
  return j.get<std::string>();
}

SensorModel parse_model(const json& j, const std::string& p) {
  const std::string kind = get_str(at(j, "kind", p), p + "kind");
  if (kind == "per_axis_linear") {
    PerAxisLinear m;
    m.sensitivity = get_vec(at(j, "sensitivity", p), p + "sensitivity");
    m.offset = get_vec(at(j, "offset", p), p + "offset");
    for (int i = 0; i < 3; ++i)
      if (m.sensitivity[i] == 0) throw Bad{fmt::format("field '{}sensitivity[{}]' is 0", p, i)};
    return m;
  }
  if (kind == "piecewise") {
    Piecewise m;
    const auto& axes = at(j, "axes", p);
    if (!axes.is_array() || axes.size() != 3) throw Bad{fmt::format("field '{}axes' must be an array of 3 axes", p)};
    for (std::size_t a = 0; a < 3; ++a) {
      const std::string ap = fmt::format("{}axes[{}].", p, a);
      const auto& c = at(axes[a], "counts", ap);
      const auto& v = at(axes[a], "values", ap);
      if (!c.is_array() || !v.is_array() || c.size() != v.size() || c.size() < 2)
        throw Bad{fmt::format("fields '{0}counts' and '{0}values' must be arrays of the same length, at least 2", ap)};
      for (std::size_t k = 0; k < c.size(); ++k) {
        m.axes[a].counts.push_back(get_num(c[k], fmt::format("{}counts[{}]", ap, k)));
        m.axes[a].values.push_back(get_num(v[k], fmt::format("{}values[{}]", ap, k)));
        if (k && !(m.axes[a].counts[k] > m.axes[a].counts[k - 1]))
          throw Bad{fmt::format("field '{}counts' must be strictly increasing", ap)};
      }
    }
    return m;
  }
  if (kind == "matrix") {
    MatrixModel m;
    const auto& mat = at(j, "matrix", p);
    if (!mat.is_array() || mat.size() != 3) throw Bad{fmt::format("field '{}matrix' must be 3 rows of 3", p)};
    for (std::size_t r = 0; r < 3; ++r)
      m.matrix.row(static_cast<Eigen::Index>(r)) = get_vec(mat[r], fmt::format("{}matrix[{}]", p, r)).transpose();
    m.bias = get_vec(at(j, "bias", p), p + "bias");
    m.normaliser = get_vec(at(j, "normaliser", p), p + "normaliser");
    m.quadratic = get_vec(at(j, "quadratic", p), p + "quadratic");
    m.cubic = get_vec(at(j, "cubic", p), p + "cubic");
    for (int i = 0; i < 3; ++i)
      if (m.normaliser[i] == 0) throw Bad{fmt::format("field '{}normaliser[{}]' is 0", p, i)};
    return m;
  }
  throw Bad{fmt::format("field '{}kind' is '{}'; expected per_axis_linear, piecewise or matrix", p, kind)};
}

std::map<std::string, double> number_map_from(const core::JsonFields& f, const json& j, const std::string& path) {
  std::map<std::string, double> m;
  for (const auto& [k, v] : f.object(j, path).items()) m[k] = f.number_or_null(v, path + "." + k);
  return m;
}

std::vector<std::string> strings_from(const core::JsonFields& f, const json& j, const std::string& path) {
  std::vector<std::string> out;
  const auto& a = f.array(j, path);
  for (std::size_t i = 0; i < a.size(); ++i) out.push_back(f.string(a[i], fmt::format("{}[{}]", path, i)));
  return out;
}

SensorDetails details_from(const core::JsonFields& f, const json& j, Sensor sensor, const std::string& p) {
  SensorDetails d;
  d.unit = f.string(f.at(j, "unit", p), p + "unit");
  d.references = strings_from(f, f.at(j, "references", p), p + "references");
  const std::string sp = p + "solver.";
  const auto& solver = f.object(f.at(j, "solver", p), p + "solver");
  d.solver.solver = f.string(f.at(solver, "solver", sp), sp + "solver");
  d.solver.converged = f.boolean(f.at(solver, "converged", sp), sp + "converged");
  d.solver.termination = f.string(f.at(solver, "termination", sp), sp + "termination");
  d.solver.iterations =
      static_cast<int>(f.integer(f.at(solver, "iterations", sp), sp + "iterations", 0, std::int64_t{1} << 30));
  d.solver.initial_cost = f.number_or_null(f.at(solver, "initial_cost", sp), sp + "initial_cost");
  d.solver.final_cost = f.number_or_null(f.at(solver, "final_cost", sp), sp + "final_cost");
  const std::string rp = p + "residuals.";
  const auto& res = f.object(f.at(j, "residuals", p), p + "residuals");
  d.residuals.unit = f.string(f.at(res, "unit", rp), rp + "unit");
  d.residuals.count = static_cast<std::size_t>(f.unsigned_integer(f.at(res, "count", rp), rp + "count"));
  d.residuals.rms = f.number_or_null(f.at(res, "rms", rp), rp + "rms");
  d.residuals.max_abs = f.number_or_null(f.at(res, "max_abs", rp), rp + "max_abs");
  d.uncertainty = number_map_from(f, f.at(j, "uncertainty", p), p + "uncertainty");
  d.statistics = number_map_from(f, f.at(j, "statistics", p), p + "statistics");
  const auto& ver = f.object(f.at(j, "verification", p), p + "verification");
  d.verification = scores_from(f, ver, sensor, p + "verification.");
  d.notes = strings_from(f, f.at(j, "notes", p), p + "notes");
  return d;
}

ThermalPolynomial polynomial_from(const json& coefficients, const json& uncertainty, const std::string& p,
                                  const std::string& up) {
  ThermalPolynomial out;
  if (!coefficients.is_array() || coefficients.size() > 3)
    throw Bad{fmt::format("field '{}' must be an array of at most 3 coefficients", p)};
  if (!uncertainty.is_array() || uncertainty.size() != coefficients.size())
    throw Bad{fmt::format("field '{}' must hold one uncertainty per coefficient of '{}'", up, p)};
  for (std::size_t k = 0; k < coefficients.size(); ++k) {
    out.coefficients.push_back(get_num(coefficients[k], fmt::format("{}[{}]", p, k)));
    out.uncertainty.push_back(get_num(uncertainty[k], fmt::format("{}[{}]", up, k)));
  }
  return out;
}

ThermalCorrection parse_thermal(const json& j, const std::string& p) {
  ThermalCorrection t;
  (void)get_str(at(j, "equation", p), p + "equation");
  t.reference_c = get_num(at(j, "reference_c", p), p + "reference_c");
  const auto& range = at(j, "range_c", p);
  if (!range.is_array() || range.size() != 2) throw Bad{fmt::format("field '{}range_c' must be [min, max]", p)};
  t.min_c = get_num(range[0], p + "range_c[0]");
  t.max_c = get_num(range[1], p + "range_c[1]");
  t.pivot = get_vec(at(j, "pivot", p), p + "pivot");
  for (const char* kind : {"bias", "scale"}) {
    const std::string up = std::string(kind) + "_uncertainty";
    const auto& c = at(j, kind, p);
    const auto& u = at(j, up, p);
    for (std::size_t a = 0; a < 3; ++a) {
      const std::string axis = detail_axis(a);
      auto poly = polynomial_from(at(c, axis, p + kind + "."), at(u, axis, p + up + "."), p + kind + "." + axis,
                                  p + up + "." + axis);
      (std::string(kind) == "bias" ? t.axes[a].bias : t.axes[a].scale) = std::move(poly);
    }
  }
  return t;
}

SensorCalibration parse_section(const json& j, Sensor sensor, const std::string& p, int schema_version) {
  SensorCalibration s;
  s.method = get_str(at(j, "method", p), p + "method");
  s.model = parse_model(at(j, "model", p), p + "model.");
  if (const auto problem = model_problem(s.model); !problem.empty())
    throw Bad{fmt::format("the {}model cannot be applied: {}", p, problem)};
  if (j.contains("thermal")) {
    if (schema_version < 2)
      throw Bad{fmt::format("field '{}thermal' needs schema {}2; this file says {}", p, kCalibrationSchemaPrefix,
                            calibration_schema(schema_version))};
    s.thermal = parse_thermal(j["thermal"], p + "thermal.");
    if (const auto problem = s.thermal->problem(); !problem.empty())
      throw Bad{fmt::format("the {}thermal correction cannot be applied: {}", p, problem)};
  }
  // A section holding only its method and model (and temperature correction) was read back from a CSV export.
  if (j.size() > (s.thermal ? 3u : 2u)) {
    try {
      s.details = details_from(core::JsonFields{}, j, sensor, p);
    } catch (const core::JsonFieldError& e) {
      throw Bad{e.message};
    }
  }
  return s;
}

}  // namespace

CalibrationFile make_calibration(const NodeFit& fit, const MethodOutcome& o, const std::string& created_utc,
                                 const json& source) {
  CalibrationFile f;
  f.serial = fit.node.serial;
  f.model = fit.node.model;
  f.firmware = fit.node.firmware;
  f.method = o.method.name();
  f.created_utc = created_utc;
  f.software_version = core::software_version();
  f.source = source;
  if (o.accel.fit)
    f.accel = section(*o.accel.fit, o.accel.scores);
  else
    f.skipped["accel"] = o.accel.skipped;
  if (o.gyro.fit)
    f.gyro = section(*o.gyro.fit, o.gyro.scores);
  else
    f.skipped["gyro"] = o.gyro.skipped;
  return f;
}

std::optional<CalibrationFile> make_node_calibration(const NodeFit& fit, const std::string& created_utc,
                                                     const json& source) {
  CalibrationFile f;
  f.serial = fit.node.serial;
  f.model = fit.node.model;
  f.firmware = fit.node.firmware;
  f.method = kRecommendedMethod;
  f.created_utc = created_utc;
  f.software_version = core::software_version();
  f.source = source;
  for (const auto sensor : {Sensor::accel, Sensor::gyro}) {
    const bool accel = sensor == Sensor::accel;
    const Recommendation& r = accel ? fit.accel : fit.gyro;
    const char* key = accel ? "accel" : "gyro";
    const MethodOutcome* chosen = nullptr;
    for (const auto& m : fit.methods)
      if (!r.method.empty() && m.method.name() == r.method) chosen = &m;
    const SensorOutcome* o = chosen ? (accel ? &chosen->accel : &chosen->gyro) : nullptr;
    if (!o || !o->fit) {
      f.skipped[key] = r.reason.empty() ? "no method was recommended" : r.reason;
      continue;
    }
    (accel ? f.accel : f.gyro) = section(*o->fit, o->scores);
    f.recommendation[key] = SensorChoice{r.method, r.reason};
  }
  if (!f.accel && !f.gyro) return std::nullopt;
  return f;
}

bool is_node_calibration(const CalibrationFile& file) {
  return file.method == kRecommendedMethod;
}

std::string methods_summary(const std::string& accel_method, const std::string& gyro_method) {
  std::string out;
  if (!accel_method.empty()) out = "accel " + accel_method;
  if (!gyro_method.empty()) out += (out.empty() ? "gyro " : ", gyro ") + gyro_method;
  return out;
}

std::string methods_summary(const CalibrationFile& file) {
  return methods_summary(file.accel ? file.accel->method : "", file.gyro ? file.gyro->method : "");
}

namespace {
// The checksum covers the compact canonical dump (keys sorted, shortest
// round-trip numbers), so reformatting the file does not change it.
std::string content_checksum(const json& content) {
  return "sha256:" + core::sha256_hex(content.dump());
}
}  // namespace

std::string checksum(const CalibrationFile& f) {
  return content_checksum(content_json(f));
}

std::string to_text(const CalibrationFile& f) {
  json j = content_json(f);
  j["checksum"] = content_checksum(j);
  return j.dump(2) + "\n";
}

Expected<CalibrationFile> parse_calibration(const std::string& text, const std::string& source) {
  auto parsed = core::parse_json(text, source, ErrorKind::integrity);
  if (!parsed) return tl::unexpected(parsed.error());
  json j = std::move(*parsed);
  if (!j.is_object() || !j.contains("schema"))
    return fail(ErrorKind::integrity,
                fmt::format("{}: no 'schema' field; this is not a calbench calibration file", source));
  int version = 0;
  for (int v = kOldestCalibrationSchema; v <= kNewestCalibrationSchema; ++v)
    if (j["schema"] == calibration_schema(v)) version = v;
  if (!version)
    return fail(
        ErrorKind::integrity,
        fmt::format("{}: schema is {}; this calbench reads {} to {}", source, core::clip(core::dump_json(j["schema"])),
                    calibration_schema(kOldestCalibrationSchema), calibration_schema(kNewestCalibrationSchema)));
  if (!j.contains("checksum") || !j["checksum"].is_string())
    return fail(ErrorKind::integrity, fmt::format("{}: no 'checksum' field", source));
  const std::string stored = j["checksum"].get<std::string>();
  j.erase("checksum");
  const std::string actual = content_checksum(j);
  if (stored != actual)
    return fail(ErrorKind::integrity,
                fmt::format("{}: checksum mismatch: the content was changed after calbench wrote it (stored {}, "
                            "content gives {})",
                            source, core::clip(stored), actual));
  CalibrationFile f;
  f.schema_version = version;
  try {
    const auto& node = at(j, "node", "");
    f.serial = get_str(at(node, "serial", "node."), "node.serial");
    if (const auto bad = core::file_name_problem(f.serial); !bad.empty())
      throw Bad{fmt::format("field 'node.serial' {} cannot be a file name: {}", core::quote(f.serial), bad)};
    f.model = get_str(at(node, "model", "node."), "node.model");
    f.firmware = get_str(at(node, "firmware", "node."), "node.firmware");
    f.method = get_str(at(j, "method", ""), "method");
    f.created_utc = get_str(at(j, "created", ""), "created");
    f.software_version = get_str(at(at(j, "software", ""), "version", "software."), "software.version");
    f.source = at(j, "source", "");
    if (j.contains("accel")) f.accel = parse_section(j["accel"], Sensor::accel, "accel.", f.schema_version);
    if (j.contains("gyro")) f.gyro = parse_section(j["gyro"], Sensor::gyro, "gyro.", f.schema_version);
    if (j.contains("skipped")) {
      if (!j["skipped"].is_object()) throw Bad{"field 'skipped' must be an object"};
      for (const auto& [sensor, why] : j["skipped"].items()) f.skipped[sensor] = get_str(why, "skipped." + sensor);
    }
    if (j.contains("noise")) {
      if (f.schema_version < kNoiseCalibrationSchema)
        throw Bad{fmt::format("field 'noise' needs schema {}{}; this file says {}", kCalibrationSchemaPrefix,
                              kNoiseCalibrationSchema, calibration_schema(f.schema_version))};
      const auto& n = j["noise"];
      if (!n.is_object()) throw Bad{"field 'noise' must be an object"};
      NoiseRecord r;
      r.recording = get_str(at(n, "recording", "noise."), "noise.recording");
      r.seconds = get_num(at(n, "seconds", "noise."), "noise.seconds");
      r.rate_hz = get_num(at(n, "rate_hz", "noise."), "noise.rate_hz");
      for (const char* key : {"accel", "gyro"}) {
        if (!n.contains(key)) continue;
        const std::string p = std::string("noise.") + key + ".";
        const auto& x = n[key];
        SensorNoise sn;
        sn.unit = get_str(at(x, "unit", p), p + "unit");
        sn.white = get_vec(at(x, "white", p), p + "white");
        sn.instability = get_vec(at(x, "instability", p), p + "instability");
        sn.random_walk = get_vec(at(x, "random_walk", p), p + "random_walk");
        for (const auto* v : {&sn.white, &sn.instability, &sn.random_walk})
          if ((v->array() < 0).any()) throw Bad{fmt::format("field '{}' has a negative noise term", p)};
        (std::string(key) == "accel" ? r.accel : r.gyro) = sn;
      }
      f.noise = r;
    }
    if (j.contains("recommendation")) {
      const auto& r = j["recommendation"];
      if (!r.is_object()) throw Bad{"field 'recommendation' must be an object"};
      for (const auto& [sensor, c] : r.items()) {
        const std::string p = "recommendation." + sensor + ".";
        f.recommendation[sensor] =
            SensorChoice{get_str(at(c, "method", p), p + "method"), get_str(at(c, "reason", p), p + "reason")};
      }
    }
    if (!f.accel && !f.gyro) throw Bad{"the file has neither an 'accel' nor a 'gyro' section"};
    for (const auto& [sensor, c] : f.recommendation) {
      const auto* s = sensor == "accel" ? &f.accel : sensor == "gyro" ? &f.gyro : nullptr;
      if (!s || !*s)
        throw Bad{fmt::format("field 'recommendation.{}' names a sensor the file has no section for", sensor)};
      if ((*s)->method != c.method)
        throw Bad{fmt::format("field 'recommendation.{}.method' is {} but the {} section is from {}", sensor,
                              core::quote(c.method), sensor, core::quote((*s)->method))};
    }
    // What was read must be all there is: the typed record written again is the
    // file's content, so an export or a copy of it keeps the checksum.
    if (content_json(f).dump() != j.dump())
      throw Bad{
          fmt::format("the content has fields this calbench does not read, or fields of another type "
                      "(schema {} written by another calbench?)",
                      calibration_schema(version))};
  } catch (const Bad& b) {
    return fail(ErrorKind::integrity, fmt::format("{}: {}", source, b.message));
  }
  return f;
}

std::string calibration_schema(int version) {
  return fmt::format("{}{}", kCalibrationSchemaPrefix, version);
}

Eigen::Vector3d apply_section(const SensorCalibration& s, const Eigen::Vector3d& raw, double temp_c) {
  return calibrate(s.model, s.thermal ? s.thermal->at_reference(raw, temp_c) : raw);
}

bool is_thermal(const CalibrationFile& file) {
  return (file.accel && file.accel->thermal) || (file.gyro && file.gyro->thermal);
}

std::string calibration_file_name(const std::string& serial, const MethodSpec& method) {
  // Serials are checked where they enter (references, devices, manifests,
  // options: core::check_file_name), so the serial is the file name's start.
  return fmt::format("{}.{}.calib.json", serial, method.file_tag());
}

std::string node_calibration_file_name(const std::string& serial) {
  return fmt::format("{}.calib.json", serial);
}

std::string comparison_file_name(const std::string& serial) {
  return fmt::format("{}.comparison.json", serial);
}

}  // namespace calbench::calib
