#include "devices/modbus/client.hpp"

#include <fmt/format.h>
#include <modbus.h>

#include <cerrno>
#include <cstring>
#include <thread>

namespace calbench::devices::modbus {

struct ModbusClient::Ctx {
  modbus_t* m = nullptr;
  bool connected = false;
  ~Ctx() {
    if (m) {
      if (connected) modbus_close(m);
      modbus_free(m);
    }
  }
};

std::optional<std::string> ClientOptions::validate() const {
  if (unit < 0 || unit > 247) return fmt::format("unit {} must be 0-247", unit);
  if (response_timeout.count() < 1) return "the response timeout must be at least 1 ms";
  if (byte_timeout.count() < 1) return "the byte timeout must be at least 1 ms";
  if (retries < 0 || retries > 10) return fmt::format("retries {} must be 0-10", retries);
  if (backoff.count() < 0) return "the backoff must not be negative";
  if (deadline && deadline->count() < 1) return "the call deadline must be at least 1 ms";
  return std::nullopt;
}

ClientOptions ClientOptions::within(std::chrono::milliseconds total, int retries, int unit) {
  ClientOptions o;
  o.unit = unit;
  o.retries = retries;
  o.deadline = total;
  o.response_timeout = std::max(std::chrono::milliseconds(2), total / (2 * (retries + 1)));
  o.byte_timeout = std::min(o.response_timeout, std::chrono::milliseconds(50));
  o.backoff = std::min(o.backoff, std::max(std::chrono::milliseconds(1), total / 50));
  return o;
}

std::chrono::milliseconds ClientOptions::call_bound() const {
  if (deadline) return *deadline;
  std::chrono::milliseconds total{0}, b = backoff;
  for (int i = 0; i <= retries; ++i) {
    total += 2 * response_timeout + byte_timeout + inter_frame_gap;
    if (i < retries) {
      total += b;
      b *= 2;
    }
  }
  return total;
}

ModbusClient::ModbusClient(PortSpec port, ClientOptions options)
    : port_(std::move(port)), options_(options), ctx_(std::make_unique<Ctx>()) {}

ModbusClient::~ModbusClient() = default;

std::string ModbusClient::describe() const {
  return fmt::format("{} unit {}", port_.to_string(), options_.unit);
}

Expected<std::unique_ptr<ModbusClient>> ModbusClient::open(const PortSpec& port, const ClientOptions& options) {
  if (auto bad = options.validate()) return fail(ErrorKind::invalid_input, *bad);
  std::unique_ptr<ModbusClient> c(new ModbusClient(port, options));
  if (port.kind == PortSpec::Kind::tcp)
    c->ctx_->m = modbus_new_tcp(port.host.c_str(), port.port);
  else
    c->ctx_->m = modbus_new_rtu(port.device.c_str(), port.baud, port.parity, port.data_bits, port.stop_bits);
  if (!c->ctx_->m)
    return fail(ErrorKind::invalid_input, fmt::format("{}: {}", port.to_string(), modbus_strerror(errno)));
  modbus_t* m = c->ctx_->m;
  modbus_set_slave(m, options.unit);
  const auto rt = options.response_timeout.count(), bt = options.byte_timeout.count();
  modbus_set_response_timeout(m, static_cast<uint32_t>(rt / 1000), static_cast<uint32_t>((rt % 1000) * 1000));
  modbus_set_byte_timeout(m, static_cast<uint32_t>(bt / 1000), static_cast<uint32_t>((bt % 1000) * 1000));
  modbus_set_error_recovery(m, static_cast<modbus_error_recovery_mode>(MODBUS_ERROR_RECOVERY_LINK));
  if (auto r = c->connect(); !r) return tl::unexpected(r.error());
  return c;
}

Expected<void> ModbusClient::connect() {
  if (ctx_->connected) {
    modbus_close(ctx_->m);
    ctx_->connected = false;
  }
  if (modbus_connect(ctx_->m) != 0)
    return fail(ErrorKind::connection, fmt::format("{}: cannot connect: {}", describe(), modbus_strerror(errno)));
  ctx_->connected = true;
  // RS-485 direction control is the adapter's business; a pty or an adapter
  // that refuses the ioctl works without it.
  if (port_.kind == PortSpec::Kind::rtu && port_.rs485) modbus_rtu_set_serial_mode(ctx_->m, MODBUS_RTU_RS485);
  modbus_flush(ctx_->m);
  return {};
}

namespace {

enum class Verdict { retry, reconnect, final };

struct Failure {
  ErrorKind kind;
  std::string text;
  Verdict verdict;
};

Failure classify(int err) {
  if (err == ETIMEDOUT) return {ErrorKind::timeout, "no reply (timed out)", Verdict::retry};
  if (err > MODBUS_ENOBASE && err <= MODBUS_ENOBASE + 11) {
    const auto code = static_cast<ExceptionCode>(err - MODBUS_ENOBASE);
    const bool transient = code == ExceptionCode::server_device_busy || code == ExceptionCode::acknowledge;
    // A gateway's 10 and 11 say that nothing answers behind it at that unit: no device, as a timeout
    // says on a direct line (not a device that lacks the register).
    if (code == ExceptionCode::gateway_path_unavailable || code == ExceptionCode::gateway_target_failed)
      return {
          ErrorKind::timeout,
          fmt::format("Modbus exception {} ({}): nothing answers at this unit", err - MODBUS_ENOBASE, to_string(code)),
          Verdict::final};
    return {ErrorKind::device_exception, fmt::format("Modbus exception {} ({})", err - MODBUS_ENOBASE, to_string(code)),
            transient ? Verdict::retry : Verdict::final};
  }
  if (err == EMBBADCRC) return {ErrorKind::protocol, "reply with a bad CRC", Verdict::retry};
  if (err == EMBBADDATA || err == EMBBADEXC || err == EMBMDATA || err == EMBBADSLAVE || err == EMBUNKEXC)
    return {ErrorKind::protocol, fmt::format("malformed reply ({})", modbus_strerror(err)), Verdict::retry};
  if (err == EPIPE || err == ECONNRESET || err == ECONNREFUSED || err == EBADF || err == ENOTCONN ||
      err == ECONNABORTED)
    return {ErrorKind::connection, fmt::format("link lost ({})", modbus_strerror(err)), Verdict::reconnect};
  return {ErrorKind::connection, fmt::format("i/o error ({})", modbus_strerror(err)), Verdict::reconnect};
}

}  // namespace

namespace {
void set_reply_timeout(modbus_t* m, std::chrono::milliseconds t) {
  const auto ms = std::max<long long>(1, t.count());
  modbus_set_response_timeout(m, static_cast<uint32_t>(ms / 1000), static_cast<uint32_t>((ms % 1000) * 1000));
}
}  // namespace

template <typename Op>
Expected<void> ModbusClient::transact(const char* what, Op op) {
  using Clock = std::chrono::steady_clock;
  ++stats_.transactions;
  auto backoff = options_.backoff;
  const auto start = Clock::now();
  auto remaining = [&] {
    return options_.deadline
               ? *options_.deadline - std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - start)
               : std::chrono::milliseconds::max();
  };
  Failure last{ErrorKind::connection, "not attempted", Verdict::retry};
  for (int attempt = 0; attempt <= options_.retries; ++attempt) {
    if (attempt) {
      if (remaining() <= backoff + std::chrono::milliseconds(2)) break;  // no time left for another try
      ++stats_.retries;
      std::this_thread::sleep_for(backoff);
      backoff *= 2;
    }
    if (options_.deadline) {
      // A timed-out attempt costs its reply timeout twice (libmodbus' recovery wait).
      const auto left = remaining();
      if (left.count() <= 2) break;
      set_reply_timeout(ctx_->m, std::min(options_.response_timeout, left / 2));
    }
    if (!ctx_->connected) {
      if (auto c = connect(); !c) {
        last = {ErrorKind::connection, c.error().message, Verdict::reconnect};
        continue;
      }
      ++stats_.reconnects;
    }
    modbus_flush(ctx_->m);  // drop anything stale: a late reply must not answer this request
    if (options_.inter_frame_gap.count() > 0 && port_.kind == PortSpec::Kind::rtu)
      std::this_thread::sleep_for(options_.inter_frame_gap);
    ++stats_.attempts;
    errno = 0;
    if (op(ctx_->m) >= 0) return {};
    last = classify(errno);
    if (last.verdict == Verdict::final) break;
    if (last.verdict == Verdict::reconnect) {
      modbus_close(ctx_->m);
      ctx_->connected = false;
    }
  }
  ++stats_.failures;
  const auto timeout = options_.deadline ? *options_.deadline : options_.response_timeout;
  return fail(last.kind, fmt::format("{}: {}: {} (timeout {} ms, {} retries)", describe(), what, last.text,
                                     timeout.count(), options_.retries));
}

Expected<std::vector<std::uint16_t>> ModbusClient::read(FunctionCode fc, std::uint16_t address, std::uint16_t count) {
  std::vector<std::uint16_t> regs(count);
  const std::string what = fmt::format("read {} register{} at 0x{:04X} (FC{:02})", count, count == 1 ? "" : "s",
                                       address, static_cast<int>(fc));
  auto r = transact(what.c_str(), [&](modbus_t* m) {
    const int n = fc == FunctionCode::read_input_registers ? modbus_read_input_registers(m, address, count, regs.data())
                                                           : modbus_read_registers(m, address, count, regs.data());
    if (n >= 0 && n != count) {
      errno = EMBBADDATA;
      return -1;
    }
    return n;
  });
  if (!r) return tl::unexpected(r.error());
  return regs;
}

Expected<void> ModbusClient::write_single(std::uint16_t address, std::uint16_t value) {
  const std::string what = fmt::format("write 0x{:04X} to register 0x{:04X} (FC06)", value, address);
  return transact(what.c_str(), [&](modbus_t* m) { return modbus_write_register(m, address, value); });
}

Expected<void> ModbusClient::write_multiple(std::uint16_t address, std::span<const std::uint16_t> values) {
  const std::string what = fmt::format("write {} registers at 0x{:04X} (FC16)", values.size(), address);
  return transact(what.c_str(), [&](modbus_t* m) {
    const int n = modbus_write_registers(m, address, static_cast<int>(values.size()), values.data());
    if (n >= 0 && n != static_cast<int>(values.size())) {
      errno = EMBBADDATA;
      return -1;
    }
    return n;
  });
}

}  // namespace calbench::devices::modbus
