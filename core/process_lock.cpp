#include "core/process_lock.hpp"

#include <fcntl.h>
#include <fmt/chrono.h>
#include <fmt/format.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <fstream>

namespace calbench::core {
namespace fs = std::filesystem;

ProcessLock::ProcessLock(ProcessLock&& o) noexcept : fd_(o.fd_), path_(std::move(o.path_)) {
  o.fd_ = -1;
}

ProcessLock& ProcessLock::operator=(ProcessLock&& o) noexcept {
  if (this != &o) {
    release();
    fd_ = o.fd_;
    path_ = std::move(o.path_);
    o.fd_ = -1;
  }
  return *this;
}

ProcessLock::~ProcessLock() {
  release();
}

void ProcessLock::release() {
  if (fd_ < 0) return;
  ::flock(fd_, LOCK_UN);
  ::close(fd_);
  fd_ = -1;
}

std::string lock_holder_line() {
  char host[256] = {};
  if (::gethostname(host, sizeof host - 1) != 0) std::strcpy(host, "?");
  std::string cmd;
  std::ifstream in("/proc/self/cmdline", std::ios::binary);
  for (std::string arg; std::getline(in, arg, '\0');) cmd += (cmd.empty() ? "" : " ") + arg;
  if (cmd.size() > 200) cmd = cmd.substr(0, 200) + "…";
  const auto now = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  return fmt::format("pid {} host {} since {:%Y-%m-%dT%H:%M:%SZ} command {}", ::getpid(), host, fmt::gmtime(now), cmd);
}

fs::path lock_dir() {
  if (const char* env = std::getenv("CALBENCH_LOCK_DIR"); env && *env) return env;
  if (::access("/run/lock", W_OK | X_OK) == 0) return "/run/lock";
  std::error_code ec;
  const auto tmp = fs::temp_directory_path(ec);
  return ec ? fs::path("/tmp") : tmp;
}

Expected<ProcessLock> ProcessLock::acquire(const fs::path& path, const std::string& what) {
  // Read-write to record the holder; read-only still locks (a finished session is read-only).
  int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC | O_NOFOLLOW, 0644);
  if (fd < 0 && (errno == EACCES || errno == EROFS)) fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NOFOLLOW);
  if (fd < 0)
    return fail(ErrorKind::io,
                fmt::format("cannot open the lock file {} for {}: {}", path.string(), what, std::strerror(errno)));
  if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
    const int e = errno;
    std::string holder;
    char buf[512];
    const ssize_t n = ::pread(fd, buf, sizeof buf - 1, 0);
    if (n > 0) holder.assign(buf, static_cast<std::size_t>(n));
    while (!holder.empty() && (holder.back() == '\n' || holder.back() == '\0')) holder.pop_back();
    ::close(fd);
    if (e != EWOULDBLOCK)
      return fail(ErrorKind::io, fmt::format("cannot lock {} for {}: {}", path.string(), what, std::strerror(e)));
    return fail(ErrorKind::bench, fmt::format("{} is in use by another calbench ({}); wait for it to end, or stop it",
                                              what, holder.empty() ? "holder unknown" : holder));
  }
  const std::string line = lock_holder_line() + "\n";
  if (::ftruncate(fd, 0) == 0) {
    // Best effort: the lock is what matters, the note only helps the next one.
    [[maybe_unused]] const ssize_t w = ::pwrite(fd, line.data(), line.size(), 0);
  }
  ProcessLock lock;
  lock.fd_ = fd;
  lock.path_ = path;
  return lock;
}

}  // namespace calbench::core
