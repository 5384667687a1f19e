#include "app/instrument_options.hpp"

#include <fmt/format.h>
#include <unistd.h>

#include <filesystem>

#include "bench/profiles.hpp"
#include "core/atomic_file.hpp"

namespace calbench::cli {

void InstrumentOptions::add_to(CLI::App& app, bool turntable) {
  app.add_option("--profile", profile, "instrument model: a profile name (see fixtures/profiles) or a YAML file")
      ->required();
  app.add_option("--port", port, "rtu:/dev/ttyUSB0?baud=9600&parity=N&data=8&stop=1 or tcp://HOST:PORT")->required();
  app.add_option("--unit", unit, "Modbus unit id (default: the profile's)")->check(CLI::Range(0, 247));
  app.add_option("--timeout", timeout_ms, "ms: every call to the instrument ends within this, retries included")
      ->default_val(1000)
      ->check(CLI::Range(10, 600000));
  app.add_option("--retries", retries, "retries after a timeout or busy reply")
      ->default_val(2)
      ->check(CLI::Range(0, 10));
  app.add_flag("--json", json, "print one JSON object");
  if (turntable) {
    app.add_option("--steps-per-rev", steps_per_rev, "motor steps per revolution (default: the profile's)")
        ->check(CLI::PositiveNumber);
    app.add_option("--gear", gear, "motor turns per table turn (default: the profile's)")->check(CLI::PositiveNumber);
  }
}

modbus::ClientOptions InstrumentOptions::client_options(const modbus::Profile& p) const {
  return modbus::ClientOptions::within(std::chrono::milliseconds(timeout_ms), retries, unit >= 0 ? unit : p.unit);
}

Expected<Opened> resolve(const InstrumentOptions& o) {
  auto p = bench::load_profile(o.profile);
  if (!p) return tl::unexpected(p.error());
  if (o.steps_per_rev > 0) p->turntable.steps_per_rev = o.steps_per_rev;
  if (o.gear > 0) p->turntable.gear = o.gear;
  auto port = modbus::parse_port(o.port, p->serial);
  if (!port) return tl::unexpected(port.error());
  return Opened{*p, *port};
}

}  // namespace calbench::cli
