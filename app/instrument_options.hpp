#pragma once
// Options every instrument command shares, and finding profiles by name.
#include <CLI/CLI.hpp>
#include <string>

#include "bench/profiles.hpp"
#include "devices/modbus/client.hpp"
#include "devices/modbus/profile.hpp"

namespace calbench::cli {
namespace modbus = devices::modbus;

struct InstrumentOptions {
  std::string profile;
  std::string port;
  int unit = -1;  // -1: the profile's
  int timeout_ms = 1000;
  int retries = 2;
  double steps_per_rev = 0;  // 0: the profile's
  double gear = 0;
  bool json = false;

  void add_to(CLI::App& app, bool turntable);
  modbus::ClientOptions client_options(const modbus::Profile& p) const;
};

struct Opened {
  modbus::Profile profile;
  modbus::PortSpec port;
};
Expected<Opened> resolve(const InstrumentOptions& o);

}  // namespace calbench::cli
