#include "core/json_fields.hpp"

#include <fmt/format.h>

#include <cmath>
#include <limits>

#include "core/text.hpp"

namespace calbench::core {
using nlohmann::json;

namespace {

// Nesting depth is checked before parsing: nlohmann's parser is iterative,
// but dump(), comparisons and our readers recurse.
std::optional<std::size_t> too_deep_at(std::string_view text) {
  int depth = 0;
  bool in_string = false, escaped = false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (in_string) {
      if (escaped)
        escaped = false;
      else if (c == '\\')
        escaped = true;
      else if (c == '"')
        in_string = false;
      continue;
    }
    if (c == '"')
      in_string = true;
    else if (c == '[' || c == '{') {
      if (++depth > kMaxJsonDepth) return i;
    } else if (c == ']' || c == '}') {
      --depth;
    }
  }
  return std::nullopt;
}

std::string field(std::string_view path) {
  return path.empty() ? "the document" : fmt::format("field '{}'", path);
}

}  // namespace

Expected<json> parse_json(std::string_view text, const std::string& source, ErrorKind kind) {
  if (const auto deep = too_deep_at(text))
    return fail(kind, fmt::format("{}:{}: JSON nested more than {} levels deep; this is not a file calbench wrote",
                                  source, line_of(text, *deep), kMaxJsonDepth));
  try {
    return json::parse(text);
  } catch (const json::parse_error& e) {
    const std::size_t at = e.byte > 0 ? e.byte - 1 : 0;
    std::string what = e.what();
    // "[json.exception.parse_error.101] parse error at line 1, column 2: syntax error ..." -> the part after ": "
    if (const auto p = what.find("error while parsing"); p != std::string::npos)
      what = what.substr(p);
    else if (const auto q = what.rfind(": "); q != std::string::npos)
      what = what.substr(q + 2);
    return fail(kind, fmt::format("{}:{}: not valid JSON (byte {}: {}): the file is damaged or cut short", source,
                                  line_of(text, at), e.byte, clip(what, 160)));
  } catch (const json::out_of_range& e) {
    // 406: "number overflow parsing '1e400'"
    std::string what = e.what();
    std::size_t line = 0;
    if (const auto q = what.find('\''); q != std::string::npos) {
      const std::string token = what.substr(q + 1, what.size() - q - 2);
      if (const auto at = text.find(token); at != std::string_view::npos) line = line_of(text, at);
      what = fmt::format("the number {} is beyond the range of a double", quote(token, 40));
    }
    return fail(kind, line ? fmt::format("{}:{}: {}", source, line, what) : fmt::format("{}: {}", source, what));
  } catch (const json::exception& e) {
    return fail(kind, fmt::format("{}: not valid JSON: {}", source, e.what()));
  }
}

std::string dump_json(const json& j, int indent) {
  return j.dump(indent, ' ', false, json::error_handler_t::replace);
}

void JsonFields::fail(std::string_view path, std::string_view what) const {
  throw JsonFieldError{fmt::format("{} {}", field(path), what)};
}

bool JsonFields::has(const json& j, std::string_view key) const {
  return j.is_object() && j.contains(key);
}

const json& JsonFields::at(const json& j, std::string_view key, std::string_view path) const {
  if (!j.is_object()) fail(path.empty() ? path : path.substr(0, path.size() - 1), "must be an object");
  const auto it = j.find(key);
  if (it == j.end()) throw JsonFieldError{fmt::format("missing field '{}{}'", path, key)};
  return *it;
}

const json& JsonFields::object(const json& j, std::string_view path) const {
  if (!j.is_object()) fail(path, "must be an object");
  return j;
}

const json& JsonFields::array(const json& j, std::string_view path) const {
  if (!j.is_array()) fail(path, "must be an array");
  return j;
}

std::string JsonFields::string(const json& j, std::string_view path) const {
  if (!j.is_string()) fail(path, "must be a string");
  return j.get<std::string>();
}

double JsonFields::number(const json& j, std::string_view path) const {
  if (!j.is_number()) fail(path, "must be a number");
  const double v = j.get<double>();
  if (!std::isfinite(v)) fail(path, "must be a finite number");
  return v;
}

double JsonFields::number_or_null(const json& j, std::string_view path) const {
  if (j.is_null()) return std::numeric_limits<double>::quiet_NaN();
  return number(j, path);
}

std::int64_t JsonFields::integer(const json& j, std::string_view path, std::int64_t lo, std::int64_t hi) const {
  const auto range = [&] { return fmt::format("must be a whole number from {} to {}", lo, hi); };
  if (j.is_number_unsigned()) {
    const auto v = j.get<std::uint64_t>();
    if (v > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max()) || static_cast<std::int64_t>(v) > hi ||
        static_cast<std::int64_t>(v) < lo)
      fail(path, range());
    return static_cast<std::int64_t>(v);
  }
  if (j.is_number_integer()) {
    const auto v = j.get<std::int64_t>();
    if (v < lo || v > hi) fail(path, range());
    return v;
  }
  fail(path, range());
}

std::uint64_t JsonFields::unsigned_integer(const json& j, std::string_view path) const {
  if (j.is_number_unsigned()) return j.get<std::uint64_t>();
  if (j.is_number_integer() && j.get<std::int64_t>() >= 0) return static_cast<std::uint64_t>(j.get<std::int64_t>());
  fail(path, "must be a whole number from 0 to 18446744073709551615");
}

bool JsonFields::boolean(const json& j, std::string_view path) const {
  if (!j.is_boolean()) fail(path, "must be true or false");
  return j.get<bool>();
}

}  // namespace calbench::core
