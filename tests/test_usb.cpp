// The libusb driver against emulated USB nodes (umockdev): enumerate,
// identity, stream, STALL, timeout and unplug, with the real libusb code.
// Runs under `umockdev-wrapper` (CTest does that).
#include <fmt/format.h>
#include <gtest/gtest.h>

#include "devices/nodes/capture.hpp"
#include "devices/nodes/usb_link.hpp"
#include "tests/usb_mock.hpp"

using namespace calbench;
using namespace calbench::devices;
using namespace std::chrono_literals;

namespace {

struct Bench {
  test::MockUsbBus bus;
  std::vector<std::shared_ptr<sim::SimNode>> sims;
  explicit Bench(int n) {
    // The emulated nodes' clocks run on the same steady clock the driver stamps with.
    sims = sim::make_sim_nodes(n, 21, [] {
      return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
    });
    for (auto& s : sims) bus.add_node(s);
  }
};

class Usb : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!test::MockUsbBus::in_mock_environment()) GTEST_SKIP() << "run under umockdev-wrapper (ctest does)";
  }
};

}  // namespace

TEST_F(Usb, EnumeratesByVidPidAndSerialAndReadsIdentity) {
  Bench b(3);
  // (umockdev serves one open handle per emulated device: each scope closes its nodes.)
  {
    auto nodes = nodes::open_usb_nodes({});
    ASSERT_TRUE(nodes) << nodes.error().message;
    ASSERT_EQ(nodes->links.size(), 3u);
    std::vector<std::string> serials;
    for (auto& l : nodes->links) {
      auto id = l->identity();
      ASSERT_TRUE(id) << id.error().message;
      serials.push_back(id->serial);
      EXPECT_EQ(id->model, "simnode-1");
      EXPECT_EQ(id->adc_bits, 12);
      EXPECT_NEAR(id->accel.sensitivity[0], 409.6, 1e-3);
      EXPECT_NEAR(id->gyro.offset[2], 2048, 1e-3);
    }
    std::sort(serials.begin(), serials.end());
    EXPECT_EQ(serials, (std::vector<std::string>{"SIM0001", "SIM0002", "SIM0003"}));
  }
  {
    nodes::UsbOptions only;
    only.serials = {"SIM0002"};
    auto one = nodes::open_usb_nodes(only);
    ASSERT_TRUE(one);
    ASSERT_EQ(one->links.size(), 1u);
    EXPECT_EQ(one->links[0]->identity()->serial, "SIM0002");
  }
  {
    nodes::UsbOptions other;
    other.pid = 0x0002;
    auto none = nodes::open_usb_nodes(other);
    ASSERT_TRUE(none);
    EXPECT_TRUE(none->links.empty());
  }
}

TEST_F(Usb, StreamsWithTransfersInFlightAndSynchronises) {
  Bench b(2);
  auto nodes = nodes::open_usb_nodes({});
  ASSERT_TRUE(nodes) << nodes.error().message;
  std::vector<nodes::NodeLink*> links;
  for (auto& l : nodes->links) links.push_back(l.get());
  nodes::CaptureOptions o;
  o.rate_hz = 1000;
  o.samples = 800;
  auto caps = nodes::capture(links, o, {}, core::real_clock());
  for (std::size_t i = 0; i < caps.size(); ++i) {
    ASSERT_FALSE(caps[i].error) << caps[i].error->message;
    EXPECT_EQ(caps[i].samples.size(), 800u);
    EXPECT_EQ(caps[i].stats.gaps, 0u);
    EXPECT_EQ(caps[i].stats.bad_checksums, 0u);
    EXPECT_LT(caps[i].clock.uncertainty_s, 5e-3);
  }
}

TEST_F(Usb, StallIsANamedErrorAndABulkStallIsCleared) {
  Bench b(1);
  auto nodes = nodes::open_usb_nodes({});
  ASSERT_TRUE(nodes);
  auto& link = *nodes->links[0];
  b.bus.set_faults(0, {static_cast<int>(nodes::Request::start), std::nullopt, 0});
  auto r = link.start(1000);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, ErrorKind::device_exception);
  EXPECT_EQ(r.error().message, "node SIM0001 (USB): START failed: LIBUSB_ERROR_PIPE");
  b.bus.set_faults(0, {std::nullopt, std::nullopt, 3});  // three bulk reads STALL, then data flows
  std::vector<nodes::NodeLink*> links = {&link};
  nodes::CaptureOptions o;
  o.samples = 300;
  auto caps = nodes::capture(links, o, {}, core::real_clock());
  ASSERT_FALSE(caps[0].error) << caps[0].error->message;
  EXPECT_EQ(caps[0].samples.size(), 300u);
  EXPECT_EQ(caps[0].stats.gaps, 0u);  // nothing lost to the stalls
}

TEST_F(Usb, ControlTimeoutIsANamedError) {
  Bench b(1);
  nodes::UsbOptions o;
  o.control_timeout = 150ms;
  auto nodes = nodes::open_usb_nodes(o);
  ASSERT_TRUE(nodes);
  b.bus.set_faults(0, {std::nullopt, static_cast<int>(nodes::Request::get_clock), 0});
  const auto t0 = std::chrono::steady_clock::now();
  auto x = nodes->links[0]->exchange_clock();
  ASSERT_FALSE(x);
  EXPECT_EQ(x.error().kind, ErrorKind::timeout);
  EXPECT_EQ(x.error().message, "node SIM0001 (USB): GET_CLOCK failed: LIBUSB_ERROR_TIMEOUT");
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 2s);
}

TEST_F(Usb, UnpluggedNodeFailsAloneWhileTheOthersGoOn) {
  Bench b(2);
  auto nodes = nodes::open_usb_nodes({});
  ASSERT_TRUE(nodes);
  std::vector<nodes::NodeLink*> links;
  for (auto& l : nodes->links) links.push_back(l.get());
  std::size_t victim = 0;
  for (std::size_t i = 0; i < links.size(); ++i)
    if (links[i]->identity()->serial == "SIM0002") victim = i;
  nodes::CaptureOptions o;
  o.samples = 600;
  std::size_t seen = 0;
  auto caps = nodes::capture(
      links, o,
      [&](std::size_t i, const nodes::StreamSample&) {
        if (i == victim && ++seen == 200) b.bus.unplug(1);  // SIM0002 is the second emulated node
      },
      core::real_clock());
  ASSERT_TRUE(caps[victim].error);
  EXPECT_EQ(caps[victim].error->kind, ErrorKind::connection);
  // Said while it streams ("node SIM0002 (USB): unplugged while streaming"), or, on a loaded machine
  // where its last frames came in one late burst, when it is stopped ("… STOP failed: … (unplugged)").
  EXPECT_EQ(caps[victim].error->message.rfind("node SIM0002 (USB): ", 0), 0u) << caps[victim].error->message;
  EXPECT_NE(caps[victim].error->message.find("unplugged"), std::string::npos) << caps[victim].error->message;
  EXPECT_GE(caps[victim].samples.size(), 200u);
  const std::size_t other = 1 - victim;
  ASSERT_FALSE(caps[other].error) << caps[other].error->message;
  EXPECT_EQ(caps[other].samples.size(), 600u);
}

// The node kit (firmware/, built for the host) as the device behind umockdev: the libusb driver lists
// it, reads its identity, streams it, and every count it records is one the kit was given, in order;
// a burst its full ring dropped is the gap the host counts, and its sequence wraps without one.
TEST_F(Usb, TheNodeKitIsADeviceTheDriverListsAndStreamsSampleForSample) {
  test::MockUsbBus bus;
  const auto sims = sim::make_sim_nodes(
      2, 23, [] { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); });
  // The first kit's ring rides out 2.5 s of a loaded host's pauses (it must drop nothing); the second's
  // 16 samples overflow in its 150 ms hold (its drops are the gap the host must count).
  bus.add_kit_node(sims[0], 1024);
  bus.add_kit_node(sims[1], 16);
  auto nodes = nodes::open_usb_nodes({});
  ASSERT_TRUE(nodes) << nodes.error().message;
  ASSERT_EQ(nodes->links.size(), 2u);
  std::vector<nodes::NodeLink*> links;
  for (auto& l : nodes->links) {
    auto id = l->identity();
    ASSERT_TRUE(id) << id.error().message;
    EXPECT_EQ(id->model, "simnode-1");
    EXPECT_EQ(id->firmware, "kit-1.1");
    EXPECT_EQ(id->version, 2);
    EXPECT_TRUE(id->holds_calibrations());
    EXPECT_NEAR(id->accel.sensitivity[0], 409.6, 1e-3);
    links.push_back(l.get());
  }
  // Node 0 streams plainly; node 1's kit is held for a while (its 16-frame ring overflows) and
  // numbers its samples from just below the wrap.
  bus.set_kit_sequence(1, 65500);
  bus.hold_kit(1, 150ms);  // 75 samples at 500 Hz into a 16-frame ring
  nodes::CaptureOptions o;
  o.rate_hz = 500;
  o.samples = 600;
  auto caps = nodes::capture(links, o, {}, core::real_clock());
  for (std::size_t i = 0; i < caps.size(); ++i) {
    ASSERT_FALSE(caps[i].error) << caps[i].error->message;
    EXPECT_EQ(caps[i].stats.bad_checksums, 0u);
    const auto serial = caps[i].identity.serial;
    const std::size_t node = serial == "SIM0001" ? 0 : 1;
    const auto given = bus.kit_given(node);
    // The kept samples are the kit's, sent, in order: find the first, then every next one sent.
    std::vector<const devices::nodes::Sample*> sent;
    std::size_t dropped = 0;
    for (const auto& g : given) {
      if (g.dropped)
        ++dropped;
      else
        sent.push_back(&g.sample);
    }
    const auto& got = caps[i].samples;
    ASSERT_FALSE(got.empty()) << serial;
    std::size_t at = 0;
    while (at < sent.size() && std::abs(sent[at]->node_ticks * 1e-6 - got[0].node_s) > 0.5e-6) ++at;
    ASSERT_LT(at + got.size(), sent.size() + 1) << serial << ": the first sample kept is not one the kit sent";
    for (std::size_t k = 0; k < got.size(); ++k)
      for (std::size_t a = 0; a < 6; ++a)
        ASSERT_EQ(got[k].counts[a], sent[at + k]->raw[a]) << serial << " sample " << k;
    std::cout << fmt::format(
        "[kit] {}: {} samples kept, {} given, {} dropped by the kit's ring, host: {} gaps, {} "
        "missing\n",
        serial, got.size(), given.size(), dropped, caps[i].stats.gaps, caps[i].stats.missing);
    if (node == 1) {
      EXPECT_GT(dropped, 0u);
      EXPECT_EQ(caps[i].stats.missing, dropped);  // the drops are the host's missing samples
      EXPECT_GE(caps[i].stats.gaps, 1u);
      EXPECT_LT(given.back().sample.seq, 65500);  // it wrapped
    } else {
      EXPECT_EQ(dropped, 0u);
      EXPECT_EQ(caps[i].stats.gaps, 0u);
    }
  }
}
