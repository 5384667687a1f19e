#include "devices/sim/modbus_server.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <fmt/format.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <pty.h>
#include <sys/socket.h>
#include <termios.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cstring>
#include <map>
#include <mutex>
#include <random>

namespace calbench::devices::sim {
using namespace modbus;

Expected<FaultSpec> FaultSpec::parse(const std::string& text) {
  FaultSpec f;
  std::size_t start = 0;
  while (start < text.size()) {
    auto comma = text.find(',', start);
    const std::string kv = text.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    start = comma == std::string::npos ? text.size() : comma + 1;
    if (kv.empty()) continue;
    const auto eq = kv.find('=');
    if (eq == std::string::npos)
      return fail(ErrorKind::invalid_input, fmt::format("--faults '{}': '{}' is not KIND=VALUE", text, kv));
    const std::string k = kv.substr(0, eq), v = kv.substr(eq + 1);
    double x = 0;
    auto [p, ec] = std::from_chars(v.data(), v.data() + v.size(), x);
    if (ec != std::errc() || p != v.data() + v.size() || x < 0)
      return fail(ErrorKind::invalid_input, fmt::format("--faults '{}': '{}' needs a non-negative number", text, k));
    if (k == "drop")
      f.drop = x;
    else if (k == "late")
      f.late = x;
    else if (k == "corrupt")
      f.corrupt = x;
    else if (k == "exception")
      f.exception = x;
    else if (k == "disconnect")
      f.disconnect = x;
    else if (k == "all")
      f.drop = f.late = f.corrupt = f.exception = f.disconnect = x / 5;
    else if (k == "late_ms")
      f.late_ms = static_cast<int>(x);
    else if (k == "seed")
      f.seed = static_cast<std::uint64_t>(x);
    else
      return fail(ErrorKind::invalid_input,
                  fmt::format("--faults '{}': unknown kind '{}' (drop, late, corrupt, exception, disconnect, all, "
                              "late_ms, seed)",
                              text, k));
  }
  if (f.total() > 1)
    return fail(ErrorKind::invalid_input, fmt::format("--faults '{}': probabilities add up to more than 1", text));
  return f;
}

namespace {

bool loopback(const std::string& host, in_addr& out) {
  const std::string h = host == "localhost" ? "127.0.0.1" : host;
  if (inet_pton(AF_INET, h.c_str(), &out) != 1) return false;
  return (ntohl(out.s_addr) >> 24) == 127;
}

void write_all(int fd, const std::vector<std::uint8_t>& bytes) {
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      if (errno == EAGAIN) {
        ::usleep(1000);
        continue;
      }
      return;
    }
    done += static_cast<std::size_t>(n);
  }
}

enum class Fault { none, drop, late, corrupt, exception, disconnect };

}  // namespace

struct ModbusServer::Impl {
  std::vector<std::shared_ptr<SimDevice>> devices;
  FaultSpec faults;
  std::mutex fault_mutex;
  std::mt19937_64 rng;
  int listen_fd = -1, pty_master = -1, pty_slave = -1;
  int wake[2] = {-1, -1};
  std::vector<std::thread> threads;
  std::atomic<bool> running{false};
  ServerStats* stats = nullptr;

  Fault draw(bool tcp) {
    std::lock_guard lock(fault_mutex);
    std::uniform_real_distribution<double> u(0, 1);
    double r = u(rng);
    for (auto [p, kind] : {std::pair{faults.drop, Fault::drop}, std::pair{faults.late, Fault::late},
                           std::pair{faults.corrupt, Fault::corrupt}, std::pair{faults.exception, Fault::exception},
                           std::pair{faults.disconnect, Fault::disconnect}}) {
      if (r < p) return kind == Fault::disconnect && !tcp ? Fault::drop : kind;
      r -= p;
    }
    return Fault::none;
  }
  bool coin() {
    std::lock_guard lock(fault_mutex);
    return std::uniform_int_distribution<int>(0, 1)(rng) == 1;
  }
  std::size_t pick(std::size_t n) {
    std::lock_guard lock(fault_mutex);
    return std::uniform_int_distribution<std::size_t>(0, n - 1)(rng);
  }

  SimDevice* device(int unit) {
    for (auto& d : devices)
      if (d->unit() == unit) return d.get();
    return nullptr;
  }

  // The reply PDU for a request, or nothing when the addressed device is absent.
  std::optional<std::vector<std::uint8_t>> answer(const Request& req, bool tcp) {
    SimDevice* d = device(req.unit);
    if (!d) {
      if (tcp) return exception_pdu(req.function, ExceptionCode::gateway_target_failed);
      return std::nullopt;  // RTU: nobody on the bus answers
    }
    switch (req.function) {
      case FunctionCode::read_holding_registers:
      case FunctionCode::read_input_registers: {
        auto r = d->read(req.function, req.address, req.count);
        if (auto* e = std::get_if<ExceptionCode>(&r)) return exception_pdu(req.function, *e);
        return read_response_pdu(req.function, std::get<std::vector<std::uint16_t>>(r));
      }
      case FunctionCode::write_single_register:
      case FunctionCode::write_multiple_registers: {
        if (auto e = d->write(req.address, req.values)) return exception_pdu(req.function, *e);
        return write_response_pdu(req);
      }
    }
    return exception_pdu(req.function, ExceptionCode::illegal_function);
  }

  // Serves one request; returns false when the connection is to be closed.
  bool serve(int fd, const Request& req, bool tcp) {
    ++stats->requests;
    auto pdu = answer(req, tcp);
    if (!pdu) return true;
    const Fault f = draw(tcp);
    if (f == Fault::drop) {
      ++stats->dropped;
      return true;
    }
    if (f == Fault::disconnect) {
      ++stats->disconnects;
      return false;
    }
    if (f == Fault::exception) {
      ++stats->exceptions;
      pdu = exception_pdu(req.function,
                          coin() ? ExceptionCode::server_device_busy : ExceptionCode::server_device_failure);
    }
    auto frame = tcp ? tcp_frame(req.transaction, req.unit, *pdu) : rtu_frame(req.unit, *pdu);
    if (f == Fault::corrupt) {
      ++stats->corrupted;
      if (tcp) {
        frame[1] ^= 0x5A;  // wrong transaction id
      } else {
        frame[pick(frame.size())] ^= static_cast<std::uint8_t>(1u << pick(8));
      }
    }
    if (f == Fault::late) {
      ++stats->late;
      int slept = 0;
      while (running && slept < faults.late_ms) {
        ::usleep(10000);
        slept += 10;
      }
    }
    write_all(fd, frame);
    ++stats->replies;
    return true;
  }

  void tcp_loop() {
    std::map<int, std::vector<std::uint8_t>> clients;
    while (running) {
      std::vector<pollfd> fds = {{wake[0], POLLIN, 0}, {listen_fd, POLLIN, 0}};
      for (auto& [fd, buf] : clients) fds.push_back({fd, POLLIN, 0});
      if (::poll(fds.data(), fds.size(), 200) < 0 && errno != EINTR) break;
      if (fds[0].revents) break;
      if (fds[1].revents & POLLIN) {
        const int c = ::accept(listen_fd, nullptr, nullptr);
        if (c >= 0) {
          int one = 1;
          ::setsockopt(c, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
          clients[c];
        }
      }
      for (std::size_t i = 2; i < fds.size(); ++i) {
        if (!fds[i].revents) continue;
        const int fd = fds[i].fd;
        std::uint8_t tmp[512];
        const ssize_t n = ::read(fd, tmp, sizeof tmp);
        bool keep = n > 0;
        auto& buf = clients[fd];
        if (keep) buf.insert(buf.end(), tmp, tmp + n);
        while (keep) {
          auto r = parse_tcp_request(buf);
          if (r.status == ParseResult::Status::need_more) break;
          buf.erase(buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(r.consumed));
          if (r.status == ParseResult::Status::bad) {
            ++stats->bad_frames;
            if (r.unsupported_function)
              write_all(fd, tcp_frame(r.request.transaction, r.request.unit,
                                      exception_pdu(r.request.function, ExceptionCode::illegal_function)));
            continue;
          }
          keep = serve(fd, r.request, true);
        }
        if (!keep) {
          ::close(fd);
          clients.erase(fd);
        }
      }
    }
    for (auto& [fd, buf] : clients) ::close(fd);
  }

  void rtu_loop() {
    std::vector<std::uint8_t> buf;
    auto last = std::chrono::steady_clock::now();
    while (running) {
      pollfd fds[2] = {{wake[0], POLLIN, 0}, {pty_master, POLLIN, 0}};
      if (::poll(fds, 2, 20) < 0 && errno != EINTR) break;
      if (fds[0].revents) break;
      const auto now = std::chrono::steady_clock::now();
      if (fds[1].revents & POLLIN) {
        std::uint8_t tmp[512];
        const ssize_t n = ::read(pty_master, tmp, sizeof tmp);
        if (n > 0) {
          buf.insert(buf.end(), tmp, tmp + n);
          last = now;
        } else if (n < 0 && errno == EIO) {
          ::usleep(10000);  // no client has the terminal open
        }
      } else if (!buf.empty() && now - last > std::chrono::milliseconds(30)) {
        ++stats->bad_frames;  // a silence ends a frame: drop what never made one
        buf.clear();
      }
      while (!buf.empty()) {
        auto r = parse_rtu_request(buf);
        if (r.status == ParseResult::Status::need_more) break;
        buf.erase(buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(r.consumed));
        if (r.status == ParseResult::Status::bad) {
          ++stats->bad_frames;
          continue;
        }
        serve(pty_master, r.request, false);
      }
    }
  }
};

void give_distinct_units(const std::vector<std::shared_ptr<SimDevice>>& devices) {
  for (std::size_t i = 1; i < devices.size(); ++i) {
    auto taken = [&](int unit) {
      return std::any_of(devices.begin(), devices.begin() + static_cast<std::ptrdiff_t>(i),
                         [unit](const auto& d) { return d->unit() == unit; });
    };
    for (int tries = 0; tries < 247 && taken(devices[i]->unit()); ++tries)
      devices[i]->set_unit(devices[i]->unit() % 247 + 1);
  }
}

ModbusServer::ModbusServer(std::vector<std::shared_ptr<SimDevice>> devices, FaultSpec faults)
    : impl_(std::make_unique<Impl>()) {
  impl_->devices = std::move(devices);
  impl_->faults = faults;
  impl_->rng.seed(faults.seed);
  impl_->stats = &stats_;
  if (::pipe(impl_->wake) != 0) impl_->wake[0] = impl_->wake[1] = -1;
}

ModbusServer::~ModbusServer() {
  stop();
}

void ModbusServer::set_faults(const FaultSpec& f) {
  std::lock_guard lock(impl_->fault_mutex);
  impl_->faults = f;
  impl_->rng.seed(f.seed);
}

Expected<int> ModbusServer::listen_tcp(const std::string& host, int port) {
  in_addr addr{};
  if (!loopback(host, addr))
    return fail(ErrorKind::invalid_input,
                fmt::format("the simulated bench listens on loopback only (127.0.0.1), not on '{}'", host));
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return fail(ErrorKind::connection, fmt::format("socket: {}", std::strerror(errno)));
  int one = 1;
  ::setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  sockaddr_in sa{};
  sa.sin_family = AF_INET;
  sa.sin_addr = addr;
  sa.sin_port = htons(static_cast<std::uint16_t>(port));
  if (::bind(fd, reinterpret_cast<sockaddr*>(&sa), sizeof sa) != 0 || ::listen(fd, 8) != 0) {
    const int e = errno;
    ::close(fd);
    return fail(ErrorKind::connection, fmt::format("cannot listen on {}:{}: {}", host, port, std::strerror(e)));
  }
  socklen_t len = sizeof sa;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&sa), &len);
  impl_->listen_fd = fd;
  return static_cast<int>(ntohs(sa.sin_port));
}

Expected<std::string> ModbusServer::open_rtu() {
  int master = -1, slave = -1;
  char name[256] = {0};
  if (::openpty(&master, &slave, name, nullptr, nullptr) != 0)
    return fail(ErrorKind::connection, fmt::format("openpty: {}", std::strerror(errno)));
  termios t{};
  ::tcgetattr(slave, &t);
  ::cfmakeraw(&t);
  ::tcsetattr(slave, TCSANOW, &t);
  ::fcntl(master, F_SETFL, ::fcntl(master, F_GETFL) | O_NONBLOCK);
  impl_->pty_master = master;
  impl_->pty_slave = slave;  // kept open so the master never sees a hang-up between clients
  return std::string(name);
}

void ModbusServer::start() {
  impl_->running = true;
  if (impl_->listen_fd >= 0) impl_->threads.emplace_back([this] { impl_->tcp_loop(); });
  if (impl_->pty_master >= 0) impl_->threads.emplace_back([this] { impl_->rtu_loop(); });
}

void ModbusServer::stop() {
  if (!impl_) return;
  impl_->running = false;
  if (impl_->wake[1] >= 0) {
    const char c = 'x';
    [[maybe_unused]] auto n = ::write(impl_->wake[1], &c, 1);
  }
  for (auto& t : impl_->threads)
    if (t.joinable()) t.join();
  impl_->threads.clear();
  for (int* fd : {&impl_->listen_fd, &impl_->pty_master, &impl_->pty_slave, &impl_->wake[0], &impl_->wake[1]})
    if (*fd >= 0) {
      ::close(*fd);
      *fd = -1;
    }
}

}  // namespace calbench::devices::sim
