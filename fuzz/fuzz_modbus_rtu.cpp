// Modbus RTU requests as the simulated instruments parse them (frame.hpp): a
// request that parses is answered, and the answer framed with a valid CRC.
#include <vector>

#include "devices/modbus/frame.hpp"
#include "fuzz/fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace calbench::devices::modbus;
  const auto r = parse_rtu_request(std::span<const std::uint8_t>(data, size));
  if (r.consumed > size) calbench::fuzz::broken("consumed more bytes than given");
  if (r.status == ParseResult::Status::ok) {
    const bool read = r.request.function == FunctionCode::read_holding_registers ||
                      r.request.function == FunctionCode::read_input_registers;
    const std::vector<std::uint16_t> regs(r.request.count, 0xA55A);
    const auto reply =
        rtu_frame(r.request.unit, read ? read_response_pdu(r.request.function, regs) : write_response_pdu(r.request));
    if (crc16(reply) != 0) calbench::fuzz::broken("a framed reply does not check its own CRC");
  }
  return 0;
}
