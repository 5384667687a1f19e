#include "core/version.hpp"

namespace calbench::core {
const char* software_version() {
  return CALBENCH_VERSION;
}
}  // namespace calbench::core
