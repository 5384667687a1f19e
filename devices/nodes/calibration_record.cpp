#include "devices/nodes/calibration_record.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <bit>
#include <cstring>

#include "devices/nodes/byte_order.hpp"
#include "devices/nodes/protocol.hpp"

namespace calbench::devices::nodes {
namespace {

void putf(std::vector<std::uint8_t>& v, double x) {
  put_le32(v, std::bit_cast<std::uint32_t>(static_cast<float>(x)));
}
void put_text(std::vector<std::uint8_t>& v, const std::string& s, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i) v.push_back(i < s.size() ? static_cast<std::uint8_t>(s[i]) : 0);
}

int hex_digit(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

// 32 hex digits -> 16 bytes (empty: zeros).
Expected<std::array<std::uint8_t, 16>> session_bytes(const std::string& id) {
  std::array<std::uint8_t, 16> b{};
  if (id.empty()) return b;
  if (id.size() != 32)
    return fail(ErrorKind::invalid_input, fmt::format("session id '{}' is not 32 hexadecimal digits", id));
  for (std::size_t i = 0; i < 16; ++i) {
    const int hi = hex_digit(id[2 * i]), lo = hex_digit(id[2 * i + 1]);
    if (hi < 0 || lo < 0)
      return fail(ErrorKind::invalid_input, fmt::format("session id '{}' is not 32 hexadecimal digits", id));
    b[i] = static_cast<std::uint8_t>(hi * 16 + lo);
  }
  return b;
}

// The parameters a model of this kind holds.
std::size_t parameters_of(const RecordModel& m) {
  std::size_t n = 0;
  switch (m.kind) {
    case 0:
      return 0;
    case 1:
      n = 6;
      break;
    case 2:
      n = 2u * (m.knots[0] + m.knots[1] + m.knots[2]);
      break;
    case 3:
      n = 21;
      break;
    default:
      return static_cast<std::size_t>(-1);
  }
  return n + (m.thermal ? 24 : 0);
}

}  // namespace

std::string checksum_text(const Checksum& sum) {
  std::string s = "sha256:";
  for (auto b : sum) s += fmt::format("{:02x}", b);
  return s;
}

Expected<Checksum> parse_checksum(const std::string& text) {
  Checksum sum{};
  const std::string prefix = "sha256:";
  if (text.rfind(prefix, 0) != 0 || text.size() != prefix.size() + 64)
    return fail(ErrorKind::integrity, fmt::format("checksum '{}' is not sha256:<64 hex digits>", text));
  for (std::size_t i = 0; i < 32; ++i) {
    const int hi = hex_digit(text[prefix.size() + 2 * i]), lo = hex_digit(text[prefix.size() + 2 * i + 1]);
    if (hi < 0 || lo < 0)
      return fail(ErrorKind::integrity, fmt::format("checksum '{}' is not sha256:<64 hex digits>", text));
    sum[i] = static_cast<std::uint8_t>(hi * 16 + lo);
  }
  return sum;
}

Expected<std::vector<std::uint8_t>> encode_record(const RecordContent& c) {
  auto session = session_bytes(c.session_id);
  if (!session) return tl::unexpected(session.error());
  if (c.serial.size() > 16)
    return fail(ErrorKind::invalid_input,
                fmt::format("serial '{}' is longer than the 16 characters a record holds", c.serial));
  std::vector<std::uint8_t> b = {'C', 'B', 'C', 'L', kRecordVersion, 0, 0, 0};
  b.insert(b.end(), c.checksum.begin(), c.checksum.end());
  put_text(b, c.serial, 16);
  b.insert(b.end(), session->begin(), session->end());
  put_le32(b, c.created_s);
  put_le32(b, 0);
  for (const auto* m : {&c.accel, &c.gyro}) {
    if (parameters_of(*m) != m->parameters.size())
      return fail(ErrorKind::invalid_input,
                  fmt::format("a model of kind {} with {} parameters", m->kind, m->parameters.size()));
    b.push_back(m->kind);
    b.push_back(m->thermal ? 1 : 0);
    b.insert(b.end(), m->knots.begin(), m->knots.end());
    for (double v : m->parameters) putf(b, v);
  }
  const std::size_t length = b.size() + 2;
  if (length > 0xFFFF)
    return fail(ErrorKind::invalid_input, fmt::format("a record of {} bytes; at most 65535", length));
  b[6] = static_cast<std::uint8_t>(length & 0xFF);
  b[7] = static_cast<std::uint8_t>(length >> 8);
  put_le16(b, crc16_ccitt(b));
  return b;
}

Expected<RecordHeader> decode_record_header(std::span<const std::uint8_t> r) {
  if (r.size() < kRecordHeaderLength + 12)
    return fail(ErrorKind::protocol, fmt::format("a calibration record of {} bytes is too short", r.size()));
  if (std::memcmp(r.data(), "CBCL", 4) != 0)
    return fail(ErrorKind::protocol, "the node's calibration record does not start with CBCL");
  RecordHeader h;
  h.version = r[4];
  if (h.version != kRecordVersion)
    return fail(ErrorKind::protocol, fmt::format("calibration record version {}; this calbench reads version {}",
                                                 h.version, kRecordVersion));
  h.length = static_cast<std::size_t>(r[6] | (r[7] << 8));
  if (h.length != r.size())
    return fail(ErrorKind::protocol,
                fmt::format("the calibration record says {} bytes and {} were read", h.length, r.size()));
  const auto crc = static_cast<std::uint16_t>(r[h.length - 2] | (r[h.length - 1] << 8));
  if (crc != crc16_ccitt(r.first(h.length - 2)))
    return fail(ErrorKind::protocol, "the node's calibration record fails its CRC");
  std::memcpy(h.checksum.data(), &r[8], 32);
  for (std::size_t i = 0; i < 16 && r[40 + i]; ++i) h.serial.push_back(static_cast<char>(r[40 + i]));
  bool any = false;
  std::string sid;
  for (std::size_t i = 0; i < 16; ++i) {
    any = any || r[56 + i] != 0;
    sid += fmt::format("{:02x}", r[56 + i]);
  }
  if (any) h.session_id = sid;
  h.created_s = static_cast<std::uint32_t>(r[72]) | (static_cast<std::uint32_t>(r[73]) << 8) |
                (static_cast<std::uint32_t>(r[74]) << 16) | (static_cast<std::uint32_t>(r[75]) << 24);
  return h;
}

std::string cal_result_text(int code) {
  switch (code) {
    case 0:
      return "done";
    case 1:
      return "the record is longer than the node holds (or shorter than a header)";
    case 2:
      return "a chunk out of order (not at the next offset, past the length, or without CAL_BEGIN)";
    case 3:
      return "a chunk's CRC is wrong";
    case 4:
      return "the commit came before the whole record";
    case 5:
      return "the record's CRC is wrong";
    case 6:
      return "a record version this node does not read";
    case 7:
      return "the node finds the record malformed (a model kind, more knots than it holds, a parameter that is "
             "not finite or divides by zero)";
    case 8:
      return "the node's storage refused it";
    case 9:
      return "the node holds no calibration";
    default:
      return fmt::format("result {}", code);
  }
}

}  // namespace calbench::devices::nodes
