// Session manifests: a manifest that reads writes back to one that reads the same.
#include "bench/session/manifest.hpp"
#include "core/json_fields.hpp"
#include "fuzz/fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace calbench;
  auto j = core::parse_json(fuzz::text(data, size), "manifest.json");
  if (!j) return 0;
  auto m = bench::manifest_from_json(*j, "manifest.json");
  if (!m) return 0;
  auto back = bench::manifest_from_json(bench::to_json(*m), "back.json");
  if (!back) fuzz::broken("a manifest written back does not read", back.error().message);
  if (back->nodes.size() != m->nodes.size()) fuzz::broken("a manifest written back lost nodes");
  return 0;
}
