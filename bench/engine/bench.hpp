#pragma once
// What the procedure engine drives: a bench. It has a clock, an inclinometer,
// a turntable, the nodes in the bracket and someone (an operator, a tilt
// stage, or the simulated operator) who puts the bracket where a step wants it.
//
// Two benches implement it: the simulated bench (virtual clock, simulated
// instruments on Modbus loopback through the real drivers, simulated nodes)
// and the real bench of a bench file (real time, instruments on their ports,
// USB nodes, a technician answering prompts). The engine does not know which.
//
// Axes: steps speak in node axes. The inclinometer measures the fixture's
// tilt; the bracket maps node axes to the fixture's (fixture = R · node), so a
// measured gravity direction in node axes is Rᵀ · g_fixture.
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "core/error.hpp"
#include "core/clock.hpp"
#include "devices/instruments/inclinometer.hpp"
#include "devices/instruments/turntable.hpp"
#include "devices/nodes/link.hpp"

namespace calbench::bench {

// Where a step wants the bracket.
struct Placement {
  std::string step;
  Eigen::Vector3d gravity = Eigen::Vector3d::UnitZ();  // wanted gravity direction, node axes (pose steps)
  Eigen::Vector3d spin_axis = Eigen::Vector3d::Zero();  // node axis pointing up on the turntable (spin/rotate)
  bool unknown = false;    // a free orientation, different from the others
  bool motorised = false;  // a tilt stage sets it rather than the operator
  std::string instruction;    // the procedure's prompt just before this step, shown with the placement
  std::string correction;     // set when asking again: how far the last attempt missed
};

// Whoever answers a bench's questions: a technician at a terminal, `--yes`, or a test.
class Operator {
 public:
  virtual ~Operator() = default;
  // Shows an instruction and waits until it is done. An error means the
  // operator aborted (or nobody can answer); the run stops safely.
  // `where` is the placement asked for, when the question is one.
  virtual Expected<void> confirm(const std::string& step, const std::string& instruction, const Placement* where) = 0;
  // What answered, for the journal ("operator", "--yes", ...).
  virtual std::string who() const = 0;
};

class Bench {
 public:
  virtual ~Bench() = default;

  virtual std::shared_ptr<core::BenchClock> clock() = 0;
  virtual devices::Inclinometer& inclinometer() = 0;
  virtual devices::Turntable& turntable() = 0;
  virtual std::vector<devices::nodes::NodeLink*> links() = 0;
  virtual int rate_hz() const = 0;
  virtual Eigen::Matrix3d node_to_fixture() const { return Eigen::Matrix3d::Identity(); }
  virtual bool simulated() const = 0;

  // Puts the bracket where the step wants it (the operator is asked, or the
  // simulated operator does it). The engine then measures where it really is.
  virtual Expected<void> place(const Placement& where) = 0;
  // A procedure's prompt step.
  virtual Expected<void> prompt(const std::string& step, const std::string& text) = 0;

  // Called before each step (simulated: restarts the noise streams from the
  // seed and the step so steps repeat exactly on resume).
  virtual void begin_step(std::size_t /*index*/) {}
  // Resuming: the clock of the last finished step (simulated benches continue from it).
  virtual void resume_at(double /*clock_s*/) {}
  // What the nodes truly feel now (simulated benches only): acc_g and rate_dps in node axes.
  virtual std::optional<nlohmann::json> truth_now() const { return std::nullopt; }
};

// Inclinometer angles of a gravity direction (node axes): x = roll, y = pitch,
// and back. g = [-sin p, cos p sin r, cos p cos r].
void gravity_to_tilt(const Eigen::Vector3d& g, double& x_deg, double& y_deg);
Eigen::Vector3d tilt_to_gravity(double x_deg, double y_deg);

}  // namespace calbench::bench
