#include "devices/modbus/port.hpp"

#include <fmt/format.h>

#include <charconv>

namespace calbench::devices::modbus {

std::string PortSpec::to_string() const {
  if (kind == Kind::tcp) return fmt::format("tcp://{}:{}", host, port);
  return fmt::format("rtu:{}?baud={}&parity={}&data={}&stop={}", device, baud, parity, data_bits, stop_bits);
}

namespace {
bool to_int(const std::string& s, int& out) {
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  return ec == std::errc() && p == s.data() + s.size();
}
}  // namespace

Expected<PortSpec> parse_port(const std::string& uri, const PortSpec& defaults) {
  PortSpec p = defaults;
  auto bad = [&](const std::string& what) {
    return fail(ErrorKind::invalid_input,
                fmt::format("port '{}': {} (expected rtu:/dev/ttyUSB0?baud=9600&parity=N&data=8&stop=1 or "
                            "tcp://HOST:PORT)",
                            uri, what));
  };
  if (uri.rfind("tcp://", 0) == 0) {
    p.kind = PortSpec::Kind::tcp;
    const std::string rest = uri.substr(6);
    const auto colon = rest.rfind(':');
    if (colon == std::string::npos || colon == 0) return bad("no HOST:PORT");
    p.host = rest.substr(0, colon);
    if (!to_int(rest.substr(colon + 1), p.port) || p.port < 1 || p.port > 65535)
      return bad("the TCP port must be 1-65535");
    return p;
  }
  if (uri.rfind("rtu:", 0) == 0) {
    p.kind = PortSpec::Kind::rtu;
    std::string rest = uri.substr(4);
    const auto q = rest.find('?');
    p.device = rest.substr(0, q);
    if (p.device.empty()) return bad("no serial device");
    if (q != std::string::npos) {
      std::string query = rest.substr(q + 1);
      std::size_t start = 0;
      while (start <= query.size()) {
        const auto amp = query.find('&', start);
        const std::string kv = query.substr(start, amp == std::string::npos ? std::string::npos : amp - start);
        start = amp == std::string::npos ? query.size() + 1 : amp + 1;
        if (kv.empty()) continue;
        const auto eq = kv.find('=');
        if (eq == std::string::npos) return bad(fmt::format("'{}' is not key=value", kv));
        const std::string k = kv.substr(0, eq), v = kv.substr(eq + 1);
        int n = 0;
        if (k == "baud") {
          if (!to_int(v, n) || n < 300 || n > 4000000) return bad(fmt::format("baud '{}' is not a baud rate", v));
          p.baud = n;
        } else if (k == "parity") {
          if (v != "N" && v != "E" && v != "O") return bad(fmt::format("parity '{}' must be N, E or O", v));
          p.parity = v[0];
        } else if (k == "data") {
          if (!to_int(v, n) || n < 5 || n > 8) return bad(fmt::format("data bits '{}' must be 5-8", v));
          p.data_bits = n;
        } else if (k == "stop") {
          if (!to_int(v, n) || (n != 1 && n != 2)) return bad(fmt::format("stop bits '{}' must be 1 or 2", v));
          p.stop_bits = n;
        } else if (k == "rs485") {
          p.rs485 = v == "1" || v == "true";
        } else {
          return bad(fmt::format("unknown setting '{}' (baud, parity, data, stop, rs485)", k));
        }
      }
    }
    return p;
  }
  return bad("unknown scheme");
}

}  // namespace calbench::devices::modbus
