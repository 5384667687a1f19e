#include "calib/comparison.hpp"

#include <fmt/format.h>

#include <cmath>
#include <limits>

#include "calib/record_json.hpp"
#include "core/json_fields.hpp"

namespace calbench::calib {
using nlohmann::json;

const MethodComparison* Comparison::method(const std::string& name) const {
  for (const auto& m : methods)
    if (m.method == name) return &m;
  return nullptr;
}

namespace {

SensorComparison sensor_of(const SensorOutcome& o, bool with_segments) {
  SensorComparison c;
  if (!o.fit) {
    c.skipped = o.skipped;
    return c;
  }
  c.fitted = true;
  c.fit_residual_rms = o.fit->residuals.rms;
  c.converged = o.fit->solver.converged;
  c.iterations = o.fit->solver.iterations;
  c.solver = o.fit->solver.solver;
  c.scores = o.scores;
  c.has_segments = with_segments;
  return c;
}

json sensor_json(const SensorComparison& c, Sensor sensor) {
  if (!c.fitted) return {{"skipped", c.skipped}};
  json j = scores_json(c.scores, sensor);
  if (!c.has_segments) j.erase("segments");
  j["fit_residual_rms"] = c.fit_residual_rms;
  j["converged"] = c.converged;
  j["iterations"] = c.iterations;
  j["solver"] = c.solver;
  return j;
}

json opt_json(const std::optional<double>& v) {
  return v ? json(*v) : json(nullptr);
}

// --- reading -----------------------------------------------------------------

using core::JsonFields;

SensorComparison sensor_from(const JsonFields& f, const json& j, Sensor sensor, const std::string& path) {
  SensorComparison c;
  f.object(j, path.substr(0, path.size() - 1));
  if (!f.has(j, "held_out")) {
    c.skipped = f.has(j, "skipped") ? f.string(j["skipped"], path + "skipped") : "";
    return c;
  }
  c.fitted = true;
  c.scores = scores_from(f, j, sensor, path);
  c.has_segments = f.has(j, "segments");
  c.fit_residual_rms = number_or_nan(f, j, "fit_residual_rms", path);
  c.converged = f.has(j, "converged") ? f.boolean(j["converged"], path + "converged") : true;
  c.iterations =
      f.has(j, "iterations") ? static_cast<int>(f.integer(j["iterations"], path + "iterations", 0, 1 << 30)) : 0;
  c.solver = f.has(j, "solver") ? f.string(j["solver"], path + "solver") : "";
  return c;
}

}  // namespace

Comparison make_comparison(const NodeFit& fit, const Observations* obs) {
  Comparison c;
  c.serial = fit.node.serial;
  c.model = fit.node.model;
  c.firmware = fit.node.firmware;
  c.accel_datasheet = fit.node.accel_datasheet;
  c.gyro_datasheet = fit.node.gyro_datasheet;
  for (const auto& m : fit.methods) {
    MethodComparison e;
    e.method = m.method.name();
    e.accel = sensor_of(m.accel, obs != nullptr);
    e.gyro = sensor_of(m.gyro, obs != nullptr);
    c.methods.push_back(std::move(e));
  }
  c.accel = fit.accel;
  c.gyro = fit.gyro;
  c.warnings = fit.warnings;
  c.notes = fit.notes;
  if (obs) {
    c.observations.emplace();
    for (const auto& s : obs->segments) {
      ObservedSegment o;
      o.segment = s.ref.name;
      o.kind = to_string(s.ref.kind);
      o.use = s.ref.use == SegmentUse::verify ? "verify" : "fit";
      o.reference = s.ref.value;
      o.samples = s.size();
      o.duration_s = s.duration;
      o.acc_mean_counts = s.acc_mean;
      if (obs->has_gyro) {
        o.gyr_mean_counts = s.gyr_time_mean();
        o.mean_rate_dps = s.mean_rate();
      }
      o.temp_c = s.temp_mean;
      c.observations->push_back(std::move(o));
    }
  }
  return c;
}

json to_json(const Verdict& v) {
  return {{"step", v.step},         {"measurement", v.measurement}, {"value", opt_json(v.value)},
          {"min", opt_json(v.min)}, {"max", opt_json(v.max)},       {"verdict", v.verdict}};
}

json to_json(const Comparison& c) {
  json j;
  j["schema"] = c.schema;
  j["node"] = {{"serial", c.serial}, {"model", c.model}, {"firmware", c.firmware}};
  for (const auto& [name, ds] : {std::pair{"accel", c.accel_datasheet}, std::pair{"gyro", c.gyro_datasheet}})
    if (ds) j["node"]["datasheet"][name] = datasheet_json(*ds);
  j["methods"] = json::array();
  for (const auto& m : c.methods)
    j["methods"].push_back({{"method", m.method},
                            {"accel", sensor_json(m.accel, Sensor::accel)},
                            {"gyro", sensor_json(m.gyro, Sensor::gyro)}});
  j["recommended"] = {{"accel", {{"method", c.accel.method}, {"reason", c.accel.reason}}},
                      {"gyro", {{"method", c.gyro.method}, {"reason", c.gyro.reason}}}};
  if (!c.warnings.empty()) j["warnings"] = c.warnings;
  if (!c.notes.empty()) j["notes"] = c.notes;
  if (c.observations) {
    j["observations"] = json::array();
    for (const auto& o : *c.observations) {
      json e = {{"segment", o.segment},
                {"kind", o.kind},
                {"use", o.use},
                {"reference", vector_json(o.reference)},
                {"samples", o.samples},
                {"duration_s", o.duration_s},
                {"acc_mean_counts", vector_json(o.acc_mean_counts)}};
      if (o.gyr_mean_counts) e["gyr_mean_counts"] = vector_json(*o.gyr_mean_counts);
      if (o.mean_rate_dps) e["mean_rate_dps"] = vector_json(*o.mean_rate_dps);
      if (o.temp_c) e["temp_c"] = *o.temp_c;
      j["observations"].push_back(std::move(e));
    }
  }
  if (c.verdicts) {
    j["verdicts"] = json::array();
    for (const auto& v : *c.verdicts) j["verdicts"].push_back(to_json(v));
  }
  if (!c.source.is_null()) j["source"] = c.source;
  return j;
}

Verdict verdict_from_json(const JsonFields& f, const json& j, const std::string& path) {
  const std::string p = path + ".";
  const auto& e = f.object(j, path);
  Verdict v;
  v.step = f.has(e, "step") ? f.string(e["step"], p + "step") : "";
  v.measurement = f.has(e, "measurement") ? f.string(e["measurement"], p + "measurement") : "";
  v.value = optional_number(f, e, "value", p);
  v.min = optional_number(f, e, "min", p);
  v.max = optional_number(f, e, "max", p);
  v.verdict = f.has(e, "verdict") ? f.string(e["verdict"], p + "verdict") : "";
  return v;
}

Expected<Comparison> comparison_from_json(const json& j, const std::string& source) {
  return core::read_json_fields(source, ErrorKind::integrity, [&](const JsonFields& f) {
    Comparison c;
    f.object(j, "");
    if (f.has(j, "schema")) {
      c.schema = static_cast<int>(f.integer(j["schema"], "schema", 1, 1000000));
      if (c.schema > kComparisonSchema)
        f.fail("schema",
               fmt::format("is {}: written by a newer calbench (this one reads {})", c.schema, kComparisonSchema));
    }
    if (!f.has(j, "node") || !f.has(j, "methods") || !f.has(j, "recommended"))
      throw core::JsonFieldError{"not a comparison (no node, methods or recommended)"};
    const auto& node = f.object(j["node"], "node");
    c.serial = f.has(node, "serial") ? f.string(node["serial"], "node.serial") : "";
    c.model = f.has(node, "model") ? f.string(node["model"], "node.model") : "";
    c.firmware = f.has(node, "firmware") ? f.string(node["firmware"], "node.firmware") : "";
    if (f.has(node, "datasheet")) {
      const auto& ds = f.object(node["datasheet"], "node.datasheet");
      if (f.has(ds, "accel")) c.accel_datasheet = datasheet_from(f, ds["accel"], "node.datasheet.accel");
      if (f.has(ds, "gyro")) c.gyro_datasheet = datasheet_from(f, ds["gyro"], "node.datasheet.gyro");
    }
    const auto& methods = f.array(j["methods"], "methods");
    for (std::size_t i = 0; i < methods.size(); ++i) {
      const std::string p = fmt::format("methods[{}].", i);
      MethodComparison m;
      m.method = f.has(methods[i], "method") ? f.string(methods[i]["method"], p + "method") : "";
      m.accel = f.has(methods[i], "accel") ? sensor_from(f, methods[i]["accel"], Sensor::accel, p + "accel.")
                                           : SensorComparison{};
      m.gyro = f.has(methods[i], "gyro") ? sensor_from(f, methods[i]["gyro"], Sensor::gyro, p + "gyro.")
                                         : SensorComparison{};
      c.methods.push_back(std::move(m));
    }
    const auto& rec = f.object(j["recommended"], "recommended");
    for (auto [name, r] : {std::pair{"accel", &c.accel}, std::pair{"gyro", &c.gyro}}) {
      if (!f.has(rec, name)) continue;
      const std::string p = std::string("recommended.") + name + ".";
      const auto& e = f.object(rec[name], p.substr(0, p.size() - 1));
      r->method = f.has(e, "method") ? f.string(e["method"], p + "method") : "";
      r->reason = f.has(e, "reason") ? f.string(e["reason"], p + "reason") : "";
    }
    if (f.has(j, "warnings"))
      for (std::size_t i = 0; i < f.array(j["warnings"], "warnings").size(); ++i)
        c.warnings.push_back(f.string(j["warnings"][i], fmt::format("warnings[{}]", i)));
    if (f.has(j, "notes"))
      for (std::size_t i = 0; i < f.array(j["notes"], "notes").size(); ++i)
        c.notes.push_back(f.string(j["notes"][i], fmt::format("notes[{}]", i)));
    if (f.has(j, "observations")) {
      c.observations.emplace();
      const auto& obs = f.array(j["observations"], "observations");
      for (std::size_t i = 0; i < obs.size(); ++i) {
        const std::string p = fmt::format("observations[{}].", i);
        const auto& e = f.object(obs[i], p.substr(0, p.size() - 1));
        ObservedSegment o;
        o.segment = f.has(e, "segment") ? f.string(e["segment"], p + "segment") : "";
        o.kind = f.has(e, "kind") ? f.string(e["kind"], p + "kind") : "";
        o.use = f.has(e, "use") ? f.string(e["use"], p + "use") : "";
        if (f.has(e, "reference")) o.reference = vector_from(f, e["reference"], p + "reference");
        o.samples = count_or_zero(f, e, "samples", p);
        o.duration_s = number_or_nan(f, e, "duration_s", p);
        if (f.has(e, "acc_mean_counts"))
          o.acc_mean_counts = vector_from(f, e["acc_mean_counts"], p + "acc_mean_counts");
        if (f.has(e, "gyr_mean_counts"))
          o.gyr_mean_counts = vector_from(f, e["gyr_mean_counts"], p + "gyr_mean_counts");
        if (f.has(e, "mean_rate_dps")) o.mean_rate_dps = vector_from(f, e["mean_rate_dps"], p + "mean_rate_dps");
        o.temp_c = optional_number(f, e, "temp_c", p);
        c.observations->push_back(std::move(o));
      }
    }
    if (f.has(j, "verdicts")) {
      c.verdicts.emplace();
      const auto& vs = f.array(j["verdicts"], "verdicts");
      for (std::size_t i = 0; i < vs.size(); ++i) {
        const std::string p = fmt::format("verdicts[{}].", i);
        c.verdicts->push_back(verdict_from_json(f, vs[i], p.substr(0, p.size() - 1)));
      }
    }
    if (f.has(j, "source")) c.source = j["source"];
    return c;
  });
}

}  // namespace calbench::calib
