#include <gtest/gtest.h>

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
      ASSERT_EQ(syn.recording.rows[i].segment, faces[k].name) << "row " << i;
    EXPECT_GT(iv.last_row - iv.first_row, 200u);  // most of the 300-sample rest
  }
  References refs;
  refs.node.serial = "x";
  label_static(syn.recording, refs, *intervals);
  EXPECT_EQ(refs.segments.size(), 6u);
  EXPECT_EQ(refs.segments[0].name, "static_001");
  EXPECT_EQ(refs.segments[0].kind, ReferenceKind::static_unknown);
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
