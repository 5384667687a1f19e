#pragma once
// Reading the fields of a YAML file (profiles, procedures, bench files) so
// that every error names the file, the line and the field. A failure throws
// YamlFieldError, which the file's parser turns into an Error at its edge.
#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include <set>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "core/text.hpp"

namespace calbench::core {

struct YamlFieldError {
  std::string message;  // "file:line: what is wrong"
  // The same without a byte of the file: "file: line N: what is wrong" (Error::unquoted).
  std::string unquoted;
};

struct YamlFields {
  const std::string& source;
  // Set by yaml_file_mistakes: each part that fails is recorded here and the
  // file is read on, so `calbench check` lists every mistake at once.
  std::vector<std::string>* mistakes = nullptr;

  // Reads one part of a file that does not depend on the others (a step, an
  // instrument). Without `mistakes` a failure propagates as usual; with it,
  // it is recorded and false returned.
  template <typename F>
  bool part(F&& read) const {
    if (!mistakes) {
      read();
      return true;
    }
    try {
      read();
      return true;
    } catch (const YamlFieldError& e) {
      mistakes->push_back(e.message);
      return false;
    }
  }

  // `what` may quote the file; the error's unquoted form then says only which
  // line is wrong. `plain` is `what` without a byte of the file, where there is one.
  [[noreturn]] void fail(const YAML::Node& n, const std::string& what) const;
  [[noreturn]] void fail(const YAML::Node& n, const std::string& what, const std::string& plain) const;
  // A map whose keys must come from `allowed` (named in the message when not).
  void only(const YAML::Node& map, const std::set<std::string>& allowed, const std::string& what) const;
  // A finite number; integers may be hexadecimal (0x3D), as vendor maps write them.
  double number(const YAML::Node& n, const std::string& field) const;
  double positive(const YAML::Node& n, const std::string& field) const;
  // A number from `lo` to `hi` inclusive; the message gives the range and its unit.
  double in_range(const YAML::Node& n, const std::string& field, double lo, double hi, const char* unit = "") const;
  // Above 0 and at most `hi`.
  double positive_up_to(const YAML::Node& n, const std::string& field, double hi, const char* unit = "") const;
  // A whole number from `lo` to `hi`.
  long long whole(const YAML::Node& n, const std::string& field, long long lo, long long hi) const;
  // "180/32768" or a number.
  double ratio(const YAML::Node& n, const std::string& field) const;
  std::string text(const YAML::Node& n, const std::string& field) const;
  // x, y or z -> 0, 1, 2.
  int axis(const YAML::Node& n, const std::string& field) const;
};

// An Error naming the file and line for anything yaml-cpp throws (syntax,
// nesting past its recursion limit, a key that is not text).
Error yaml_error(const YAML::Exception& e, const std::string& source);

// Loads `text` and hands its root to `parse(fields, root)`, turning field
// errors and YAML syntax errors into an Error that names the file and line.
// Text that is not UTF-8 is refused before it is parsed.
template <typename Parse>
auto parse_yaml_file(const std::string& text, const std::string& source, Parse&& parse)
    -> Expected<decltype(parse(std::declval<const YamlFields&>(), YAML::Node()))> {
  if (auto utf8 = check_utf8_file(text, source); !utf8) return tl::unexpected(utf8.error());
  const YamlFields fields{source};
  try {
    return parse(fields, YAML::Load(text));
  } catch (const YamlFieldError& e) {
    return tl::unexpected(Error{ErrorKind::invalid_input, e.message, e.unquoted});
  } catch (const YAML::Exception& e) {
    return tl::unexpected(yaml_error(e, source));
  }
}

// Every mistake `parse` finds in `text`, its parts read on after one fails
// (YamlFields::part); a file that is not YAML (or not UTF-8) is one mistake.
template <typename Parse>
std::vector<std::string> yaml_file_mistakes(const std::string& text, const std::string& source, Parse&& parse) {
  if (auto utf8 = check_utf8_file(text, source); !utf8) return {utf8.error().message};
  std::vector<std::string> mistakes;
  const YamlFields fields{source, &mistakes};
  try {
    (void)parse(fields, YAML::Load(text));
  } catch (const YamlFieldError& e) {
    mistakes.push_back(e.message);
  } catch (const YAML::Exception& e) {
    mistakes.push_back(yaml_error(e, source).message);
  }
  return mistakes;
}

}  // namespace calbench::core
