#pragma once
// Reads named profile registers through a client, merging neighbours that the
// same function code reads into one transaction (never reading across a gap,
// which a device may refuse). A failed transaction fails the whole read: no
// value is returned that did not come from a good reply.
#include <map>
#include <string>
#include <vector>

#include "devices/modbus/client.hpp"
#include "devices/modbus/profile.hpp"

namespace calbench::devices {

using RegisterValues = std::map<std::string, std::vector<std::uint16_t>>;

Expected<RegisterValues> read_registers(modbus::ModbusClient& client, const modbus::Profile& profile,
                                        const std::vector<std::string>& names);

// Writes one command step, its value `speed` replaced by the argument `speed`.
Expected<void> write_step(modbus::ModbusClient& client, const modbus::Profile& profile, const modbus::CommandStep& step,
                          double speed = 0);

}  // namespace calbench::devices
