#pragma once
// Helpers shared by the tests: synthetic recordings from nodes with known
// truth, and the paths of the datasets and the calbench binary.
#include <gtest/gtest.h>

#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include "calib/observations.hpp"
#include "devices/sim/synthetic_recording.hpp"

namespace calbench::test {

inline calib::Observations observe_or_die(const devices::sim::SyntheticRecording& s) {
  auto obs = calib::observe(s.recording, s.references);
  EXPECT_TRUE(obs) << (obs ? "" : obs.error().message);
  return obs ? *obs : calib::Observations{};
}

inline calib::Observations synth_obs(const devices::sim::NodeTruth& node,
                                     const std::vector<devices::sim::SegmentPlan>& plan, std::uint64_t seed = 1,
                                     double rate_hz = 100) {
  devices::sim::SynthesisOptions o;
  o.seed = seed;
  o.sample_rate_hz = rate_hz;
  return observe_or_die(devices::sim::synthesize(node, plan, o));
}

// ../shared/datasets next to the checkout, or $CALBENCH_DATASETS.
inline std::filesystem::path datasets_dir() {
  if (const char* env = std::getenv("CALBENCH_DATASETS")) return env;
  return std::filesystem::path(CALBENCH_SOURCE_DIR) / ".." / "shared" / "datasets";
}

inline std::filesystem::path source_dir() {
  return CALBENCH_SOURCE_DIR;
}
inline std::filesystem::path calbench_binary() {
  return CALBENCH_BINARY;
}

struct CommandResult {
  int exit_code = -1;
  std::string out, err;
};

// "A5 5A 14" -> bytes, for byte fixtures.
std::vector<std::uint8_t> hex(const std::string& s);

// Runs a shell command and returns its standard output; `exit_code`, when
// given, receives its exit status (-1 if it did not exit normally).
std::string shell(const std::string& command, int* exit_code = nullptr);

// Runs calbench with arguments (shell-quoted by the caller) and captures output.
CommandResult run_calbench(const std::string& args);

// Starts calbench in the background (stdout and stderr to the files given, or
// /dev/null) and returns its pid; the caller waits for it with wait_exit().
int spawn_calbench(const std::string& args, const std::string& out = "/dev/null", const std::string& err = "/dev/null");
// Waits for a spawned process: its exit status, or -1 when a signal ended it.
int wait_exit(int pid);

// A fresh empty folder under the build tree, removed when it goes out of scope.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

std::string read_file(const std::filesystem::path& p);
void write_file(const std::filesystem::path& p, const std::string& content);

// A CSV's rows after its header, each from its third column on (`apply`'s
// output: serial and segment first); an empty cell is NaN.
std::vector<std::vector<double>> csv_numbers(const std::string& csv);
// How many steps a session's journal records as done.
std::size_t steps_done(const std::filesystem::path& session);

}  // namespace calbench::test
