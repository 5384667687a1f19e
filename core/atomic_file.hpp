#pragma once
// Files are written whole or not at all: a temporary file in the same folder,
// flushed to disk, then renamed over the target. A crash leaves either the old
// file or the new one, never half of one.
#include <filesystem>
#include <string>

#include "core/error.hpp"

namespace calbench::core {

Expected<void> write_file_atomically(const std::filesystem::path& path, const std::string& content);
Expected<std::string> read_text_file(const std::filesystem::path& path);

}  // namespace calbench::core
