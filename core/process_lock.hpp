#pragma once
// One process at a time: an OS lock (flock) on a lock file. The kernel drops
// the lock when its holder exits, however it exits (kill -9 included), so a
// stale lock file never blocks anyone; the file only says who held it last.
//
// The file holds "pid PID host HOST since ISO-8601 command CMD" of the holder,
// which is how a refused second process can name who is in the way.
#include <filesystem>
#include <string>

#include "core/error.hpp"

namespace calbench::core {

class ProcessLock {
 public:
  ProcessLock() = default;
  ProcessLock(ProcessLock&& other) noexcept;
  ProcessLock& operator=(ProcessLock&& other) noexcept;
  ProcessLock(const ProcessLock&) = delete;
  ProcessLock& operator=(const ProcessLock&) = delete;
  ~ProcessLock();

  // Takes the lock on `path` (created if missing) without waiting. When another
  // process holds it: an error of kind `bench`, "WHAT is in use by pid N on
  // host H since T (CMD)". `what` names the thing locked: "session s1/".
  static Expected<ProcessLock> acquire(const std::filesystem::path& path, const std::string& what);

  bool held() const { return fd_ >= 0; }
  const std::filesystem::path& path() const { return path_; }
  void release();

 private:
  int fd_ = -1;
  std::filesystem::path path_;
};

// Who this process is, as a lock file records it.
std::string lock_holder_line();
// Where port lock files live: $CALBENCH_LOCK_DIR, else /run/lock when it is
// writable (world-writable on Debian, so every user's runs see each other),
// else the system's temporary folder.
std::filesystem::path lock_dir();

}  // namespace calbench::core
