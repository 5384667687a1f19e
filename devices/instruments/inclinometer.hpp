#pragma once
// A digital inclinometer on Modbus: tilt about one or two axes and
// temperature, decoded through the model's profile.
#include <memory>
#include <optional>

#include "core/clock.hpp"
#include "devices/modbus/client.hpp"
#include "devices/modbus/profile.hpp"

namespace calbench::devices {

struct TiltReading {
  std::optional<double> x_deg, y_deg;  // an axis the model lacks stays empty
  std::optional<double> temperature_c;
};

// Mean and standard deviation of several readings: the reference of a pose.
struct StableTilt {
  TiltReading mean, std_dev;
  int samples = 0;
};

class Inclinometer {
 public:
  static Expected<Inclinometer> open(const modbus::Profile& profile, const modbus::PortSpec& port,
                                     const modbus::ClientOptions& options, std::shared_ptr<core::BenchClock> clock);
  Expected<TiltReading> read();
  Expected<StableTilt> read_stable(int samples, std::chrono::milliseconds interval);
  modbus::ModbusClient& client() { return *client_; }
  const modbus::Profile& profile() const { return profile_; }

 private:
  Inclinometer(modbus::Profile p, std::unique_ptr<modbus::ModbusClient> c, std::shared_ptr<core::BenchClock> clock)
      : profile_(std::move(p)), client_(std::move(c)), clock_(std::move(clock)) {}
  modbus::Profile profile_;
  std::unique_ptr<modbus::ModbusClient> client_;
  std::shared_ptr<core::BenchClock> clock_;
};

}  // namespace calbench::devices
