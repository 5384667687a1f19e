#include "calib/version.hpp"

namespace calbench {
const char* software_version() { return CALBENCH_VERSION; }
}  // namespace calbench
