// Session journals: whatever reads is what the engine may trust (completed
// steps are named, references well-formed) and dumps back.
#include "bench/session/session.hpp"
#include "core/json_fields.hpp"
#include "fuzz/fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace calbench;
  auto j = bench::parse_journal(fuzz::text(data, size), "journal.jsonl");
  if (!j) return 0;
  for (const auto& r : j->records) {
    if (!bench::journal_record_problem(r).empty()) fuzz::broken("an accepted record the engine cannot read");
    (void)core::dump_json(r);
  }
  return 0;
}
