// Every way a technician's data can fall short gets an error that says what is
// missing. Each message is checked in full.
#include <gtest/gtest.h>

#include "calib/methods.hpp"
#include "tests/support.hpp"

using namespace calbench;
using namespace calbench::calib;
using devices::sim::SegmentPlan;

namespace {
std::vector<SegmentPlan> only(const std::vector<std::string>& names, std::vector<SegmentPlan> from) {
  std::vector<SegmentPlan> out;
  for (const auto& n : names)
    for (const auto& s : from)
      if (s.name == n) out.push_back(s);
  return out;
}
const auto kNode = devices::sim::paper_node(5);
}  // namespace

TEST(MethodErrors, NewtonNeedsSixOrientations) {
  const auto obs = test::synth_obs(kNode, only({"x_up", "x_down", "y_up", "z_up"}, devices::sim::paper_protocol()));
  auto r = fit_newton(obs, kNode.info());
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, ErrorKind::insufficient);
  EXPECT_EQ(r.error().message,
            "newton: needs at least 6 static orientations, got 4 (x_up, x_down, y_up, z_up); add static segments with "
            "the node in other orientations");
}

TEST(MethodErrors, NewtonDegenerateOrientations) {
  // Six orientations, all with z pointing up: z's sensitivity and offset trade off.
  std::vector<SegmentPlan> plan;
  for (int k = 0; k < 6; ++k) {
    SegmentPlan p;
    p.name = "o" + std::to_string(k);
    p.kind = ReferenceKind::static_unknown;
    const double a = k * 1.047;
    p.gravity = Eigen::Vector3d(0.3 * std::cos(a), 0.3 * std::sin(a), 1).normalized();
    plan.push_back(p);
  }
  const auto obs = test::synth_obs(kNode, plan);
  auto r = fit_newton(obs, kNode.info());
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, ErrorKind::degenerate);
  EXPECT_NE(r.error().message.find("newton: the static orientations do not excite axis z"), std::string::npos)
      << r.error().message;
  EXPECT_NE(r.error().message.find("turn the node so that z points up and down too"), std::string::npos);
}

TEST(MethodErrors, LinearNeedsBothSignsOnEveryAxis) {
  const auto obs =
      test::synth_obs(kNode, only({"x_up", "x_down", "y_up", "z_up", "z_down"}, devices::sim::paper_protocol()));
  auto r = fit_linear(obs, Sensor::accel);
  ASSERT_FALSE(r);
  EXPECT_EQ(
      r.error().message,
      "linear: accelerometer axis y needs static references with y along +g and along -g (|expected y| >= 0.9 g); "
      "found: y_up (+1)");
}

TEST(MethodErrors, LinearGyroNeedsRatesAboutEachAxis) {
  const auto obs = test::synth_obs(
      kNode, only({"x_up", "spin_x_p200", "spin_x_m200", "spin_y_p200"}, devices::sim::paper_protocol()));
  auto r = fit_linear(obs, Sensor::gyro);
  ASSERT_FALSE(r);
  EXPECT_EQ(
      r.error().message,
      "linear: gyroscope axis z needs two rates about z (spins or rotations), or one and a static segment; found: "
      "static segments (+0)");
}

TEST(MethodErrors, PiecewiseNeedsItsLevels) {
  const auto obs = test::synth_obs(kNode, devices::sim::six_faces());
  auto r = fit_piecewise(obs, Sensor::accel, 5);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().message,
            "piecewise:5: accel axis x has 3 distinct reference levels (-1 g, 0 g, 1 g); it needs 5");
}

TEST(MethodErrors, PiecewiseNamesTheMissingAngle) {
  auto plan = devices::sim::paper_protocol();
  std::vector<SegmentPlan> keep;
  for (const auto& s : plan)
    if (s.name != "tilt_x_030" && s.name != "tilt_x_150" && s.kind == ReferenceKind::static_known) keep.push_back(s);
  const auto obs = test::synth_obs(kNode, keep);
  auto r = fit_piecewise(obs, Sensor::accel, 7);
  ASSERT_FALSE(r);
  EXPECT_EQ(
      r.error().message.rfind("piecewise:7: accel axis x has no reference near -0.866 g (θ = 150°); the nearest is", 0),
      0u)
      << r.error().message;
}

TEST(MethodErrors, PiecewiseRefusesNonMonotonicReferences) {
  // Two tilt labels swapped: 30° and 60° of x exchanged (x tilts only, so no
  // other series shares those levels).
  auto plan = devices::sim::six_faces();
  for (const auto& s : devices::sim::paper_protocol())
    if (s.name.rfind("tilt_x_", 0) == 0) plan.push_back(s);
  for (auto& s : plan) {
    if (s.name == "tilt_x_030")
      s.gravity = Eigen::Vector3d(0.5, 0, 0.866);
    else if (s.name == "tilt_x_060")
      s.gravity = Eigen::Vector3d(0.866, 0, 0.5);
  }
  auto syn = devices::sim::synthesize(kNode, plan);
  for (auto& r : syn.references.segments) {
    if (r.name == "tilt_x_030") r.value = Eigen::Vector3d(0.866, 0, 0.5).normalized();
    if (r.name == "tilt_x_060") r.value = Eigen::Vector3d(0.5, 0, 0.866).normalized();
  }
  const auto obs = test::observe_or_die(syn);
  auto r = fit_piecewise(obs, Sensor::accel, 7);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, ErrorKind::degenerate);
  EXPECT_NE(r.error().message.find("piecewise:7: accel axis x: the references are not monotonic: tilt_x_060 (0.500 g)"),
            std::string::npos)
      << r.error().message;
  EXPECT_NE(r.error().message.find("and tilt_x_030 (0.866 g)"), std::string::npos) << r.error().message;
}

TEST(MethodErrors, FullGyroNeedsThreeAxes) {
  auto plan = only({"x_up", "x_down", "spin_x_p200", "spin_x_m200", "spin_z_p200", "spin_z_m270"},
                   devices::sim::paper_protocol());
  const auto obs = test::synth_obs(kNode, plan);
  auto r = fit_full(obs, Sensor::gyro, kNode.info());
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().message,
            "full: the gyroscope needs known rates or rotations about three independent axes; the fitted references "
            "turn about [200, 0, 0], [-200, 0, 0], [0, 0, 200], [0, 0, -270]");
}

TEST(MethodErrors, FullAccelNeedsEnoughOrientations) {
  const auto obs = test::synth_obs(kNode, only({"x_up", "x_down", "y_up"}, devices::sim::paper_protocol()));
  auto r = fit_full(obs, Sensor::accel, kNode.info());
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().message,
            "full: the accelerometer needs known static directions that span three axes (e.g. each axis up and down), "
            "or at least 9 static orientations of any direction; got 3 known and 0 unknown");
}

TEST(MethodErrors, DatasheetNeedsTheDatasheet) {
  const auto obs = test::synth_obs(kNode, devices::sim::six_faces());
  NodeInfo bare;
  bare.serial = "x";
  auto r = fit_datasheet(obs, Sensor::gyro, bare);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().message,
            "datasheet: synthetic:SIM0001.refs gives no node.datasheet.gyro (sensitivity and offset)");
}

TEST(MethodErrors, MethodNames) {
  EXPECT_EQ(
      parse_method("spline").error().message,
      "unknown method 'spline'; choose datasheet, linear, newton, piecewise:N, full, thermal-linear, thermal-full, "
      "thermal-bias or all");
  EXPECT_EQ(parse_method("piecewise:1").error().message,
            "method 'piecewise:1': piecewise needs a whole number of references from 2 to 64, e.g. piecewise:5");
  EXPECT_EQ(parse_method("piecewise:7")->name(), "piecewise:7");
  EXPECT_EQ(parse_method("piecewise:7")->file_tag(), "piecewise7");
  const auto obs = test::synth_obs(kNode, devices::sim::six_faces());
  auto r = fit_method(*parse_method("newton"), Sensor::gyro, obs, kNode.info());
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().message, "newton calibrates only the accelerometer (it relies on |a| = 1 g)");
}
