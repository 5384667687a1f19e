#pragma once
// Where an instrument is: `rtu:/dev/ttyUSB0?baud=9600&parity=N&data=8&stop=1`
// (RS-485 / RS-232, Modbus RTU) or `tcp://HOST:PORT` (Modbus TCP).
#include <string>

#include "core/error.hpp"

namespace calbench::devices::modbus {

struct PortSpec {
  enum class Kind { rtu, tcp } kind = Kind::tcp;
  // RTU
  std::string device;
  int baud = 9600;
  char parity = 'N';  // N, E, O
  int data_bits = 8;
  int stop_bits = 1;
  bool rs485 = false;  // ?rs485=1: ask the adapter for RS-485 mode (refusal is not an error)
  // TCP
  std::string host;
  int port = 502;

  std::string to_string() const;
};

// Parses a port URI; `defaults` supplies serial settings the URI leaves out
// (a profile's factory settings). Errors name the part that is wrong.
Expected<PortSpec> parse_port(const std::string& uri, const PortSpec& defaults = {});

}  // namespace calbench::devices::modbus
