#include "calib/c_header.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <map>

namespace calbench::calib {
namespace {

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
  // The temperature correction (thermal_model.hpp): off, or the reference, range, pivot and per axis
  // the polynomials' coefficients of ΔT, ΔT², ΔT³ (a lower order's others 0).
  std::string thermal = "0, 0, 0, 0, {0, 0, 0}, {{0, 0, 0}, {0, 0, 0}, {0, 0, 0}}, {{0, 0, 0}, {0, 0, 0}, {0, 0, 0}}";
  if (s && s->thermal) {
    const auto& t = *s->thermal;
    auto poly = [&](bool scale) {
      std::string o;
      for (std::size_t a = 0; a < 3; ++a) {
        const auto& c = (scale ? t.axes[a].scale : t.axes[a].bias).coefficients;
        o += fmt::format("{}{{{}, {}, {}}}", a ? ", " : "", c.size() > 0 ? c_num(c[0]) : "0",
                         c.size() > 1 ? c_num(c[1]) : "0", c.size() > 2 ? c_num(c[2]) : "0");
      }
      return o;
    };
    thermal = fmt::format("1, {}, {}, {}, {}, {{{}}}, {{{}}}", c_num(t.reference_c), c_num(t.min_c), c_num(t.max_c),
                          c_vec(t.pivot), poly(false), poly(true));
  }
  return fmt::format("{{{}, {}, {}, {}, {}, {}, {}, {}, {}, {{{}}}, {{{}}}, {}}}", kind, sens, off, mat, bias, norm,
                     quad, cub, n, counts, values, thermal);
}

std::size_t knots_of(const CalibrationFile& f) {
  std::size_t knots = 2;
  for (const auto* s : {&f.accel, &f.gyro})
    if (*s)
      if (const auto* p = std::get_if<Piecewise>(&(*s)->model))
        for (const auto& a : p->axes) knots = std::max(knots, a.counts.size());
  return knots;
}

std::string upper(std::string s) {
  for (auto& c : s) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return s;
}

// The types and calbench_apply(), once per build. The first header sizes the
// piecewise knots (unless CALBENCH_MAX_KNOTS is defined before it).
std::string c_types(std::size_t knots) {
  std::string t = R"(#ifndef CALBENCH_REAL
#define CALBENCH_REAL float
#endif

@TYPES@
)";
  std::string types = R"T(#ifndef CALBENCH_CALIBRATION_TYPES
#define CALBENCH_CALIBRATION_TYPES
@KNOTS@enum { CALBENCH_MODEL_NONE = 0, CALBENCH_MODEL_PER_AXIS_LINEAR = 1, CALBENCH_MODEL_PIECEWISE = 2, CALBENCH_MODEL_MATRIX = 3 };

/* One sensor's model (docs/calibration-file.md):
 *   per-axis linear  value_i = (counts_i - offset_i) / sensitivity_i
 *   piecewise        value_i = linear interpolation between knots, end segments extended
 *   matrix           u_i = (counts_i - bias_i) / normaliser_i; w_i = u_i + quadratic_i u_i^2 + cubic_i u_i^3;
 *                    value = matrix (row-major) * w
 * and, when `thermal` is 1 (thermal-linear, thermal-full, thermal-bias), the counts first brought to
 * the reference temperature: dT = clamp(T, t_min, t_max) - t_ref,
 *   counts_i = pivot_i + (counts_i - pivot_i - sum_k bias_tc[i][k] dT^(k+1)) / (1 + sum_k scale_tc[i][k] dT^(k+1)) */
typedef struct {
  int kind;
  CALBENCH_REAL sensitivity[3], offset[3];
  CALBENCH_REAL matrix[9], bias[3], normaliser[3], quadratic[3], cubic[3];
  int knots[3];
  CALBENCH_REAL knot_counts[3][CALBENCH_MAX_KNOTS], knot_values[3][CALBENCH_MAX_KNOTS];
  int thermal;
  CALBENCH_REAL t_ref, t_min, t_max, pivot[3], bias_tc[3][3], scale_tc[3][3];
} calbench_sensor_model;

typedef struct {
  const char* serial;
  const char* method;
  const char* checksum; /* of the calibration file this was generated from */
  calbench_sensor_model accel; /* g */
  calbench_sensor_model gyro;  /* deg/s */
} calbench_calibration_t;

/* Calibrated value of one raw sample at the node's temperature temp_c (deg C; used only by a thermal
 * model, and clamped into the range it was fitted on); returns 0, or -1 when the sensor has no model. */
static inline int calbench_apply(const calbench_sensor_model* m, const CALBENCH_REAL counts[3], CALBENCH_REAL temp_c,
                                 CALBENCH_REAL out[3]) {
  int i, k;
  CALBENCH_REAL raw[3];
  for (i = 0; i < 3; ++i) raw[i] = counts[i];
  if (m->thermal) {
    const CALBENCH_REAL t = temp_c < m->t_min ? m->t_min : temp_c > m->t_max ? m->t_max : temp_c;
    const CALBENCH_REAL d = t - m->t_ref;
    for (i = 0; i < 3; ++i) {
      const CALBENCH_REAL b = d * (m->bias_tc[i][0] + d * (m->bias_tc[i][1] + d * m->bias_tc[i][2]));
      const CALBENCH_REAL s = d * (m->scale_tc[i][0] + d * (m->scale_tc[i][1] + d * m->scale_tc[i][2]));
      raw[i] = m->pivot[i] + (counts[i] - m->pivot[i] - b) / (1 + s);
    }
  }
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
#endif /* CALBENCH_CALIBRATION_TYPES */)T";
  const std::string k = fmt::format("#ifndef CALBENCH_MAX_KNOTS\n#define CALBENCH_MAX_KNOTS {}\n#endif\n", knots);
  types.replace(types.find("@KNOTS@"), 7, k);
  t.replace(t.find("@TYPES@"), 7, types);
  return t;
}

// One node's object, in its own guard. The guard's ID (the checksum's first
// 32 bits) tells a second, different calibration of the node apart.
std::string c_node(const CalibrationFile& f, const std::string& checksum, const std::string& symbol) {
  const std::string guard = upper(symbol) + "_H", id = upper(symbol) + "_ID";
  const std::string id_value = "0x" + checksum.substr(checksum.find(':') + 1, 8) + "UL";
  const std::size_t knots = knots_of(f);
  std::string o;
  o += fmt::format("#if defined({0}) && {0} != {1}\n", id, id_value);
  o += fmt::format("#error \"two different calibrations of node {} ({}) in one build: include one of them\"\n#endif\n",
                   c_string(f.serial).substr(1, c_string(f.serial).size() - 2), symbol);
  if (knots > 2) o += fmt::format("#if CALBENCH_MAX_KNOTS < {}\n", knots);
  if (knots > 2)
    o += fmt::format(
        "#error \"{} has {} piecewise knots: #define CALBENCH_MAX_KNOTS {} (or more) before the first calbench "
        "header\"\n#endif\n",
        symbol, knots, knots);
  o += fmt::format("#ifndef {0}\n#define {0}\n#define {1} {2} /* the first 32 bits of its checksum */\n", guard, id,
                   id_value);
  o += fmt::format(
      "static const calbench_calibration_t {} = {{\n  {},\n  {},\n  \"{}\",\n  {},\n  {}\n}};\n#endif /* {} */\n",
      symbol, c_string(f.serial), c_string(f.method), checksum, c_sensor(f.accel, knots), c_sensor(f.gyro, knots),
      guard);
  return o;
}

std::string comment_text(const std::string& s) {
  // c_string without its quotes: no "*/", no trigraph, no raw bytes.
  const std::string q = c_string(s);
  return q.substr(1, q.size() - 2);
}

}  // namespace

std::string c_symbol_of(const std::string& serial) {
  std::string s = "calbench_";
  for (unsigned char c : serial) s += std::isalnum(c) && c < 0x80 ? static_cast<char>(std::tolower(c)) : '_';
  return s.substr(0, 63);
}

std::string c_symbol_problem(const std::string& name) {
  if (name.empty()) return "it is empty";
  if (name.size() > 63) return "it is longer than 63 characters";
  if (std::isdigit(static_cast<unsigned char>(name[0]))) return "it starts with a digit";
  for (unsigned char c : name)
    if (!(c < 0x80 && (std::isalnum(c) || c == '_'))) return "C symbols are letters, digits and '_'";
  return {};
}

std::string c_header(const CalibrationFile& f, const std::string& checksum, const std::string& symbol) {
  const std::string sym = symbol.empty() ? c_symbol_of(f.serial) : symbol;
  std::string o = fmt::format(
      "/* calbench calibration of node {}, method {}, written {} by calbench {}.\n"
      " * Generated from the calibration file with checksum {}; do not edit.\n"
      " * `static const calbench_calibration_t {}`; calbench_apply(&{}.accel, raw, temp_c, out).\n"
      " * CALBENCH_REAL is float unless defined before; headers of many nodes go into one build. */\n",
      comment_text(f.serial), comment_text(f.method), comment_text(f.created_utc), comment_text(f.software_version),
      checksum, sym, sym);
  o += c_types(knots_of(f));
  o += "\n" + c_node(f, checksum, sym);
  return o;
}

Expected<std::string> c_fleet_header(const std::vector<std::pair<CalibrationFile, std::string>>& nodes,
                                     const std::string& session, const std::string& symbol) {
  const std::string sym = symbol.empty() ? "calbench_fleet" : symbol;
  std::map<std::string, std::string> serial_of;  // C symbol -> serial
  std::size_t knots = 2;
  for (const auto& [f, sum] : nodes) {
    const std::string s = c_symbol_of(f.serial);
    if (auto [it, fresh] = serial_of.emplace(s, f.serial); !fresh)
      return fail(ErrorKind::invalid_input,
                  fmt::format("nodes {} and {} both become the C symbol {}: a fleet header cannot hold both",
                              it->second, f.serial, s));
    if (s == sym)
      return fail(ErrorKind::invalid_input, fmt::format("node {} has the fleet's symbol {}", f.serial, sym));
    knots = std::max(knots, knots_of(f));
  }
  const std::string guard = upper(sym) + "_H";
  std::string o = fmt::format(
      "/* calbench calibrations of the {} nodes of {}; generated, do not edit.\n"
      " * {}[{}_count] holds them; {}_find(serial) returns one, or a null pointer.\n"
      " * CALBENCH_REAL is float unless defined before. */\n#ifndef {}\n#define {}\n",
      nodes.size(), comment_text(session), sym, sym, sym, guard, guard);
  o += c_types(knots);
  for (const auto& [f, sum] : nodes) o += "\n" + c_node(f, sum, c_symbol_of(f.serial));
  o += fmt::format("\nstatic const calbench_calibration_t* const {}[] = {{\n", sym);
  for (const auto& [f, sum] : nodes) o += fmt::format("  &{},\n", c_symbol_of(f.serial));
  o += "};\n";
  o += fmt::format("enum {{ {}_count = {} }};\n\n", sym, nodes.size());
  o += fmt::format(R"(/* The calibration of the node with this serial, or a null pointer. */
static inline const calbench_calibration_t* {0}_find(const char* serial) {{
  int n;
  for (n = 0; n < {0}_count; ++n) {{
    const char* a = {0}[n]->serial;
    const char* b = serial;
    while (*a && *a == *b) {{
      ++a;
      ++b;
    }}
    if (*a == *b) return {0}[n];
  }}
  return (const calbench_calibration_t*)0;
}}
#endif /* {1} */
)",
                   sym, guard);
  return o;
}

}  // namespace calbench::calib
