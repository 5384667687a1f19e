// Procedure files (docs/procedures.md): every accepted procedure has named,
// file-safe steps and bounded settle and capture parameters.
#include "bench/procedure/procedure.hpp"
#include "core/file_name.hpp"
#include "fuzz/fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace calbench;
  auto p = bench::parse_procedure(fuzz::text(data, size), "fuzz.yaml");
  if (!p) return 0;
  for (const auto& s : p->steps) {
    if (!core::file_name_problem(s.name).empty()) fuzz::broken("a step name that cannot be a folder", s.name);
    if (!(s.settle.timeout_s > 0 && s.settle.timeout_s <= bench::kLimits.timeout_s))
      fuzz::broken("an unbounded timeout");
    if (!(s.settle.still_hold_s >= 0 && s.settle.still_hold_s <= bench::kLimits.still_hold_s))
      fuzz::broken("an unbounded hold");
  }
  return 0;
}
