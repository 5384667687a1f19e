#pragma once
// The Modbus client all instrument drivers talk through (libmodbus underneath).
//
// Every transaction flushes stale bytes first, so a reply that arrives after
// its request timed out is discarded instead of being read as the answer to the
// next request (on RTU, which has no transaction ids, libmodbus' link recovery
// also waits a full response timeout and flushes after each timeout). Timeouts,
// bad replies and busy/acknowledge exceptions are retried with exponential
// backoff; other exceptions are final. A TCP link reset by the peer is closed
// and reconnected. A failed read never yields a value.
#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "devices/modbus/frame.hpp"
#include "devices/modbus/port.hpp"

namespace calbench::devices::modbus {

struct ClientOptions {
  int unit = 1;
  std::chrono::milliseconds response_timeout{300};
  std::chrono::milliseconds byte_timeout{50};
  std::chrono::milliseconds inter_frame_gap{2};  // silence kept before each request (RTU)
  int retries = 2;                               // further attempts after the first
  std::chrono::milliseconds backoff{20};         // before the first retry; doubles each time
  // When set, no call takes longer than this: attempts, recovery waits and
  // backoffs are cut to fit, and the error names this as the timeout.
  std::optional<std::chrono::milliseconds> deadline;

  // A technician's "--timeout T --retries N": every call ends within T, its
  // attempts sharing it (each attempt's reply timeout is T / (2·(N + 1)), the
  // 2 for libmodbus' recovery wait after a timeout).
  static ClientOptions within(std::chrono::milliseconds total, int retries, int unit);

  std::optional<std::string> validate() const;
  // The longest one call can take: the deadline if set, else every attempt
  // timing out, with link recovery's wait, plus the backoffs.
  std::chrono::milliseconds call_bound() const;
};

struct ClientStats {
  std::uint64_t transactions = 0, attempts = 0, retries = 0, reconnects = 0, failures = 0;
};

class ModbusClient {
 public:
  static Expected<std::unique_ptr<ModbusClient>> open(const PortSpec& port, const ClientOptions& options);
  ~ModbusClient();
  ModbusClient(const ModbusClient&) = delete;
  ModbusClient& operator=(const ModbusClient&) = delete;

  // FC03 (holding) or FC04 (input) registers.
  Expected<std::vector<std::uint16_t>> read(FunctionCode fc, std::uint16_t address, std::uint16_t count);
  Expected<void> write_single(std::uint16_t address, std::uint16_t value);                      // FC06
  Expected<void> write_multiple(std::uint16_t address, std::span<const std::uint16_t> values);  // FC16

  const PortSpec& port() const { return port_; }
  const ClientOptions& options() const { return options_; }
  const ClientStats& stats() const { return stats_; }
  std::string describe() const;  // "tcp://127.0.0.1:1502 unit 1"

 private:
  ModbusClient(PortSpec port, ClientOptions options);
  Expected<void> connect();
  template <typename Op>
  Expected<void> transact(const char* what, Op op);

  PortSpec port_;
  ClientOptions options_;
  ClientStats stats_;
  struct Ctx;
  std::unique_ptr<Ctx> ctx_;
};

}  // namespace calbench::devices::modbus
