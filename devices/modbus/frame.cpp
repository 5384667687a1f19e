#include "devices/modbus/frame.hpp"

#include <fmt/format.h>

#include <bit>
#include <cmath>
#include <cstring>
#include <limits>

namespace calbench::devices::modbus {

const char* to_string(ExceptionCode code) {
  switch (code) {
    case ExceptionCode::illegal_function:
      return "illegal function";
    case ExceptionCode::illegal_data_address:
      return "illegal data address";
    case ExceptionCode::illegal_data_value:
      return "illegal data value";
    case ExceptionCode::server_device_failure:
      return "server device failure";
    case ExceptionCode::acknowledge:
      return "acknowledge";
    case ExceptionCode::server_device_busy:
      return "server device busy";
    case ExceptionCode::gateway_path_unavailable:
      return "gateway path unavailable";
    case ExceptionCode::gateway_target_failed:
      return "gateway target device failed to respond";
  }
  return "unknown exception";
}

std::uint16_t crc16(std::span<const std::uint8_t> bytes) {
  std::uint16_t crc = 0xFFFF;
  for (std::uint8_t b : bytes) {
    crc ^= b;
    for (int i = 0; i < 8; ++i)
      crc = (crc & 1) ? static_cast<std::uint16_t>((crc >> 1) ^ 0xA001) : static_cast<std::uint16_t>(crc >> 1);
  }
  return crc;
}

namespace {
void put16(std::vector<std::uint8_t>& v, std::uint16_t x) {
  v.push_back(static_cast<std::uint8_t>(x >> 8));
  v.push_back(static_cast<std::uint8_t>(x & 0xFF));
}
std::uint16_t get16(std::span<const std::uint8_t> b, std::size_t at) {
  return static_cast<std::uint16_t>((b[at] << 8) | b[at + 1]);
}
}  // namespace

std::vector<std::uint8_t> read_response_pdu(FunctionCode fc, std::span<const std::uint16_t> registers) {
  std::vector<std::uint8_t> pdu = {static_cast<std::uint8_t>(fc), static_cast<std::uint8_t>(2 * registers.size())};
  for (auto r : registers) put16(pdu, r);
  return pdu;
}

std::vector<std::uint8_t> write_response_pdu(const Request& req) {
  std::vector<std::uint8_t> pdu = {static_cast<std::uint8_t>(req.function)};
  put16(pdu, req.address);
  put16(pdu, req.function == FunctionCode::write_single_register ? req.values.at(0) : req.count);
  return pdu;
}

std::vector<std::uint8_t> exception_pdu(FunctionCode fc, ExceptionCode code) {
  return {static_cast<std::uint8_t>(static_cast<std::uint8_t>(fc) | 0x80), static_cast<std::uint8_t>(code)};
}

std::vector<std::uint8_t> rtu_frame(std::uint8_t unit, std::span<const std::uint8_t> pdu) {
  // Reserved, then filled: built as {unit} + insert, GCC 12 at -O3 sees an out-of-bounds
  // write that is not there (-Warray-bounds).
  std::vector<std::uint8_t> f;
  f.reserve(pdu.size() + 3);
  f.push_back(unit);
  f.insert(f.end(), pdu.begin(), pdu.end());
  const std::uint16_t crc = crc16(f);
  f.push_back(static_cast<std::uint8_t>(crc & 0xFF));  // CRC: low byte first
  f.push_back(static_cast<std::uint8_t>(crc >> 8));
  return f;
}

std::vector<std::uint8_t> tcp_frame(std::uint16_t transaction, std::uint8_t unit, std::span<const std::uint8_t> pdu) {
  std::vector<std::uint8_t> f;
  put16(f, transaction);
  put16(f, 0);
  put16(f, static_cast<std::uint16_t>(pdu.size() + 1));
  f.push_back(unit);
  f.insert(f.end(), pdu.begin(), pdu.end());
  return f;
}

namespace {

// Length of a request PDU from its first bytes, or 0 if more bytes are needed,
// or -1 for a function code we cannot frame.
long pdu_length(std::span<const std::uint8_t> pdu) {
  if (pdu.empty()) return 0;
  switch (pdu[0]) {
    case 0x03:
    case 0x04:
    case 0x06:
      return 5;
    case 0x10:
      return pdu.size() < 6 ? 0 : 6 + static_cast<long>(pdu[5]);
    default:
      return -1;
  }
}

ParseResult decode_pdu(std::uint8_t unit, std::span<const std::uint8_t> pdu) {
  ParseResult r;
  r.status = ParseResult::Status::ok;
  r.request.unit = unit;
  r.request.function = static_cast<FunctionCode>(pdu[0]);
  r.request.address = get16(pdu, 1);
  if (pdu[0] == 0x06) {
    r.request.count = 1;
    r.request.values = {get16(pdu, 3)};
  } else {
    r.request.count = get16(pdu, 3);
    if (pdu[0] == 0x10) {
      if (pdu[5] != 2 * r.request.count) {
        r.status = ParseResult::Status::bad;
        r.error = fmt::format("byte count {} does not match {} registers", pdu[5], r.request.count);
        return r;
      }
      for (std::uint16_t i = 0; i < r.request.count; ++i) r.request.values.push_back(get16(pdu, 6 + 2 * i));
    }
  }
  return r;
}

}  // namespace

ParseResult parse_rtu_request(std::span<const std::uint8_t> buf) {
  ParseResult r;
  if (buf.size() < 2) return r;
  const long n = pdu_length(buf.subspan(1));
  if (n < 0) {
    // Cannot frame it: drop a byte and resynchronise.
    r.status = ParseResult::Status::bad;
    r.consumed = 1;
    r.error = fmt::format("unknown function code 0x{:02X}", buf[1]);
    return r;
  }
  if (n == 0 || buf.size() < static_cast<std::size_t>(1 + n + 2)) return r;
  const std::size_t len = static_cast<std::size_t>(1 + n);
  const std::uint16_t want = crc16(buf.first(len));
  const std::uint16_t got = static_cast<std::uint16_t>(buf[len] | (buf[len + 1] << 8));
  if (want != got) {
    r.status = ParseResult::Status::bad;
    r.consumed = 1;
    r.error = "bad CRC";
    return r;
  }
  r = decode_pdu(buf[0], buf.subspan(1, static_cast<std::size_t>(n)));
  r.consumed = len + 2;
  return r;
}

ParseResult parse_tcp_request(std::span<const std::uint8_t> buf) {
  ParseResult r;
  if (buf.size() < 8) return r;
  const std::uint16_t length = get16(buf, 4);
  if (get16(buf, 2) != 0 || length < 2 || length > 254) {
    r.status = ParseResult::Status::bad;
    r.consumed = buf.size();  // a TCP stream that lost its framing cannot be resynchronised
    r.error = "bad MBAP header";
    return r;
  }
  if (buf.size() < 6u + length) return r;
  const auto pdu = buf.subspan(7, length - 1u);
  const long n = pdu_length(pdu);
  if (n < 0) {
    r.status = ParseResult::Status::bad;
    r.unsupported_function = true;
    r.request.unit = buf[6];
    r.request.function = static_cast<FunctionCode>(pdu[0]);
    r.request.transaction = get16(buf, 0);
    r.consumed = 6u + length;
    r.error = fmt::format("unsupported function code 0x{:02X}", pdu[0]);
    return r;
  }
  if (n != static_cast<long>(pdu.size())) {
    r.status = ParseResult::Status::bad;
    r.consumed = 6u + length;
    r.error = "PDU length does not match the MBAP length";
    return r;
  }
  r = decode_pdu(buf[6], pdu);
  r.request.transaction = get16(buf, 0);
  r.consumed = 6u + length;
  return r;
}

const char* to_string(ValueType t) {
  switch (t) {
    case ValueType::int16:
      return "int16";
    case ValueType::uint16:
      return "uint16";
    case ValueType::int32:
      return "int32";
    case ValueType::uint32:
      return "uint32";
    case ValueType::float32:
      return "float32";
  }
  return "?";
}

int register_count(ValueType t) {
  return t == ValueType::int16 || t == ValueType::uint16 ? 1 : 2;
}

double decode_value(ValueType type, WordOrder order, std::span<const std::uint16_t> regs) {
  if (register_count(type) == 1) {
    return type == ValueType::int16 ? static_cast<double>(static_cast<std::int16_t>(regs[0])) : regs[0];
  }
  const std::uint32_t hi = order == WordOrder::high_first ? regs[0] : regs[1];
  const std::uint32_t lo = order == WordOrder::high_first ? regs[1] : regs[0];
  const std::uint32_t u = (hi << 16) | lo;
  switch (type) {
    case ValueType::int32:
      return static_cast<double>(static_cast<std::int32_t>(u));
    case ValueType::uint32:
      return static_cast<double>(u);
    default:
      return static_cast<double>(std::bit_cast<float>(u));
  }
}

std::vector<std::uint16_t> encode_value(ValueType type, WordOrder order, double value, bool* saturated) {
  auto clamp = [&](double lo, double hi) {
    const double r = std::round(value);
    const double c = std::min(std::max(r, lo), hi);
    if (saturated) *saturated = c != r;
    return c;
  };
  if (saturated) *saturated = false;
  switch (type) {
    case ValueType::int16:
      return {static_cast<std::uint16_t>(static_cast<std::int16_t>(clamp(-32768, 32767)))};
    case ValueType::uint16:
      return {static_cast<std::uint16_t>(clamp(0, 65535))};
    default:
      break;
  }
  std::uint32_t u = 0;
  if (type == ValueType::int32)
    u = static_cast<std::uint32_t>(static_cast<std::int32_t>(clamp(-2147483648.0, 2147483647.0)));
  else if (type == ValueType::uint32)
    u = static_cast<std::uint32_t>(clamp(0, 4294967295.0));
  else
    u = std::bit_cast<std::uint32_t>(static_cast<float>(value));
  const auto hi = static_cast<std::uint16_t>(u >> 16), lo = static_cast<std::uint16_t>(u & 0xFFFF);
  return order == WordOrder::high_first ? std::vector<std::uint16_t>{hi, lo} : std::vector<std::uint16_t>{lo, hi};
}

}  // namespace calbench::devices::modbus
