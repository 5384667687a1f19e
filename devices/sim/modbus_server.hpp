#pragma once
// Puts simulated instruments on a real wire: Modbus TCP on a loopback address
// and Modbus RTU on a pseudo-terminal, several devices per wire by unit id, as
// on an RS-485 bus. Built on the pure codec of devices/modbus/frame.hpp, not
// on libmodbus, so the drivers' libmodbus client meets an independent peer.
//
// Fault injection (FaultSpec): each request may be dropped (no reply), answered
// late, answered corrupted (RTU: one bit flipped, caught by the CRC; TCP, which
// has no checksum of its own, a wrong transaction id), answered with an
// exception (busy or device failure), or, on TCP, met by closing the connection.
#include <atomic>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "core/error.hpp"
#include "devices/sim/instruments.hpp"

namespace calbench::devices::sim {

struct FaultSpec {
  double drop = 0, late = 0, corrupt = 0, exception = 0, disconnect = 0;  // probabilities per request
  int late_ms = 700;
  std::uint64_t seed = 1;

  // "drop=0.01,late=0.01,corrupt=0.01,exception=0.01,disconnect=0.01,late_ms=700,seed=3"
  // or "all=0.05" (that probability split evenly over the five kinds).
  static Expected<FaultSpec> parse(const std::string& text);
  double total() const { return drop + late + corrupt + exception + disconnect; }
};

struct ServerStats {
  std::atomic<std::uint64_t> requests{0}, replies{0}, dropped{0}, late{0}, corrupted{0}, exceptions{0}, disconnects{0},
      bad_frames{0};
};

// One bus: a device whose unit id an earlier one already has moves to the
// next free id (1-247, wrapping), so profiles that share a default still serve.
void give_distinct_units(const std::vector<std::shared_ptr<SimDevice>>& devices);

class ModbusServer {
 public:
  ModbusServer(std::vector<std::shared_ptr<SimDevice>> devices, FaultSpec faults = {});
  ~ModbusServer();
  ModbusServer(const ModbusServer&) = delete;
  ModbusServer& operator=(const ModbusServer&) = delete;

  // Listens on a loopback address (port 0: a free one); returns the port.
  Expected<int> listen_tcp(const std::string& host, int port);
  // Opens a pseudo-terminal and returns the path clients open.
  Expected<std::string> open_rtu();
  void start();
  void stop();  // closes everything; idempotent

  const ServerStats& stats() const { return stats_; }
  void set_faults(const FaultSpec& f);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  ServerStats stats_;
};

}  // namespace calbench::devices::sim
