#pragma once
// The one gate for names that become file or folder names: node serials (from
// a USB iSerial, a references file or --serial), procedure step names (capture
// folders), segment names and method tags. A name that passes stays inside
// the folder it is joined to and is a valid name on Linux, on the FAT/exFAT
// sticks sessions are carried on, and in a shell:
//
//   1–100 bytes of UTF-8, no control characters, none of / \ : * ? " < > |,
//   not starting with '.' (hidden; our temporary files) or '-' (read as an
//   option), not ending in '.' or ' '.
//
// Names that fail are refused with the reason rather than rewritten: two
// different serials must never share a calibration file.
#include <cstddef>
#include <filesystem>
#include <string>
#include <string_view>

#include "core/error.hpp"

namespace calbench::core {

inline constexpr std::size_t kMaxNameBytes = 100;

// Empty when `name` is usable as a file name; otherwise why not
// ("contains '/'", "is 300 bytes long (at most 100)").
std::string file_name_problem(std::string_view name);

// An invalid_input error "WHAT 'NAME' cannot be a file name: REASON" unless
// the name is usable.
Expected<void> check_file_name(std::string_view name, std::string_view what);

// A folder as a user types it, normalised and without a trailing slash
// ("s1/" is the folder s1, "./a//b/" is a/b), so that filename() is its name.
std::filesystem::path folder_path(const std::filesystem::path& typed);

}  // namespace calbench::core
