// What the operator is told and how answers are read; the ETA arithmetic;
// the measurements verify steps take.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <sstream>

#include "bench/engine/measurements.hpp"
#include "bench/engine/operator.hpp"
#include "bench/engine/progress.hpp"

using namespace calbench;
using namespace calbench::bench;

TEST(Operator, PlacementsAreDescribedInNodeAxesAndInclinometerAngles) {
  const Eigen::Matrix3d id = Eigen::Matrix3d::Identity();
  Placement p;
  p.gravity = Eigen::Vector3d(0, -1, 0);
  EXPECT_EQ(describe_placement(p, id),
            "put the bracket with node -Y up: the inclinometer should read x -90.00°, y -0.00°");
  p.gravity = Eigen::Vector3d(std::sqrt(3) / 2, 0, 0.5);
  EXPECT_EQ(
      describe_placement(p, id),
      "put the bracket with gravity along node [0.866, 0.000, 0.500]: the inclinometer should read x 0.00°, y -60.00°");
  // The bracket turns node axes into the fixture's: node +X is fixture +Y.
  Eigen::Matrix3d r;
  r << 0, -1, 0, 1, 0, 0, 0, 0, 1;
  p.gravity = Eigen::Vector3d(1, 0, 0);
  EXPECT_EQ(describe_placement(p, r),
            "put the bracket with node +X up: the inclinometer should read x 90.00°, y -0.00°");
  p.unknown = true;
  EXPECT_EQ(describe_placement(p, id), "put the bracket in a new orientation, unlike the ones before (any is fine)");
  p.spin_axis = Eigen::Vector3d(0, 0, 1);
  EXPECT_EQ(describe_placement(p, id), "mount the bracket on the turntable with node +Z pointing up");
}

TEST(Operator, TerminalAnswersEnterAbortAndClosedInput) {
  std::istringstream in("\nabort\n");
  std::ostringstream out;
  TerminalOperator op(in, out);
  EXPECT_TRUE(op.confirm("s1", "do it", nullptr));
  EXPECT_EQ(out.str(), "\n>>> [s1] do it\n    press Enter when done, or type a and Enter to abort: ");
  auto aborted = op.confirm("s2", "again", nullptr);
  ASSERT_FALSE(aborted);
  EXPECT_EQ(aborted.error().message, "aborted by the operator at step 's2'");
  auto closed = op.confirm("s3", "once more", nullptr);
  ASSERT_FALSE(closed);
  EXPECT_EQ(closed.error().message,
            "step 's3' needs the operator, but nobody answered (input closed); unattended motorised "
            "benches run with --yes");
}

TEST(Operator, JsonQuestionsCarryThePlacement) {
  std::istringstream in("\n");
  std::ostringstream out;
  TerminalOperator op(in, out, true);
  Placement p;
  p.step = "x_up";
  p.gravity = Eigen::Vector3d(1, 0, 0);
  p.correction = "the bracket is 2.00° off";
  ASSERT_TRUE(op.confirm("x_up", "put it there", &p));
  const auto j = nlohmann::json::parse(out.str());
  EXPECT_EQ(j["event"], "operator");
  EXPECT_EQ(j["instruction"], "put it there");
  EXPECT_EQ(j["placement"]["gravity"], nlohmann::json::array({1.0, 0.0, 0.0}));
  EXPECT_EQ(j["placement"]["correction"], "the bracket is 2.00° off");
}

TEST(Progress, EtaIsTheNominalTimeLeftAtThisRunsPace) {
  auto p = parse_procedure(
      "procedure: t\n"
      "defaults: {settle: {hold_s: 1, still_hold_s: 0.5}, capture: {seconds: 2}}\n"
      "steps:\n"
      "  - pose: {name: a, gravity: [0, 0, 1]}\n"
      "  - capture: {}\n"
      "  - spin: {name: b, rate_dps: 100, axis: z}\n"
      "  - capture: {}\n"
      "  - rotate: {name: c, rate_dps: 180, axis: z, turns: 2}\n",
      "t.yaml");
  ASSERT_TRUE(p) << p.error().message;
  // The plan's bench time per step (tests/test_plan.cpp checks it): the pose
  // 2 × 0.45 s + 2 s; the spin 2 × 1/6 s of ramps, 1.05 s held, 0.15 s at rest, 2 s;
  // the turns 2 × 0.3 s, 1.05 s, 0.15 s and 720° at 180 °/s.
  const double pose = 2.9, spin = 1.0 / 3 + 1.2 + 2, turns = 0.6 + 1.2 + 4;
  Progress pr(*p, 100);
  EXPECT_DOUBLE_EQ(pr.eta_s(100), pose + spin + turns);
  pr.done(0);  // 2.9 s of nominal work took 6 s (at 106): the rest takes 6 / 2.9 as long
  pr.done(1);
  EXPECT_DOUBLE_EQ(pr.elapsed_s(106), 6);
  EXPECT_NEAR(pr.eta_s(106), (spin + turns) * 6 / 2.9, 1e-9);
}

TEST(Measurements, AVerifyStepChecksTheSegmentsSinceTheLastOne) {
  auto p = parse_procedure(
      "procedure: t\n"
      "steps:\n"
      "  - pose: {name: a, gravity: [0, 0, 1]}\n"
      "  - capture: {}\n"
      "  - verify: {name: v1, text: t, limits: {noise_counts: {max: 5}}}\n"
      "  - pose: {name: b, gravity: [0, 0, -1]}\n"
      "  - capture: {}\n"
      "  - pose: {name: c, gravity: [0, 1, 0]}\n"
      "  - capture: {}\n"
      "  - verify: {name: v2, text: t, limits: {noise_counts: {max: 5}}}\n",
      "t.yaml");
  ASSERT_TRUE(p) << p.error().message;
  EXPECT_EQ(segments_checked(*p, 2), std::vector<std::string>{"a"});
  EXPECT_EQ(segments_checked(*p, 7), (std::vector<std::string>{"b", "c"}));
  EXPECT_EQ(segments_checked(*p, 3), std::vector<std::string>{"b"});
  // The value farthest from zero over the segments decides.
  StepRecords records;
  records["b"].stats["N1"].noise_counts = 2.0;
  records["c"].stats["N1"].noise_counts = 6.5;
  const auto v = measure("noise_counts", segments_checked(*p, 7), "N1", records, nullptr, nullptr);
  ASSERT_TRUE(v);
  EXPECT_DOUBLE_EQ(*v, 6.5);
  EXPECT_EQ(verdict("v2", p->steps[7].limits[0], v).verdict, "FAIL");
  EXPECT_EQ(verdict("v2", p->steps[7].limits[0], 4.0).verdict, "PASS");
  EXPECT_EQ(verdict("v2", p->steps[7].limits[0], std::nullopt).verdict, "NOT MEASURED");
  // Hand-computed capture statistics: channel values 0, 2, 4 → std 2.
  calib::Recording r;
  for (double x : {0.0, 2.0, 4.0}) {
    calib::RecordingRow row;
    row.acc = Eigen::Vector3d(x, 0, 0);
    row.gyr = Eigen::Vector3d::Zero();
    row.temp_c = 20 + x;
    r.rows.push_back(row);
  }
  r.has_temp = true;
  const auto st = capture_stats(r);
  EXPECT_DOUBLE_EQ(st.noise_counts.value_or(0), 2.0);
  EXPECT_DOUBLE_EQ(st.temperature_c.value_or(0), 22.0);
}
