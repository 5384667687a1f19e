#pragma once
// The simulated bench: a virtual clock; a simulated inclinometer and turntable
// served as real Modbus devices on loopback and driven through the real
// drivers; simulated nodes in a bracket whose gravity and rate follow what the
// (simulated) operator and turntable do. Everything is seeded.
#include <memory>
#include <mutex>
#include <optional>
#include <vector>

#include <Eigen/Core>

#include "devices/clock.hpp"
#include "devices/instruments/inclinometer.hpp"
#include "devices/instruments/turntable.hpp"
#include "devices/sim/modbus_server.hpp"
#include "devices/sim/sim_node.hpp"

namespace calbench::bench {

struct SimBenchOptions {
  int nodes = 4;
  int rate_hz = 200;
  std::uint64_t seed = 1;
  double placement_error_deg = 0.2;  // how far the operator misses a commanded pose
  std::string inclinometer = "witmotion-hwt9073-485";
  std::string turntable = "oriental-az";
};

class SimBench {
 public:
  static Expected<std::unique_ptr<SimBench>> create(const SimBenchOptions& options);
  ~SimBench();

  std::shared_ptr<devices::VirtualClock> clock;
  std::shared_ptr<devices::sim::SimInclinometer> inclinometer_sim;
  std::shared_ptr<devices::sim::SimTurntable> turntable_sim;
  std::unique_ptr<devices::sim::ModbusServer> server;
  std::optional<devices::Inclinometer> inclinometer;
  std::unique_ptr<devices::Turntable> turntable;
  std::vector<std::shared_ptr<devices::sim::SimNode>> nodes;
  std::vector<std::unique_ptr<devices::nodes::NodeLink>> links;
  SimBenchOptions options;

  // The world the nodes feel: gravity (node axes) and the axis the table turns
  // them about (node axes, unit; zero when they sit still).
  void place(const Eigen::Vector3d& gravity, const Eigen::Vector3d& spin_axis);
  // Restarts every noise stream for a step, so steps repeat exactly on resume.
  void reseed(std::uint64_t step_index);

 private:
  mutable std::mutex m_;
  Eigen::Vector3d gravity_ = Eigen::Vector3d::UnitZ(), spin_axis_ = Eigen::Vector3d::Zero();
};

// Inclinometer angles of a gravity direction (node axes): x = roll, y = pitch,
// and back. g = [-sin p, cos p sin r, cos p cos r].
void gravity_to_tilt(const Eigen::Vector3d& g, double& x_deg, double& y_deg);
Eigen::Vector3d tilt_to_gravity(double x_deg, double y_deg);

}  // namespace calbench::bench
