#include "devices/nodes/serial/text_lines.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <cmath>

namespace calbench::devices::nodes::serial {

std::optional<std::string> TextLinesFormat::validate() const {
  if (delimiter != "whitespace" && delimiter.size() != 1)
    return fmt::format("delimiter must be one character or \"whitespace\", not \"{}\"", delimiter);
  static const char* kNames[] = {"ax", "ay", "az", "gx", "gy", "gz"};
  for (std::size_t k = 0; k < channels.size(); ++k) {
    const auto& c = channels[k];
    if (!c.index && c.name.empty())
      return fmt::format("channel {} has no column (a number or a header name)", kNames[k]);
    if (c.index && (*c.index < 0 || *c.index > 63))
      return fmt::format("channel {}: column {} is not 0..63", kNames[k], *c.index);
    if (!c.name.empty() && !header && labels.empty())
      return fmt::format("channel {} is named '{}' but the format has no header and no labels", kNames[k], c.name);
    if (!labels.empty() && c.index)
      return fmt::format("channel {}: with labelled fields a column is named by its label, not numbered", kNames[k]);
    if (!std::isfinite(c.scale) || c.scale == 0)
      return fmt::format("channel {}: scale must be a non-zero number", kNames[k]);
  }
  if (header && !labels.empty()) return std::string("a header and labelled fields: a line says its names one way");
  if (labels.size() > 4 ||
      (!labels.empty() && (labels == delimiter || labels.find_first_of("\r\n") != std::string::npos)))
    return fmt::format("labels '{}' must be 1-4 characters, neither the delimiter nor a line end", labels);
  for (const auto* c : {time ? &*time : nullptr, temperature ? &*temperature : nullptr})
    if (c && !labels.empty() && c->index)
      return std::string("with labelled fields the time and temperature columns are named by their labels");
  if (!(time_unit_s > 0)) return std::string("the time unit must be positive");
  if (prefix.size() > 64) return std::string("the prefix is longer than 64 characters");
  return std::nullopt;
}

TextLinesDecoder::TextLinesDecoder(TextLinesFormat format) : format_(std::move(format)) {}

std::vector<SerialSample> TextLinesDecoder::push(std::span<const std::uint8_t> bytes) {
  std::vector<SerialSample> out;
  for (const std::uint8_t b : bytes) {
    if (b == '\n') {
      if (overlong_) {
        ++stats_.unparsable_lines;
        overlong_ = false;
      } else {
        std::string_view l(partial_);
        if (!l.empty() && l.back() == '\r') l.remove_suffix(1);
        line(l, out);
      }
      partial_.clear();
      continue;
    }
    if (overlong_) continue;
    if (partial_.size() >= kMaxTextLine) {
      overlong_ = true;
      partial_.clear();
      continue;
    }
    partial_.push_back(static_cast<char>(b));
  }
  return out;
}

namespace {
std::vector<std::string_view> split(std::string_view s, const std::string& delimiter) {
  std::vector<std::string_view> fields;
  if (delimiter == "whitespace") {
    std::size_t i = 0;
    while (i < s.size()) {
      while (i < s.size() && (s[i] == ' ' || s[i] == '\t')) ++i;
      if (i >= s.size()) break;
      const std::size_t j = s.find_first_of(" \t", i);
      fields.push_back(s.substr(i, j == std::string_view::npos ? std::string_view::npos : j - i));
      i = j == std::string_view::npos ? s.size() : j;
    }
    return fields;
  }
  const char d = delimiter[0];
  std::size_t i = 0;
  while (true) {
    const std::size_t j = s.find(d, i);
    fields.push_back(s.substr(i, j == std::string_view::npos ? std::string_view::npos : j - i));
    if (j == std::string_view::npos) break;
    i = j + 1;
  }
  return fields;
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

std::optional<double> number(std::string_view s) {
  s = trim(s);
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  double v = 0;
  const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || p != s.data() + s.size() || s.empty() || !std::isfinite(v)) return std::nullopt;
  return v;
}
}  // namespace

std::optional<int> TextLinesDecoder::column_of(const TextColumn& c) const {
  if (c.index) return c.index;
  const auto it = std::find(names_.begin(), names_.end(), c.name);
  if (it == names_.end()) return std::nullopt;
  return static_cast<int>(it - names_.begin());
}

void TextLinesDecoder::line(std::string_view text, std::vector<SerialSample>& out) {
  if (trim(text).empty()) return;  // blank lines say nothing
  if (!format_.prefix.empty()) {
    if (text.substr(0, format_.prefix.size()) != format_.prefix) {
      ++stats_.frames;
      ++stats_.ignored_frames;  // another message of the sketch
      return;
    }
    text.remove_prefix(format_.prefix.size());
  }
  const auto fields = split(text, format_.delimiter);
  // A header: the first line, or a line whose first field is not a number (the sketch restarted).
  if (format_.header && (names_.empty() || !number(fields.front()))) {
    if (std::all_of(fields.begin(), fields.end(), [](std::string_view f) { return !number(f); })) {
      // A header only when it names every column the format reads by name (else it is noise).
      std::vector<std::string> names;
      for (const auto f : fields) names.emplace_back(trim(f));
      auto named = [&](const TextColumn& c) {
        return c.index || std::find(names.begin(), names.end(), c.name) != names.end();
      };
      const bool all = std::all_of(format_.channels.begin(), format_.channels.end(), named) &&
                       (!format_.time || named(*format_.time)) && (!format_.temperature || named(*format_.temperature));
      if (!all) {
        ++stats_.unparsable_lines;
        return;
      }
      names_ = std::move(names);
      ++stats_.frames;
      ++stats_.ignored_frames;
      return;
    }
    if (names_.empty()) {  // samples before any header cannot be read by name
      ++stats_.unparsable_lines;
      return;
    }
  }
  // Labelled fields: each read by its label (a field without the separator names nothing).
  auto labelled = [&](const std::string& name) -> std::optional<std::string_view> {
    for (const auto f : fields) {
      const auto at = f.find(format_.labels);
      if (at != std::string_view::npos && trim(f.substr(0, at)) == name) return f.substr(at + format_.labels.size());
    }
    return std::nullopt;
  };
  auto field = [&](const TextColumn& c) -> std::optional<double> {
    std::optional<double> v;
    if (!format_.labels.empty()) {
      if (const auto text = labelled(c.name)) v = number(*text);
    } else {
      const auto at = column_of(c);
      if (!at || static_cast<std::size_t>(*at) >= fields.size()) return std::nullopt;
      v = number(fields[static_cast<std::size_t>(*at)]);
    }
    if (!v) return std::nullopt;
    return *v * c.scale;
  };
  SerialSample s;
  for (std::size_t k = 0; k < 6; ++k) {
    const auto v = field(format_.channels[k]);
    if (!v) {
      ++stats_.unparsable_lines;
      return;
    }
    s.values[k] = *v;
  }
  if (format_.time) {
    const auto t = field(*format_.time);
    if (!t) {
      ++stats_.unparsable_lines;
      return;
    }
    s.device_time_s = *t * format_.time_unit_s;
  }
  if (format_.temperature) s.temp_c = field(*format_.temperature);
  ++stats_.frames;
  ++stats_.samples;
  out.push_back(s);
}

}  // namespace calbench::devices::nodes::serial
