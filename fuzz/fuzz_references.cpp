// The references YAML (docs/references-format.md); what it accepts is written
// back with to_yaml and must read again with the same segments.
#include "calib/references.hpp"
#include "fuzz/fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace calbench;
  auto refs = calib::parse_references(fuzz::text(data, size), "fuzz.refs.yaml");
  if (!refs) return 0;
  auto again = calib::parse_references(calib::to_yaml(*refs), "back.refs.yaml");
  if (!again) fuzz::broken("references written back do not read", again.error().message);
  if (again->segments.size() != refs->segments.size()) fuzz::broken("references written back lost segments");
  return 0;
}
