#include "app/output.hpp"

#include <cstdio>

#include "core/atomic_file.hpp"

namespace calbench::cli {

Expected<void> write_output(const std::string& path, std::string_view content) {
  if (!is_stdout(path)) return core::write_file_atomically(path, content);
  if (std::fwrite(content.data(), 1, content.size(), stdout) != content.size() || std::fflush(stdout) != 0)
    return fail(ErrorKind::io, "cannot write to standard output");
  return {};
}

}  // namespace calbench::cli
