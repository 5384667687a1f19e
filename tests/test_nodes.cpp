// The node protocol on byte fixtures, time synchronisation against known
// clocks, and capturing simulated nodes.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <random>

#include "calib/recording.hpp"
#include "core/atomic_file.hpp"
#include "core/read_file.hpp"
#include "devices/nodes/capture.hpp"
#include "devices/nodes/protocol.hpp"
#include "devices/nodes/time_sync.hpp"
#include "devices/sim/sim_node.hpp"
#include "tests/support.hpp"

using namespace calbench;
using namespace calbench::devices;
using namespace calbench::devices::nodes;

namespace {
using test::hex;
// seq 0x0102, t 0x0A0B0C0D, ax..gz 0x0800 0x0801 0x0802 0x0803 0x0804 0x0805, temp 2450 (0x0992)
const char* kFrame = "A5 5A 14 02 01 0D 0C 0B 0A 00 08 01 08 02 08 03 08 04 08 05 08 92 09";
// Simulated nodes and their in-process links, kept alive together.
struct SimLinks {
  std::vector<std::shared_ptr<sim::SimNode>> nodes;
  std::vector<std::unique_ptr<NodeLink>> owned;
  std::vector<NodeLink*> links;
  SimLinks(int n, std::uint64_t seed, sim::HostClock clock = sim::steady_host_clock())
      : nodes(sim::make_sim_nodes(n, seed, std::move(clock))) {
    for (auto& node : nodes) {
      owned.push_back(node->link());
      links.push_back(owned.back().get());
    }
  }
};
}  // namespace

TEST(NodeProtocol, FrameLayoutAndCrc) {
  // CRC-16/CCITT-FALSE check value: "123456789" -> 0x29B1.
  const std::string check = "123456789";
  EXPECT_EQ(crc16_ccitt(std::span(reinterpret_cast<const std::uint8_t*>(check.data()), check.size())), 0x29B1);
  Sample s;
  s.seq = 0x0102;
  s.node_ticks = 0x0A0B0C0D;
  s.raw = {0x0800, 0x0801, 0x0802, 0x0803, 0x0804, 0x0805};
  s.temp_centi_c = 2450;
  auto f = encode_frame(s);
  ASSERT_EQ(f.size(), kFrameLength);
  const auto want = hex(kFrame);
  EXPECT_EQ(std::vector<std::uint8_t>(f.begin(), f.end() - 2), want);
  const std::uint16_t crc = crc16_ccitt(std::span(want).subspan(2));
  EXPECT_EQ(f[23], crc & 0xFF);
  EXPECT_EQ(f[24], crc >> 8);
}

TEST(NodeProtocol, ParserResynchronisesCountsCrcErrorsAndGaps) {
  std::vector<std::uint8_t> stream = {0x00, 0xA5, 0x13, 0x77};  // garbage, a false start
  Sample s;
  auto add = [&](std::uint16_t seq, bool corrupt = false) {
    s.seq = seq;
    s.node_ticks = seq * 1000u;
    auto f = encode_frame(s);
    if (corrupt) f[10] ^= 0x40;
    stream.insert(stream.end(), f.begin(), f.end());
  };
  add(1);
  add(2);
  add(3, true);  // CRC error
  add(4);
  add(7);                  // 5 and 6 lost
  stream.push_back(0xA5);  // trailing garbage that looks like a start
  StreamParser p;
  std::vector<Sample> got;
  // Fed in uneven pieces, as USB transfers split a stream.
  for (std::size_t i = 0; i < stream.size(); i += 7) {
    auto part = p.push(std::span(stream).subspan(i, std::min<std::size_t>(7, stream.size() - i)));
    got.insert(got.end(), part.begin(), part.end());
  }
  ASSERT_EQ(got.size(), 4u);
  EXPECT_EQ(got[0].seq, 1);
  EXPECT_EQ(got[2].seq, 4);
  EXPECT_EQ(got[3].seq, 7);
  EXPECT_EQ(p.stats().frames, 4u);
  EXPECT_EQ(p.stats().crc_errors, 1u);
  EXPECT_EQ(p.stats().gaps, 2u);     // 2 -> 4 and 4 -> 7
  EXPECT_EQ(p.stats().missing, 3u);  // 3 (corrupt), 5, 6
  EXPECT_GE(p.stats().skipped_bytes, 4u);
}

TEST(NodeProtocol, LengthFromTheWireIsNeverTrusted) {
  auto f = encode_frame(Sample{});
  f[2] = 0xFF;  // claims 255 bytes of payload
  StreamParser p;
  EXPECT_TRUE(p.push(f).empty());
  auto good = encode_frame(Sample{});
  EXPECT_EQ(p.push(good).size(), 1u);  // recovered on the next real frame
}

TEST(NodeProtocol, IdentityBlockRoundTripsAndIsChecked) {
  Identity id;
  id.model = "TEMPO-3.1";
  id.firmware = "3.1.4";
  id.adc_bits = 12;
  id.accel.sensitivity = Eigen::Vector3d(409.5, 410, 411);
  id.accel.offset = Eigen::Vector3d(2048, 2047, 2049);
  id.gyro.sensitivity = Eigen::Vector3d::Constant(2.73);
  id.gyro.offset = Eigen::Vector3d::Constant(2048);
  const auto b = encode_identity(id);
  ASSERT_EQ(b.size(), kIdentityLength);
  EXPECT_EQ(b[0], 1);
  EXPECT_EQ(b[1], 12);
  auto back = decode_identity(b);
  ASSERT_TRUE(back) << back.error().message;
  EXPECT_EQ(back->model, "TEMPO-3.1");
  EXPECT_EQ(back->firmware, "3.1.4");
  EXPECT_FLOAT_EQ(static_cast<float>(back->accel.sensitivity[1]), 410.0f);
  EXPECT_NEAR(back->gyro.sensitivity[2], 2.73, 1e-6);
  EXPECT_EQ(decode_identity(std::span(b).first(40)).error().message, "identity block of 40 bytes; 82 expected");
  auto v0 = b;
  v0[0] = 0;
  EXPECT_EQ(decode_identity(v0).error().message, "identity block version 0; this calbench reads versions 1-2");
  // Version 2: the kit's version, capabilities and the checksum of the calibration it applies.
  id.version = 2;
  id.kit_major = 1;
  id.kit_minor = 7;
  id.capabilities = kCapCalibration | kCapCalibratedStream | 0x8000;  // a bit this calbench does not know: ignored
  id.calibration_checksum = std::array<std::uint8_t, 32>{};
  (*id.calibration_checksum)[31] = 0x5A;
  const auto v2 = encode_identity(id);
  ASSERT_EQ(v2.size(), kIdentityLengthV2);
  auto back2 = decode_identity(v2);
  ASSERT_TRUE(back2) << back2.error().message;
  EXPECT_EQ(back2->version, 2);
  EXPECT_EQ(back2->kit_minor, 7);
  EXPECT_TRUE(back2->holds_calibrations());
  EXPECT_EQ(back2->calibration_checksum, id.calibration_checksum);
  EXPECT_EQ(decode_identity(std::span(v2).first(100)).error().message,
            "identity block version 2 of 100 bytes; 118 expected");
  // A newer kit: refused, naming its block's version and the kit's (bytes 82-83, kept by every version).
  auto v3 = v2;
  v3[0] = 3;
  v3[82] = 2;
  v3[83] = 0;
  EXPECT_EQ(decode_identity(v3).error().message,
            "identity block version 3 (node kit 2.0); this calbench reads versions 1-2: a newer calbench reads this "
            "node");
}

TEST(TimeSync, RecoversOffsetAndDriftWithJitteryDelays) {
  // A node 123.4 s ahead, fast by 73 ppm; one-way delays 0.1 ms + exponential 0.8 ms.
  std::mt19937_64 rng(3);
  std::exponential_distribution<double> jitter(1 / 0.8e-3);
  const double offset = 123.4, drift = 73e-6;
  auto node_time = [&](double h) { return offset + h * (1 + drift); };
  std::vector<ClockExchange> ex;
  for (int k = 0; k < 120; ++k) {  // one exchange every 0.5 s for a minute
    const double s = 5 + 0.5 * k;
    const double at_node = s + 0.1e-3 + jitter(rng);
    ex.push_back({s, at_node + 0.1e-3 + jitter(rng), std::floor(node_time(at_node) * 1e6) * 1e-6});
  }
  auto fit = fit_clock(ex);
  ASSERT_TRUE(fit) << fit.error().message;
  EXPECT_NEAR(fit->drift_ppm(), -73, 2);           // host runs slow relative to the node
  EXPECT_NEAR(fit->node_rate_error_ppm(), 73, 2);  // what `stream` prints: the node is 73 ppm fast
  // Its uncertainty covers the truth, and halving the span doubles it (issue 27: a figure with none).
  EXPECT_GT(fit->ratio_uncertainty, 0);
  EXPECT_LT(std::abs(fit->node_rate_error_ppm() - 73), 3 * fit->ratio_uncertainty * 1e6);
  auto half = fit_clock(std::span<const ClockExchange>(ex.data(), ex.size() / 2));
  ASSERT_TRUE(half);
  EXPECT_GT(half->ratio_uncertainty, 1.8 * fit->ratio_uncertainty);
  double worst = 0;
  for (double h = 0; h < 70; h += 0.37) worst = std::max(worst, std::abs(fit->host_time(node_time(h)) - h));
  EXPECT_LT(worst, 1e-3);  // synchronised sample times within 1 ms of the truth
  std::cout << "[sync] 60 s, 120 exchanges: drift " << fit->drift_ppm() << " ppm (truth -73), worst error "
            << worst * 1e3 << " ms, stated uncertainty " << fit->uncertainty_s * 1e3 << " ms\n";
  EXPECT_LT(fit->uncertainty_s, 1e-3);
  EXPECT_GT(fit->uncertainty_s, 0.2 * worst);  // the stated uncertainty is of the size of the error
  // Eq. 4 without drift would be off by 73 ppm × 60 s = 4.4 ms at the end.
}

TEST(TimeSync, UnwrapsTheTickCounter) {
  TickUnwrapper u;
  EXPECT_EQ(u.unwrap(0xFFFFFF00u), 0xFFFFFF00ull);
  EXPECT_EQ(u.unwrap(0x00000100u), 0x100000100ull);
  EXPECT_EQ(u.unwrap(0x00000200u), 0x100000200ull);
}

TEST(TimeSync, CrossCorrelationRecoversAKnownLag) {
  // A gait-like signal, the second stream 7.3 samples late.
  std::mt19937_64 rng(5);
  std::normal_distribution<double> n(0, 0.05);
  auto sig = [](double t) {
    return std::sin(2 * std::numbers::pi * 0.9 * t) + 0.4 * std::sin(2 * std::numbers::pi * 2.3 * t + 1);
  };
  const double fs = 120, lag = 7.3;
  std::vector<double> x, y;
  for (int i = 0; i < 1200; ++i) {
    x.push_back(sig(i / fs) + n(rng));
    y.push_back(sig((i - lag) / fs) + n(rng));
  }
  auto e = cross_correlation_lag(x, y, 60);
  ASSERT_TRUE(e) << e.error().message;
  EXPECT_NEAR(e->lag_samples, lag, 1.0);  // the issue asks for one sample; sub-sample interpolation does better:
  EXPECT_NEAR(e->lag_samples, lag, 0.3);
  std::cout << "[xcorr] true lag 7.3 samples, estimated " << e->lag_samples << "\n";
  EXPECT_GT(e->peak, 0.9);
  EXPECT_EQ(cross_correlation_lag(x, std::span(y).first(100), 10).error().message,
            "cross-correlation needs two streams of the same length, at least 8 samples");
}

TEST(SimNodes, SynchronisedTimesMatchTheTruth) {
  SimLinks s(3, 4);
  auto& nodes = s.nodes;
  CaptureOptions o;
  o.rate_hz = 1000;
  o.samples = 1500;
  auto caps = capture(s.links, o, {}, core::real_clock());
  for (std::size_t i = 0; i < caps.size(); ++i) {
    ASSERT_FALSE(caps[i].error) << caps[i].error->message;
    ASSERT_EQ(caps[i].samples.size(), 1500u);
    EXPECT_EQ(caps[i].stats.gaps, 0u);
    const auto& clock = nodes[i]->options().clock;
    double worst = 0;
    for (std::size_t k = 0; k < caps[i].samples.size(); ++k) {
      const double truth =
          clock.host_time(caps[i].samples[k].node_s + std::floor(clock.node_time(0) / 4294.967296) * 4294.967296);
      worst = std::max(worst, std::abs(caps[i].host_s[k] - truth));
    }
    EXPECT_LT(worst, 1e-3) << caps[i].identity.serial;
    std::cout << "[sync] " << caps[i].identity.serial << ": worst sample-time error " << worst * 1e3
              << " ms, stated uncertainty " << caps[i].clock.uncertainty_s * 1e3 << " ms\n";
    // Over a 1.5 s baseline the drift itself is only loosely pinned down (the
    // 60 s case in TimeSync pins it to ppm); what matters is that its error
    // stays well inside the time budget over the capture.
    const double span = caps[i].host_s.back() - caps[i].host_s.front();
    EXPECT_LT(std::abs(caps[i].clock.drift_ppm() + clock.drift_ppm) * 1e-6 * span, 0.5e-3) << caps[i].identity.serial;
  }
}

TEST(SimNodes, CaptureOnTheVirtualClock) {
  // Ten simulated seconds of four nodes: the simulated world's time, not the wall's.
  auto clock = std::make_shared<core::VirtualClock>(1000);
  SimLinks s(4, 12, [clock] { return clock->now_s(); });
  auto& nodes = s.nodes;
  CaptureOptions o;
  o.samples = 10000;
  const double t0 = clock->now_s();
  auto caps = capture(s.links, o, {}, clock);
  EXPECT_NEAR(clock->now_s() - t0, 10.0, 0.2);
  for (std::size_t i = 0; i < caps.size(); ++i) {
    ASSERT_FALSE(caps[i].error) << caps[i].error->message;
    EXPECT_EQ(caps[i].samples.size(), 10000u);
    EXPECT_EQ(caps[i].stats.gaps, 0u);
    const auto& c = nodes[i]->options().clock;
    const double truth =
        c.host_time(caps[i].samples.back().node_s + std::floor(c.node_time(0) / 4294.967296) * 4294.967296);
    EXPECT_NEAR(caps[i].host_s.back(), truth, 1e-3);
  }
}

// A stream longer than half the 32-bit µs counter's period (2^31 µs, 35.8 min) and across its wrap
// (71.6 min): every sample kept, its time within a millisecond of the truth to the end.
TEST(SimNodes, AStreamOfTwoHoursOutlastsTheTickCounter) {
  auto clock = std::make_shared<core::VirtualClock>(1000);
  SimLinks s(1, 5, [clock] { return clock->now_s(); });
  CaptureOptions o;
  o.rate_hz = 20;
  o.samples = 2 * 3600 * 20;
  auto caps = capture(s.links, o, {}, clock);
  ASSERT_FALSE(caps[0].error) << caps[0].error->message;
  ASSERT_EQ(caps[0].samples.size(), o.samples);
  EXPECT_EQ(caps[0].stats.gaps, 0u);
  const auto& c = s.nodes[0]->options().clock;
  const double wraps = std::floor(c.node_time(1000) / 4294.967296) * 4294.967296;
  for (const std::size_t k : {std::size_t{0}, o.samples / 2, o.samples - 1})
    EXPECT_NEAR(caps[0].host_s[k], c.host_time(caps[0].samples[k].node_s + wraps), 1e-3) << k;
  for (std::size_t k = 1; k < caps[0].samples.size(); ++k)
    ASSERT_NEAR(caps[0].samples[k].node_s - caps[0].samples[k - 1].node_s, 0.05, 1e-5) << k;
}

TEST(SimNodes, AnUnpluggedNodeFailsAloneAndKeepsItsData) {
  SimLinks s(3, 9);
  auto& nodes = s.nodes;
  CaptureOptions o;
  o.rate_hz = 1000;
  o.samples = 600;
  std::size_t seen = 0;
  auto caps = capture(
      s.links, o,
      [&](std::size_t i, const StreamSample&) {
        if (i == 1 && ++seen == 200) nodes[1]->unplug();
      },
      core::real_clock());
  EXPECT_FALSE(caps[0].error);
  EXPECT_FALSE(caps[2].error);
  EXPECT_EQ(caps[0].samples.size(), 600u);
  EXPECT_EQ(caps[2].samples.size(), 600u);
  ASSERT_TRUE(caps[1].error);
  EXPECT_EQ(caps[1].error->kind, ErrorKind::connection);
  EXPECT_EQ(caps[1].error->message, "node SIM0002 (simulated): unplugged");
  EXPECT_GE(caps[1].samples.size(), 200u);  // what arrived before is kept
}

TEST(StreamCli, FourSimulatedNodesTwoSeconds) {
  test::TempDir out;
  auto r = test::run_calbench("stream --sim 4 --seconds 2 --rate 1000 --out '" + (out.path() / "rec").string() + "'");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (int i = 1; i <= 4; ++i) {
    const auto p = out.path() / "rec" / fmt::format("SIM{:04}.csv", i);
    auto lines = core::FileLines::open(p, core::kMaxRecordingBytes);
    ASSERT_TRUE(lines) << lines.error().message;
    auto rec = calib::parse_recording_csv(*lines, p.string());
    ASSERT_TRUE(rec) << rec.error().message;
    EXPECT_EQ(rec->rows.size(), 2000u);  // 1000 Hz × 2 s
    EXPECT_TRUE(rec->has_gyro);
    // No gaps: consecutive samples 1 ms apart (node clocks drift by < 100 ppm).
    for (std::size_t k = 1; k < rec->rows.size(); ++k)
      ASSERT_NEAR(rec->rows[k].t - rec->rows[k - 1].t, 1e-3, 1e-6) << p << " row " << k;
  }
  EXPECT_NE(r.out.find("wrote"), std::string::npos);
  // Every count the protocol keeps, and the node's own clock rate error (signed as the node's: TimeSync tests it).
  EXPECT_NE(r.out.find("2000 samples; 0 gaps missing 0 samples, 0 CRC errors, "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find(" stale frames dropped; node clock "), std::string::npos) << r.out;
  EXPECT_TRUE(r.out.find(" ppm fast, synchronised to ±") != std::string::npos ||
              r.out.find(" ppm slow, synchronised to ±") != std::string::npos)
      << r.out;
  // The size and its word, not a sign as well ("-48.6 ppm slow"), with the figure's uncertainty.
  EXPECT_EQ(r.out.find("node clock -"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("node clock +"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find(" ppm "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find(" ± "), std::string::npos) << r.out;
  auto list = test::run_calbench("nodes --sim 2 --json");
  ASSERT_EQ(list.exit_code, 0);
  const auto j = nlohmann::json::parse(list.out);
  ASSERT_EQ(j["nodes"].size(), 2u);
  EXPECT_EQ(j["nodes"][0]["serial"], "SIM0001");
  EXPECT_EQ(j["nodes"][1]["stream_rate_hz"], 200);  // as asked (--rate): a node does not report its rate
  EXPECT_TRUE(j["nodes"][0].contains("model"));
  EXPECT_TRUE(j["nodes"][0].contains("firmware"));
}
