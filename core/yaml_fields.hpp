#pragma once
// Reading the fields of a YAML file (profiles, procedures, bench files) so
// that every error names the file, the line and the field. A failure throws
// YamlFieldError, which the file's parser turns into an Error at its edge.
#include <set>
#include <string>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include "core/error.hpp"

namespace calbench::core {

struct YamlFieldError {
  std::string message;  // "file:line: what is wrong"
};

struct YamlFields {
  const std::string& source;

  [[noreturn]] void fail(const YAML::Node& n, const std::string& what) const;
  // A map whose keys must come from `allowed` (named in the message when not).
  void only(const YAML::Node& map, const std::set<std::string>& allowed, const std::string& what) const;
  // A finite number; integers may be hexadecimal (0x3D), as vendor maps write them.
  double number(const YAML::Node& n, const std::string& field) const;
  double positive(const YAML::Node& n, const std::string& field) const;
  // "180/32768" or a number.
  double ratio(const YAML::Node& n, const std::string& field) const;
  std::string text(const YAML::Node& n, const std::string& field) const;
  // x, y or z -> 0, 1, 2.
  int axis(const YAML::Node& n, const std::string& field) const;
};

// Loads `text` and hands its root to `parse(fields, root)`, turning field
// errors and YAML syntax errors into an Error that names the file and line.
template <typename Parse>
auto parse_yaml_file(const std::string& text, const std::string& source, Parse&& parse)
    -> Expected<decltype(parse(std::declval<const YamlFields&>(), YAML::Node()))> {
  const YamlFields fields{source};
  try {
    return parse(fields, YAML::Load(text));
  } catch (const YamlFieldError& e) {
    return fail(ErrorKind::invalid_input, e.message);
  } catch (const YAML::Exception& e) {
    return fail(ErrorKind::invalid_input, fmt::format("{}:{}: not valid YAML: {}", source, e.mark.line + 1, e.msg));
  }
}

}  // namespace calbench::core
