#pragma once
namespace calbench {
// The version CMake's project() declares; written into every calibration file.
const char* software_version();
}  // namespace calbench
