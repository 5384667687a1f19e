#pragma once
namespace calbench::core {
// The version CMake's project() declares; written into every calibration file.
const char* software_version();
}  // namespace calbench::core
