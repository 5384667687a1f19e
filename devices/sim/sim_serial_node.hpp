#pragma once
// A simulated serial node: a node_truth.hpp sensor that streams in a node profile's format
// (devices/nodes/serial/node_profile.hpp) over a serial line with the line's limits — its bytes
// leave at the line's byte rate (baud / bits per byte), and a node set faster than its line can
// carry loses the samples its transmit buffer cannot hold, as a UART's does — and with faults put
// in on request (garbage between samples, a bit flipped in a sample, the node going quiet).
// Time is the host clock it is given, so it runs on the simulated bench's virtual clock as well as
// in real time; receive() hands over what has come off the line by now, torn frames included.
#include <cstdint>
#include <functional>
#include <memory>
#include <random>
#include <vector>

#include "core/error.hpp"
#include "devices/nodes/serial/node_profile.hpp"
#include "devices/nodes/serial/serial_node_stream.hpp"
#include "devices/sim/node_truth.hpp"
#include "devices/sim/noise_truth.hpp"
#include "devices/sim/sim_node.hpp"

namespace calbench::devices::sim {

struct SerialFaults {
  int garbage_every = 0;  // after every n-th sample, `garbage` (0: none)
  std::vector<std::uint8_t> garbage{0x01, 0x02, 0x03};
  int flip_every = 0;            // every n-th sample corrupted (0: none): a bit flipped; in text, a '?'
  double quiet_after_s = 1e300;  // host seconds after the start: the node sends nothing more
};

struct SimSerialNodeOptions {
  NodeTruth truth;
  nodes::serial::NodeProfile profile;
  double rate_hz = 0;  // what the node streams at (0: the profile's)
  SimNodeClock clock;
  std::uint64_t seed = 1;
  std::function<void(double host_s, Eigen::Vector3d& gravity, Eigen::Vector3d& rate_dps)> world;
  std::function<double(double host_s)> temperature;
  SerialFaults faults;
  std::size_t tx_buffer = 256;  // bytes the node can queue for the line
  // A CSV node's header again every this many seconds (0: at the start only, as a sketch prints it
  // in setup(); a reader that opens the port later sees it again only after a reset).
  double preamble_every_s = 0;
  bool keep_sent = true;  // what it sent, for sent() (a bench's node keeps nothing: its runs are long)
};

// A node's truth drawn as paper_node() draws it, around the profile's datasheet instead of the
// paper's 12-bit one: the same relative errors, in the profile's counts and ADC range.
NodeTruth serial_node_truth(const nodes::serial::NodeProfile& profile, std::uint64_t seed, const std::string& serial);

// The options of the `index`-th simulated node of a bench (0-based, counting its USB nodes too) when
// it streams by `profile`: serial SIM<index+1>, its truth drawn from (seed, index) as
// make_sim_nodes draws a USB node's, its clock booted at its own time and drifting, nothing kept
// of what it sent. The caller gives it the world it feels.
SimSerialNodeOptions bench_serial_node(const nodes::serial::NodeProfile& profile, int index, std::uint64_t seed);

class SimSerialNode {
 public:
  SimSerialNode(SimSerialNodeOptions options, HostClock clock);
  void start();
  // Its noise stream restarted from `seed` at now, as if its line had been idle until now: what it
  // sends from here depends on the seed and the clock only (the simulated bench's begin_step).
  void reseed(std::uint64_t seed);
  // The bytes off the line since the last call.
  std::vector<std::uint8_t> receive();
  const SimSerialNodeOptions& options() const { return opt_; }

  // What it sent, for tests: each sample as the format carries it, and whether a bit of it was flipped.
  struct Sent {
    nodes::serial::SerialSample sample;
    bool flipped = false;
    double host_s = 0;  // when it was made
  };
  // The node as a byte source for a SerialNodeStream, in process (the simulated bench's way).
  std::unique_ptr<nodes::serial::SerialByteSource> source();
  const std::vector<Sent>& sent() const { return sent_; }
  std::uint64_t dropped_by_line() const { return dropped_; }  // samples the line could not carry
  std::uint64_t garbage_bytes() const { return garbage_bytes_; }

 private:
  void emit_until(double host_s);
  void queue(std::vector<std::uint8_t> bytes, double at_s);

  SimSerialNodeOptions opt_;
  HostClock clock_;
  std::mt19937_64 rng_;
  bool started_ = false;
  double start_host_s_ = 0;
  std::uint64_t next_ = 0;
  HysteresisState hysteresis_;
  NodeNoise noise_;
  // The line: chunks of bytes, each leaving from its start time at the line's rate.
  struct Chunk {
    std::vector<std::uint8_t> bytes;
    double start_s;
    std::size_t sent = 0;
  };
  std::vector<Chunk> line_;
  double line_free_s_ = 0;
  std::vector<Sent> sent_;
  std::uint64_t dropped_ = 0, garbage_bytes_ = 0;
  bool preamble_sent_ = false;
  double next_preamble_s_ = 0;
};

}  // namespace calbench::devices::sim
