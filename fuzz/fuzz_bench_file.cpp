// Bench files (docs/bench-file.md), with the built-in profiles they name.
#include "bench/benchfile/bench_file.hpp"
#include "fuzz/fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace calbench;
  (void)bench::parse_bench_file(fuzz::text(data, size), "fuzz-bench.yaml");
  return 0;
}
