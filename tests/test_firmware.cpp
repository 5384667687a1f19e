// The node kit (firmware/, issue 32) built for the host and read by the host's own protocol code:
// its frames parsed by calbench's StreamParser sample for sample, its identity block decoded by
// decode_identity, its ring's drops and a wrapped sequence seen as the host counts them, its
// control requests and STALLs, the bitwise CRC against the table's, and the UART transport's
// replies never inside a frame.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <random>
#include <vector>

#include "devices/nodes/protocol.hpp"
#include "devices/nodes/serial/node_profile.hpp"
#include "devices/nodes/serial/serial_node_stream.hpp"
#include "tests/kit_board.hpp"
#include "tests/uart_replies.hpp"

extern "C" {
#include "calbench/uart.h"
uint16_t bitwise_crc16(const uint8_t* bytes, size_t n);
}

using namespace calbench;
using test::Board;
using test::counts_of;
namespace nodes = calbench::devices::nodes;

TEST(NodeKit, FramesAreTheHostsSampleForSampleInAnySplit) {
  Board b;
  ASSERT_EQ(b.control(CALBENCH_START, 200), 0);
  EXPECT_EQ(b.started_at, 200);
  nodes::StreamParser parser;
  std::vector<nodes::Sample> got;
  for (int i = 0; i < 1000; ++i) {
    const auto c = counts_of(i);
    ASSERT_EQ(calbench_node_push(&b.node, 5000u * static_cast<std::uint32_t>(i), c.data(),
                                 static_cast<std::int16_t>(2500 + i)),
              0);
    if (i % 10 == 9) {
      // Read in 7-byte pieces: frames split across transfers, as a USB or UART transport may.
      const auto bytes = b.drain(7);
      auto s = parser.push(bytes);
      got.insert(got.end(), s.begin(), s.end());
    }
  }
  ASSERT_EQ(got.size(), 1000u);
  for (int i = 0; i < 1000; ++i) {
    const auto& s = got[static_cast<std::size_t>(i)];
    EXPECT_EQ(s.seq, i);
    EXPECT_EQ(s.node_ticks, 5000u * static_cast<std::uint32_t>(i));
    const auto c = counts_of(i);
    EXPECT_TRUE(std::equal(c.begin(), c.end(), s.raw.begin())) << i;
    EXPECT_EQ(s.temp_centi_c, 2500 + i);
  }
  EXPECT_EQ(parser.stats().crc_errors, 0u);
  EXPECT_EQ(parser.stats().gaps, 0u);
  // The kit's frame is the host's encoder's, byte for byte.
  nodes::Sample s;
  s.seq = 65535;
  s.node_ticks = 0xFEDCBA98u;
  s.raw = counts_of(3);
  s.temp_centi_c = -1234;
  std::uint8_t frame[CALBENCH_FRAME_SIZE];
  calbench_encode_frame(frame, s.seq, s.node_ticks, s.raw.data(), s.temp_centi_c);
  EXPECT_EQ(std::vector<std::uint8_t>(frame, frame + CALBENCH_FRAME_SIZE), nodes::encode_frame(s));
}

TEST(NodeKit, AFullRingDropsCountsAndTheHostSeesTheGapAndAWrappedSequenceIsNoGap) {
  Board b(16);
  ASSERT_EQ(b.control(CALBENCH_START, 1000), 0);
  const auto c = counts_of(1);
  int dropped = 0;
  for (int i = 0; i < 40; ++i) dropped += calbench_node_push(&b.node, 0, c.data(), 0) == 1;  // nobody reads
  EXPECT_EQ(dropped, 24);
  EXPECT_EQ(b.node.dropped, 24u);
  EXPECT_EQ(calbench_node_pending(&b.node), 16u);
  nodes::StreamParser parser;
  (void)parser.push(b.drain());
  for (int i = 0; i < 5; ++i) ASSERT_EQ(calbench_node_push(&b.node, 0, c.data(), 0), 0);
  auto after = parser.push(b.drain());
  ASSERT_EQ(after.size(), 5u);
  EXPECT_EQ(after[0].seq, 40);  // the dropped samples' numbers were used
  EXPECT_EQ(parser.stats().gaps, 1u);
  EXPECT_EQ(parser.stats().missing, 24u);
  // 70 000 samples more, read as they come: through 65535 -> 0 without a gap.
  for (int i = 0; i < 70000; ++i) {
    ASSERT_EQ(calbench_node_push(&b.node, 0, c.data(), 0), 0);
    if (i % 8 == 7) (void)parser.push(b.drain());
  }
  (void)parser.push(b.drain());
  EXPECT_EQ(parser.stats().gaps, 1u);
  EXPECT_EQ(parser.stats().frames, 16u + 5u + 70000u);
}

TEST(NodeKit, ControlRequestsAndTheirStalls) {
  Board b;
  std::vector<std::uint8_t> data;
  ASSERT_EQ(b.control(CALBENCH_GET_IDENTITY, 0, &data), static_cast<int>(CALBENCH_IDENTITY_SIZE));
  auto id = nodes::decode_identity(data);
  ASSERT_TRUE(id) << id.error().message;
  EXPECT_EQ(id->model, "kit-test");
  EXPECT_EQ(id->firmware, "0123456789abcdef");
  EXPECT_EQ(id->adc_bits, 12);
  EXPECT_FLOAT_EQ(static_cast<float>(id->accel.sensitivity.y()), 411.5f);
  EXPECT_FLOAT_EQ(static_cast<float>(id->gyro.sensitivity.z()), 0.75f);
  EXPECT_FLOAT_EQ(static_cast<float>(id->gyro.offset.x()), -3.5f);
  // Version 2: the kit's version, what it can do, and no calibration held yet.
  EXPECT_EQ(id->version, 2);
  EXPECT_EQ(id->kit_major, CALBENCH_KIT_VERSION_MAJOR);
  EXPECT_EQ(id->kit_minor, CALBENCH_KIT_VERSION_MINOR);
  EXPECT_EQ(id->capabilities, nodes::kCapCalibration | nodes::kCapCalibratedStream);
  EXPECT_TRUE(id->holds_calibrations());
  EXPECT_FALSE(id->calibration_checksum);
  ASSERT_EQ(b.control(CALBENCH_GET_CLOCK, 0, &data), 4);
  EXPECT_EQ(data, (std::vector<std::uint8_t>{0x40, 0xE2, 0x01, 0x00}));  // 123456
  // Not streaming: a sample is not queued.
  const auto c = counts_of(0);
  EXPECT_EQ(calbench_node_push(&b.node, 0, c.data(), 0), -1);
  EXPECT_EQ(b.control(CALBENCH_START, 0), CALBENCH_STALL);
  EXPECT_EQ(b.control(CALBENCH_START, 10001), CALBENCH_STALL);
  EXPECT_EQ(b.control(0x7F, 0), CALBENCH_STALL);
  b.refuse = true;  // the board cannot sample at this rate
  EXPECT_EQ(b.control(CALBENCH_START, 5000), CALBENCH_STALL);
  EXPECT_EQ(calbench_node_push(&b.node, 0, c.data(), 0), -1);
  b.refuse = false;
  ASSERT_EQ(b.control(CALBENCH_START, 100), 0);
  EXPECT_EQ(calbench_node_push(&b.node, 0, c.data(), 0), 0);
  // A new START drops the old stream's frames; STOP stops sampling.
  ASSERT_EQ(b.control(CALBENCH_START, 100), 0);
  EXPECT_EQ(b.stops, 1);
  EXPECT_EQ(calbench_node_pending(&b.node), 0u);
  ASSERT_EQ(b.control(CALBENCH_STOP, 0), 0);
  EXPECT_EQ(b.stops, 2);
  EXPECT_EQ(calbench_node_push(&b.node, 0, c.data(), 0), -1);
  // A configuration the kit cannot use.
  calbench_node_t n{};
  calbench_node_config_t bad = b.node.config;
  bad.ring_frames = 48;  // not a power of two
  EXPECT_EQ(calbench_node_init(&n, &bad), -1);
  bad.ring_frames = 64;
  bad.clock_us = nullptr;
  EXPECT_EQ(calbench_node_init(&n, &bad), -1);
}

TEST(NodeKit, TheBitwiseCrcIsTheTablesAndTheHosts) {
  std::mt19937 rng(7);
  for (int trial = 0; trial < 200; ++trial) {
    std::vector<std::uint8_t> bytes(static_cast<std::size_t>(rng() % 64));
    for (auto& x : bytes) x = static_cast<std::uint8_t>(rng());
    const auto host = nodes::crc16_ccitt(bytes);
    EXPECT_EQ(calbench_crc16(bytes.data(), bytes.size()), host);
    EXPECT_EQ(bitwise_crc16(bytes.data(), bytes.size()), host);
  }
  const std::uint8_t check[] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
  EXPECT_EQ(calbench_crc16(check, sizeof check), 0x29B1);  // CRC-16/CCITT-FALSE's check value
}

TEST(NodeKitUart, CommandsAreAnsweredBetweenFramesNeverInside) {
  Board b;
  calbench_uart_t uart;
  calbench_uart_init(&uart, &b.node);
  std::vector<std::uint8_t> line;
  const auto send = [&](std::initializer_list<std::uint8_t> bytes) {
    for (auto x : bytes) calbench_uart_receive(&uart, x);
  };
  const auto transmit = [&](std::size_t chunk) {
    std::uint8_t buf[64];
    while (std::size_t n = calbench_uart_transmit(&uart, buf, std::min(chunk, sizeof buf)))
      line.insert(line.end(), buf, buf + n);
  };
  send({'I'});
  transmit(64);
  send({'S', 0xC8, 0x00});  // START 200 Hz
  transmit(64);
  EXPECT_EQ(b.started_at, 200);
  const auto c = counts_of(9);
  for (int i = 0; i < 20; ++i) ASSERT_EQ(calbench_node_push(&b.node, static_cast<std::uint32_t>(i), c.data(), 0), 0);
  // Half a frame out, then a command: its reply waits for the frame's end.
  std::uint8_t head[10];
  ASSERT_EQ(calbench_uart_transmit(&uart, head, sizeof head), 10u);
  line.insert(line.end(), head, head + 10);
  b.now_us = 0x01020304;
  send({'C'});
  transmit(5);
  send({'Q'});  // unknown: stalled, named
  transmit(64);
  send({'P'});
  transmit(64);
  EXPECT_EQ(b.stops, 1);
  nodes::StreamParser parser;
  const auto frames = parser.push(line);
  EXPECT_EQ(frames.size(), 20u);
  EXPECT_EQ(parser.stats().crc_errors, 0u);
  EXPECT_EQ(parser.stats().gaps, 0u);
  const auto r = test::uart_replies_in(line);
  ASSERT_EQ(r.size(), 5u);
  EXPECT_EQ(r[0].request, CALBENCH_GET_IDENTITY);
  EXPECT_EQ(r[0].data.size(), CALBENCH_IDENTITY_SIZE);
  EXPECT_TRUE(nodes::decode_identity(r[0].data));
  EXPECT_EQ(r[1].request, CALBENCH_START);
  EXPECT_EQ(r[1].status, 0);
  EXPECT_EQ(r[2].request, CALBENCH_GET_CLOCK);
  EXPECT_EQ(r[2].data, (std::vector<std::uint8_t>{0x04, 0x03, 0x02, 0x01}));
  // It came after the frame that was half out, whole: the bytes before it are whole frames.
  const std::uint8_t clock_reply[] = {0xA5, 0x5B, CALBENCH_GET_CLOCK};
  const auto at = std::search(line.begin(), line.end(), std::begin(clock_reply), std::end(clock_reply));
  ASSERT_NE(at, line.end());
  EXPECT_EQ((at - line.begin() - (7 + static_cast<long>(CALBENCH_IDENTITY_SIZE)) - 7) % 25,
            0);  // after the identity's and START's replies
  EXPECT_EQ(r[3].request, 'Q');
  EXPECT_EQ(r[3].status, 1);
  EXPECT_EQ(r[4].request, CALBENCH_STOP);
}

// The host's calbench-uart node profile against the kit itself (in process): GET_IDENTITY gives the
// node's model and datasheet, begin() starts it at the profile's rate, every sample arrives as the
// kit was given it, end() stops it.
namespace {
class KitSource final : public nodes::serial::SerialByteSource {
 public:
  explicit KitSource(Board& b) : board_(b) { calbench_uart_init(&uart_, &b.node); }
  Expected<std::vector<std::uint8_t>> read(std::chrono::milliseconds) override {
    // Each read, the node has sampled 4 more times (when streaming) and sends what it can.
    for (int i = 0; i < 4 && board_.node.streaming; ++i, ++pushed_) {
      const auto c = counts_of(pushed_);
      (void)calbench_node_push(&board_.node, 5000u * static_cast<std::uint32_t>(pushed_), c.data(), 2000);
    }
    std::vector<std::uint8_t> out(512);
    out.resize(calbench_uart_transmit(&uart_, out.data(), out.size()));
    return out;
  }
  Expected<void> write(std::span<const std::uint8_t> bytes) override {
    for (auto x : bytes) calbench_uart_receive(&uart_, x);
    return {};
  }
  std::string describe() const override { return "the kit in process"; }

 private:
  Board& board_;
  calbench_uart_t uart_;
  int pushed_ = 0;
};
}  // namespace

TEST(NodeKitUart, TheHostsCalbenchUartProfileReadsTheKit) {
  Board b;
  auto profile = nodes::serial::parse_node_profile(
      "model: calbench-uart\nnode: calbench-uart\nsource: test\nserial: {baud: 115200}\nrate_hz: 200\n", "p.yaml");
  ASSERT_TRUE(profile) << profile.error().message;
  double now = 0;
  nodes::serial::SerialNodeStream stream(
      *profile, std::make_unique<KitSource>(b), [&] { return now += 0.001; }, "KIT0001");
  auto id = stream.identity();
  ASSERT_TRUE(id) << id.error().message;
  EXPECT_EQ(id->serial, "KIT0001");
  EXPECT_EQ(id->model, "kit-test");
  EXPECT_NEAR(id->accel.sensitivity.x(), 410.5, 1e-4);
  ASSERT_TRUE(stream.begin({}, 0));
  EXPECT_EQ(b.started_at, 200);
  while (stream.samples() < 200) ASSERT_TRUE(stream.poll(std::chrono::milliseconds(0)));
  const auto timed = stream.timed();
  for (std::size_t k = 0; k < 200; ++k) {
    const auto c = counts_of(static_cast<int>(k));
    for (std::size_t a = 0; a < 6; ++a) ASSERT_EQ(timed[k].counts[a], c[a]) << "sample " << k;
    EXPECT_DOUBLE_EQ(*timed[k].temp_c, 20.0);
  }
  EXPECT_EQ(stream.stats().bad_checksums, 0u);
  EXPECT_EQ(stream.stats().gaps, 0u);
  EXPECT_TRUE(stream.has_device_time());
  ASSERT_TRUE(stream.end());
  EXPECT_EQ(b.stops, 1);
  // A node that refuses the rate is named.
  Board refusing;
  refusing.refuse = true;
  nodes::serial::SerialNodeStream other(
      *profile, std::make_unique<KitSource>(refusing), [&] { return now += 0.001; }, "KIT0002");
  auto started = other.begin({}, 0);
  ASSERT_FALSE(started);
  EXPECT_NE(started.error().message.find("node KIT0002 (calbench-uart on the kit in process): the node refused 'S' at "
                                         "200 Hz (STALL)"),
            std::string::npos)
      << started.error().message;
}
