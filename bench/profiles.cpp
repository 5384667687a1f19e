#include "bench/profiles.hpp"

#include <filesystem>

#include "bench/data_files.hpp"
#include "core/atomic_file.hpp"
#include "core/read_file.hpp"

namespace calbench::bench {
namespace fs = std::filesystem;
namespace modbus = devices::modbus;

Expected<modbus::Profile> load_profile(const std::string& name) {
  fs::path path = name;
  if (name.find('/') == std::string::npos && path.extension() != ".yaml") {
    auto found = find_data_file(DataKind::profiles, name);
    if (!found) return tl::unexpected(found.error());
    path = *found;
  }
  auto text = core::read_text_file(path);
  if (!text) return tl::unexpected(text.error());
  return modbus::parse_profile(*text, path.string());
}

}  // namespace calbench::bench
