#include "calib/calibration_export.hpp"

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include <charconv>
#include <cmath>
#include <map>
#include <regex>
#include <sstream>

#include "core/csv.hpp"
#include "core/file_name.hpp"
#include "core/sha256.hpp"
#include "core/text.hpp"
#include "core/yaml_fields.hpp"

namespace calbench::calib {
using nlohmann::json;

Expected<ExportFormat> parse_export_format(const std::string& n) {
  if (n == "json") return ExportFormat::json;
  if (n == "yaml") return ExportFormat::yaml;
  if (n == "csv") return ExportFormat::csv;
  if (n == "c-header") return ExportFormat::c_header;
  return fail(ErrorKind::invalid_input, fmt::format("unknown export format '{}' (json, yaml, csv, c-header)", n));
}

namespace {

// --- YAML: JSON's data model in block style -----------------------------------
// Strings are always double-quoted (JSON escapes are YAML escapes), numbers are
// written as nlohmann writes them, so every value reads back to the same JSON.
void yaml_emit(const json& j, int indent, std::string& out) {
  const std::string pad(static_cast<std::size_t>(indent), ' ');
  auto scalar = [](const json& v) { return v.dump(); };
  if (j.is_object()) {
    if (j.empty()) {
      out += " {}\n";
      return;
    }
    out += "\n";
    for (const auto& [k, v] : j.items()) {
      // Plain keys where YAML reads them back unchanged; quoted otherwise.
      static const std::regex plain("[A-Za-z_][A-Za-z0-9_]*");
      out += pad + (std::regex_match(k, plain) ? k : json(k).dump()) + ":";
      if (v.is_structured() && !v.empty())
        yaml_emit(v, indent + 2, out);
      else
        out += " " + (v.is_structured() ? std::string(v.is_object() ? "{}" : "[]") : scalar(v)) + "\n";
    }
  } else if (j.is_array()) {
    if (j.empty()) {
      out += " []\n";
      return;
    }
    // Short arrays of scalars stay on one line (vectors, matrix rows).
    bool flat = j.size() <= 8;
    for (const auto& v : j) flat &= !v.is_structured();
    if (flat) {
      out += " " + j.dump() + "\n";
      return;
    }
    out += "\n";
    for (const auto& v : j) {
      out += pad + "-";
      if (v.is_object() && !v.empty()) {
        // "- key: value" then the rest indented under it.
        std::string inner;
        yaml_emit(v, indent + 2, inner);
        out += " " + inner.substr(static_cast<std::size_t>(indent + 2) + 1);
      } else if (v.is_structured()) {
        yaml_emit(v, indent + 2, out);
      } else {
        out += " " + scalar(v) + "\n";
      }
    }
  }
}

// Aliases let a small YAML file name the same node many times over (a
// "billion laughs"): the walk stops at a budget no calibration comes near.
struct TooManyNodes {};

// yaml-cpp can decode a scalar of a UTF-8 file into bytes that are not UTF-8
// (found by fuzz_calibration: "final\a\0_cost" as a key comes back with a
// 0xA0 byte): refused, since no calbench export holds one and JSON cannot
// carry it.
struct NotUtf8 {};
const std::string& utf8_scalar(const std::string& s) {
  if (core::first_invalid_utf8(s)) throw NotUtf8{};
  return s;
}

json yaml_to_json(const YAML::Node& n, std::size_t& budget) {
  if (budget-- == 0) throw TooManyNodes{};
  switch (n.Type()) {
    case YAML::NodeType::Map: {
      json j = json::object();
      for (const auto& kv : n) j[utf8_scalar(kv.first.Scalar())] = yaml_to_json(kv.second, budget);
      return j;
    }
    case YAML::NodeType::Sequence: {
      json j = json::array();
      for (const auto& v : n) j.push_back(yaml_to_json(v, budget));
      return j;
    }
    case YAML::NodeType::Scalar: {
      const std::string& s = utf8_scalar(n.Scalar());
      if (n.Tag() == "!") return s;  // quoted: a string
      if (s == "null" || s == "~") return nullptr;
      if (s == "true") return true;
      if (s == "false") return false;
      // A number, read exactly as the JSON it was written from.
      json v = json::parse(s, nullptr, false);
      if (v.is_discarded() || !v.is_number()) return s;
      return v;
    }
    default:
      return nullptr;
  }
}

// --- CSV --------------------------------------------------------------------
std::string num(double v) {
  return fmt::format("{:.17g}", v);
}

void csv_model(std::string& out, const char* sensor, const SensorCalibration& s) {
  auto row = [&](const std::string& p, const std::string& v) {
    out += fmt::format("{},{},{}\n", sensor, p, core::csv_field(v));
  };
  row("method", s.method);
  row("kind", model_kind(s.model));
  if (const auto* m = std::get_if<PerAxisLinear>(&s.model)) {
    for (int i = 0; i < 3; ++i) row(fmt::format("sensitivity[{}]", i), num(m->sensitivity[i]));
    for (int i = 0; i < 3; ++i) row(fmt::format("offset[{}]", i), num(m->offset[i]));
  } else if (const auto* p = std::get_if<Piecewise>(&s.model)) {
    for (std::size_t a = 0; a < 3; ++a)
      for (std::size_t k = 0; k < p->axes[a].counts.size(); ++k) {
        row(fmt::format("axes[{}].counts[{}]", a, k), num(p->axes[a].counts[k]));
        row(fmt::format("axes[{}].values[{}]", a, k), num(p->axes[a].values[k]));
      }
  } else {
    const auto& x = std::get<MatrixModel>(s.model);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) row(fmt::format("matrix[{}][{}]", r, c), num(x.matrix(r, c)));
    for (int i = 0; i < 3; ++i) row(fmt::format("bias[{}]", i), num(x.bias[i]));
    for (int i = 0; i < 3; ++i) row(fmt::format("normaliser[{}]", i), num(x.normaliser[i]));
    for (int i = 0; i < 3; ++i) row(fmt::format("quadratic[{}]", i), num(x.quadratic[i]));
    for (int i = 0; i < 3; ++i) row(fmt::format("cubic[{}]", i), num(x.cubic[i]));
  }
}

std::string to_csv(const CalibrationFile& f, const std::string& checksum) {
  std::string out = "section,parameter,value\n";
  auto row = [&](const std::string& p, const std::string& v) {
    out += fmt::format("node,{},{}\n", p, core::csv_field(v));
  };
  row("schema", "calbench.calibration-csv/1");
  row("serial", f.serial);
  row("model", f.model);
  row("firmware", f.firmware);
  row("method", f.method);
  row("created", f.created_utc);
  row("software_version", f.software_version);
  row("checksum", checksum);
  if (f.accel) csv_model(out, "accel", *f.accel);
  if (f.gyro) csv_model(out, "gyro", *f.gyro);
  out += "end,rows_sha256," + core::sha256_hex(out) + "\n";
  return out;
}

Expected<CalibrationFile> from_csv(const std::string& text, const std::string& source) {
  const auto bad = [&](const std::string& m) { return fail(ErrorKind::integrity, fmt::format("{}: {}", source, m)); };
  const auto end = text.rfind("end,rows_sha256,");
  if (end == std::string::npos)
    return bad("no closing 'end,rows_sha256' row: the file is cut short or not a calbench CSV export");
  const std::string stored = text.substr(end + 16, text.find_first_of("\r\n", end) - end - 16);
  if (stored != core::sha256_hex(text.substr(0, end)))
    return bad("the rows do not match their SHA-256: the file was changed after calbench wrote it");
  CalibrationFile f;
  std::map<std::string, std::map<std::string, std::string>> sections;
  const auto rows = core::csv_rows(text.substr(0, end));
  for (std::size_t k = 1; k < rows.size(); ++k) {
    if (rows[k].size() != 3)
      return bad(fmt::format("row {} has {} fields; expected section,parameter,value", k + 1, rows[k].size()));
    sections[rows[k][0]][rows[k][1]] = rows[k][2];
  }
  auto& node = sections["node"];
  if (node["schema"] != "calbench.calibration-csv/1") return bad("not a calbench calibration CSV (node,schema)");
  f.serial = node["serial"];
  if (const auto problem = core::file_name_problem(f.serial); !problem.empty())
    return bad(fmt::format("node,serial {} cannot be a file name: {}", core::quote(f.serial), problem));
  f.model = node["model"];
  f.firmware = node["firmware"];
  f.method = node["method"];
  f.created_utc = node["created"];
  f.software_version = node["software_version"];
  f.source = {{"export", "csv"}, {"checksum", node["checksum"]}};
  for (const char* sensor : {"accel", "gyro"}) {
    if (!sections.count(sensor)) continue;
    auto& p = sections[sensor];
    auto value = [&](const std::string& name) -> double {
      auto it = p.find(name);
      if (it == p.end()) throw std::runtime_error(fmt::format("{} has no {}", sensor, name));
      double v = 0;
      const auto& text = it->second;
      const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
      if (ec != std::errc() || end != text.data() + text.size() || !std::isfinite(v))
        throw std::runtime_error(fmt::format("{}.{} is {}, not a finite number", sensor, name, core::quote(text, 40)));
      return v;
    };
    SensorCalibration s;
    s.method = p["method"];
    try {
      const std::string kind = p["kind"];
      if (kind == "per_axis_linear") {
        PerAxisLinear m;
        for (int i = 0; i < 3; ++i) {
          m.sensitivity[i] = value(fmt::format("sensitivity[{}]", i));
          m.offset[i] = value(fmt::format("offset[{}]", i));
        }
        s.model = m;
      } else if (kind == "piecewise") {
        Piecewise m;
        for (std::size_t a = 0; a < 3; ++a)
          for (std::size_t k = 0; p.count(fmt::format("axes[{}].counts[{}]", a, k)); ++k) {
            m.axes[a].counts.push_back(value(fmt::format("axes[{}].counts[{}]", a, k)));
            m.axes[a].values.push_back(value(fmt::format("axes[{}].values[{}]", a, k)));
          }
        for (const auto& a : m.axes) {
          if (a.counts.size() < 2)
            throw std::runtime_error(fmt::format("{}: a piecewise axis needs at least 2 knots", sensor));
          for (std::size_t k = 1; k < a.counts.size(); ++k)
            if (!(a.counts[k] > a.counts[k - 1]))
              throw std::runtime_error(
                  fmt::format("{}: a piecewise axis's counts must be strictly increasing", sensor));
        }
        s.model = m;
      } else if (kind == "matrix") {
        MatrixModel m;
        for (int r = 0; r < 3; ++r)
          for (int c = 0; c < 3; ++c) m.matrix(r, c) = value(fmt::format("matrix[{}][{}]", r, c));
        for (int i = 0; i < 3; ++i) {
          m.bias[i] = value(fmt::format("bias[{}]", i));
          m.normaliser[i] = value(fmt::format("normaliser[{}]", i));
          m.quadratic[i] = value(fmt::format("quadratic[{}]", i));
          m.cubic[i] = value(fmt::format("cubic[{}]", i));
        }
        s.model = m;
      } else {
        throw std::runtime_error(
            fmt::format("{}.kind is '{}'; expected per_axis_linear, piecewise or matrix", sensor, kind));
      }
    } catch (const std::exception& e) {
      return bad(e.what());
    }
    if (const auto problem = model_problem(s.model); !problem.empty())
      return bad(fmt::format("the {} model cannot be applied: {}", sensor, problem));
    (std::string(sensor) == "accel" ? f.accel : f.gyro) = s;
  }
  if (!f.accel && !f.gyro) return bad("neither an accel nor a gyro section");
  return f;
}

// --- C header -------------------------------------------------------------
std::string c_string(const std::string& s) {
  std::string o = "\"";
  for (unsigned char c : s) {
    if (c == '"' || c == '\\') {
      o += '\\';
      o += static_cast<char>(c);
    } else if (c < 0x20 || c >= 0x7F || c == '?')
      o += fmt::format("\\{:03o}", c);  // no trigraphs, no raw bytes
    else
      o += static_cast<char>(c);
  }
  return o + "\"";
}

std::string c_num(double v) {
  return fmt::format("(CALBENCH_REAL){:.17g}", v);
}

std::string c_vec(const Eigen::Vector3d& v) {
  return fmt::format("{{{}, {}, {}}}", c_num(v[0]), c_num(v[1]), c_num(v[2]));
}

// Every field written, so that the struct compiles warning-free in strict C.
std::string c_sensor(const std::optional<SensorCalibration>& s, std::size_t knots) {
  const std::string z3 = "{0, 0, 0}";
  std::string kind = "CALBENCH_MODEL_NONE", sens = z3, off = z3, mat = "{0, 0, 0, 0, 0, 0, 0, 0, 0}", bias = z3,
              norm = z3, quad = z3, cub = z3, n = z3, counts, values;
  const Piecewise* p = s ? std::get_if<Piecewise>(&s->model) : nullptr;
  for (std::size_t a = 0; a < 3; ++a) {
    std::string c, v;
    for (std::size_t k = 0; k < knots; ++k) {
      const bool in = p && k < p->axes[a].counts.size();
      c += fmt::format("{}{}", k ? ", " : "", in ? c_num(p->axes[a].counts[k]) : "0");
      v += fmt::format("{}{}", k ? ", " : "", in ? c_num(p->axes[a].values[k]) : "0");
    }
    counts += fmt::format("{}{{{}}}", a ? ", " : "", c);
    values += fmt::format("{}{{{}}}", a ? ", " : "", v);
  }
  if (s) {
    if (const auto* m = std::get_if<PerAxisLinear>(&s->model)) {
      kind = "CALBENCH_MODEL_PER_AXIS_LINEAR";
      sens = c_vec(m->sensitivity);
      off = c_vec(m->offset);
    } else if (p) {
      kind = "CALBENCH_MODEL_PIECEWISE";
      n = fmt::format("{{{}, {}, {}}}", p->axes[0].counts.size(), p->axes[1].counts.size(), p->axes[2].counts.size());
    } else {
      const auto& x = std::get<MatrixModel>(s->model);
      kind = "CALBENCH_MODEL_MATRIX";
      mat.clear();
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) mat += fmt::format("{}{}", r || c ? ", " : "{", c_num(x.matrix(r, c)));
      mat += "}";
      bias = c_vec(x.bias);
      norm = c_vec(x.normaliser);
      quad = c_vec(x.quadratic);
      cub = c_vec(x.cubic);
    }
  }
  return fmt::format("{{{}, {}, {}, {}, {}, {}, {}, {}, {}, {{{}}}, {{{}}}}}", kind, sens, off, mat, bias, norm, quad,
                     cub, n, counts, values);
}

std::string to_c_header(const CalibrationFile& f, const std::string& checksum) {
  std::size_t knots = 2;
  for (const auto* s : {&f.accel, &f.gyro})
    if (*s)
      if (const auto* p = std::get_if<Piecewise>(&(*s)->model))
        for (const auto& a : p->axes) knots = std::max(knots, a.counts.size());
  std::string o = fmt::format(
      "/* calbench calibration of node {}, method {}, written {} by calbench {}.\n"
      " * Generated from the calibration file with checksum {}; do not edit.\n"
      " * Include it in one translation unit; CALBENCH_REAL is float unless defined before. */\n",
      c_string(f.serial), c_string(f.method), c_string(f.created_utc), c_string(f.software_version), checksum);
  o += R"(#ifndef CALBENCH_CALIBRATION_H
#define CALBENCH_CALIBRATION_H

#ifndef CALBENCH_REAL
#define CALBENCH_REAL float
#endif

#ifndef CALBENCH_CALIBRATION_TYPES
#define CALBENCH_CALIBRATION_TYPES
)";
  o += fmt::format("#define CALBENCH_MAX_KNOTS {}\n", knots);
  o +=
      R"(enum { CALBENCH_MODEL_NONE = 0, CALBENCH_MODEL_PER_AXIS_LINEAR = 1, CALBENCH_MODEL_PIECEWISE = 2, CALBENCH_MODEL_MATRIX = 3 };

/* One sensor's model (docs/calibration-file.md):
 *   per-axis linear  value_i = (counts_i - offset_i) / sensitivity_i
 *   piecewise        value_i = linear interpolation between knots, end segments extended
 *   matrix           u_i = (counts_i - bias_i) / normaliser_i; w_i = u_i + quadratic_i u_i^2 + cubic_i u_i^3;
 *                    value = matrix (row-major) * w */
typedef struct {
  int kind;
  CALBENCH_REAL sensitivity[3], offset[3];
  CALBENCH_REAL matrix[9], bias[3], normaliser[3], quadratic[3], cubic[3];
  int knots[3];
  CALBENCH_REAL knot_counts[3][CALBENCH_MAX_KNOTS], knot_values[3][CALBENCH_MAX_KNOTS];
} calbench_sensor_model;

typedef struct {
  const char* serial;
  const char* method;
  const char* checksum; /* of the calibration file this was generated from */
  calbench_sensor_model accel; /* g */
  calbench_sensor_model gyro;  /* deg/s */
} calbench_calibration_t;

/* Calibrated value of one raw sample; returns 0, or -1 when the sensor has no model. */
static inline int calbench_apply(const calbench_sensor_model* m, const CALBENCH_REAL raw[3], CALBENCH_REAL out[3]) {
  int i, k;
  switch (m->kind) {
    case CALBENCH_MODEL_PER_AXIS_LINEAR:
      for (i = 0; i < 3; ++i) out[i] = (raw[i] - m->offset[i]) / m->sensitivity[i];
      return 0;
    case CALBENCH_MODEL_PIECEWISE:
      for (i = 0; i < 3; ++i) {
        const CALBENCH_REAL* x = m->knot_counts[i];
        const CALBENCH_REAL* y = m->knot_values[i];
        int hi = 0;
        while (hi < m->knots[i] && !(x[hi] > raw[i])) ++hi; /* the first knot above */
        if (hi < 1) hi = 1;
        if (hi > m->knots[i] - 1) hi = m->knots[i] - 1;
        out[i] = y[hi - 1] + (y[hi] - y[hi - 1]) / (x[hi] - x[hi - 1]) * (raw[i] - x[hi - 1]);
      }
      return 0;
    case CALBENCH_MODEL_MATRIX: {
      CALBENCH_REAL w[3];
      for (i = 0; i < 3; ++i) {
        const CALBENCH_REAL u = (raw[i] - m->bias[i]) / m->normaliser[i];
        w[i] = u + m->quadratic[i] * u * u + m->cubic[i] * u * u * u;
      }
      for (i = 0; i < 3; ++i) {
        out[i] = 0;
        for (k = 0; k < 3; ++k) out[i] += m->matrix[3 * i + k] * w[k];
      }
      return 0;
    }
    default:
      return -1;
  }
}
#endif /* CALBENCH_CALIBRATION_TYPES */

)";
  o += fmt::format(
      "static const calbench_calibration_t calbench_calibration = {{\n  {},\n  {},\n  \"{}\",\n  {},\n  {}\n}};\n\n",
      c_string(f.serial), c_string(f.method), checksum, c_sensor(f.accel, knots), c_sensor(f.gyro, knots));
  o += "#endif /* CALBENCH_CALIBRATION_H */\n";
  return o;
}

}  // namespace

std::string export_calibration(const CalibrationFile& f, ExportFormat format) {
  switch (format) {
    case ExportFormat::json:
      return to_text(f);
    case ExportFormat::yaml: {
      std::string out =
          "# calbench calibration (schema calbench.calibration/1) in YAML; the checksum covers the JSON it reads back "
          "to\n";
      std::string body;
      yaml_emit(json::parse(to_text(f)), 0, body);
      return out + body.substr(1);
    }
    case ExportFormat::csv:
      return to_csv(f, checksum(f));
    case ExportFormat::c_header:
      return to_c_header(f, checksum(f));
  }
  return {};
}

Expected<CalibrationFile> read_calibration(const std::string& text, const std::string& source) {
  if (auto utf8 = core::check_utf8_file(text, source); !utf8) return fail(ErrorKind::integrity, utf8.error().message);
  const auto first = text.find_first_not_of(" \t\r\n");
  if (first != std::string::npos && (text[first] == '{' || text[first] == '[')) return parse_calibration(text, source);
  if (text.rfind("section,parameter,value", 0) == 0) return from_csv(text, source);
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    return fail(ErrorKind::integrity,
                fmt::format("neither JSON, CSV nor a calbench YAML export: {}", core::yaml_error(e, source).message));
  }
  if (!root.IsMap())
    return fail(ErrorKind::integrity, fmt::format("{}: not a calbench calibration (JSON, YAML or CSV export)", source));
  std::size_t budget = 1000000;
  try {
    return parse_calibration(yaml_to_json(root, budget).dump(), source);
  } catch (const NotUtf8&) {
    return fail(ErrorKind::integrity,
                fmt::format("{}: a YAML string decodes to bytes that are not UTF-8 (control characters in "
                            "it?); not a calbench YAML export",
                            source));
  } catch (const TooManyNodes&) {
    return fail(ErrorKind::integrity,
                fmt::format("{}: more than a million YAML nodes (aliases repeated?); not a calbench "
                            "YAML export",
                            source));
  }
}

}  // namespace calbench::calib
