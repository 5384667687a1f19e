#pragma once
// Synthetic recordings: a simulated node (node_truth.hpp) taken through a list
// of segments — static poses, constant spins, rotations — sampled as the bench
// would record it. Used by the tests (known truth) and to make the bundled
// demo recording in fixtures/.
#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "calib/recording.hpp"
#include "calib/references.hpp"
#include "devices/sim/node_truth.hpp"

namespace calbench::devices::sim {

struct SegmentPlan {
  std::string name;
  calib::ReferenceKind kind = calib::ReferenceKind::static_known;
  Eigen::Vector3d gravity = Eigen::Vector3d::UnitZ();  // true gravity reading direction, node axes
                                                       // (rotation: at its start; it turns with the node)
  Eigen::Vector3d rate = Eigen::Vector3d::Zero();      // spin: deg/s; rotation: peak deg/s
  double rotation_deg = 0;                             // rotation: angle about rate's direction
  calib::SegmentUse use = calib::SegmentUse::fit;
  int tilt_axis = 0;
  double seconds = 1.0;
  // The node's temperature through the segment (none: its truth's reference
  // temperature), and the hysteresis state it is in (node_truth.hpp).
  std::optional<double> temp_c;
  double hysteresis_state = 0;
};

struct SynthesisOptions {
  double sample_rate_hz = 100;
  std::uint64_t seed = 1;
  // The pose really placed differs from the declared one by a random tilt of
  // this standard deviation (an operator's or an inclinometer's error).
  double placement_error_deg = 0;
  double ramp_s = 0.25;  // rotation: time to reach and to leave the peak rate
};

struct SyntheticRecording {
  calib::Recording recording;
  calib::References references;
};

SyntheticRecording synthesize(const NodeTruth& node, const std::vector<SegmentPlan>& plan,
                              const SynthesisOptions& options = {});

// The paper's accelerometer and gyroscope protocol (§4.2.1): each axis along
// ±g; tilts for piecewise n = 3, 5, 7; six free orientations; verification every
// 10° from 0° to 180°; spins at ±200 and ±270 deg/s about each axis with
// held-out rates 100, -150 and 300 deg/s; one 360° rotation about each axis.
std::vector<SegmentPlan> paper_protocol(double seconds_per_segment = 1.0);

// A plan at several temperatures: `plan` repeated at each of `temps_c`, its
// segments named NAME@T (e.g. x_up@10) and kept as `use` says.
std::vector<SegmentPlan> at_temperatures(const std::vector<SegmentPlan>& plan, const std::vector<double>& temps_c);

// Only the six faces (each axis along ±g), for two-point cases.
std::vector<SegmentPlan> six_faces(double seconds_per_segment = 1.0);

}  // namespace calbench::devices::sim
