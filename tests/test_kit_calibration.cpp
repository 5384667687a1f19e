// The calibration in the node (issue 32): the host's record of a calibration file written into the
// node kit (firmware/, built for the host) through calbench's own request code, read back byte for
// byte, kept by the kit's store callback, named by the identity block, and applied by the kit to the
// counts as the host applies the file (calbench apply's apply_section) to the float precision the kit
// computes in; every refusal named with the node's reason.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <random>
#include <thread>

#include "bench/node_record.hpp"
#include "calib/calibration_file.hpp"
#include "devices/nodes/calibration_record.hpp"
#include "devices/nodes/node_calibration.hpp"
#include "tests/kit_board.hpp"
#include "tests/uart_replies.hpp"

extern "C" {
#include "calbench/calibration.h"
#include "calbench/uart.h"
}

using namespace calbench;
namespace nodes = devices::nodes;
using test::Board;

namespace {

// calbench's NodeLink over the kit's control requests, as the USB driver carries them.
class BoardLink final : public nodes::NodeLink {
 public:
  explicit BoardLink(Board& b) : b_(b) {}
  Expected<nodes::Identity> identity() override {
    auto d = request_in(nodes::Request::get_identity, 0, 255);
    if (!d) return tl::unexpected(d.error());
    auto id = nodes::decode_identity(*d);
    if (id) id->serial = "KIT0001";
    return id;
  }
  Expected<nodes::ClockExchange> exchange_clock() override { return fail(ErrorKind::bench, "no clock here"); }
  Expected<void> start(int rate_hz) override {
    return request_out(nodes::Request::start, static_cast<std::uint16_t>(rate_hz), {});
  }
  Expected<void> start_calibrated(int rate_hz) override {
    return request_out(nodes::Request::start_calibrated, static_cast<std::uint16_t>(rate_hz), {});
  }
  Expected<void> stop() override { return request_out(nodes::Request::stop, 0, {}); }
  // The node samples 20 times a call (counts a sensor near rest would give), and sends what it has.
  Expected<std::vector<std::uint8_t>> receive(std::chrono::milliseconds) override {
    for (int i = 0; i < 20 && b_.node.streaming; ++i) {
      std::array<std::int16_t, 6> c{};
      for (auto& x : c) x = static_cast<std::int16_t>(std::uniform_int_distribution<int>(1200, 2900)(rng_));
      const auto temp = static_cast<std::int16_t>(std::uniform_int_distribution<int>(500, 5500)(rng_));
      given.push_back(c);
      b_.now_us += 1000;  // the node clock GET_CLOCK reads, and the sample's stamp
      (void)calbench_node_push(&b_.node, b_.now_us, c.data(), temp);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
    auto out = std::exchange(in_flight, {});  // what the transport still held first
    const auto now = b_.drain();
    out.insert(out.end(), now.begin(), now.end());
    return out;
  }
  std::string describe() const override { return "node KIT0001 (kit in process)"; }
  Expected<std::vector<std::uint8_t>> request_in(nodes::Request r, std::uint16_t value, std::uint16_t length) override {
    std::vector<std::uint8_t> buf(length);
    const int n = calbench_node_control(&b_.node, static_cast<std::uint8_t>(r), value, buf.data(), length);
    if (n == CALBENCH_STALL)
      return fail(ErrorKind::device_exception, describe() + ": " + nodes::request_name(r) + " STALL");
    buf.resize(static_cast<std::size_t>(n));
    return buf;
  }
  Expected<void> request_out(nodes::Request r, std::uint16_t value, std::span<const std::uint8_t> data) override {
    std::vector<std::uint8_t> buf(data.begin(), data.end());
    const int n = calbench_node_control(&b_.node, static_cast<std::uint8_t>(r), value, buf.data(),
                                        static_cast<std::uint16_t>(buf.size()));
    if (n == CALBENCH_STALL)
      return fail(ErrorKind::device_exception, describe() + ": " + nodes::request_name(r) + " STALL");
    return {};
  }
  std::vector<std::array<std::int16_t, 6>> given;
  std::vector<std::uint8_t> in_flight;  // bytes of an earlier stream the transport still holds

 private:
  Board& b_;
  std::mt19937 rng_{11};
};

calib::ThermalCorrection thermal(double bias1, double scale1) {
  calib::ThermalCorrection t;
  t.reference_c = 25;
  t.min_c = 10;
  t.max_c = 45;  // the samples' 5-55 °C go beyond it both ways: clamped
  t.pivot = Eigen::Vector3d(2048, 2040, 2056);
  for (std::size_t a = 0; a < 3; ++a) {
    t.axes[a].bias.coefficients = {bias1 * static_cast<double>(a + 1), -0.002, 1e-5};
    t.axes[a].scale.coefficients = {scale1, 3e-6};
  }
  return t;
}

calib::MatrixModel matrix_model(double unit) {
  calib::MatrixModel m;
  m.matrix << 0.995, -0.0021, 0.0027, 0.0022, 1.004, -0.0051, -0.0017, 0.0034, 0.9947;
  m.matrix *= unit;
  m.bias = Eigen::Vector3d(2022.9013, 2054.6627, 2036.0962);
  m.normaliser = Eigen::Vector3d(404.88, 392.86, 400.89);
  m.quadratic = Eigen::Vector3d(0.00128, 0.00116, -0.00294);
  m.cubic = Eigen::Vector3d(0.0066, 0.0059, 0.0073);
  return m;
}

calib::Piecewise piecewise(std::size_t knots, double unit) {
  calib::Piecewise p;
  for (std::size_t a = 0; a < 3; ++a)
    for (std::size_t k = 0; k < knots; ++k) {
      const double c = 1400 + 1300.0 * static_cast<double>(k) / static_cast<double>(knots - 1);
      p.axes[a].counts.push_back(c + static_cast<double>(a));
      p.axes[a].values.push_back(unit * (c - 2048) / 410 * (1 + 0.001 * static_cast<double>(k * k)));
    }
  return p;
}

calib::CalibrationFile file_of(std::optional<calib::SensorCalibration> accel,
                               std::optional<calib::SensorCalibration> gyro) {
  calib::CalibrationFile f;
  f.serial = "KIT0001";
  f.model = "kit-test";
  f.firmware = "kit-1.1";
  f.method = calib::kRecommendedMethod;
  f.accel = std::move(accel);
  f.gyro = std::move(gyro);
  f.created_utc = "2026-12-25T06:27:18Z";
  f.software_version = "test";
  return f;
}

calib::SensorCalibration section(std::string method, calib::SensorModel m,
                                 std::optional<calib::ThermalCorrection> t = std::nullopt) {
  calib::SensorCalibration s;
  s.method = std::move(method);
  s.model = std::move(m);
  s.thermal = std::move(t);
  return s;
}

struct Case {
  std::string name;
  calib::CalibrationFile file;
};

std::vector<Case> cases() {
  calib::PerAxisLinear linear;
  linear.sensitivity = Eigen::Vector3d(409.5, 410.25, 411);
  linear.offset = Eigen::Vector3d(2047.5, 2049, 2046.25);
  calib::PerAxisLinear gyro_linear;
  gyro_linear.sensitivity = Eigen::Vector3d(16.4, 16.38, 16.41);
  gyro_linear.offset = Eigen::Vector3d(2050, 2045, 2048);
  return {
      {"linear accel, piecewise gyro", file_of(section("linear", linear), section("piecewise:5", piecewise(5, 25)))},
      {"thermal matrix accel, matrix gyro",
       file_of(section("thermal-full", matrix_model(1), thermal(0.05, 2e-4)), section("full", matrix_model(205)))},
      {"thermal piecewise accel, no gyro",
       file_of(section("piecewise:3", piecewise(3, 1), thermal(-0.03, -1e-4)), std::nullopt)},
      {"no accel, thermal linear gyro", file_of(std::nullopt, section("thermal-linear", gyro_linear, thermal(0.2, 0)))},
  };
}

}  // namespace

TEST(NodeCalibration, EachModelKindIsWrittenReadBackStoredAndAppliedAsTheHostAppliesIt) {
  for (const auto& c : cases()) {
    SCOPED_TRACE(c.name);
    Board b;
    BoardLink link(b);
    auto record = bench::node_record_of(c.file, "83f4bf5694e148b3e1637ebf79a4d7ae");
    ASSERT_TRUE(record) << record.error().message;
    ASSERT_LE(record->size(), CALBENCH_CALIBRATION_MAX);
    ASSERT_TRUE(nodes::write_calibration(link, *record));
    EXPECT_EQ(b.stored, *record);  // the store callback kept it whole
    auto back = nodes::read_calibration(link);
    ASSERT_TRUE(back) << back.error().message;
    ASSERT_TRUE(*back);
    EXPECT_EQ(**back, *record);
    auto header = nodes::decode_record_header(**back);
    ASSERT_TRUE(header) << header.error().message;
    EXPECT_EQ(header->serial, "KIT0001");
    EXPECT_EQ(header->session_id, "83f4bf5694e148b3e1637ebf79a4d7ae");
    EXPECT_EQ(header->created_s, 1798180038u);  // 2026-12-25T06:27:18Z
    auto id = link.identity();
    ASSERT_TRUE(id);
    ASSERT_TRUE(id->calibration_checksum);
    EXPECT_EQ(nodes::checksum_text(*id->calibration_checksum), calib::checksum(c.file));
    // The calibrated stream: each frame's counts, and the kit's values against the host's.
    auto cap = nodes::capture_calibrated(link, 200, std::chrono::milliseconds(30));
    ASSERT_TRUE(cap) << cap.error().message;
    ASSERT_GE(cap->samples.size(), 20u);
    EXPECT_EQ(cap->stats.crc_errors, 0u);
    double accel_max = 0, gyro_max = 0, counts_max = 0;
    for (const auto& s : cap->samples) {
      const auto& given = link.given[s.sample.seq];
      for (std::size_t k = 0; k < 6; ++k) ASSERT_EQ(s.sample.raw[k], given[k]);
      for (int sensor = 0; sensor < 2; ++sensor) {
        const auto& sec = sensor == 0 ? c.file.accel : c.file.gyro;
        const auto at = static_cast<std::size_t>(3 * sensor);
        if (!sec) {
          for (int k = 0; k < 3; ++k) EXPECT_EQ(s.value[at + static_cast<std::size_t>(k)], 0.0f);
          continue;
        }
        const Eigen::Vector3d raw(s.sample.raw[at], s.sample.raw[at + 1], s.sample.raw[at + 2]);
        const double temp_c = s.sample.temp_centi_c / 100.0;
        const Eigen::Vector3d host = calib::apply_section(*sec, raw, temp_c);
        // What one ADC count is worth on each axis here, by hand: the host's model moved a count.
        Eigen::Vector3d per = Eigen::Vector3d::Zero();
        for (int j = 0; j < 3; ++j) {
          Eigen::Vector3d r = raw;
          r[j] += 1;
          per = per.cwiseMax((calib::apply_section(*sec, r, temp_c) - host).cwiseAbs());
        }
        for (int k = 0; k < 3; ++k) {
          const double d = std::abs(s.value[at + static_cast<std::size_t>(k)] - host[k]);
          (sensor == 0 ? accel_max : gyro_max) = std::max(sensor == 0 ? accel_max : gyro_max, d);
          counts_max = std::max(counts_max, d / per[k]);
          // A thousandth of a count (at counts below 4096), and 2e-6 of the value (float's 24 bits
          // leave 6e-8).
          EXPECT_LE(d, 1e-3 * per[k] + 2e-6 * std::abs(host[k]))
              << (sensor == 0 ? "accel " : "gyro ") << k << " of sample " << s.sample.seq;
        }
      }
    }
    std::cout << fmt::format(
        "[kit calibration] {}: {} bytes, {} samples, accel within {:.2g} g, gyro within {:.2g} "
        "deg/s, at most {:.2g} ADC counts\n",
        c.name, record->size(), cap->samples.size(), accel_max, gyro_max, counts_max);
  }
}

namespace {
// A record with one byte changed and its crc made right again (what a host with another reading of
// the format might send).
std::vector<std::uint8_t> edited(std::vector<std::uint8_t> r, std::size_t at, std::uint8_t v) {
  r[at] = v;
  const auto crc = nodes::crc16_ccitt(std::span(r).first(r.size() - 2));
  r[r.size() - 2] = static_cast<std::uint8_t>(crc & 0xFF);
  r[r.size() - 1] = static_cast<std::uint8_t>(crc >> 8);
  return r;
}

std::string message_of(const Expected<void>& r) {
  return r ? std::string("(done)") : r.error().message;
}
}  // namespace

TEST(NodeCalibration, EveryRefusalIsNamedWithTheNodesReason) {
  const auto file = cases()[1].file;
  const auto record = *bench::node_record_of(file, "");
  Board b;
  BoardLink link(b);
  // Nothing held yet: nothing to read, no calibrated stream.
  auto none = nodes::read_calibration(link);
  ASSERT_TRUE(none);
  EXPECT_FALSE(*none);
  EXPECT_EQ(nodes::capture_calibrated(link, 100, std::chrono::milliseconds(10)).error().message,
            "node KIT0001 (kit in process): START_CALIBRATED refused: the node holds no calibration");
  // A record longer than the kit holds.
  EXPECT_EQ(message_of(nodes::write_calibration(link, std::vector<std::uint8_t>(CALBENCH_CALIBRATION_MAX + 1, 0))),
            "node KIT0001 (kit in process): CAL_BEGIN refused: the record is longer than the node holds (or shorter "
            "than a header)");
  // A chunk whose crc is wrong, one out of order, a commit before the whole record.
  ASSERT_TRUE(link.request_out(nodes::Request::cal_begin, static_cast<std::uint16_t>(record.size()), {}));
  std::vector<std::uint8_t> chunk(record.begin(), record.begin() + 64);
  const auto crc = nodes::crc16_ccitt(chunk);
  chunk.push_back(static_cast<std::uint8_t>(crc & 0xFF));
  chunk.push_back(static_cast<std::uint8_t>((crc >> 8) ^ 1));
  EXPECT_FALSE(link.request_out(nodes::Request::cal_write, 0, chunk));
  auto status = link.request_in(nodes::Request::cal_status, 0, 3);
  ASSERT_TRUE(status);
  EXPECT_EQ((*status)[0], CALBENCH_CAL_CHUNK_CRC);
  EXPECT_EQ(nodes::cal_result_text((*status)[0]), "a chunk's CRC is wrong");
  chunk.back() ^= 1;
  EXPECT_FALSE(link.request_out(nodes::Request::cal_write, 64, chunk));  // the next offset is 0
  EXPECT_EQ((*link.request_in(nodes::Request::cal_status, 0, 3))[0], CALBENCH_CAL_OUT_OF_ORDER);
  ASSERT_TRUE(link.request_out(nodes::Request::cal_write, 0, chunk));
  EXPECT_FALSE(link.request_out(nodes::Request::cal_commit, 0, {}));
  EXPECT_EQ(nodes::cal_result_text((*link.request_in(nodes::Request::cal_status, 0, 3))[0]),
            "the commit came before the whole record");
  // Whole records the kit refuses: a wrong crc, another version, more knots than it holds, a
  // normaliser of 0, a model kind it does not know.
  auto bad_crc = record;
  bad_crc[100] ^= 0x40;
  EXPECT_EQ(message_of(nodes::write_calibration(link, bad_crc)),
            "node KIT0001 (kit in process): CAL_COMMIT refused: the record's CRC is wrong");
  EXPECT_EQ(message_of(nodes::write_calibration(link, edited(record, 4, 2))),
            "node KIT0001 (kit in process): CAL_COMMIT refused: a record version this node does not read");
  const std::string malformed =
      "node KIT0001 (kit in process): CAL_COMMIT refused: the node finds the record malformed (a model kind, more "
      "knots than it holds, a parameter that is not finite or divides by zero)";
  EXPECT_EQ(message_of(nodes::write_calibration(link, edited(record, 80, 7))), malformed);  // kind 7
  // The accel matrix's normaliser x (f32 number 12 after the 5-byte head) set to 0.
  auto zero = record;
  for (int i = 0; i < 4; ++i) zero = edited(zero, 80 + 5 + 4 * 12 + static_cast<std::size_t>(i), 0);
  EXPECT_EQ(message_of(nodes::write_calibration(link, zero)), malformed);
  // An infinity among the parameters.
  auto inf = record;
  const float infinity = INFINITY;
  std::uint32_t bits;
  std::memcpy(&bits, &infinity, 4);
  for (int i = 0; i < 4; ++i)
    inf = edited(inf, 80 + 5 + static_cast<std::size_t>(i), static_cast<std::uint8_t>(bits >> (8 * i)));
  EXPECT_EQ(message_of(nodes::write_calibration(link, inf)), malformed);
  auto knots = *bench::node_record_of(file_of(section("piecewise:9", piecewise(9, 1)), std::nullopt), "");
  EXPECT_EQ(message_of(nodes::write_calibration(link, knots)), malformed);  // 9 knots an axis; the kit holds 5
  // The store callback refusing: the node holds nothing, and says why.
  b.storage_fails = true;
  EXPECT_EQ(message_of(nodes::write_calibration(link, record)),
            "node KIT0001 (kit in process): CAL_COMMIT refused: the node's storage refused it");
  EXPECT_FALSE(link.identity()->calibration_checksum);
  b.storage_fails = false;
  ASSERT_TRUE(nodes::write_calibration(link, record));
  EXPECT_TRUE(link.identity()->calibration_checksum);
  // A write begun drops what the node held: its identity names none until the commit.
  ASSERT_TRUE(link.request_out(nodes::Request::cal_begin, static_cast<std::uint16_t>(record.size()), {}));
  EXPECT_FALSE(link.identity()->calibration_checksum);
  EXPECT_FALSE(*nodes::read_calibration(link));
}

TEST(NodeCalibration, WhatTheStorageKeptIsCheckedAtPowerUpAsACommitIs) {
  const auto record = *bench::node_record_of(cases()[0].file, "");
  Board b;
  auto bad = record;
  bad[90] ^= 1;
  EXPECT_EQ(calbench_node_load_calibration(&b.node, bad.data(), static_cast<std::uint16_t>(bad.size())),
            CALBENCH_CAL_RECORD_CRC);
  std::vector<std::uint8_t> blank(1024, 0xFF);  // an erased flash page: its "length" 65535
  EXPECT_EQ(calbench_node_load_calibration(&b.node, blank.data(), 1024), CALBENCH_CAL_TOO_LONG);
  std::fill(blank.begin(), blank.end(), 0);  // a zeroed one
  EXPECT_EQ(calbench_node_load_calibration(&b.node, blank.data(), 1024), CALBENCH_CAL_MALFORMED);
  EXPECT_EQ(calbench_node_load_calibration(&b.node, record.data(), 50), CALBENCH_CAL_MALFORMED);  // cut short
  EXPECT_EQ(calbench_node_load_calibration(&b.node, record.data(), static_cast<std::uint16_t>(record.size() - 1)),
            CALBENCH_CAL_MALFORMED);
  BoardLink link(b);
  EXPECT_FALSE(link.identity()->calibration_checksum);
  // The whole page, the record at its start: the record's own length is what is loaded.
  std::vector<std::uint8_t> page(1024, 0xFF);
  std::copy(record.begin(), record.end(), page.begin());
  ASSERT_EQ(calbench_node_load_calibration(&b.node, page.data(), 1024), CALBENCH_CAL_OK);
  EXPECT_EQ(nodes::checksum_text(*link.identity()->calibration_checksum), calib::checksum(cases()[0].file));
  EXPECT_EQ(**nodes::read_calibration(link), record);
}

TEST(NodeCalibration, TheUartCommandsCarryTheSameRequests) {
  const auto record = *bench::node_record_of(cases()[1].file, "");
  Board b;
  calbench_uart_t uart;
  calbench_uart_init(&uart, &b.node);
  std::vector<std::uint8_t> sent;
  auto command = [&](std::vector<std::uint8_t> bytes) {
    for (auto x : bytes) calbench_uart_receive(&uart, x);
    std::uint8_t out[256];
    while (std::size_t n = calbench_uart_transmit(&uart, out, sizeof out)) sent.insert(sent.end(), out, out + n);
  };
  const auto n = static_cast<std::uint16_t>(record.size());
  command({'B', static_cast<std::uint8_t>(n & 0xFF), static_cast<std::uint8_t>(n >> 8)});
  for (std::size_t at = 0; at < record.size(); at += 64) {
    const std::size_t len = std::min<std::size_t>(64, record.size() - at);
    std::vector<std::uint8_t> w = {'W', static_cast<std::uint8_t>(at & 0xFF), static_cast<std::uint8_t>(at >> 8),
                                   static_cast<std::uint8_t>(len)};
    w.insert(w.end(), record.begin() + static_cast<long>(at), record.begin() + static_cast<long>(at + len));
    const auto crc = nodes::crc16_ccitt(std::span(record).subspan(at, len));
    w.push_back(static_cast<std::uint8_t>(crc & 0xFF));
    w.push_back(static_cast<std::uint8_t>(crc >> 8));
    command(w);
  }
  command({'M'});
  command({'T'});
  command({'R', 0, 0, 64});
  command({'W', 0, 0, 65});  // a chunk longer than the kit takes: refused at its length byte
  command({'K', 200, 0});
  const auto r = test::uart_replies_in(sent);
  const std::size_t writes = (record.size() + 63) / 64;
  ASSERT_EQ(r.size(), 1 + writes + 5);
  for (std::size_t i = 0; i < 1 + writes + 1; ++i) EXPECT_EQ(r[i].status, 0) << "reply " << i;
  EXPECT_EQ(r[0].request, CALBENCH_CAL_BEGIN);
  EXPECT_EQ(r[1].request, CALBENCH_CAL_WRITE);
  EXPECT_EQ(r[writes + 1].request, CALBENCH_CAL_COMMIT);
  EXPECT_EQ(r[writes + 2].data,
            (std::vector<std::uint8_t>{0, static_cast<std::uint8_t>(n & 0xFF), static_cast<std::uint8_t>(n >> 8)}));
  EXPECT_EQ(r[writes + 3].data, std::vector<std::uint8_t>(record.begin(), record.begin() + 64));
  EXPECT_EQ(r[writes + 4].request, CALBENCH_CAL_WRITE);
  EXPECT_EQ(r[writes + 4].status, 1);
  EXPECT_EQ(r[writes + 5].request, CALBENCH_START_CALIBRATED);
  EXPECT_EQ(r[writes + 5].status, 0);
  EXPECT_EQ(b.started_at, 200);
  EXPECT_EQ(b.stored, record);
}

TEST(NodeCalibration, TheHostsRecordRefusesWhatAKitCannotHold) {
  auto f = cases()[1].file;
  f.accel->thermal->axes[1].bias.coefficients = {0.1, 0.01, 0.001, 1e-4};
  EXPECT_EQ(bench::node_record_of(f, "").error().message,
            "the accel section's thermal polynomials are of order 4; a node kit holds up to 3");
  EXPECT_EQ(bench::node_record_of(cases()[0].file, "83f4").error().message,
            "session id '83f4' is not 32 hexadecimal digits");
  const auto record = *bench::node_record_of(cases()[0].file, "");
  EXPECT_EQ(nodes::decode_record_header(std::span(record).first(50)).error().message,
            "a calibration record of 50 bytes is too short");
  EXPECT_EQ(nodes::decode_record_header(edited(record, 4, 9)).error().message,
            "calibration record version 9; this calbench reads version 1");
  auto cut = record;
  cut.pop_back();
  EXPECT_EQ(nodes::decode_record_header(cut).error().message,
            fmt::format("the calibration record says {} bytes and {} were read", record.size(), cut.size()));
  auto flipped = record;
  flipped[60] ^= 1;
  EXPECT_EQ(nodes::decode_record_header(flipped).error().message, "the node's calibration record fails its CRC");
  EXPECT_EQ(nodes::parse_checksum("sha256:12").error().message, "checksum 'sha256:12' is not sha256:<64 hex digits>");
}

// Calibrated frames of an earlier stream (still in a FIFO or a transfer that completed after its
// STOP, made with what the node held then) are stamped before the new stream's clock reading: left
// out, counted, never compared.
TEST(NodeCalibration, FramesOfAnEarlierStreamAreLeftOut) {
  Board b;
  BoardLink link(b);
  const auto file = cases()[0].file;
  ASSERT_TRUE(nodes::write_calibration(link, *bench::node_record_of(file, "")));
  b.now_us = 5'000'000;
  for (std::uint32_t k = 0; k < 7; ++k) {
    nodes::CalibratedSample old;
    old.sample.seq = static_cast<std::uint16_t>(900 + k);
    old.sample.node_ticks = 4'000'000 + 1000 * k;  // before now
    old.value = {9, 9, 9, 9, 9, 9};                // another calibration's
    const auto f = nodes::encode_calibrated_frame(old);
    link.in_flight.insert(link.in_flight.end(), f.begin(), f.end());
  }
  auto cap = nodes::capture_calibrated(link, 200, std::chrono::milliseconds(20));
  ASSERT_TRUE(cap) << cap.error().message;
  EXPECT_EQ(cap->stale_dropped, 7u);
  ASSERT_FALSE(cap->samples.empty());
  for (const auto& c : cap->samples) EXPECT_GT(c.sample.node_ticks, 5'000'000u);
}
