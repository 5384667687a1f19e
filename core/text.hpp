#pragma once
// Text that came from outside (files, devices, the command line) on its way
// into messages, JSON and file names.
//
// - Every file calbench reads as text must be UTF-8: JSON cannot carry other
//   bytes, and a name that is not UTF-8 cannot be shown or stored faithfully.
// - A message quotes at most ~80 characters of what was wrong, so a 1 MB
//   token does not flood the terminal.
#include <cstddef>
#include <optional>
#include <string>
#include <string_view>

#include "core/error.hpp"

namespace calbench::core {

// Byte offset of the first byte that does not belong to well-formed UTF-8
// (overlong forms, surrogates and code points past U+10FFFF included), or
// nullopt when all of `text` is UTF-8.
std::optional<std::size_t> first_invalid_utf8(std::string_view text);

// "SOURCE:LINE: ..." when `text` (a whole file) is not UTF-8.
Expected<void> check_utf8_file(std::string_view text, const std::string& source);

// `text` for a message: quoted, at most `max_chars` characters, control
// characters and bytes that are not UTF-8 escaped (\n, \x00), and when cut,
// "… (N bytes)" after the closing quote.
std::string quote(std::string_view text, std::size_t max_chars = 80);
// The same without the quotes, for values that read better bare (a checksum, a number).
std::string clip(std::string_view text, std::size_t max_chars = 80);

// 1-based line number of byte `offset` in `text`.
std::size_t line_of(std::string_view text, std::size_t offset);

}  // namespace calbench::core
