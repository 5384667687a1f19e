#pragma once
// Instrument profiles by name: NAME.yaml in the data folders (bench/data_files.hpp),
// or a path to a YAML file.
#include <string>

#include "core/error.hpp"
#include "devices/modbus/profile.hpp"

namespace calbench::bench {

Expected<devices::modbus::Profile> load_profile(const std::string& name_or_path);

}  // namespace calbench::bench
