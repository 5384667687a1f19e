#include <gtest/gtest.h>

#include <bit>
#include <charconv>
#include <cmath>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "calib/recording.hpp"

using namespace calbench;
using namespace calbench::calib;

namespace {
Expected<Recording> parse(const std::string& text, const RecordingFormat& f = {}) {
  return parse_recording_csv(text, "rec.csv", f);
}
}  // namespace

TEST(Recording, ParsesTheImportFormat) {
  auto r = parse(
      "segment,t,ax,ay,az,gx,gy,gz,temp_c,extra\n"
      "x_up,0.00,2458,2048,2048,2048,2049,2047,24.5,foo\n"
      "x_up,0.01,2459,2047,2049,2048,2048,2048,24.5,bar\n");
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_TRUE(r->has_gyro);
  EXPECT_TRUE(r->has_temp);
  ASSERT_EQ(r->rows.size(), 2u);
  EXPECT_EQ(r->segment_name(r->rows[1]), "x_up");
  EXPECT_DOUBLE_EQ(r->rows[1].t, 0.01);
  EXPECT_DOUBLE_EQ(r->rows[1].acc[0], 2459);
  EXPECT_DOUBLE_EQ(r->rows[0].gyr[1], 2049);
  EXPECT_DOUBLE_EQ(r->rows[0].temp_c, 24.5);
  EXPECT_EQ(r->rows[0].line, 2u);
}

TEST(Recording, GyroColumnsMayBeAbsent) {
  auto r = parse("segment,t,ax,ay,az\na,0,1,2,3\n");
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_FALSE(r->has_gyro);
}

TEST(Recording, OtherToolsColumnNamesAndSampleIndex) {
  const std::string text = "part,samples,acc_x,acc_y,acc_z,gyr_x,gyr_y,gyr_z\nx_p,0,1,2,3,4,5,6\nx_p,2,1,2,3,4,5,6\n";
  auto no_rate = parse(text);
  ASSERT_FALSE(no_rate);
  EXPECT_EQ(
      no_rate.error().message,
      "rec.csv:1: header has no column 't' but a sample index 'samples'; give --sample-rate HZ to turn it into time");
  RecordingFormat f;
  f.sample_rate_hz = 200;
  auto r = parse(text, f);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_DOUBLE_EQ(r->rows[1].t, 0.01);
  EXPECT_EQ(r->segment_name(r->rows[0]), "x_p");
  EXPECT_DOUBLE_EQ(r->rows[0].gyr[2], 6);
}

TEST(Recording, ExplicitColumnMapping) {
  RecordingFormat f;
  f.columns = {{"ax", "AccX"}, {"ay", "AccY"}, {"az", "AccZ"}};
  auto r = parse("segment,t,AccX,AccY,AccZ\na,0,1,2,3\n", f);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_DOUBLE_EQ(r->rows[0].acc[2], 3);
  f.columns["ax"] = "Nope";
  auto bad = parse("segment,t,AccX,AccY,AccZ\na,0,1,2,3\n", f);
  ASSERT_FALSE(bad);
  EXPECT_EQ(
      bad.error().message,
      "rec.csv: column mapping ax=Nope names a column the header does not have (header: segment,t,AccX,AccY,AccZ)");
}

TEST(Recording, MissingColumnIsNamed) {
  auto r = parse("segment,t,ax,ay\na,0,1,2\n");
  ASSERT_FALSE(r);
  EXPECT_EQ(
      r.error().message,
      "rec.csv:1: header has no column 'az' (header: segment,t,ax,ay); name the file's column with --column az=NAME");
}

TEST(Recording, MalformedLineNamesFileLineAndColumn) {
  auto r = parse("segment,t,ax,ay,az\na,0,1,2,3\na,0.1,1,abc,3\n");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().message, "rec.csv:3: column 'ay' value 'abc' is not a number");
  auto short_line = parse("segment,t,ax,ay,az\na,0,1,2\n");
  ASSERT_FALSE(short_line);
  EXPECT_EQ(short_line.error().message, "rec.csv:2: line has 4 fields, the header has 5");
}

TEST(Recording, NaNIsRefused) {
  auto r = parse("segment,t,ax,ay,az\na,0,1,2,3\na,0.1,NaN,2,3\n");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().message, "rec.csv:3: column 'ax' is NaN (not a finite number)");
}

TEST(Recording, TimeMustNotGoBackwardsWithinASegment) {
  auto r = parse("segment,t,ax,ay,az\na,1,1,2,3\na,0.5,1,2,3\n");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().message, "rec.csv:3: time goes backwards within segment 'a' (0.5 s after 1 s on line 2)");
  // Files grouped by segment restart the clock between segments: allowed.
  EXPECT_TRUE(parse("segment,t,ax,ay,az\nb,5,1,2,3\na,0,1,2,3\n"));
}

TEST(Recording, EmptyFile) {
  auto r = parse("");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().message, "rec.csv: the file is empty (expected a header line 'segment,t,ax,ay,az,gx,gy,gz')");
  auto header_only = parse("segment,t,ax,ay,az\n");
  ASSERT_FALSE(header_only);
  EXPECT_EQ(header_only.error().message, "rec.csv: the file has a header but no samples");
}

TEST(Recording, PartialGyroColumnsAreAnError) {
  auto r = parse("segment,t,ax,ay,az,gx\na,0,1,2,3,4\n");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().message, "rec.csv:1: header has only some gyroscope columns; give all of gx, gy, gz or none");
}

TEST(Recording, XyzPair) {
  auto r = parse_xyz_columns("  0.01 100 200 300\n  0.02 101 201 301\n", "acc.mat", "  0.01 1 2 3\n  0.02 4 5 6\n",
                             "gyro.mat");
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_TRUE(r->has_gyro);
  EXPECT_DOUBLE_EQ(r->rows[1].acc[2], 301);
  EXPECT_DOUBLE_EQ(r->rows[1].gyr[0], 4);
  auto bad = parse_xyz_columns("0.01 1 2 3\n0.02 1 2 3\n", "acc.mat", "0.01 1 2 3\n", "gyro.mat");
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().message, "acc.mat has 2 samples but gyro.mat has 1; the two files must be sampled together");
  auto bad2 = parse_xyz_columns("0.01 1 2\n", "acc.mat", std::nullopt, "");
  ASSERT_FALSE(bad2);
  EXPECT_EQ(bad2.error().message, "acc.mat:1: expected 4 columns 't x y z', found 3");
}

TEST(Recording, WriteThenReadRoundTrips) {
  auto r = parse("segment,t,ax,ay,az,gx,gy,gz\na,0.125,1.5,2,3,4,5,6\n,0.25,7,8,9,10,11,12\n");
  ASSERT_TRUE(r);
  std::ostringstream out;
  write_recording_csv(out, *r);
  auto again = parse(out.str());
  ASSERT_TRUE(again) << again.error().message;
  ASSERT_EQ(again->rows.size(), 2u);
  EXPECT_EQ(again->segment_name(again->rows[1]), "");
  EXPECT_DOUBLE_EQ(again->rows[0].acc[0], 1.5);
  EXPECT_DOUBLE_EQ(again->rows[1].gyr[2], 12);
}

// A row names its segment by an index into its recording's names; joining
// recordings renames them, so rows keep their segments.
TEST(Recording, SegmentsAreNamedByTheirRecording) {
  auto a = parse("segment,t,ax,ay,az\nx_up,0,1,2,3\n,0.5,1,2,3\nx_down,1,1,2,3\nx_up,2,1,2,3\n");
  auto b = parse("segment,t,ax,ay,az\nspin,0,4,5,6\nx_down,1,4,5,6\n");
  ASSERT_TRUE(a && b);
  EXPECT_EQ(a->rows[0].segment, a->rows[3].segment);
  EXPECT_EQ(a->rows[1].segment, 0u);
  EXPECT_EQ(a->segment_names(), (std::vector<std::string>{"x_up", "x_down"}));
  a->append(*b);
  ASSERT_EQ(a->rows.size(), 6u);
  EXPECT_EQ(a->segment_name(a->rows[4]), "spin");
  EXPECT_EQ(a->segment_name(a->rows[5]), "x_down");
  EXPECT_EQ(a->rows[5].segment, a->rows[2].segment);
  EXPECT_EQ(a->segment_names(), (std::vector<std::string>{"x_up", "x_down", "spin"}));
}

// Numbers of an xyz file are parsed by a fast path (at most 15 significant
// digits, a power of ten within ±22) and otherwise by std::from_chars: every
// number gives the double std::from_chars gives, bit for bit, in every spelling.
TEST(Recording, XyzNumbersAreWhatFromCharsReads) {
  std::mt19937_64 rng(25);
  std::vector<std::string> tokens = {"0",
                                     "-0",
                                     "0.0",
                                     "1",
                                     "-1",
                                     "+2.5",
                                     ".5",
                                     "5.",
                                     "1e22",
                                     "1e23",
                                     "9007199254740993",
                                     "123456789012345",
                                     "1234567890123456",
                                     "0.000000000000000000001",
                                     "1e-22",
                                     "1e-23",
                                     "3.3108000e+04",
                                     "2.9840000e-02",
                                     "-3.3108000E+04",
                                     "00012.500",
                                     "1e+0",
                                     "7e-0300"};
  std::uniform_int_distribution<int> digits(1, 17), exponent(-30, 30), sign(0, 1);
  for (int i = 0; i < 20000; ++i) {
    std::string m;
    const int n = digits(rng);
    for (int d = 0; d < n; ++d) m += static_cast<char>('0' + rng() % 10);
    const auto point = rng() % (m.size() + 1);
    if (point < m.size()) m.insert(point, ".");
    std::string t = (sign(rng) ? "-" : "") + m;
    if (rng() % 2) t += (rng() % 2 ? "e" : "E") + std::to_string(exponent(rng));
    tokens.push_back(t);
  }
  std::string text;
  for (std::size_t i = 0; i < tokens.size(); ++i) text += "0.01 " + tokens[i] + " 1 2\n";
  auto r = parse_xyz_columns(text, "acc.mat", std::nullopt, "");
  ASSERT_TRUE(r) << r.error().message;
  ASSERT_EQ(r->rows.size(), tokens.size());
  for (std::size_t i = 0; i < tokens.size(); ++i) {
    const std::string& t = tokens[i];
    const char* b = t.data() + (t[0] == '+');
    double want = 0;
    std::from_chars(b, t.data() + t.size(), want);
    EXPECT_EQ(std::bit_cast<std::uint64_t>(r->rows[i].acc[0]), std::bit_cast<std::uint64_t>(want)) << t;
  }
}
