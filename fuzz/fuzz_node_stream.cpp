// The node protocol (docs/node-protocol.md): a byte stream cut into pieces at
// arbitrary points, and identity blocks.
#include <algorithm>

#include "devices/nodes/protocol.hpp"
#include "fuzz/fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace calbench::devices::nodes;
  StreamParser whole, pieces;
  const auto all = whole.push(std::span<const std::uint8_t>(data, size));
  std::size_t got = 0;
  // The first byte chooses the piece size, so splits fall everywhere.
  const std::size_t step = size ? 1 + data[0] % 31 : 1;
  for (std::size_t at = 0; at < size; at += step)
    got += pieces.push(std::span<const std::uint8_t>(data + at, std::min(step, size - at))).size();
  if (got != all.size()) calbench::fuzz::broken("the frames found depend on how the stream was cut");
  // A frame found re-encodes to itself.
  for (const auto& s : all) {
    StreamParser again;
    const auto back = again.push(encode_frame(s));
    if (back.size() != 1 || back[0].raw != s.raw || back[0].node_ticks != s.node_ticks)
      calbench::fuzz::broken("a decoded frame does not encode back to itself");
  }
  (void)decode_identity(std::span<const std::uint8_t>(data, size));
  return 0;
}
