// The lag between two nodes and what it costs (the paper's Figure 3), on two
// gyroscopes turned by one swinging motion with a known lag between them.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <random>

#include "calib/sync_lag.hpp"
#include "tests/support.hpp"

using namespace calbench;

namespace {

constexpr double kPi = 3.14159265358979323846;

// A swinging limb: two tones (not one, whose correlation would repeat every period), °/s.
double swing(double t) {
  return 200 * std::sin(2 * kPi * 1.0 * t) + 50 * std::sin(2 * kPi * 0.37 * t + 1);
}

struct Pair {
  std::vector<double> a, b;
};
// b sees the motion `lag_s` later than a; each has its own bias and white noise, sampled at `rate`.
Pair swinging_pair(double lag_s, double rate, double seconds, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0, 0.5);
  Pair p;
  const auto n = static_cast<std::size_t>(seconds * rate);
  for (std::size_t k = 0; k < n; ++k) {
    const double t = static_cast<double>(k) / rate;
    p.a.push_back(swing(t) + 0.3 + noise(rng));
    p.b.push_back(swing(t - lag_s) - 0.8 + noise(rng));
  }
  return p;
}

double rms_rate() {
  return std::sqrt(200.0 * 200 / 2 + 50.0 * 50 / 2);
}

}  // namespace

TEST(SyncLag, ATwentyMillisecondLagIsMeasuredWithinAMillisecond) {
  for (const double lag : {0.020, -0.0137, 0.0}) {
    const auto p = swinging_pair(lag, 1000, 40, 5);
    auto e = calib::estimate_lag(p.a, p.b, 1000);
    ASSERT_TRUE(e) << e.error().message;
    EXPECT_NEAR(e->lag_s, lag, 0.001) << lag;
    EXPECT_NEAR(e->lag_s, lag, 0.0002) << lag << ": the sub-sample refinement";
    EXPECT_GT(e->correlation, 0.99);
  }
  // At 100 Hz the lag is 2 samples: still within a millisecond, by the parabola.
  const auto p = swinging_pair(0.020, 100, 60, 6);
  auto e = calib::estimate_lag(p.a, p.b, 100);
  ASSERT_TRUE(e);
  EXPECT_NEAR(e->lag_s, 0.020, 0.001);
}

TEST(SyncLag, TheAngleErrorAgainstAppliedLagIsTheFigure3Curve) {
  const auto p = swinging_pair(0.020, 1000, 40, 7);
  auto c = calib::lag_cost(p.a, p.b, 1000);
  ASSERT_TRUE(c) << c.error().message;
  ASSERT_EQ(c->curve.size(), 4001u);  // −2 s to +2 s every millisecond
  // Its minimum at the true lag, within one sample.
  EXPECT_NEAR(c->minimum_at_s, 0.020, 0.001);
  // The error grows about as the lag times the motion's RMS rate: 1° is afforded by 1/146 s.
  ASSERT_TRUE(c->under_1deg_s);
  EXPECT_NEAR(*c->under_1deg_s, 1 / rms_rate(), 0.15 / rms_rate());
  for (const auto& pt : c->curve)
    if (std::abs(pt.applied_lag_s - 0.020) > 0.01 && std::abs(pt.applied_lag_s - 0.020) < 0.1) {
      EXPECT_NEAR(pt.rms_angle_deg, std::abs(pt.applied_lag_s - 0.020) * rms_rate(),
                  0.1 * std::abs(pt.applied_lag_s - 0.020) * rms_rate())
          << pt.applied_lag_s;
    }
  // b corrected by the measured lag: the minimum at zero, within one sample.
  auto e = calib::estimate_lag(p.a, p.b, 1000);
  ASSERT_TRUE(e);
  std::vector<double> corrected(p.b.size() - 100);
  for (std::size_t k = 0; k < corrected.size(); ++k) {
    const double pos = static_cast<double>(k) + e->lag_s * 1000;
    const auto j = static_cast<std::size_t>(std::floor(pos));
    corrected[k] = p.b[j] + (pos - static_cast<double>(j)) * (p.b[j + 1] - p.b[j]);
  }
  std::vector<double> a(p.a.begin(), p.a.begin() + static_cast<std::ptrdiff_t>(corrected.size()));
  auto c2 = calib::lag_cost(a, corrected, 1000);
  ASSERT_TRUE(c2);
  EXPECT_NEAR(c2->minimum_at_s, 0, 0.001);
}

TEST(SyncLag, TooShortOrStillIsRefusedByName) {
  const auto p = swinging_pair(0.02, 1000, 5, 1);
  auto e = calib::estimate_lag(p.a, p.b, 1000);
  ASSERT_FALSE(e);
  EXPECT_EQ(e.error().message,
            "5000 samples cannot show a lag of up to ±2 s at 1000 Hz: record at least 8.0 s of motion");
  std::vector<double> still(20000, 3.0);
  e = calib::estimate_lag(still, p.a.size() > 0 ? std::vector<double>(20000, 1.0) : still, 1000);
  ASSERT_FALSE(e);
  EXPECT_EQ(e.error().message, "a node's rate does not move: the motion must turn both nodes");
  auto c = calib::lag_cost(p.a, p.b, 1000);
  ASSERT_FALSE(c);
  EXPECT_EQ(c.error().message, "5.0 s of motion cannot show lags of ±2 s: record at least 8.0 s");
}

namespace {
// Two nodes' recordings of the swing on one clock, as a session's captures of one step are: counts of a
// 2.73 counts/(°/s) gyroscope about z.
void write_pair(const std::filesystem::path& dir, double lag_s) {
  const auto p = swinging_pair(lag_s, 500, 30, 9);
  for (const auto& [name, rates] : {std::pair{"a.csv", &p.a}, std::pair{"b.csv", &p.b}}) {
    std::string csv = "segment,t,ax,ay,az,gx,gy,gz,temp_c\n";
    for (std::size_t k = 0; k < rates->size(); ++k)
      csv += fmt::format("swing,{},2048,2048,2458,2048,2048,{},25\n", 100 + static_cast<double>(k) / 500,
                         std::round(2048 + 2.73 * (*rates)[k]));
    test::write_file(dir / name, csv);
  }
}
}  // namespace

TEST(SyncCli, TwoNodesRecordingsOfOneSwingGiveTheirLag) {
  test::TempDir tmp;
  write_pair(tmp.path(), 0.020);
  auto r = test::run_calbench(
      fmt::format("sync '{}' '{}' --json", (tmp.path() / "a.csv").string(), (tmp.path() / "b.csv").string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["axis"], "z");  // the busiest
  EXPECT_NEAR(j["lag_s"].get<double>(), 0.020, 0.001);
  EXPECT_NEAR(j["minimum_at_s"].get<double>(), 0.020, 0.002);  // one sample at 500 Hz
  EXPECT_EQ(j["angle_unit"], "counts*s");
  EXPECT_EQ(j["curve"].size(), 4001u);
  r = test::run_calbench(
      fmt::format("sync '{}' '{}'", (tmp.path() / "a.csv").string(), (tmp.path() / "b.csv").string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("lags"), std::string::npos);
  EXPECT_NE(r.out.find("by +20."), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("give both calibrations for degrees"), std::string::npos) << r.out;
  // Mistakes, named.
  r = test::run_calbench(fmt::format("sync '{}' '{}' --calibration-a x.calib.json", (tmp.path() / "a.csv").string(),
                                     (tmp.path() / "b.csv").string()));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("give both calibrations (--calibration-a and --calibration-b) or neither"), std::string::npos)
      << r.err;
  test::write_file(tmp.path() / "late.csv",
                   "segment,t,ax,ay,az,gx,gy,gz,temp_c\ns,5000,1,1,1,1,1,1,25\ns,5001,1,1,1,1,1,1,25\n");
  r = test::run_calbench(
      fmt::format("sync '{}' '{}'", (tmp.path() / "a.csv").string(), (tmp.path() / "late.csv").string()));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("do not overlap in time (their t): record them on one clock"), std::string::npos) << r.err;
}
