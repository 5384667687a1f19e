#pragma once
// MAVLink v2 as a flight controller streams its IMU: framing, checksum, and
// the four IMU messages, from the protocol's public definition
// (https://mavlink.io/en/guide/serialization.html, common.xml).
//
// A v2 frame, little-endian:
//   0xFD | len | incompat_flags | compat_flags | seq | sysid | compid | msgid u24 |
//   payload (len bytes) | checksum u16 | signature (13 bytes when incompat_flags & 0x01)
// checksum = CRC-16/MCRF4XX (X.25: poly 0x1021 reflected, init 0xFFFF) over len … payload, then
// over the message's CRC_EXTRA byte (a hash of its field layout, so that a sender and a receiver
// with different definitions of a message do not agree). A sender trims the payload's trailing
// zero bytes; a receiver zero-extends it to the message's length. A signed frame's signature is
// accepted and not checked (calbench holds no key). A v1 frame (0xFE | len | seq | sysid | compid |
// msgid u8 | payload | checksum) is skipped and counted.
//
// The messages (id, CRC_EXTRA, length with extensions), fields in wire order (by size, then
// extensions as declared):
//   SCALED_IMU   26  170  24  time_boot_ms u32 | xacc yacc zacc (mG) xgyro ygyro zgyro (mrad/s)
//                             xmag ymag zmag i16 | ext: temperature i16 (c°C, 0: none)
//   RAW_IMU      27  144  29  time_usec u64 | xacc … zmag i16 (raw counts) | ext: id u8, temperature i16
//   HIGHRES_IMU 105   93  63  time_usec u64 | xacc yacc zacc (m/s²) xgyro ygyro zgyro (rad/s) xmag ymag
//                             zmag abs_pressure diff_pressure pressure_alt temperature (°C) f32 |
//                             fields_updated u16 | ext: id u8
//   SCALED_IMU2 116   76  24  as SCALED_IMU
#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <utility>
#include <vector>

#include "devices/nodes/serial/serial_stream.hpp"

namespace calbench::devices::nodes::serial {

enum class MavlinkImuMessage : std::uint32_t { scaled_imu = 26, raw_imu = 27, highres_imu = 105, scaled_imu2 = 116 };

inline constexpr std::uint8_t kMavlink2Stx = 0xFD, kMavlink1Stx = 0xFE;
inline constexpr std::size_t kMavlink2Header = 10, kMavlinkChecksum = 2, kMavlinkSignature = 13;

// CRC-16/MCRF4XX accumulated over `bytes` from `crc`.
std::uint16_t mavlink_crc(std::span<const std::uint8_t> bytes, std::uint16_t crc = 0xFFFF);
// A known message's CRC_EXTRA and full payload length (nullopt for any other id).
std::optional<std::pair<std::uint8_t, std::size_t>> mavlink_message_info(std::uint32_t msgid);

struct MavlinkFrame {
  std::uint8_t seq = 0, system_id = 1, component_id = 1;
  std::uint32_t msgid = 0;
  std::vector<std::uint8_t> payload;  // as the message lays it out (trimmed on the wire)
};
// A v2 frame (payload trimmed of trailing zeros), with a 13-byte signature when `signature` is given.
// The message's CRC_EXTRA is `crc_extra`, or the known one.
std::vector<std::uint8_t> encode_mavlink2(const MavlinkFrame& frame, std::optional<std::uint8_t> crc_extra = {},
                                          const std::vector<std::uint8_t>* signature = nullptr);
// A v1 frame (ids below 256 only).
std::vector<std::uint8_t> encode_mavlink1(const MavlinkFrame& frame, std::uint8_t crc_extra);

// The IMU messages' payloads, for the simulated nodes and the tests.
struct ImuFields {
  std::uint64_t time_usec = 0;     // SCALED_IMU*: time_boot_ms = time_usec / 1000
  std::array<double, 6> values{};  // acc, gyro in the message's units (counts, mG/mrad/s, m/s²/rad/s)
  std::array<double, 3> mag{};
  std::optional<double> temp_c;
  std::uint8_t imu_id = 0;
};
std::vector<std::uint8_t> encode_imu_payload(MavlinkImuMessage message, const ImuFields& fields);

struct MavlinkFilter {
  MavlinkImuMessage message = MavlinkImuMessage::raw_imu;
  std::optional<int> system_id, component_id;  // unset: the first sender of the message
  std::optional<int> imu_id;                   // RAW_IMU and HIGHRES_IMU's `id` (several IMUs)
};

class Mavlink2Decoder final : public SerialDecoder {
 public:
  explicit Mavlink2Decoder(MavlinkFilter filter) : filter_(filter) {}
  std::vector<SerialSample> push(std::span<const std::uint8_t> bytes) override;
  const SerialStreamStats& stats() const override { return stats_; }
  // The sender the samples came from (fixed by the first match when the filter left it open).
  std::optional<std::pair<int, int>> sender() const { return sender_; }

 private:
  // Decodes the frame at the buffer's start, if one is there: bytes used (0: wait for more).
  std::size_t take(std::vector<SerialSample>& out);
  void accept(bool v2, std::uint8_t seq, int sysid, int compid, std::uint32_t msgid,
              std::span<const std::uint8_t> payload, std::vector<SerialSample>& out);

  MavlinkFilter filter_;
  std::vector<std::uint8_t> buf_;
  std::size_t start_ = 0;  // first unread byte of buf_
  std::optional<std::pair<int, int>> sender_;
  std::optional<std::uint8_t> last_seq_;
  SerialStreamStats stats_;
};

}  // namespace calbench::devices::nodes::serial
