#include "core/yaml_fields.hpp"

#include <fmt/format.h>
#include <yaml-cpp/depthguard.h>

#include <cmath>

namespace calbench::core {

void YamlFields::fail(const YAML::Node& n, const std::string& what) const {
  throw YamlFieldError{fmt::format("{}:{}: {}", source, n.Mark().line + 1, what),
                       fmt::format("{}: line {} is wrong (its text is not shown here; `calbench check` names the "
                                   "mistake)",
                                   source, n.Mark().line + 1)};
}

void YamlFields::fail(const YAML::Node& n, const std::string& what, const std::string& plain) const {
  throw YamlFieldError{fmt::format("{}:{}: {}", source, n.Mark().line + 1, what),
                       fmt::format("{}: line {}: {}", source, n.Mark().line + 1, plain)};
}

void YamlFields::only(const YAML::Node& map, const std::set<std::string>& allowed, const std::string& what) const {
  if (!map.IsMap()) fail(map, what + " must be a map", what + " must be a map");
  for (const auto& kv : map) {
    const auto k = kv.first.as<std::string>();
    if (!allowed.count(k)) {
      std::string list;
      for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
      fail(kv.first, fmt::format("unknown field {} in {} (allowed: {})", quote(k), what, list),
           fmt::format("not a field of {} (allowed: {})", what, list));
    }
  }
}

double YamlFields::number(const YAML::Node& n, const std::string& field) const {
  if (!n.IsScalar()) fail(n, field + " must be a number");
  const std::string s = n.Scalar();
  try {
    std::size_t used = 0;
    const bool hex = s.size() > 2 && s[0] == '0' && (s[1] == 'x' || s[1] == 'X');
    const double v = hex ? static_cast<double>(std::stoll(s, &used, 16)) : std::stod(s, &used);
    if (used != s.size() || !std::isfinite(v)) throw std::invalid_argument(s);
    return v;
  } catch (const std::exception&) {
    fail(n, fmt::format("{} must be a number, not {}", field, quote(s)), field + " must be a number");
  }
}

double YamlFields::positive(const YAML::Node& n, const std::string& field) const {
  const double v = number(n, field);
  if (!(v > 0)) fail(n, field + " must be positive", field + " must be positive");
  return v;
}

double YamlFields::ratio(const YAML::Node& n, const std::string& field) const {
  if (n.IsScalar()) {
    const std::string s = n.Scalar();
    const auto slash = s.find('/');
    if (slash != std::string::npos) {
      YAML::Node a(s.substr(0, slash)), b(s.substr(slash + 1));
      const double den = number(b, field);
      if (den == 0) fail(n, field + " divides by zero");
      return number(a, field) / den;
    }
  }
  return number(n, field);
}

std::string YamlFields::text(const YAML::Node& n, const std::string& field) const {
  if (!n || !n.IsScalar() || n.Scalar().empty()) fail(n, field + " must be text", field + " must be text");
  return n.Scalar();
}

int YamlFields::axis(const YAML::Node& n, const std::string& field) const {
  const std::string a = n.IsScalar() ? n.Scalar() : "";
  if (a == "x") return 0;
  if (a == "y") return 1;
  if (a == "z") return 2;
  fail(n, fmt::format("{} must be x, y or z, not {}", field, quote(a)), field + " must be x, y or z");
}

namespace {
std::string with_unit(double v, const char* unit) {
  return *unit ? fmt::format("{:.6g} {}", v, unit) : fmt::format("{:.6g}", v);
}
}  // namespace

double YamlFields::in_range(const YAML::Node& n, const std::string& field, double lo, double hi,
                            const char* unit) const {
  const double v = number(n, field);
  if (v < lo || v > hi)
    fail(n, fmt::format("{} must be from {:.6g} to {}, not {:.6g}", field, lo, with_unit(hi, unit), v),
         fmt::format("{} must be from {:.6g} to {}", field, lo, with_unit(hi, unit)));
  return v;
}

double YamlFields::positive_up_to(const YAML::Node& n, const std::string& field, double hi, const char* unit) const {
  const double v = number(n, field);
  if (!(v > 0) || v > hi)
    fail(n, fmt::format("{} must be above 0 and at most {}, not {:.6g}", field, with_unit(hi, unit), v),
         fmt::format("{} must be above 0 and at most {}", field, with_unit(hi, unit)));
  return v;
}

long long YamlFields::whole(const YAML::Node& n, const std::string& field, long long lo, long long hi) const {
  const double v = number(n, field);
  if (v < static_cast<double>(lo) || v > static_cast<double>(hi) || std::floor(v) != v)
    fail(n, fmt::format("{} must be a whole number from {} to {}, not {:.6g}", field, lo, hi, v),
         fmt::format("{} must be a whole number from {} to {}", field, lo, hi));
  return static_cast<long long>(v);
}

// yaml-cpp's messages are its own, but a conversion's may carry a key; the
// unquoted forms leave them out.
Error yaml_error(const YAML::Exception& e, const std::string& source) {
  if (dynamic_cast<const YAML::DeepRecursion*>(&e))
    return Error{ErrorKind::invalid_input,
                 fmt::format("{}:{}: nested too deeply to be a file calbench reads", source, e.mark.line + 1),
                 fmt::format("{}: line {}: nested too deeply to be a file calbench reads", source, e.mark.line + 1)};
  if (e.mark.is_null())
    return Error{ErrorKind::invalid_input, fmt::format("{}: not a file calbench reads: {}", source, clip(e.msg, 120)),
                 fmt::format("{}: not a file calbench reads", source)};
  return Error{ErrorKind::invalid_input,
               fmt::format("{}:{}: not valid YAML: {}", source, e.mark.line + 1, clip(e.msg, 120)),
               fmt::format("{}: line {} is not valid YAML", source, e.mark.line + 1)};
}

}  // namespace calbench::core
