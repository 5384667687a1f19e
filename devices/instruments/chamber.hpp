#pragma once
// A thermal chamber's controller on Modbus: the air temperature it reads (the
// process value) and the set point it holds, through the model's profile.
//
// Safety: every set point is clamped to the bench's allowed range, and from
// the first write on, a Chamber that goes out of scope — an error, an
// interruption, the end — writes the bench's safe set point back (unless
// told the chamber may keep its temperature: `release()`).
#include <chrono>
#include <functional>
#include <memory>
#include <optional>

#include "core/clock.hpp"
#include "devices/modbus/client.hpp"
#include "devices/modbus/profile.hpp"

namespace calbench::devices {

struct ChamberLimits {
  double min_c = -40, max_c = 85;  // set points outside are clamped into this range
  double safe_c = 25;              // where the chamber is left on every way out
  std::optional<std::string> validate() const;
};

struct ChamberReading {
  double air_c = 0;                   // the process value
  std::optional<double> set_point_c;  // as the controller holds it
};

struct SoakOptions {
  double tolerance_c = 0.5;               // within this of the target...
  std::chrono::milliseconds hold{60000};  // ...for this long
  std::chrono::milliseconds max_wait{3600000};
  std::chrono::milliseconds poll{1000};
  std::function<bool()> cancelled;  // asked before every poll: true ends the wait at once
  std::optional<std::string> validate() const;
};

class Chamber {
 public:
  static Expected<std::unique_ptr<Chamber>> open(const modbus::Profile& profile, const modbus::PortSpec& port,
                                                 const modbus::ClientOptions& options, const ChamberLimits& limits,
                                                 std::shared_ptr<core::BenchClock> clock);
  ~Chamber();
  Expected<ChamberReading> read();
  // Writes the set point clamped into the limits; returns what was written.
  Expected<double> set(double celsius);
  Expected<void> to_safe();  // the safe set point
  // Until the air stays within tolerance of `target_c` for the hold; an error
  // naming the chamber, its reading and the target when it does not within max_wait.
  Expected<ChamberReading> wait_settled(double target_c, const SoakOptions& options);
  void release() { safe_on_exit_ = false; }
  // Whether a set point was written since it was opened (or last put back at the safe one).
  bool was_set() const { return safe_on_exit_; }
  const ChamberLimits& limits() const { return limits_; }
  modbus::ModbusClient& client() { return *client_; }

 private:
  Chamber(modbus::Profile p, std::unique_ptr<modbus::ModbusClient> c, ChamberLimits l,
          std::shared_ptr<core::BenchClock> clock)
      : profile_(std::move(p)), client_(std::move(c)), limits_(l), clock_(std::move(clock)) {}
  modbus::Profile profile_;
  std::unique_ptr<modbus::ModbusClient> client_;
  ChamberLimits limits_;
  std::shared_ptr<core::BenchClock> clock_;
  bool safe_on_exit_ = false, unlocked_ = false;
};

}  // namespace calbench::devices
