#pragma once
// Modbus application protocol, the parts the bench uses (Modbus Application
// Protocol Specification V1.1b3): read holding registers (0x03), read input
// registers (0x04), write single register (0x06), write multiple registers
// (0x10), and exception responses (function | 0x80, exception code).
//
//   PDU        = function code, data
//   RTU frame  = unit, PDU, CRC-16/MODBUS (polynomial 0xA001 reflected, init 0xFFFF, low byte first)
//   TCP frame  = MBAP (transaction id, protocol id 0, length = 1 + |PDU|, unit), PDU
//
// Pure encode/decode: no I/O. The simulated instruments' server is built on it;
// the client side uses libmodbus, so tests pit two independent codecs against
// each other.
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace calbench::devices::modbus {

enum class FunctionCode : std::uint8_t {
  read_holding_registers = 0x03,
  read_input_registers = 0x04,
  write_single_register = 0x06,
  write_multiple_registers = 0x10,
};

enum class ExceptionCode : std::uint8_t {
  illegal_function = 0x01,
  illegal_data_address = 0x02,
  illegal_data_value = 0x03,
  server_device_failure = 0x04,
  acknowledge = 0x05,
  server_device_busy = 0x06,
  gateway_path_unavailable = 0x0A,
  gateway_target_failed = 0x0B,
};
const char* to_string(ExceptionCode code);

std::uint16_t crc16(std::span<const std::uint8_t> bytes);

struct Request {
  std::uint8_t unit = 0;
  FunctionCode function = FunctionCode::read_holding_registers;
  std::uint16_t address = 0;
  std::uint16_t count = 0;            // reads: registers to read; writes: registers written
  std::vector<std::uint16_t> values;  // writes
  std::uint16_t transaction = 0;      // TCP only
};

// Response PDUs for a request.
std::vector<std::uint8_t> read_response_pdu(FunctionCode fc, std::span<const std::uint16_t> registers);
std::vector<std::uint8_t> write_response_pdu(const Request& req);
std::vector<std::uint8_t> exception_pdu(FunctionCode fc, ExceptionCode code);

// Frames around a PDU.
std::vector<std::uint8_t> rtu_frame(std::uint8_t unit, std::span<const std::uint8_t> pdu);
std::vector<std::uint8_t> tcp_frame(std::uint16_t transaction, std::uint8_t unit, std::span<const std::uint8_t> pdu);

// Incremental request parsing from a byte stream (server side).
struct ParseResult {
  enum class Status { need_more, ok, bad } status = Status::need_more;
  std::size_t consumed = 0;  // bytes to drop from the front of the buffer
  Request request;
  std::string error;                  // status bad: why (bad CRC, unknown function, length)
  bool unsupported_function = false;  // well-framed request with a function we do not serve
};

// RTU: the request at the start of `buf`. On a bad CRC one byte is consumed, so
// the caller resynchronises on the next byte.
ParseResult parse_rtu_request(std::span<const std::uint8_t> buf);
// TCP: one MBAP-framed request at the start of `buf`.
ParseResult parse_tcp_request(std::span<const std::uint8_t> buf);

// Typed values in registers. Word order applies to 32-bit types: `high_first`
// is the Modbus convention (big-endian words); `low_first` swaps the words.
enum class ValueType { int16, uint16, int32, uint32, float32 };
enum class WordOrder { high_first, low_first };
const char* to_string(ValueType t);
int register_count(ValueType t);

// Raw register contents -> number (before scaling).
double decode_value(ValueType type, WordOrder order, std::span<const std::uint16_t> regs);
// Number -> raw register contents; out of range values saturate (and say so).
std::vector<std::uint16_t> encode_value(ValueType type, WordOrder order, double value, bool* saturated = nullptr);

}  // namespace calbench::devices::modbus
