// The node kit (firmware/) against a hostile host: the input is a sequence of control requests
// (request u8 | value u16 | length u8 | data), the calibration ones among them, run on a node kit
// that samples between them; and the same bytes as UART commands. A record the kit accepts is
// applied to every frame it then sends. Whatever comes in, the kit writes no byte outside its
// buffers, its frames are whole and CRC-right as the host's parser reads them, and a record it holds
// is one the host's header reader accepts.
#include <array>
#include <vector>

#include "devices/nodes/calibration_record.hpp"
#include "devices/nodes/protocol.hpp"
#include "fuzz/fuzz_support.hpp"

extern "C" {
#include "calbench/calibration.h"
#include "calbench/node.h"
#include "calbench/uart.h"
}

namespace {
const calbench_identity_t kIdentity = {12,     {410, 410, 410}, {2048, 2048, 2048}, {16.4f, 16.4f, 16.4f}, {0, 0, 0},
                                       "fuzz", "fuzz"};
std::uint32_t clock_us(void*) {
  return 42;
}
int start(void*, std::uint16_t) {
  return 0;
}
void stop(void*) {}
int store(void*, const std::uint8_t*, std::uint16_t) {
  return 0;
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace calbench::devices::nodes;
  std::array<calbench_sample_t, 16> ring{};
  calbench_node_t node;
  const calbench_node_config_t config = {&kIdentity, clock_us, start, stop, nullptr, ring.data(), 16, store};
  if (calbench_node_init(&node, &config) != 0) calbench::fuzz::broken("the kit refused a good configuration");
  StreamParser parser;
  std::size_t made = 0;
  std::int16_t n = 0;
  for (std::size_t at = 0; at + 4 <= size;) {
    const std::uint8_t request = data[at];
    const auto value = static_cast<std::uint16_t>(data[at + 1] | (data[at + 2] << 8));
    const std::size_t length = data[at + 3];
    at += 4;
    std::vector<std::uint8_t> buf(length);
    for (std::size_t k = 0; k < length && at + k < size; ++k) buf[k] = data[at + k];
    at += length;
    const int r = calbench_node_control(&node, request, value, buf.data(), static_cast<std::uint16_t>(length));
    if (r > static_cast<int>(length)) calbench::fuzz::broken("an IN request wrote past its wLength");
    // The node samples, and sends what it has.
    for (int k = 0; k < 5; ++k, ++n) {
      const std::int16_t c[6] = {n,     static_cast<std::int16_t>(-n),     static_cast<std::int16_t>(n * 7), 2048,
                                 -2048, static_cast<std::int16_t>(n * 131)};
      if (calbench_node_push(&node, static_cast<std::uint32_t>(n) * 1000u, c, static_cast<std::int16_t>(n)) == 0)
        ++made;
    }
    std::vector<std::uint8_t> out(97);
    for (std::size_t got; (got = calbench_node_read(&node, out.data(), out.size())) > 0;)
      (void)parser.push(std::span<const std::uint8_t>(out.data(), got));
  }
  if (node.out_at != node.out_len) calbench::fuzz::broken("a frame was left half sent with nothing queued");
  if (parser.stats().crc_errors || parser.stats().skipped_bytes || parser.stats().frames != made)
    calbench::fuzz::broken("the kit's frames do not read back whole and CRC-right");
  if (node.cal_length) {
    auto h = decode_record_header(std::span<const std::uint8_t>(node.calibration, node.cal_length));
    if (!h) calbench::fuzz::broken("the kit holds a record the host's header reader refuses");
  }
  // The same bytes as UART commands.
  calbench_node_t other;
  if (calbench_node_init(&other, &config) != 0) calbench::fuzz::broken("the kit refused a good configuration");
  calbench_uart_t uart;
  calbench_uart_init(&uart, &other);
  std::vector<std::uint8_t> sent(64);
  for (std::size_t k = 0; k < size; ++k) {
    calbench_uart_receive(&uart, data[k]);
    while (calbench_uart_transmit(&uart, sent.data(), sent.size()) > 0) {
    }
  }
  return 0;
}
