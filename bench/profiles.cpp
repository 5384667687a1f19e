#include "bench/profiles.hpp"

#include <fmt/format.h>

#include <filesystem>

#include "bench/data_files.hpp"
#include "core/atomic_file.hpp"
#include "core/read_file.hpp"

namespace calbench::bench {
namespace fs = std::filesystem;
namespace modbus = devices::modbus;
namespace serial = devices::nodes::serial;

namespace {
// A node's profile file or an instrument's, by its `node:` key.
bool names_a_node_profile(const std::string& name) {
  auto path = find_data_file(DataKind::profiles, name);
  if (!path) return false;
  auto text = core::read_text_file(*path);
  return text && serial::is_node_profile(*text);
}

Expected<std::pair<fs::path, std::string>> profile_text(const std::string& name, bool node) {
  fs::path path = name;
  if (name.find('/') == std::string::npos && path.extension() != ".yaml") {
    auto found = find_data_file(DataKind::profiles, name,
                                [node](const std::string& n) { return names_a_node_profile(n) == node; });
    if (!found) return tl::unexpected(found.error());
    path = *found;
  }
  auto text = core::read_text_file(path);
  if (!text) return tl::unexpected(text.error());
  return std::pair{path, std::move(*text)};
}
}  // namespace

Expected<modbus::Profile> load_profile(const std::string& name) {
  auto t = profile_text(name, false);
  if (!t) return tl::unexpected(t.error());
  if (serial::is_node_profile(t->second))
    return fail(ErrorKind::invalid_input,
                fmt::format("{}: a node's profile, not an instrument's: a bench file names it under "
                            "`nodes: {{serial: [{{port: …, profile: {}}}]}}` (docs/node-profiles.md)",
                            t->first.string(), name));
  return modbus::parse_profile(t->second, t->first.string());
}

Expected<serial::NodeProfile> load_node_profile(const std::string& name) {
  auto t = profile_text(name, true);
  if (!t) return tl::unexpected(t.error());
  if (!serial::is_node_profile(t->second))
    return fail(ErrorKind::invalid_input,
                fmt::format("{}: an instrument's profile, not a node's (a node's has `node: text-lines`, "
                            "`witmotion-0x55` or `mavlink2`)",
                            t->first.string()));
  return serial::parse_node_profile(t->second, t->first.string());
}

}  // namespace calbench::bench
