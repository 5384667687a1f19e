#pragma once
// A simulated sensor node: the true sensor errors of node_truth.hpp, a clock
// with its own offset and drift, a USB link with delay jitter, and the node
// protocol's frames and identity. Reached through an in-process NodeLink.
#include <chrono>
#include <functional>
#include <memory>
#include <random>

#include "devices/nodes/link.hpp"
#include "devices/sim/node_truth.hpp"
#include "devices/sim/noise_truth.hpp"

namespace calbench::devices::sim {

// Host time in seconds; the simulated world can run on a virtual clock.
using HostClock = std::function<double()>;
HostClock steady_host_clock();

struct SimNodeClock {
  double offset_s = 0;   // node time at host time 0
  double drift_ppm = 0;  // the node's oscillator is fast by this much
  double node_time(double host_s) const { return offset_s + host_s * (1 + drift_ppm * 1e-6); }
  double host_time(double node_s) const { return (node_s - offset_s) / (1 + drift_ppm * 1e-6); }
};

struct SimNodeOptions {
  NodeTruth truth;
  SimNodeClock clock;
  double delay_min_ms = 0.1;  // one-way USB delay: minimum plus exponential jitter
  double delay_jitter_ms = 0.4;
  // Extra delay on a clock exchange's way back (a hub or a loaded host that
  // answers slower than it asks): the sync's offset then errs by half of it,
  // as a real node's does, since a round trip cannot tell the two ways apart.
  double reply_delay_ms = 0;
  // Each sample is of the world this long before its stamp says (a filter's group delay, a sample
  // read late from a FIFO): a lag the clock exchanges cannot see, which a gyroscope cross-correlation can.
  double sample_lag_s = 0;
  // What the node felt `lag_s` before a host time (for sample_lag_s; none: `world` at the earlier time).
  std::function<void(double host_s, double lag_s, Eigen::Vector3d& gravity, Eigen::Vector3d& rate_dps)> lagged_world;
  std::uint64_t seed = 1;
  // What the node feels at a host time: gravity direction (node axes) and rate (deg/s).
  std::function<void(double host_s, Eigen::Vector3d& gravity, Eigen::Vector3d& rate_dps)> world;
  // The node's temperature at a host time (°C); none: its truth's reference temperature.
  std::function<double(double host_s)> temperature;
};

class SimNode {
 public:
  SimNode(SimNodeOptions options, HostClock clock);
  const SimNodeOptions& options() const { return opt_; }
  std::unique_ptr<nodes::NodeLink> link();
  void unplug() { unplugged_ = true; }
  // Restarts the noise stream: a resumed run repeats an uninterrupted one step by step.
  void reseed(std::uint64_t seed) {
    rng_.seed(seed);
    noise_.reseed(seed);
  }

 private:
  friend class SimNodeLink;
  double delay_s();
  SimNodeOptions opt_;
  HostClock clock_;
  std::mt19937_64 rng_;
  bool unplugged_ = false;
  bool streaming_ = false;
  int rate_hz_ = 0;
  double start_node_s_ = 0;
  std::uint64_t next_ = 0;  // index of the next sample to emit
  HysteresisState hysteresis_;
  NodeNoise noise_;  // bias instability and random walk (truth's accel_noise, gyro_noise)
};

// Fills `count` simulated nodes with serials SIM0001... drawn with paper_node()
// and draw_thermal() (their temperature coefficients, and a hysteresis when asked)
// and draw_noise() (their bias instability and random walk).
std::vector<std::shared_ptr<SimNode>> make_sim_nodes(int count, std::uint64_t seed, HostClock clock,
                                                     bool hysteresis = false);

}  // namespace calbench::devices::sim
