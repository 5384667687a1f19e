// The real recordings in ../shared/datasets fit without hand-tuning. The
// figures asserted here are the ones docs/notes/real-recordings.md reports.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "bench/inputs.hpp"
#include "calib/fit_support.hpp"
#include "calib/node_fit.hpp"
#include "calib/sensor_model.hpp"
#include "tests/support.hpp"

using namespace calbench;
using namespace calbench::calib;

namespace {
const MethodOutcome& method(const NodeFit& f, const std::string& name) {
  for (const auto& m : f.methods)
    if (m.method.name() == name) return m;
  throw std::runtime_error(name);
}
}  // namespace

TEST(Datasets, ImucalAnnotatedSession) {
  const auto csv = test::datasets_dir() / "imucal" / "annotated_session.csv";
  if (!std::filesystem::exists(csv)) GTEST_SKIP() << "dataset not found: " << csv;
  bench::InputOptions in;
  in.recording.path = csv.string();
  in.recording.sample_rate_hz = 204.8;
  in.refs = (test::source_dir() / "fixtures" / "datasets" / "imucal-annotated.refs.yaml").string();
  auto loaded = bench::load_input(in);
  ASSERT_TRUE(loaded) << loaded.error().message;
  const auto fit = fit_node(loaded->observations, loaded->references.node, all_methods());

  const auto& lin = method(fit, "linear");
  ASSERT_TRUE(lin.accel.fit) << lin.accel.skipped;
  const auto& la = std::get<PerAxisLinear>(lin.accel.fit->model);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(la.sensitivity[i], 2048, 60) << "axis " << i;  // ±16 g part, 2048 counts/g nominal
    EXPECT_NEAR(la.offset[i], 0, 100) << "axis " << i;
  }
  // imucal's rotations are -360° while the counts integrate positive: the
  // fitted gyro scale is negative, as the sign is fitted, not assumed.
  ASSERT_TRUE(lin.gyro.fit) << lin.gyro.skipped;
  const auto& lg = std::get<PerAxisLinear>(lin.gyro.fit->model);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(lg.sensitivity[i], -16.4, 1.0) << "axis " << i;

  const auto& nr = method(fit, "newton");
  ASSERT_TRUE(nr.accel.fit) << nr.accel.skipped;
  EXPECT_TRUE(nr.accel.fit->solver.converged);
  EXPECT_EQ(nr.accel.fit->solver.solver, "newton-raphson");  // exactly six orientations
  const auto& full = method(fit, "full");
  ASSERT_TRUE(full.accel.fit) << full.accel.skipped;
  ASSERT_TRUE(full.gyro.fit) << full.gyro.skipped;
  // In-sample (nothing held out): the 3-axis model removes the cross-axis error
  // that the per-axis methods leave.
  EXPECT_LT(full.accel.scores.tilt_rmse_deg, 0.5);
  EXPECT_LT(full.accel.scores.tilt_rmse_deg, 0.5 * lin.accel.scores.tilt_rmse_deg);
  EXPECT_EQ(fit.accel.method, "full");
  // Each -360° turn integrates to within a degree.
  for (const auto& g : full.gyro.scores.gyro)
    if (g.rotation) {
      EXPECT_LT(std::abs(g.angle_error_deg), 1.0) << g.segment;
    }
}

TEST(Datasets, ImuTkXsensUnlabelled) {
  const auto acc = test::datasets_dir() / "imu_tk" / "xsens_acc.mat";
  const auto gyr = test::datasets_dir() / "imu_tk" / "xsens_gyro.mat";
  if (!std::filesystem::exists(acc)) GTEST_SKIP() << "dataset not found: " << acc;
  bench::InputOptions in;
  in.recording.path = acc.string();
  in.recording.gyro_file = gyr.string();
  in.detect_static = true;
  auto loaded = bench::load_input(in);
  ASSERT_TRUE(loaded) << loaded.error().message;
  EXPECT_EQ(loaded->references.node.serial, "xsens_acc");
  EXPECT_GE(loaded->observations.segments.size(), 30u);
  const auto fit = fit_node(loaded->observations, loaded->references.node, all_methods());
  const auto& nr = method(fit, "newton");
  ASSERT_TRUE(nr.accel.fit) << nr.accel.skipped;
  EXPECT_EQ(nr.accel.fit->solver.solver, "gauss-newton (levenberg-marquardt)");
  const auto& full = method(fit, "full");
  ASSERT_TRUE(full.accel.fit) << full.accel.skipped;
  EXPECT_LT(nr.accel.scores.norm_rms_g, 5e-3);
  EXPECT_LT(full.accel.scores.norm_rms_g, 5e-4);
  EXPECT_LT(full.accel.scores.norm_rms_g, 0.2 * nr.accel.scores.norm_rms_g);
  EXPECT_EQ(fit.accel.method, "full");
  // The gyroscope from the moves between rests alone (imu_tk's method).
  ASSERT_TRUE(full.gyro.fit) << full.gyro.skipped;
  EXPECT_TRUE(full.gyro.fit->solver.converged);
  EXPECT_GE(full.gyro.fit->statistics.at("transitions"), 30);
  EXPECT_LT(full.gyro.fit->statistics.at("transition_gravity_rms_deg"), 1.0);
  EXPECT_LT(full.gyro.scores.zero_rate_rms_dps, 0.5);
  // The accelerometer's residuals, in m/s² as imu_tk's users compare them: |a| − g over every sample
  // of the 40 rests as observed (32 150 samples), and over each rest's mean (the fit's own measure).
  // Issue 25's restructuring left them as they were (docs/notes/start-up.md).
  constexpr double kG = 9.80665;
  double ss_samples = 0, ss_means = 0;
  std::size_t samples = 0, rests = 0;
  for (const auto& seg : loaded->observations.segments) {
    if (!seg.ref.is_static()) continue;
    for (const auto& raw : seg.acc) {
      const double e = (calib::calibrate(full.accel.fit->model, raw).norm() - 1) * kG;
      ss_samples += e * e;
      ++samples;
    }
    const double e = (calib::detail::calibrated_mean(full.accel.fit->model, seg.acc).norm() - 1) * kG;
    ss_means += e * e;
    ++rests;
  }
  EXPECT_NEAR(std::sqrt(ss_samples / static_cast<double>(samples)), 0.008076, 0.000001) << samples << " samples";
  EXPECT_NEAR(std::sqrt(ss_means / static_cast<double>(rests)), 0.00098, 0.000005) << rests << " rests";
  EXPECT_EQ(samples, 32150u);
  EXPECT_EQ(rests, 40u);
}
