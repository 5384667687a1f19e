// Instrument profiles (docs/profiles.md): what is accepted decodes and encodes
// every register it defines without overflow. Node profiles (docs/node-profiles.md): what is
// accepted makes a decoder, and its line carries its rate.
#include <vector>

#include "devices/modbus/profile.hpp"
#include "devices/nodes/serial/node_profile.hpp"
#include "fuzz/fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace calbench;
  const auto text = fuzz::text(data, size);
  if (auto n = devices::nodes::serial::parse_node_profile(text, "fuzz-node-profile.yaml")) {
    if (!devices::nodes::serial::make_decoder(*n)) fuzz::broken("a node profile makes no decoder");
    if (n->rate_hz > n->max_rate_hz()) fuzz::broken("a node profile's rate is beyond its line");
  }
  auto p = devices::modbus::parse_profile(text, "fuzz-profile.yaml");
  if (!p) return 0;
  for (const auto& [name, r] : p->registers) {
    const std::vector<std::uint16_t> regs(static_cast<std::size_t>(r.width()), 0xFFFF);
    for (int i = 0; i < r.count; ++i) (void)r.decode(regs, i);
    const std::vector<double> values(static_cast<std::size_t>(r.count), 1e300);
    if (r.encode(values).size() != regs.size()) fuzz::broken("a register encodes to the wrong width", name);
  }
  (void)p->turntable.to_device_speed(2000);
  return 0;
}
