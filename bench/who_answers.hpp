#pragma once
// Who answers at a Modbus port and unit when the model asked for does not: a
// read of one instrument met a Modbus exception (the unit is there, but has not
// got that register), so each built-in profile of another model is tried with
// reads only — every register it reads, never a write (a chamber's unlock
// neither) — and the models whose registers all answer are named. Both `check`
// and `read` say it ("an oriental-az turntable answers there").
#include <chrono>
#include <string>

#include "core/error.hpp"
#include "devices/modbus/port.hpp"

namespace calbench::bench {

// "an oriental-az turntable" (or "a witmotion-wt901c-485 or witmotion-hwt9073-485
// inclinometer", when their registers are alike), or "" when no built-in model's
// registers all answer. `asked` is the model tried, left out.
std::string who_answers(const devices::modbus::PortSpec& port, int unit, const std::string& asked,
                        std::chrono::milliseconds timeout);

// The message for an instrument that answered with a Modbus exception or a
// reply that does not decode: "tcp://… unit 1 answers, but not as a
// watlow-ez-zone-pm chamber (MESSAGE); an oriental-az turntable answers there:
// check --profile and --unit". Other errors are returned as they are.
Error not_this_model(const Error& e, const devices::modbus::PortSpec& port, int unit, const std::string& model,
                     const char* instrument, std::chrono::milliseconds timeout);

}  // namespace calbench::bench
