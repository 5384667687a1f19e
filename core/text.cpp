#include "core/text.hpp"

#include <fmt/format.h>

#include <algorithm>

namespace calbench::core {
namespace {

// Length of the UTF-8 sequence starting at text[i], or 0 when it is malformed.
std::size_t sequence_length(std::string_view text, std::size_t i) {
  const auto b = [&](std::size_t k) { return static_cast<unsigned char>(text[k]); };
  const unsigned char c = b(i);
  if (c < 0x80) return 1;
  std::size_t n = 0;
  unsigned lo = 0x80, hi = 0xBF;  // the allowed range of the second byte
  if (c >= 0xC2 && c <= 0xDF)
    n = 2;
  else if (c == 0xE0) {
    n = 3;
    lo = 0xA0;
  } else if (c >= 0xE1 && c <= 0xEC)
    n = 3;
  else if (c == 0xED) {
    n = 3;
    hi = 0x9F;
  }  // no UTF-16 surrogates
  else if (c >= 0xEE && c <= 0xEF)
    n = 3;
  else if (c == 0xF0) {
    n = 4;
    lo = 0x90;
  } else if (c >= 0xF1 && c <= 0xF3)
    n = 4;
  else if (c == 0xF4) {
    n = 4;
    hi = 0x8F;
  }  // nothing past U+10FFFF
  else
    return 0;
  if (i + n > text.size()) return 0;
  if (b(i + 1) < lo || b(i + 1) > hi) return 0;
  for (std::size_t k = 2; k < n; ++k)
    if (b(i + k) < 0x80 || b(i + k) > 0xBF) return 0;
  return n;
}

}  // namespace

std::optional<std::size_t> first_invalid_utf8(std::string_view text) {
  for (std::size_t i = 0; i < text.size();) {
    // Fast path over ASCII.
    if (static_cast<unsigned char>(text[i]) < 0x80) {
      ++i;
      continue;
    }
    const std::size_t n = sequence_length(text, i);
    if (n == 0) return i;
    i += n;
  }
  return std::nullopt;
}

std::size_t line_of(std::string_view text, std::size_t offset) {
  offset = std::min(offset, text.size());
  return 1 +
         static_cast<std::size_t>(std::count(text.begin(), text.begin() + static_cast<std::ptrdiff_t>(offset), '\n'));
}

Expected<void> check_utf8_file(std::string_view text, const std::string& source) {
  const auto bad = first_invalid_utf8(text);
  if (!bad) return {};
  const std::size_t line_start = text.rfind('\n', *bad == 0 ? 0 : *bad - 1);
  const std::size_t column = *bad - (line_start == std::string_view::npos || *bad == 0 ? 0 : line_start + 1) + 1;
  return tl::unexpected(Error{ErrorKind::invalid_input,
                              fmt::format("{}:{}: not UTF-8 text (byte 0x{:02X} at column {}); save the file as UTF-8",
                                          source, line_of(text, *bad), static_cast<unsigned char>(text[*bad]), column),
                              fmt::format("{}: line {} is not UTF-8 text", source, line_of(text, *bad))});
}

std::string quote(std::string_view text, std::size_t max_chars) {
  std::string out = clip(text, max_chars);
  const auto cut = out.rfind("… (");
  // Appended rather than added: GCC 12's -Wrestrict misfires on chains of + at -O3 (GCC bug 105329).
  std::string quoted = "'";
  if (cut != std::string::npos && text.size() > max_chars) {
    quoted.append(out, 0, cut).append("'").append(out, cut, std::string::npos);
    return quoted;
  }
  quoted.append(out).append("'");
  return quoted;
}

std::string clip(std::string_view text, std::size_t max_chars) {
  std::string out;
  std::size_t chars = 0, i = 0;
  for (; i < text.size() && chars < max_chars; ++chars) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    if (c == '\n') {
      out += "\\n";
      ++i;
      continue;
    }
    if (c == '\t') {
      out += "\\t";
      ++i;
      continue;
    }
    if (c == '\r') {
      out += "\\r";
      ++i;
      continue;
    }
    if (c < 0x20 || c == 0x7F) {
      out += fmt::format("\\x{:02X}", c);
      ++i;
      continue;
    }
    if (c < 0x80) {
      out += static_cast<char>(c);
      ++i;
      continue;
    }
    const std::size_t n = sequence_length(text, i);
    if (n == 0) {
      out += fmt::format("\\x{:02X}", c);
      ++i;
      continue;
    }
    out.append(text.substr(i, n));
    i += n;
  }
  if (i < text.size()) out += fmt::format("… ({} bytes)", text.size());
  return out;
}

}  // namespace calbench::core
