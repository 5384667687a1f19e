#pragma once
// Rehearsal: a real bench's instruments with simulated nodes in the bracket,
// so a technician can rehearse a procedure's poses and spins (and check the
// bench) before the nodes arrive — `nodes: {simulated: N}` in the bench file
// or `run --bench FILE --sim N`.
//
// The simulated nodes feel what the real instruments say the bracket does:
// at a pose, the gravity of the inclinometer's last stable reading,
// g_node = Rᵀ · g_fixture (bench.hpp); on the turntable, the placed axis up
// and the rate the table was last commanded (0 once stopped). Their errors are
// the simulated bench's (paper_node), drawn from the seed; their clock is the
// bench's. So a rehearsal's calibrations fit, and say whether the bench's
// references are consistent — nothing about any real node.
#include <memory>
#include <mutex>
#include <vector>

#include "bench/engine/bench.hpp"
#include "bench/simulated_nodes.hpp"
#include "devices/sim/sim_node.hpp"
#include "devices/sim/sim_serial_node.hpp"

namespace calbench::bench {

class RehearsalNodes {
 public:
  // `mix` says what each node is (simulated_nodes.hpp: the USB ones first, then serial ones that
  // stream by their profiles in process).
  static Expected<std::unique_ptr<RehearsalNodes>> create(const SimulatedNodeMix& mix, std::uint64_t seed,
                                                          const Eigen::Matrix3d& node_to_fixture,
                                                          std::shared_ptr<core::BenchClock> clock);

  // Every node as a stream (the USB ones through their in-process links).
  std::vector<std::unique_ptr<devices::nodes::NodeStream>> streams();
  // The instrument plugs, watched: what they read and command is what the nodes feel.
  std::unique_ptr<Inclinometer> watch(std::unique_ptr<Inclinometer> plug);
  std::unique_ptr<Turntable> watch(std::unique_ptr<Turntable> plug);
  std::unique_ptr<Chamber> watch(std::unique_ptr<Chamber> plug);
  // Where the bracket was put (a spin's axis up; a pose waits for the inclinometer).
  void placed(const Placement& where);

 private:
  class WatchedInclinometer;
  class WatchedTurntable;
  class WatchedChamber;
  void air_read(double celsius);
  void tilt_read(double x_deg, double y_deg);
  void rate_commanded(double dps);

  explicit RehearsalNodes(const Eigen::Matrix3d& node_to_fixture) : node_to_fixture_(node_to_fixture) {}
  Eigen::Matrix3d node_to_fixture_;
  std::vector<std::shared_ptr<devices::sim::SimNode>> nodes_;
  std::vector<std::unique_ptr<devices::nodes::NodeLink>> links_;
  std::vector<std::unique_ptr<devices::sim::SimSerialNode>> serial_nodes_;
  devices::sim::HostClock host_;
  std::mutex m_;
  Eigen::Vector3d gravity_ = Eigen::Vector3d::UnitZ(), spin_axis_ = Eigen::Vector3d::Zero();
  double rate_dps_ = 0;
  double temp_c_ = 25;
};

}  // namespace calbench::bench
