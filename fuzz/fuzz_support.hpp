#pragma once
// libFuzzer harnesses: each feeds arbitrary bytes to one parser. A parser may
// refuse the input (an Error) but must never crash, hang, leak, hit undefined
// behaviour or throw; what it accepts must survive what calbench does next
// with it (serialising, writing it back). A broken promise aborts, which is
// how libFuzzer sees a failure.
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

namespace calbench::fuzz {

inline std::string text(const std::uint8_t* data, std::size_t size) {
  return std::string(reinterpret_cast<const char*>(data), size);
}

[[noreturn]] inline void broken(const char* what, const std::string& detail = {}) {
  std::fprintf(stderr, "broken promise: %s %s\n", what, detail.c_str());
  std::abort();
}

}  // namespace calbench::fuzz
