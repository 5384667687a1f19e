#include <gtest/gtest.h>

#include <sstream>

#include "calib/observations.hpp"
#include "tests/support.hpp"

using namespace calbench;
using namespace calbench::calib;

namespace {
struct Input {
  Recording rec;
  References refs;
};

Input make(const std::string& csv, const std::string& yaml) {
  auto rec = parse_recording_csv(csv, "rec.csv");
  EXPECT_TRUE(rec) << rec.error().message;
  auto refs = parse_references(yaml, "refs.yaml");
  EXPECT_TRUE(refs) << refs.error().message;
  return {*rec, *refs};
}
}  // namespace

TEST(Observations, MeansIntegralsAndDurations) {
  auto in = make("segment,t,ax,ay,az,gx,gy,gz\nr,0,0,0,1,10,0,0\nr,1,0,0,1,30,0,0\nr,2,0,0,1,10,0,0\n",
                 "node: {serial: a}\nsegments: {r: {rotation_deg: [40, 0, 0]}}\n");
  auto obs = observe(in.rec, in.refs);
  ASSERT_TRUE(obs) << obs.error().message;
  const auto& s = obs->segments[0];
  EXPECT_DOUBLE_EQ(s.gyr_mean[0], 50.0 / 3);
  EXPECT_DOUBLE_EQ(s.gyr_integral[0], 40);  // trapezoid: (10+30)/2 + (30+10)/2
  EXPECT_DOUBLE_EQ(s.duration, 2);
  EXPECT_DOUBLE_EQ(s.mean_rate()[0], 20);
  EXPECT_DOUBLE_EQ(s.gyr_time_mean()[0], 20);
}

TEST(Observations, ReferencedSegmentWithoutSamples) {
  auto in = make("segment,t,ax,ay,az\na,0,1,2,3\na,1,1,2,3\n",
                 "node: {serial: a}\nsegments:\n  a: {static: unknown}\n  x_up: {static: [1, 0, 0]}\n");
  auto obs = observe(in.rec, in.refs);
  ASSERT_FALSE(obs);
  EXPECT_EQ(obs.error().message, "refs.yaml:4: segment 'x_up' has no samples in rec.csv");
}

TEST(Observations, UnreferencedSegmentsAreNoted) {
  auto in = make("segment,t,ax,ay,az\na,0,1,2,3\na,1,1,2,3\nb,2,1,2,3\n",
                 "node: {serial: a}\nsegments: {a: {static: unknown}}\n");
  auto obs = observe(in.rec, in.refs);
  ASSERT_TRUE(obs);
  ASSERT_EQ(obs->notes.size(), 1u);
  EXPECT_EQ(obs->notes[0], "segments in rec.csv without a reference in refs.yaml are ignored: b");
}

TEST(Observations, SaturatedCountsAgainstTheAdcRange) {
  auto in = make("segment,t,ax,ay,az\nx_up,0,4095,2048,2048\nx_up,1,4095,2049,2047\n",
                 "node: {serial: a, adc: {bits: 12}}\nsegments: {x_up: {static: [1, 0, 0]}}\n");
  auto obs = observe(in.rec, in.refs);
  ASSERT_FALSE(obs);
  EXPECT_EQ(
      obs.error().message,
      "rec.csv: segment 'x_up' (lines 2-3): accelerometer x is saturated (2 of 2 samples at 4095 counts, the ADC's "
      "maximum in refs.yaml: node.adc); calibrate within the sensor's range");
}

TEST(Observations, CountsTheAdcCannotGiveNameTheRangeAndTheFiles) {
  auto in = make("segment,t,ax,ay,az\nx_up,0,1e9,2048,2048\nx_up,1,4000,2049,2047\n",
                 "node: {serial: a, adc: {bits: 12}}\nsegments: {x_up: {static: [1, 0, 0]}}\n");
  auto obs = observe(in.rec, in.refs);
  ASSERT_FALSE(obs);
  EXPECT_EQ(obs.error().message,
            "rec.csv: segment 'x_up' (lines 2-3): accelerometer x has 1 of 2 samples outside the ADC's range 0 to 4095 "
            "counts (refs.yaml: node.adc), e.g. 1000000000 counts; the recording is not from this node, or node.adc is "
            "wrong");
}

TEST(Observations, ClippedChannelWithoutAnAdcRange) {
  std::string csv = "segment,t,ax,ay,az\n";
  for (int i = 0; i < 60; ++i)
    csv += "x_up," + std::to_string(i) + "," + std::to_string(i % 10 ? 3000 : 2990) + "," +
           std::to_string(2040 + i % 5) + "," + std::to_string(2050 - i % 7) + "\n";
  auto in = make(csv, "node: {serial: a}\nsegments: {x_up: {static: [1, 0, 0]}}\n");
  auto obs = observe(in.rec, in.refs);
  ASSERT_FALSE(obs);
  EXPECT_EQ(obs.error().message,
            "segment 'x_up' (lines 2-61): accelerometer x looks saturated (54 of 60 samples sit at 3000 counts while "
            "the other axes vary); calibrate within the sensor's range, or give node.adc to check exactly");
}

TEST(Observations, SplitRotationIsRefused) {
  auto in = make("segment,t,ax,ay,az,gx,gy,gz\nr,0,0,0,1,1,0,0\ns,1,0,0,1,0,0,0\nr,2,0,0,1,1,0,0\ns,3,0,0,1,0,0,0\n",
                 "node: {serial: a}\nsegments: {r: {rotation_deg: [90, 0, 0]}, s: {static: unknown}}\n");
  auto obs = observe(in.rec, in.refs);
  ASSERT_FALSE(obs);
  EXPECT_EQ(obs.error().message,
            "segment 'r' (lines 2-4): the rotation is split by other segments; it must be one unbroken stretch of "
            "samples to be integrated");
}

TEST(Observations, GyroReferenceNeedsGyroColumns) {
  auto in =
      make("segment,t,ax,ay,az\nr,0,0,0,1\nr,1,0,0,1\n", "node: {serial: a}\nsegments: {r: {rate_dps: [0, 0, 200]}}\n");
  auto obs = observe(in.rec, in.refs);
  ASSERT_FALSE(obs);
  EXPECT_EQ(obs.error().message,
            "refs.yaml:2: segment 'r' is a gyroscope reference but rec.csv has no gyroscope columns");
}
