#pragma once
// A thermal chamber's controller on Modbus: the air temperature it reads (the
// process value) and the set point it holds, through the model's profile.
//
// Safety: every set point is clamped to the bench's allowed range, and from
// the first write on, a Chamber that goes out of scope — an error, an
// interruption, the end — writes the bench's safe set point back (unless
// told the chamber may keep its temperature: `release()`).
//
// Run/stop: a profile may have the commands `run` and `stop` (the loop on and
// off, e.g. a Watlow's Loop Control Mode) and a `control_mode` register to
// read back. Writing a set point runs the loop first, so a chamber that was
// stopped does not ignore a soak; `stop()` switches it off. A profile without
// them holds the chamber by its set point alone.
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
  std::optional<bool> running;        // the loop on, when the profile can read it back
};

struct SoakOptions {
  double tolerance_c = 0.5;               // within this of the target...
  std::chrono::milliseconds hold{60000};  // ...for this long
  std::chrono::milliseconds max_wait{3600000};
  std::chrono::milliseconds poll{1000};
  std::function<bool()> cancelled;  // asked before every poll: true ends the wait at once
  // Told after every read: the reading, how long the air has been within the
  // tolerance (0: not yet) and how long the wait may still take (max_wait).
  std::function<void(const ChamberReading& reading, double within_s, double left_s)> progress;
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
  // Whether the profile can switch the loop on and off.
  bool can_run_stop() const { return profile_.command("run") && profile_.command("stop"); }
  // The loop on / off (an invalid_input error naming the profile when it cannot).
  Expected<void> run();
  Expected<void> stop();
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
  Expected<void> unlock();  // the profile's first writes, once
  Expected<void> command(const char* name);
  bool safe_on_exit_ = false, unlocked_ = false, ran_ = false;
};

}  // namespace calbench::devices
