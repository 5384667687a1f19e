#pragma once
// Instrument and node profiles by name: NAME.yaml in the data folders (bench/data_files.hpp),
// or a path to a YAML file. Each refuses the other kind with what to do instead.
#include <string>

#include "core/error.hpp"
#include "devices/modbus/profile.hpp"
#include "devices/nodes/serial/node_profile.hpp"

namespace calbench::bench {

Expected<devices::modbus::Profile> load_profile(const std::string& name_or_path);
// A serial node's profile (devices/nodes/serial/node_profile.hpp), found the same way.
Expected<devices::nodes::serial::NodeProfile> load_node_profile(const std::string& name_or_path);

}  // namespace calbench::bench
