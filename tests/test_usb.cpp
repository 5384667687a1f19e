// The libusb driver against emulated USB nodes (umockdev): enumerate,
// identity, stream, STALL, timeout and unplug, with the real libusb code.
// Runs under `umockdev-wrapper` (CTest does that).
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
