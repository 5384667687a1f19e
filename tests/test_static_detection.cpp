#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <numbers>
#include <random>

#include "calib/methods.hpp"
#include "calib/static_detection.hpp"
#include "tests/support.hpp"

using namespace calbench;
using namespace calbench::calib;

TEST(StaticDetection, FindsEveryRestBetweenMoves) {
  // Rests of 3 s alternate with 1 s turns; the detector must find each rest
  // and keep every moving sample out.
  std::vector<devices::sim::SegmentPlan> plan;
  const auto faces = devices::sim::six_faces(3.0);
  for (std::size_t k = 0; k < faces.size(); ++k) {
    plan.push_back(faces[k]);
    devices::sim::SegmentPlan turn;
    turn.name = "turn" + std::to_string(k);
    turn.kind = ReferenceKind::rotation;
    turn.gravity = faces[k].gravity;
    turn.rate = Eigen::Vector3d(0, 0, 180);
    turn.rotation_deg = 90;
    plan.push_back(turn);
  }
  auto syn = devices::sim::synthesize(devices::sim::paper_node(2), plan);
  // Close the gaps between segments so the recording is one continuous stream.
  for (std::size_t i = 0; i < syn.recording.rows.size(); ++i) syn.recording.rows[i].t = static_cast<double>(i) / 100;
  auto intervals = detect_static(syn.recording);
  ASSERT_TRUE(intervals) << intervals.error().message;
  ASSERT_EQ(intervals->size(), 6u);
  for (std::size_t k = 0; k < 6; ++k) {
    const auto& iv = (*intervals)[k];
    for (std::size_t i = iv.first_row; i <= iv.last_row; ++i)
      ASSERT_EQ(syn.recording.segment_name(syn.recording.rows[i]), faces[k].name) << "row " << i;
    EXPECT_GT(iv.last_row - iv.first_row, 200u);  // most of the 300-sample rest
  }
  References refs;
  refs.node.serial = "x";
  label_static(syn.recording, refs, *intervals);
  ASSERT_EQ(refs.segments.size(), 11u);  // six rests and the five moves between them
  EXPECT_EQ(refs.segments[0].name, "static_001");
  EXPECT_EQ(refs.segments[0].kind, ReferenceKind::static_unknown);
  EXPECT_EQ(refs.segments[6].name, "move_001");
  EXPECT_EQ(refs.segments[6].kind, ReferenceKind::transition);
  EXPECT_EQ(refs.segments[6].from, "static_001");
  EXPECT_EQ(refs.segments[6].to, "static_002");
}

TEST(StaticDetection, NoRestIsAnError) {
  Recording rec;
  rec.source = "moving.csv";
  for (int i = 0; i < 500; ++i) {
    RecordingRow r;
    r.t = i * 0.01;
    r.acc = Eigen::Vector3d(2048 + 400 * std::sin(i * 0.05), 2048 + 400 * std::cos(i * 0.05), 2048);
    rec.rows.push_back(r);
  }
  // A smooth continuous motion: the 10th percentile is motion too, yet no
  // window is quiet enough for the minimum duration of 10 s.
  StaticDetectionOptions o;
  o.min_duration_s = 10;
  auto r = detect_static(rec, o);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().message,
            "moving.csv: no static interval of at least 10 s found; the node must rest between moves");
}

TEST(StaticDetection, OptionsAreValidated) {
  StaticDetectionOptions o;
  o.window_s = 2;
  o.min_duration_s = 1;
  EXPECT_EQ(*o.validate(), "static detection: the minimum duration must be at least the window");
}

TEST(StaticDetection, MovesBetweenRestsCalibrateTheGyroscope) {
  // imu_tk's method on a node with known truth: rests in random orientations,
  // joined by 90° turns about changing axes; no known rate anywhere.
  auto node = devices::sim::ideal_node(1.5);
  node.gyro.sensitivity = Eigen::Vector3d(2.81, 2.64, 2.77);
  node.gyro.offset = Eigen::Vector3d(2031.5, 2019.8, 2061.1);
  Eigen::Matrix3d c;
  c << 1, 0.01, -0.006, 0.004, 1, 0.008, -0.009, 0.003, 1;
  node.gyro.coupling = c;
  std::mt19937_64 rng(9);
  std::normal_distribution<double> n(0, 1);
  std::vector<devices::sim::SegmentPlan> plan;
  Eigen::Vector3d g = Eigen::Vector3d(0.3, -0.2, 1).normalized();
  for (int k = 0; k < 16; ++k) {
    devices::sim::SegmentPlan rest;
    rest.name = "rest" + std::to_string(k);
    rest.kind = ReferenceKind::static_unknown;
    rest.gravity = g;
    rest.seconds = 3;
    plan.push_back(rest);
    devices::sim::SegmentPlan turn;
    turn.name = "turn" + std::to_string(k);
    turn.kind = ReferenceKind::rotation;
    turn.gravity = g;
    const Eigen::Vector3d axis = Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
    turn.rate = 120 * axis;
    turn.rotation_deg = 90;
    plan.push_back(turn);
    g = Eigen::AngleAxisd(-90 * std::numbers::pi / 180, axis) * g;
  }
  auto syn = devices::sim::synthesize(node, plan);
  for (std::size_t i = 0; i < syn.recording.rows.size(); ++i) syn.recording.rows[i].t = static_cast<double>(i) / 100;
  auto intervals = detect_static(syn.recording);
  ASSERT_TRUE(intervals) << intervals.error().message;
  ASSERT_EQ(intervals->size(), 16u);
  References refs;
  refs.node.serial = "x";
  label_static(syn.recording, refs, *intervals);
  auto obs = observe(syn.recording, refs);
  ASSERT_TRUE(obs) << obs.error().message;
  auto f = fit_full(*obs, Sensor::gyro, refs.node);
  ASSERT_TRUE(f) << f.error().message;
  const auto& m = std::get<MatrixModel>(f->model);
  const Eigen::Matrix3d got = m.matrix * m.normaliser.cwiseInverse().asDiagonal();
  const Eigen::Matrix3d want = node.gyro.coupling.inverse() * node.gyro.sensitivity.cwiseInverse().asDiagonal();
  // Frames agree (the accelerometer has no misalignment here): within 0.5 %.
  EXPECT_LT((got - want).cwiseAbs().maxCoeff() / want.cwiseAbs().maxCoeff(), 5e-3) << got << "\n" << want;
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(m.bias[i], node.gyro.offset[i], 0.2) << "axis " << i;
}
