#include "core/yaml_fields.hpp"

#include <cmath>

#include <fmt/format.h>

namespace calbench::core {

void YamlFields::fail(const YAML::Node& n, const std::string& what) const {
  throw YamlFieldError{fmt::format("{}:{}: {}", source, n.Mark().line + 1, what)};
}

void YamlFields::only(const YAML::Node& map, const std::set<std::string>& allowed, const std::string& what) const {
  if (!map.IsMap()) fail(map, what + " must be a map");
  for (const auto& kv : map) {
    const auto k = kv.first.as<std::string>();
    if (!allowed.count(k)) {
      std::string list;
      for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
      fail(kv.first, fmt::format("unknown field '{}' in {} (allowed: {})", k, what, list));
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
    fail(n, fmt::format("{} must be a number, not '{}'", field, s));
  }
}

double YamlFields::positive(const YAML::Node& n, const std::string& field) const {
  const double v = number(n, field);
  if (!(v > 0)) fail(n, field + " must be positive");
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
  if (!n || !n.IsScalar() || n.Scalar().empty()) fail(n, field + " must be text");
  return n.Scalar();
}

int YamlFields::axis(const YAML::Node& n, const std::string& field) const {
  const std::string a = n.IsScalar() ? n.Scalar() : "";
  if (a == "x") return 0;
  if (a == "y") return 1;
  if (a == "z") return 2;
  fail(n, fmt::format("{} must be x, y or z, not '{}'", field, a));
}

}  // namespace calbench::core
