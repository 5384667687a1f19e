#pragma once
// Reading the fields of a YAML file (profiles, procedures, bench files) so
// that every error names the file, the line and the field. A failure throws
// YamlFieldError, which the file's parser turns into an Error at its edge.
#include <set>
#include <string>

#include <yaml-cpp/yaml.h>

namespace calbench {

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

}  // namespace calbench
