#pragma once
// Where a command's output file goes: `-` is standard output; any other path
// is written by core::write_file_atomically (atomically, or through a device
// or FIFO it names). Every option that names an output file uses this.
#include <string>
#include <string_view>

#include "core/error.hpp"

namespace calbench::cli {

inline bool is_stdout(const std::string& path) {
  return path == "-";
}

Expected<void> write_output(const std::string& path, std::string_view content);

}  // namespace calbench::cli
