#pragma once
// A rehearsal's processes, for the tests and benchmarks that drive a run as a
// technician would: a calbench child with its stdin and stdout on pipes, and
// `calbench sim --control` (simulated instruments on real Modbus TCP at
// 127.0.0.1) with bench files pointing at it and the technician's hands that
// tilt its inclinometer.
#include <sys/resource.h>
#include <sys/types.h>

#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace calbench::test {

// A calbench process (the build's binary) with its stdin and stdout on pipes;
// stderr is the caller's. SIGTERM and reaped when it goes out of scope unless
// waited for.
class Child {
 public:
  explicit Child(const std::vector<std::string>& args);
  ~Child();
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;

  // The next line of its stdout (with its newline); false at the end.
  bool line(std::string& text);
  // One line to its stdin; throws std::runtime_error when the pipe is gone.
  void write_line(const std::string& text);
  void close_input();
  void signal(int sig);
  // Its exit status (-1 when a signal ended it), and what it used when `usage` is given.
  int wait(rusage* usage = nullptr);
  pid_t pid() const { return pid_; }

 private:
  pid_t pid_ = -1;
  int to_ = -1;
  FILE* from_ = nullptr;
  bool waited_ = false;
};

// User and system CPU a live process has used so far, in seconds (/proc/PID/stat).
double cpu_seconds(pid_t pid);

// `calbench sim --control --json` and bench files for it.
struct Simulator {
  Child process;
  nlohmann::json endpoints;  // what it printed: {"tcp", "inclinometer": {"unit"}, ...}; null if it did not start
  // `extra`: more arguments of `calbench sim` (--serial-node PROFILE…).
  explicit Simulator(const std::vector<std::string>& extra = {});
  // A bench file of the simulator's inclinometer and turntable, and `nodes` (a YAML line or two).
  std::string bench_yaml(const std::string& nodes) const;
  // The same with the simulator's chamber, allowed 0-60 °C and left at 22 °C.
  std::string bench_with_chamber_yaml(const std::string& nodes) const;
  // The chamber's set point, as `calbench read chamber` (a process of its own) reads it; NaN if unread.
  double chamber_set_point() const;
  // The technician's hands: the bracket (and the inclinometer on it) tilted.
  // Throws std::runtime_error unless the simulator answers `tilt …`.
  void tilt(double x, double y);
};

}  // namespace calbench::test
