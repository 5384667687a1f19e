// The Allan deviation and the IEEE Std 952 terms against simulated nodes whose
// stochastic truth is known (devices/sim/noise_truth.hpp).
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include "calib/allan.hpp"
#include "devices/sim/noise_truth.hpp"
#include "tests/support.hpp"

using namespace calbench;
using devices::sim::NoiseTruth;

namespace {

// Noise like a consumer MEMS part's, sized to the paper's 12-bit node so that
// each sample's white noise spans about two counts (the rounding dithered), the
// flat minimum lies between 3 s and 100 s (0.664·B = N/√3 = K·√(100/3)), and a
// 3 h capture (τ up to 1080 s) runs a decade along the random walk's +½ slope.
NoiseTruth accel_noise() {
  NoiseTruth n;
  n.white = Eigen::Vector3d(1.55e-4, 1.45e-4, 1.65e-4);        // g·√s (0.15 mg/√Hz)
  n.instability = Eigen::Vector3d(1.35e-4, 1.25e-4, 1.45e-4);  // g
  n.random_walk = Eigen::Vector3d(1.55e-5, 1.45e-5, 1.65e-5);  // g/√s
  n.flicker_low_hz = 1e-4;
  return n;
}
NoiseTruth gyro_noise() {
  NoiseTruth n;
  n.white = Eigen::Vector3d(0.023, 0.025, 0.021);           // °/s·√s (1.4 °/√h)
  n.instability = Eigen::Vector3d(0.020, 0.022, 0.018);     // °/s (72 °/h)
  n.random_walk = Eigen::Vector3d(2.3e-3, 2.5e-3, 2.1e-3);  // °/s/√s
  n.flicker_low_hz = 1e-4;
  return n;
}

double within(double got, double want) {
  return std::abs(got / want - 1);
}

}  // namespace

TEST(Allan, WhiteNoiseFollowsTheMinusHalfSlopeWithinItsConfidence) {
  const auto node = devices::sim::ideal_node();
  NoiseTruth n;
  n.white = Eigen::Vector3d::Constant(0.05);  // °/s·√s
  auto node_big = node;
  node_big.gyro.sensitivity = Eigen::Vector3d::Constant(100);  // fine counts: quantisation far below
  node_big.gyro.adc_max = 1 << 20;
  node_big.gyro.offset = Eigen::Vector3d::Constant(30000);
  const auto y = devices::sim::still_capture(node_big.gyro, n, Eigen::Vector3d::Zero(), 200, 1800, 5);
  const auto curve = calib::allan_deviation(y[0], 200);
  ASSERT_GT(curve.size(), 40u);  // ≥ 10 per decade from 5 ms to 180 s
  EXPECT_DOUBLE_EQ(curve.front().tau_s, 0.005);
  EXPECT_NEAR(curve.back().tau_s, 180, 1e-9);
  std::size_t outside = 0;
  for (const auto& p : curve) {
    const double want = 0.05 * 100 / std::sqrt(p.tau_s);  // counts
    if (want < p.adev - 2 * (p.adev - p.low) || want > p.adev + 2 * (p.high - p.adev)) ++outside;
  }
  EXPECT_LE(outside, curve.size() / 10) << "points outside their 2σ confidence";
  const auto t = calib::noise_terms(curve);
  ASSERT_TRUE(t.white);
  EXPECT_LT(within(t.white->value / 100, 0.05), 0.02) << t.white->value / 100;
  EXPECT_LT(within(t.N / 100, 0.05), 0.02) << t.N / 100;
  EXPECT_LT(t.B / 100, 0.005);
}

TEST(Allan, CountsOffsetByThousandsGiveTheSameCurveAsCountsNearZero) {
  const auto node = devices::sim::ideal_node();
  NoiseTruth n;
  n.white = Eigen::Vector3d::Constant(0.01);
  n.random_walk = Eigen::Vector3d::Constant(1e-4);
  auto near_zero = node.gyro, far = node.gyro;
  near_zero.sensitivity = far.sensitivity = Eigen::Vector3d::Constant(1000);
  near_zero.adc_min = far.adc_min = -1e9;
  near_zero.adc_max = far.adc_max = 1e9;
  near_zero.offset.setZero();
  far.offset = Eigen::Vector3d::Constant(32768);
  const auto a = devices::sim::still_capture(near_zero, n, Eigen::Vector3d::Zero(), 1000, 600, 9);
  const auto b = devices::sim::still_capture(far, n, Eigen::Vector3d::Zero(), 1000, 600, 9);
  const auto ca = calib::allan_deviation(a[0], 1000), cb = calib::allan_deviation(b[0], 1000);
  ASSERT_EQ(ca.size(), cb.size());
  for (std::size_t i = 0; i < ca.size(); ++i) EXPECT_EQ(ca[i].adev, cb[i].adev) << ca[i].tau_s;  // exact: integer sums
}

TEST(Allan, ThreeHoursAt1kHzOfTwoNodesGiveNKAndBWithinTheirTolerances) {
  // The check: N within 5 %, K and B within 25 % of the truth, every axis of both sensors of 2 nodes.
  for (const std::uint64_t seed : {11u, 12u}) {
    const auto node = devices::sim::paper_node(seed, fmt::format("SIM{:04}", seed));
    for (const bool gyro : {false, true}) {
      const auto& sensor = gyro ? node.gyro : node.accel;
      const NoiseTruth truth = gyro ? gyro_noise() : accel_noise();
      const Eigen::Vector3d still = gyro ? Eigen::Vector3d::Zero() : Eigen::Vector3d(0, 0, 1);
      const auto y = devices::sim::still_capture(sensor, truth, still, 1000, 3 * 3600, seed * 10 + gyro);
      for (int a = 0; a < 3; ++a) {
        const auto curve = calib::allan_deviation(y[static_cast<std::size_t>(a)], 1000);
        const auto t = calib::noise_terms(curve);
        const double S = sensor.sensitivity[a];
        const std::string what = fmt::format("{} {} axis {}", node.serial, gyro ? "gyro" : "accel", "xyz"[a]);
        EXPECT_LT(within(t.N / S, truth.white[a]), 0.05) << what << ": fitted N " << t.N / S;
        EXPECT_LT(within(t.B / S, truth.instability[a]), 0.25) << what << ": fitted B " << t.B / S;
        EXPECT_LT(within(t.K / S, truth.random_walk[a]), 0.25) << what << ": fitted K " << t.K / S;
        ASSERT_TRUE(t.white && t.instability) << what;
        EXPECT_LT(within(t.white->value / S, truth.white[a]), 0.05) << what << ": read N " << t.white->value / S;
        EXPECT_LT(within(t.instability->value / S, truth.instability[a]), 0.25)
            << what << ": read B " << t.instability->value / S;
        RecordProperty(fmt::format("{}_{}_{}", node.serial, gyro ? "gyro" : "accel", "xyz"[a]),
                       fmt::format("N {:.3f} B {:.3f} K {:.3f} (fitted / truth)", t.N / S / truth.white[a],
                                   t.B / S / truth.instability[a], t.K / S / truth.random_walk[a]));
      }
    }
  }
}

namespace {

// A still recording in calbench's CSV (and its references with the node's datasheet), of known noise.
struct StillFile {
  std::filesystem::path csv, refs;
};
StillFile still_file(const std::filesystem::path& dir, double seconds, double rate, const NoiseTruth& acc_noise,
                     const NoiseTruth& gyro_noise, bool knock = false) {
  const auto node = devices::sim::paper_node(3);
  const auto acc = devices::sim::still_capture(node.accel, acc_noise, Eigen::Vector3d(0, 0, 1), rate, seconds, 1);
  const auto gyr = devices::sim::still_capture(node.gyro, gyro_noise, Eigen::Vector3d::Zero(), rate, seconds, 2);
  std::string csv = "segment,t,ax,ay,az,gx,gy,gz,temp_c\n";
  for (std::size_t k = 0; k < acc[0].size(); ++k) {
    // A knock every 3 s: a second of samples shaken ±40 counts.
    const double bump = knock && (k / static_cast<std::size_t>(rate)) % 3 == 1 ? (k % 2 ? 40 : -40) : 0;
    csv += fmt::format("still,{},{},{},{},{},{},{},25\n", static_cast<double>(k) / rate, acc[0][k] + bump, acc[1][k],
                       acc[2][k], gyr[0][k], gyr[1][k], gyr[2][k]);
  }
  StillFile f{dir / "still.csv", dir / "still.refs.yaml"};
  test::write_file(f.csv, csv);
  const auto& a = node.accel_datasheet;
  const auto& g = node.gyro_datasheet;
  test::write_file(f.refs,
                   fmt::format("node: {{serial: \"SIM0003\", datasheet: {{accel: {{sensitivity: [{0}, {0}, {0}], "
                               "offset: [{1}, {1}, {1}]}}, gyro: {{sensitivity: [{2}, {2}, {2}], offset: "
                               "[{3}, {3}, {3}]}}}}}}\nsegments:\n  still: {{static: [0, 0, 1]}}\n",
                               a.sensitivity[0], a.offset[0], g.sensitivity[0], g.offset[0]));
  return f;
}

}  // namespace

TEST(NoiseCli, AStillRecordingGivesItsTermsInIeeeAndKalibrUnits) {
  test::TempDir tmp;
  NoiseTruth a, g;
  a.white = Eigen::Vector3d::Constant(4e-4);  // g·√s: 3 counts a sample at 200 Hz (12-bit, 409.6 counts/g)
  g.white = Eigen::Vector3d::Constant(0.08);  // °/s·√s
  const auto f = still_file(tmp.path(), 600, 200, a, g);
  auto r = test::run_calbench(fmt::format("noise '{}' --refs '{}' --json", f.csv.string(), f.refs.string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_TRUE(j["still"]["whole"].get<bool>());
  EXPECT_NEAR(j["rate_hz"].get<double>(), 200, 1e-9);
  // The datasheet's sensitivity: the simulated node's true one is within a few per cent of it, so N is too.
  const auto node = devices::sim::paper_node(3);
  double kalibr_gyro = 0, kalibr_acc = 0;
  ASSERT_EQ(j["axes"].size(), 6u);
  for (const auto& ax : j["axes"]) {
    const bool gyro = ax["sensor"] == "gyro";
    const int i = ax["axis"] == "x" ? 0 : ax["axis"] == "y" ? 1 : 2;
    const double S = gyro ? node.gyro.sensitivity[i] : node.accel.sensitivity[i];
    const double ds = gyro ? node.gyro_datasheet.sensitivity[i] : node.accel_datasheet.sensitivity[i];
    const double truth = (gyro ? g.white[i] : a.white[i]) * S / ds;  // in the datasheet's units
    EXPECT_EQ(ax["unit"], gyro ? "deg/s" : "g");
    EXPECT_LT(within(ax["fit"]["N"].get<double>(), truth), 0.05) << ax["sensor"] << ax["axis"];
    EXPECT_LT(within(ax["read"]["N"]["value"].get<double>(), truth), 0.05) << ax["sensor"] << ax["axis"];
    // IEEE's units and Kalibr's, each with its unit spelled out.
    const double N = ax["fit"]["N"].get<double>();
    if (gyro) {
      EXPECT_EQ(ax["ieee"]["white_noise"]["unit"], "deg/sqrt(h)");
      EXPECT_NEAR(ax["ieee"]["white_noise"]["value"].get<double>(), N * 60, 1e-12);
      EXPECT_EQ(ax["kalibr"]["noise_density"]["unit"], "rad/s/sqrt(Hz)");
      EXPECT_NEAR(ax["kalibr"]["noise_density"]["value"].get<double>(), N * 3.14159265358979323846 / 180, 1e-15);
      kalibr_gyro = std::max(kalibr_gyro, ax["kalibr"]["noise_density"]["value"].get<double>());
    } else {
      EXPECT_EQ(ax["ieee"]["white_noise"]["unit"], "m/s/sqrt(h)");
      EXPECT_EQ(ax["ieee"]["bias_instability"]["unit"], "mg");
      EXPECT_EQ(ax["kalibr"]["noise_density"]["unit"], "m/s^2/sqrt(Hz)");
      EXPECT_NEAR(ax["kalibr"]["noise_density"]["value"].get<double>(), N * 9.80665, 1e-15);
      kalibr_acc = std::max(kalibr_acc, ax["kalibr"]["noise_density"]["value"].get<double>());
    }
    // ≥ 10 τ per decade, up to a tenth of the capture.
    EXPECT_NEAR(ax["tau_s"]["max"].get<double>(), 60, 0.01);
    EXPECT_GE(ax["curve"].size(), 10u * 4);
  }
  // Kalibr takes one figure a sensor: the largest axis's.
  EXPECT_EQ(j["kalibr"]["gyroscope_noise_density"].get<double>(), kalibr_gyro);
  EXPECT_EQ(j["kalibr"]["accelerometer_noise_density"].get<double>(), kalibr_acc);
  // The text says the same, named.
  r = test::run_calbench(fmt::format("noise '{}' --refs '{}'", f.csv.string(), f.refs.string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("the whole recording, 600.0 s, still"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("white noise        N "), std::string::npos);
  EXPECT_NE(r.out.find("rad/s/sqrt(Hz) (Kalibr)"), std::string::npos);
  // A datasheet that gives the noise density: shown beside the measured N, and how far off it is.
  std::string refs = test::read_file(f.refs);
  refs.replace(refs.find("}, gyro: {"), 10, ", noise_density: 4e-4}, gyro: {");
  refs.replace(refs.find("]}}}"), 4, "], noise_density: [0.1, 0.1, 0.1]}}}");
  test::write_file(f.refs, refs);
  r = test::run_calbench(fmt::format("noise '{}' --refs '{}' --json", f.csv.string(), f.refs.string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto with_datasheet = nlohmann::json::parse(r.out);  // kept: a range-for over a temporary's member dangles
  for (const auto& ax : with_datasheet["axes"]) {
    const bool gyro = ax["sensor"] == "gyro";
    EXPECT_DOUBLE_EQ(ax["datasheet"]["noise_density"].get<double>(), gyro ? 0.1 : 4e-4);
    EXPECT_NEAR(ax["datasheet"]["white_noise"]["value"].get<double>(), gyro ? 6 : 4e-4 * 9.80665 * 60, 1e-9);
  }
  r = test::run_calbench(fmt::format("noise '{}' --refs '{}'", f.csv.string(), f.refs.string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("  datasheet          N 6 deg/sqrt(h) (0.1 deg/s/sqrt(Hz)): measured 0."), std::string::npos)
      << r.out;
  // A density that cannot be one is refused, named.
  refs.replace(refs.find("noise_density: 4e-4"), 19, "noise_density: -1");
  test::write_file(f.refs, refs);
  r = test::run_calbench(fmt::format("noise '{}' --refs '{}'", f.csv.string(), f.refs.string()));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("node.datasheet.accel.noise_density must be above 0 (g/√Hz)"), std::string::npos) << r.err;
}

TEST(NoiseCli, ARecordingTooShortOrNotStillIsRefusedSayingWhich) {
  test::TempDir tmp;
  NoiseTruth a, g;
  a.white = Eigen::Vector3d::Constant(4e-4);
  g.white = Eigen::Vector3d::Constant(0.08);
  auto f = still_file(tmp.path(), 3, 100, a, g);
  auto r = test::run_calbench(fmt::format("noise '{}'", f.csv.string()));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("is too short for a noise analysis: 2.99 s"), std::string::npos) << r.err;
  f = still_file(tmp.path(), 60, 100, a, g, true);  // knocked every 3 s
  r = test::run_calbench(fmt::format("noise '{}'", f.csv.string()));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("is not still: its longest still stretch is 1.99 s of 59.99 s"), std::string::npos) << r.err;
  r = test::run_calbench(fmt::format("noise '{}' --per-decade 5", f.csv.string()));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("5 τ per decade: give 10 to 100"), std::string::npos) << r.err;
  r = test::run_calbench(
      fmt::format("noise '{}' --refs '{}' --calibration x.calib.json", f.csv.string(), f.refs.string()));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("give the units once"), std::string::npos) << r.err;
}

TEST(NoiseCli, ImuTksAndImucalsRecordingsGiveFiguresOverTheTauTheirStillStretchesAllow) {
  const auto ds = test::datasets_dir();
  if (!std::filesystem::exists(ds / "imu_tk" / "xsens_acc.mat")) GTEST_SKIP() << "datasets not found";
  struct Case {
    std::string args;
    double still_s, rate;
  };
  const std::vector<Case> cases = {
      {fmt::format("'{}' --gyro-file '{}'", (ds / "imu_tk/xsens_acc.mat").string(),
                   (ds / "imu_tk/xsens_gyro.mat").string()),
       51, 100},
      {fmt::format("'{}' --sample-rate 204.8", (ds / "imucal/annotated_session.csv").string()), 5, 204.8},
      {fmt::format("'{}' --sample-rate 102.4", (ds / "imucal/example_ferraris_session.csv").string()), 9, 102.4},
  };
  for (const auto& c : cases) {
    auto r = test::run_calbench("noise " + c.args + " --json");
    ASSERT_EQ(r.exit_code, 0) << c.args << ": " << r.err;
    const auto j = nlohmann::json::parse(r.out);
    EXPECT_FALSE(j["still"]["whole"].get<bool>()) << c.args;  // their rests, between moves
    EXPECT_NEAR(j["still"]["seconds"].get<double>(), c.still_s, 1) << c.args;
    EXPECT_NEAR(j["rate_hz"].get<double>(), c.rate, 1e-6) << c.args;
    ASSERT_EQ(j["axes"].size(), 6u) << c.args;
    for (const auto& ax : j["axes"]) {
      EXPECT_NEAR(ax["tau_s"]["min"].get<double>(), 1 / c.rate, 1e-9) << c.args;
      EXPECT_NEAR(ax["tau_s"]["max"].get<double>(), j["still"]["seconds"].get<double>() / 10, 0.02) << c.args;
      EXPECT_GT(ax["fit"]["N"].get<double>(), 0) << c.args << ax["sensor"] << ax["axis"];
    }
  }
}

TEST(NoiseCli, IntoACalibrationTheNoiseGoesWithTheExportsForKalibrOpenVinsAndRos) {
  test::TempDir tmp;
  // A calibration of the node: the session's, fitted on the simulated bench.
  auto r = test::run_calbench(fmt::format("run quick --nodes 1 --seed 3 --out '{}'", (tmp.path() / "s").string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto cal = tmp.path() / "s" / "SIM0001.calib.json";
  NoiseTruth a, g;
  a.white = Eigen::Vector3d::Constant(4e-4);
  g.white = Eigen::Vector3d::Constant(0.08);
  g.random_walk = Eigen::Vector3d::Constant(1e-3);
  const auto f = still_file(tmp.path(), 600, 200, a, g);
  r = test::run_calbench(fmt::format("noise '{}' --into '{}' --json", f.csv.string(), cal.string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("wrote the noise section into"), std::string::npos) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  const auto file = nlohmann::json::parse(test::read_file(cal));
  EXPECT_EQ(file["schema"], "calbench.calibration/3");
  ASSERT_TRUE(file.contains("noise"));
  EXPECT_EQ(file["noise"]["gyro"]["unit"], "deg/s");
  // The file still applies, its checksum over the new section.
  const auto capture = tmp.path() / "s" / "captures" / "z_up" / "SIM0001.csv";
  r = test::run_calbench(fmt::format("apply '{}' '{}'", cal.string(), capture.string()));
  EXPECT_EQ(r.exit_code, 0) << r.err;
  // Kalibr's four fields are the analysis's, in Kalibr's units (the largest axis's).
  r = test::run_calbench(fmt::format("export '{}' --format kalibr --out '{}'", cal.string(), tmp.path().string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const YAML::Node imu0 = YAML::LoadFile((tmp.path() / "SIM0001.imu.yaml").string())["imu0"];
  for (const char* key :
       {"accelerometer_noise_density", "accelerometer_random_walk", "gyroscope_noise_density", "gyroscope_random_walk"})
    EXPECT_NEAR(imu0[key].as<double>(), j["kalibr"][key].get<double>(), 1e-15 + 1e-12 * j["kalibr"][key].get<double>())
        << key;
  EXPECT_NEAR(imu0["gyroscope_noise_density"].as<double>(), 0.08 * 3.14159265358979323846 / 180,
              0.05 * 0.08 * 0.0175 * 1.1);
  // ROS: the covariance of one message, (N·√rate)², in SI.
  r = test::run_calbench(fmt::format("export '{}' --format ros --out '{}'", cal.string(), tmp.path().string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const YAML::Node ros = YAML::LoadFile((tmp.path() / "SIM0001.ros.yaml").string());
  const double n_x = file["noise"]["gyro"]["white"][0].get<double>() * 3.14159265358979323846 / 180;
  EXPECT_GT(ros["angular_velocity_covariance"][0].as<double>(), 0);
  const double msg_rate =
      nlohmann::json::parse(test::read_file(tmp.path() / "s" / "manifest.json"))["bench"]["rate_hz"];
  EXPECT_NEAR(ros["angular_velocity_covariance"][0].as<double>(), n_x * n_x * msg_rate, 0.02 * n_x * n_x * msg_rate);
  // A file the analysis has no units for is not written.
  r = test::run_calbench(
      fmt::format("noise '{}' --into '{}'", f.csv.string(), (tmp.path() / "SIM0001.imu.yaml").string()));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("--into takes the calibration file itself"), std::string::npos) << r.err;
}
