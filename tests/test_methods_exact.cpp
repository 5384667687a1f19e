// Hand-computed cases: with noise-free, hand-written counts the closed-form
// methods must give the textbook numbers exactly.
#include <gtest/gtest.h>

#include <sstream>

#include "calib/methods.hpp"
#include "calib/metrics.hpp"

using namespace calbench;
using namespace calbench::calib;

namespace {

Observations obs_of(const std::string& csv, const std::string& yaml) {
  auto rec = parse_recording_csv(csv, "rec.csv");
  EXPECT_TRUE(rec) << rec.error().message;
  auto refs = parse_references(yaml, "refs.yaml");
  EXPECT_TRUE(refs) << refs.error().message;
  auto obs = observe(*rec, *refs);
  EXPECT_TRUE(obs) << obs.error().message;
  return *obs;
}

// Two samples per segment with the same counts.
std::string rows(const std::string& seg, double t0, const std::string& counts) {
  return seg + "," + std::to_string(t0) + "," + counts + "\n" + seg + "," + std::to_string(t0 + 0.5) + "," + counts +
         "\n";
}

const char* kFaces =
    R"(node: {serial: hand, datasheet: {accel: {sensitivity: 400, offset: 2048}, gyro: {sensitivity: 2.5, offset: 2000}}}
segments:
  x_up: {static: [1, 0, 0]}
  x_down: {static: [-1, 0, 0]}
  y_up: {static: [0, 1, 0]}
  y_down: {static: [0, -1, 0]}
  z_up: {static: [0, 0, 1]}
  z_down: {static: [0, 0, -1]}
  wx_p: {rate_dps: [200, 0, 0]}
  wx_m: {rate_dps: [-200, 0, 0]}
  wy_p: {rate_dps: [0, 200, 0]}
  wy_m: {rate_dps: [0, -200, 0]}
  wz_p: {rate_dps: [0, 0, 200]}
  wz_m: {rate_dps: [0, 0, -200]}
)";

// Accelerometer: S = (500, 420, -380) counts/g, O = (2000, 2100, 1990);
// gyroscope: S = (2.5, 3.0, -2.0) counts/(deg/s), O = (2010, 1995, 2040).
std::string faces_csv() {
  std::string c = "segment,t,ax,ay,az,gx,gy,gz\n";
  c += rows("x_up", 0, "2500,2100,1990,2010,1995,2040");
  c += rows("x_down", 1, "1500,2100,1990,2010,1995,2040");
  c += rows("y_up", 2, "2000,2520,1990,2010,1995,2040");
  c += rows("y_down", 3, "2000,1680,1990,2010,1995,2040");
  c += rows("z_up", 4, "2000,2100,1610,2010,1995,2040");
  c += rows("z_down", 5, "2000,2100,2370,2010,1995,2040");
  c += rows("wx_p", 6, "2500,2100,1990,2510,1995,2040");
  c += rows("wx_m", 7, "2500,2100,1990,1510,1995,2040");
  c += rows("wy_p", 8, "2000,2520,1990,2010,2595,2040");
  c += rows("wy_m", 9, "2000,2520,1990,2010,1395,2040");
  c += rows("wz_p", 10, "2000,2100,1610,2010,1995,1640");
  c += rows("wz_m", 11, "2000,2100,1610,2010,1995,2440");
  return c;
}

}  // namespace

TEST(ExactCases, LinearTwoPointIsEquation7) {
  const auto obs = obs_of(faces_csv(), kFaces);
  auto a = fit_linear(obs, Sensor::accel);
  ASSERT_TRUE(a) << a.error().message;
  const auto& m = std::get<PerAxisLinear>(a->model);
  EXPECT_DOUBLE_EQ(m.sensitivity[0], 500);  // (2500 - 1500) / 2 g
  EXPECT_DOUBLE_EQ(m.offset[0], 2000);      // (2500 + 1500) / 2
  EXPECT_DOUBLE_EQ(m.sensitivity[1], 420);
  EXPECT_DOUBLE_EQ(m.offset[1], 2100);
  EXPECT_DOUBLE_EQ(m.sensitivity[2], -380);  // axis mounted reversed: the sign is fitted
  EXPECT_DOUBLE_EQ(m.offset[2], 1990);
  auto g = fit_linear(obs, Sensor::gyro);
  ASSERT_TRUE(g) << g.error().message;
  const auto& gm = std::get<PerAxisLinear>(g->model);
  EXPECT_DOUBLE_EQ(gm.sensitivity[0], 2.5);  // (2510 - 1510) / 400 deg/s
  EXPECT_DOUBLE_EQ(gm.offset[0], 2010);
  EXPECT_DOUBLE_EQ(gm.sensitivity[1], 3.0);
  EXPECT_DOUBLE_EQ(gm.sensitivity[2], -2.0);  // reversed gyro: negative scale
  EXPECT_DOUBLE_EQ(gm.offset[2], 2040);
}

TEST(ExactCases, DatasheetIsEquation6) {
  const auto obs = obs_of(faces_csv(), kFaces);
  auto refs = parse_references(kFaces, "refs.yaml");
  auto a = fit_datasheet(obs, Sensor::accel, refs->node);
  ASSERT_TRUE(a);
  EXPECT_DOUBLE_EQ(calibrate(a->model, Eigen::Vector3d(2448, 2048, 1648))[0], 1.0);  // (2448-2048)/400
  EXPECT_DOUBLE_EQ(calibrate(a->model, Eigen::Vector3d(2448, 2048, 1648))[2], -1.0);
  auto g = fit_datasheet(obs, Sensor::gyro, refs->node);
  ASSERT_TRUE(g);
  EXPECT_DOUBLE_EQ(calibrate(g->model, Eigen::Vector3d(2500, 2000, 1500))[0], 200.0);  // (2500-2000)/2.5
}

TEST(ExactCases, NewtonOnSixFacesEqualsTheLinearAnswer) {
  const auto obs = obs_of(faces_csv(), kFaces);
  // Only the six faces are static; newton sees them as orientations of unknown direction.
  auto refs = parse_references(kFaces, "refs.yaml");
  auto n = fit_newton(obs, refs->node);
  ASSERT_TRUE(n) << n.error().message;
  EXPECT_EQ(n->solver.solver, "newton-raphson");
  EXPECT_TRUE(n->solver.converged);
  EXPECT_GT(n->solver.iterations, 0);
  const auto& m = std::get<PerAxisLinear>(n->model);
  EXPECT_NEAR(m.sensitivity[0], 500, 1e-9);
  EXPECT_NEAR(m.offset[0], 2000, 1e-9);
  EXPECT_NEAR(m.sensitivity[1], 420, 1e-9);
  EXPECT_NEAR(m.offset[1], 2100, 1e-9);
  EXPECT_NEAR(m.sensitivity[2], -380, 1e-9);  // sign from the known directions
  EXPECT_NEAR(m.offset[2], 1990, 1e-9);
}

TEST(ExactCases, PiecewiseThreePointsPassThroughTheKnots) {
  // Axis x at 0°, 90°, 180°: +1 g, 0 g, -1 g with a non-linear response.
  std::string csv = "segment,t,ax,ay,az\n";
  csv += rows("p0", 0, "2510,2048,2048");
  csv += rows("p90", 1, "2040,2048,1648");
  csv += rows("p180", 2, "1590,2048,2048");
  csv += rows("q0", 3, "2040,2448,2048");
  csv += rows("q1", 4, "2040,1648,2048");
  csv += rows("r0", 5, "2040,2048,2448");
  const auto obs = obs_of(csv, R"(node: {serial: hand}
segments:
  p0: {static: [1, 0, 0]}
  p90: {static: [0, 0, -1]}
  p180: {static: [-1, 0, 0]}
  q0: {static: [0, 1, 0]}
  q1: {static: [0, -1, 0]}
  r0: {static: [0, 0, 1]}
)");
  auto p = fit_piecewise(obs, Sensor::accel, 3);
  ASSERT_TRUE(p) << p.error().message;
  const auto& ax = std::get<Piecewise>(p->model).axes[0];
  ASSERT_EQ(ax.counts.size(), 3u);
  EXPECT_DOUBLE_EQ(ax.counts[0], 1590);
  EXPECT_DOUBLE_EQ(ax.values[0], -1);
  // Level 0 g pools p90, q0, q1 and r0 (all read 2040 on x).
  EXPECT_DOUBLE_EQ(ax.counts[1], 2040);
  EXPECT_DOUBLE_EQ(ax.values[1], 0);
  EXPECT_DOUBLE_EQ(ax.counts[2], 2510);
  // Between knots: eq. 10's sensitivity of that piece, S = (2510 - 2040) / 1 g.
  EXPECT_DOUBLE_EQ(apply_piecewise_axis(ax, 2275), 0.5);
  // Beyond the ends: the end pieces extended.
  EXPECT_DOUBLE_EQ(apply_piecewise_axis(ax, 2980), 2.0);
  EXPECT_DOUBLE_EQ(apply_piecewise_axis(ax, 1140), -2.0);
}

TEST(ExactCases, TiltAngleIsEquation1) {
  EXPECT_DOUBLE_EQ(tilt_angle_deg(Eigen::Vector3d(1, 0, 1), 0), 45.0);
  EXPECT_NEAR(tilt_angle_deg(Eigen::Vector3d(0.5, 0, std::sqrt(3.0) / 2), 0), 30.0, 1e-12);
  EXPECT_DOUBLE_EQ(tilt_angle_deg(Eigen::Vector3d(-1, 0, 0), 0), -90.0);
  EXPECT_DOUBLE_EQ(tilt_angle_deg(Eigen::Vector3d(0, 0, 1), 2), 90.0);
}

TEST(ExactCases, RotationScoredByItsIntegral) {
  // Counts 2000 + 2.5·ω; a 90° turn in 1 s at 90 deg/s, sampled at 3 points.
  const auto obs = obs_of(
      "segment,t,ax,ay,az,gx,gy,gz\n"
      "r,0,0,0,1,2225,2000,2000\nr,0.5,0,0,1,2225,2000,2000\nr,1,0,0,1,2225,2000,2000\n"
      "s,2,0,0,1,2000,2000,2000\ns,3,0,0,1,2000,2000,2000\n",
      "node: {serial: hand, datasheet: {gyro: {sensitivity: 2.5, offset: 2000}}}\n"
      "segments: {r: {rotation_deg: [90, 0, 0], use: verify}, s: {static: unknown}}\n");
  auto refs = parse_references("node: {serial: hand, datasheet: {gyro: {sensitivity: 2.5, offset: 2000}}}\n", "r");
  auto ds = fit_datasheet(obs, Sensor::gyro, refs->node);
  ASSERT_TRUE(ds);
  const auto sc = score(*ds, obs);
  ASSERT_EQ(sc.gyro.size(), 1u);
  EXPECT_DOUBLE_EQ(sc.gyro[0].measured_dps[0], 90);
  EXPECT_DOUBLE_EQ(sc.gyro[0].angle_error_deg, 0);
}
