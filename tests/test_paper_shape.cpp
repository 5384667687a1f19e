// On synthetic nodes with the paper's error sources the comparison must have
// Table 1's shape: datasheet far worst, linear ≈ newton, piecewise improving
// with n, and the best method under 0.1° on the 10° verification sweep. On the
// gyroscope (Figure 5) datasheet is far worst and the full model is at the
// noise floor.
#include <gtest/gtest.h>

#include <cmath>

#include "calib/node_fit.hpp"
#include "tests/support.hpp"

using namespace calbench;
using namespace calbench::calib;

namespace {
const Scores& accel(const NodeFit& f, const std::string& m) {
  for (const auto& o : f.methods)
    if (o.method.name() == m) return o.accel.scores;
  throw std::runtime_error("no method " + m);
}
const Scores& gyro(const NodeFit& f, const std::string& m) {
  for (const auto& o : f.methods)
    if (o.method.name() == m) return o.gyro.scores;
  throw std::runtime_error("no method " + m);
}
}  // namespace

class PaperShape : public ::testing::TestWithParam<std::uint64_t> {};

TEST_P(PaperShape, Table1) {
  const auto node = devices::sim::paper_node(GetParam());
  const auto obs = test::synth_obs(node, devices::sim::paper_protocol(2.0), GetParam());
  const auto fit = fit_node(obs, node.info(), all_methods());
  for (const auto& m : fit.methods) ASSERT_TRUE(m.accel.fit) << m.method.name() << ": " << m.accel.skipped;
  const double ds = accel(fit, "datasheet").tilt_rmse_deg, lin = accel(fit, "linear").tilt_rmse_deg,
               nr = accel(fit, "newton").tilt_rmse_deg, p3 = accel(fit, "piecewise:3").tilt_rmse_deg,
               p5 = accel(fit, "piecewise:5").tilt_rmse_deg, p7 = accel(fit, "piecewise:7").tilt_rmse_deg,
               full = accel(fit, "full").tilt_rmse_deg;
  EXPECT_EQ(accel(fit, "full").tilt_count, 19u);  // 0° to 180° in 10° steps
  EXPECT_GT(ds, 5 * lin) << "datasheet far worst";
  EXPECT_LT(std::abs(lin - nr), 0.5 * std::max(lin, nr)) << "linear ≈ newton: " << lin << " vs " << nr;
  EXPECT_GE(p3, p5 * 0.98) << "piecewise improves with n";
  EXPECT_GE(p5, p7 * 0.98) << "piecewise improves with n";
  EXPECT_LT(p7, lin) << "piecewise:7 beats linear";
  EXPECT_LT(full, 0.1) << "best method under 0.1°";
  EXPECT_EQ(fit.accel.method, "full");
  // Gyroscope: the full model is at the noise floor of the held-out rates
  // (σ of a 200-sample mean ≈ 0.03 deg/s), within a quarter of the best
  // method there, and under 0.1 % of the rate.
  double best = INFINITY;
  for (const auto& m : fit.methods)
    if (m.gyro.fit) best = std::min(best, m.gyro.scores.rate_rmse_dps);
  EXPECT_LE(gyro(fit, "full").rate_rmse_dps, 1.25 * best);
  EXPECT_LT(gyro(fit, "full").rate_rms_pct, 0.1);
  EXPECT_GT(gyro(fit, "datasheet").rate_rmse_dps, 5 * gyro(fit, "linear").rate_rmse_dps);
}

INSTANTIATE_TEST_SUITE_P(Seeds, PaperShape, ::testing::Values(1, 7, 23));
