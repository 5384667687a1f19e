#pragma once
// Reading JSON files that calbench wrote (calibration files, comparisons,
// session manifests and journals) without trusting them: the text may be cut
// short, edited by hand, damaged or hostile.
//
// parse_json never throws. Syntax errors, a number beyond a double (1e400),
// invalid UTF-8 and nesting deeper than kMaxJsonDepth (which would overflow
// the stack of every recursive walk after it) are an Error naming the source
// and the line.
//
// JsonFields reads the fields of a parsed document so that every error names
// the file and the field's path ("manifest.json: field 'bench.seed' must be a
// whole number from 0 to 18446744073709551615"); like YamlFields it throws
// JsonFieldError, which read_json_fields turns into an Error at the parser's edge.
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

#include "core/error.hpp"

namespace calbench::core {

inline constexpr int kMaxJsonDepth = 64;

Expected<nlohmann::json> parse_json(std::string_view text, const std::string& source,
                                    ErrorKind kind = ErrorKind::integrity);

// dump() that never throws: a string that is not UTF-8 (which no input should
// let through) is written with U+FFFD in place of the bad bytes.
std::string dump_json(const nlohmann::json& j, int indent = -1);

struct JsonFieldError {
  std::string message;  // "field 'a.b' must be ..."
};

struct JsonFields {
  // `path` names fields in messages: "" for the root, "bench." inside bench.
  const nlohmann::json& at(const nlohmann::json& j, std::string_view key, std::string_view path) const;
  bool has(const nlohmann::json& j, std::string_view key) const;
  const nlohmann::json& object(const nlohmann::json& j, std::string_view path) const;
  const nlohmann::json& array(const nlohmann::json& j, std::string_view path) const;
  std::string string(const nlohmann::json& j, std::string_view path) const;
  double number(const nlohmann::json& j, std::string_view path) const;  // finite
  // A finite number, or null (written for a value that was not finite): NaN.
  double number_or_null(const nlohmann::json& j, std::string_view path) const;
  std::int64_t integer(const nlohmann::json& j, std::string_view path, std::int64_t lo, std::int64_t hi) const;
  std::uint64_t unsigned_integer(const nlohmann::json& j, std::string_view path) const;
  bool boolean(const nlohmann::json& j, std::string_view path) const;
  [[noreturn]] void fail(std::string_view path, std::string_view what) const;
};

// Runs `read(fields)` and turns a JsonFieldError into an Error of `kind`
// "SOURCE: field ...".
template <typename Read>
auto read_json_fields(const std::string& source, ErrorKind kind, Read&& read)
    -> Expected<decltype(read(std::declval<const JsonFields&>()))> {
  const JsonFields fields;
  try {
    return read(fields);
  } catch (const JsonFieldError& e) {
    return tl::unexpected(Error{kind, source + ": " + e.message});
  }
}

}  // namespace calbench::core
