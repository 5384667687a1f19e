#include "calib/calibration_export.hpp"

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include <charconv>
#include <cmath>
#include <map>
#include <regex>
#include <sstream>

#include "calib/c_header.hpp"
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
std::string number_text(double v) {
  return fmt::format("{:.17g}", v);
}

void csv_model(std::string& out, const char* sensor, const SensorCalibration& s) {
  auto row = [&](const std::string& p, const std::string& v) {
    out += fmt::format("{},{},{}\n", sensor, p, core::csv_field(v));
  };
  row("method", s.method);
  row("kind", model_kind(s.model));
  if (const auto* m = std::get_if<PerAxisLinear>(&s.model)) {
    for (int i = 0; i < 3; ++i) row(fmt::format("sensitivity[{}]", i), number_text(m->sensitivity[i]));
    for (int i = 0; i < 3; ++i) row(fmt::format("offset[{}]", i), number_text(m->offset[i]));
  } else if (const auto* p = std::get_if<Piecewise>(&s.model)) {
    for (std::size_t a = 0; a < 3; ++a)
      for (std::size_t k = 0; k < p->axes[a].counts.size(); ++k) {
        row(fmt::format("axes[{}].counts[{}]", a, k), number_text(p->axes[a].counts[k]));
        row(fmt::format("axes[{}].values[{}]", a, k), number_text(p->axes[a].values[k]));
      }
  } else {
    const auto& x = std::get<MatrixModel>(s.model);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) row(fmt::format("matrix[{}][{}]", r, c), number_text(x.matrix(r, c)));
    for (int i = 0; i < 3; ++i) row(fmt::format("bias[{}]", i), number_text(x.bias[i]));
    for (int i = 0; i < 3; ++i) row(fmt::format("normaliser[{}]", i), number_text(x.normaliser[i]));
    for (int i = 0; i < 3; ++i) row(fmt::format("quadratic[{}]", i), number_text(x.quadratic[i]));
    for (int i = 0; i < 3; ++i) row(fmt::format("cubic[{}]", i), number_text(x.cubic[i]));
  }
  if (s.thermal) {
    const auto& t = *s.thermal;
    row("thermal.reference_c", number_text(t.reference_c));
    row("thermal.min_c", number_text(t.min_c));
    row("thermal.max_c", number_text(t.max_c));
    for (int i = 0; i < 3; ++i) row(fmt::format("thermal.pivot[{}]", i), number_text(t.pivot[i]));
    for (std::size_t a = 0; a < 3; ++a)
      for (const char* kind : {"bias", "scale"}) {
        const auto& p = std::string(kind) == "bias" ? t.axes[a].bias : t.axes[a].scale;
        for (std::size_t k = 0; k < p.coefficients.size(); ++k) {
          row(fmt::format("thermal.{}[{}][{}]", kind, a, k), number_text(p.coefficients[k]));
          row(fmt::format("thermal.{}_uncertainty[{}][{}]", kind, a, k), number_text(p.uncertainty[k]));
        }
      }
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
    if (p.count("thermal.reference_c")) {
      try {
        ThermalCorrection t;
        t.reference_c = value("thermal.reference_c");
        t.min_c = value("thermal.min_c");
        t.max_c = value("thermal.max_c");
        for (int i = 0; i < 3; ++i) t.pivot[i] = value(fmt::format("thermal.pivot[{}]", i));
        for (std::size_t a = 0; a < 3; ++a)
          for (const char* kind : {"bias", "scale"}) {
            auto& poly = std::string(kind) == "bias" ? t.axes[a].bias : t.axes[a].scale;
            for (std::size_t k = 0; k < 3 && p.count(fmt::format("thermal.{}[{}][{}]", kind, a, k)); ++k) {
              poly.coefficients.push_back(value(fmt::format("thermal.{}[{}][{}]", kind, a, k)));
              poly.uncertainty.push_back(value(fmt::format("thermal.{}_uncertainty[{}][{}]", kind, a, k)));
            }
          }
        s.thermal = t;
      } catch (const std::exception& e) {
        return bad(e.what());
      }
      if (const auto problem = s.thermal->problem(); !problem.empty())
        return bad(fmt::format("the {} temperature correction cannot be applied: {}", sensor, problem));
    }
    if (const auto problem = model_problem(s.model); !problem.empty())
      return bad(fmt::format("the {} model cannot be applied: {}", sensor, problem));
    (std::string(sensor) == "accel" ? f.accel : f.gyro) = s;
  }
  if (!f.accel && !f.gyro) return bad("neither an accel nor a gyro section");
  return f;
}

}  // namespace

std::string export_calibration(const CalibrationFile& f, ExportFormat format, const std::string& symbol) {
  switch (format) {
    case ExportFormat::json:
      return to_text(f);
    case ExportFormat::yaml: {
      std::string out =
          fmt::format("# calbench calibration (schema {}) in YAML; the checksum covers the JSON it reads back to\n",
                      calibration_schema(f.schema_version));
      std::string body;
      yaml_emit(json::parse(to_text(f)), 0, body);
      return out + body.substr(1);
    }
    case ExportFormat::csv:
      return to_csv(f, checksum(f));
    case ExportFormat::c_header:
      return c_header(f, checksum(f), symbol);
  }
  return {};
}

Expected<std::string> export_fleet(const std::vector<CalibrationFile>& nodes, const std::string& session,
                                   ExportFormat format, const std::string& symbol) {
  if (nodes.empty()) return fail(ErrorKind::invalid_input, fmt::format("{} holds no node calibration", session));
  switch (format) {
    case ExportFormat::json:
    case ExportFormat::yaml: {
      json doc = {{"schema", kFleetSchema}, {"session", session}, {"nodes", json::array()}};
      for (const auto& f : nodes) doc["nodes"].push_back(json::parse(to_text(f)));
      if (format == ExportFormat::json) return doc.dump(2) + "\n";
      std::string body;
      yaml_emit(doc, 0, body);
      return "# calbench calibrations of a session (schema calbench.fleet/1) in YAML; each node's checksum covers the "
             "JSON it reads back to\n" +
             body.substr(1);
    }
    case ExportFormat::csv: {
      // Each node's own export, its rows led by the serial: a node's rows with
      // the first column taken off are its CSV export, SHA-256 row included.
      std::string out = "serial,section,parameter,value\n";
      for (const auto& f : nodes) {
        std::istringstream rows(to_csv(f, checksum(f)));
        std::string row;
        std::getline(rows, row);  // its own header
        while (std::getline(rows, row)) out += core::csv_field(f.serial) + "," + row + "\n";
      }
      return out;
    }
    case ExportFormat::c_header: {
      std::vector<std::pair<CalibrationFile, std::string>> with_sums;
      for (const auto& f : nodes) with_sums.emplace_back(f, checksum(f));
      return c_fleet_header(with_sums, session, symbol);
    }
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
