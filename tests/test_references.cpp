#include <gtest/gtest.h>

#include "calib/references.hpp"

using namespace calbench;
using namespace calbench::calib;

namespace {
const char* kIssueExample =
    R"(node: {serial: "N0001", datasheet: {accel: {sensitivity: 409.6, offset: 2048},   # counts per g
                                    gyro:  {sensitivity: 2.73,  offset: 2048}}}  # counts per deg/s
segments:
  x_up:    {static: [1, 0, 0]}
  tilt30:  {static: [0.5, 0, 0.866]}
  any3:    {static: unknown}
  spin200: {rate_dps: [0, 0, 200]}
  rot_x:   {rotation_deg: [-360, 0, 0]}
  v40:     {static: [0.643, 0, 0.766], use: verify}
)";

Error parse_error(const std::string& yaml) {
  auto r = parse_references(yaml, "refs.yaml");
  EXPECT_FALSE(r);
  return r ? Error{} : r.error();
}
}  // namespace

TEST(References, ParsesTheDocumentedExample) {
  auto r = parse_references(kIssueExample, "refs.yaml");
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_EQ(r->node.serial, "N0001");
  ASSERT_TRUE(r->node.accel_datasheet);
  EXPECT_DOUBLE_EQ(r->node.accel_datasheet->sensitivity[1], 409.6);
  EXPECT_DOUBLE_EQ(r->node.gyro_datasheet->offset[2], 2048);
  ASSERT_EQ(r->segments.size(), 6u);
  EXPECT_EQ(r->segments[0].kind, ReferenceKind::static_known);
  EXPECT_EQ(r->segments[2].kind, ReferenceKind::static_unknown);
  EXPECT_EQ(r->segments[3].kind, ReferenceKind::rate);
  EXPECT_DOUBLE_EQ(r->segments[3].value[2], 200);
  EXPECT_EQ(r->segments[4].kind, ReferenceKind::rotation);
  EXPECT_DOUBLE_EQ(r->segments[4].value[0], -360);
  EXPECT_EQ(r->segments[5].use, SegmentUse::verify);
  EXPECT_NEAR(r->segments[1].value.norm(), 1.0, 1e-12);  // normalised direction
  EXPECT_EQ(r->segments[4].line, 8u);
}

TEST(References, PerAxisDatasheet) {
  auto r = parse_references(
      "node: {serial: a, datasheet: {gyro: {sensitivity: [1, -2, 3], offset: 0}}}\n"
      "segments: {s: {static: unknown}}\n",
      "refs.yaml");
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_DOUBLE_EQ(r->node.gyro_datasheet->sensitivity[1], -2);
}

TEST(References, UnknownFieldIsNamedWithItsLine) {
  auto e = parse_error("node: {serial: a}\nsegments:\n  s1: {static: [0, 0, 1]}\n  s2: {statik: [0, 0, 1]}\n");
  EXPECT_EQ(e.message,
            "refs.yaml:4: unknown field 'statik' in segment 's2' (allowed: axis, between, rate_dps, rotation_deg, "
            "static, use)");
}

TEST(References, StaticMustBeOneG) {
  auto e = parse_error("node: {serial: a}\nsegments:\n  s1: {static: [0, 0, 2]}\n");
  EXPECT_EQ(e.message,
            "refs.yaml:3: segment 's1'.static [0, 0, 2] has magnitude 2.000 g; a static accelerometer reads 1 g");
}

TEST(References, MissingSerial) {
  auto e = parse_error("node: {model: x}\nsegments: {}\n");
  EXPECT_EQ(e.message, "refs.yaml:1: node has no 'serial'");
}

TEST(References, ExactlyOneKind) {
  auto e = parse_error("node: {serial: a}\nsegments:\n  s: {use: verify}\n");
  EXPECT_EQ(e.message, "refs.yaml:3: segment 's' needs exactly one of 'static', 'rate_dps', 'rotation_deg', 'between'");
}

TEST(References, BadUseAndAxis) {
  EXPECT_EQ(parse_error("node: {serial: a}\nsegments:\n  s: {static: unknown, use: later}\n").message,
            "refs.yaml:3: segment 's'.use must be 'fit' or 'verify', not 'later'");
  EXPECT_EQ(parse_error("node: {serial: a}\nsegments:\n  s: {static: [1,0,0], axis: w}\n").message,
            "refs.yaml:3: segment 's'.axis must be x, y or z, not 'w'");
}

TEST(References, ZeroSensitivityIsRefused) {
  EXPECT_EQ(parse_error("node: {serial: a, datasheet: {accel: {sensitivity: 0, offset: 0}}}\n").message,
            "refs.yaml:1: node.datasheet.accel.sensitivity must not be 0");
}

TEST(References, InvalidYamlNamesTheLine) {
  auto e = parse_error("node: {serial: a}\nsegments:\n  s: {static: [1, 0, 0\n");
  EXPECT_EQ(e.message.rfind("refs.yaml:", 0), 0u) << e.message;
  EXPECT_NE(e.message.find("not valid YAML"), std::string::npos) << e.message;
}

TEST(References, TransitionsNameTheirRests) {
  auto r = parse_references(
      "node: {serial: a}\nsegments:\n  a: {static: unknown}\n  m: {between: [a, b]}\n"
      "  b: {static: [0, 0, 1]}\n",
      "refs.yaml");
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_EQ(r->segments[1].kind, ReferenceKind::transition);
  EXPECT_EQ(r->segments[1].from, "a");
  EXPECT_EQ(r->segments[1].to, "b");
  EXPECT_EQ(parse_error("node: {serial: a}\nsegments:\n  a: {static: unknown}\n  m: {between: [a, c]}\n").message,
            "refs.yaml:4: segment 'm'.between names 'c', which is not a static segment of this file");
}

TEST(References, AdcBits) {
  auto r = parse_references("node: {serial: a, adc: {bits: 12}}\n", "refs.yaml");
  ASSERT_TRUE(r);
  EXPECT_DOUBLE_EQ(r->node.adc->max, 4095);
  auto s = parse_references("node: {serial: a, adc: {bits: 16, signed: true}}\n", "refs.yaml");
  ASSERT_TRUE(s);
  EXPECT_DOUBLE_EQ(s->node.adc->min, -32768);
  EXPECT_DOUBLE_EQ(s->node.adc->max, 32767);
}

TEST(References, YamlRoundTrip) {
  auto r = parse_references(kIssueExample, "refs.yaml");
  ASSERT_TRUE(r);
  auto again = parse_references(to_yaml(*r), "again.yaml");
  ASSERT_TRUE(again) << again.error().message << "\n" << to_yaml(*r);
  ASSERT_EQ(again->segments.size(), r->segments.size());
  for (std::size_t i = 0; i < r->segments.size(); ++i) {
    EXPECT_EQ(again->segments[i].name, r->segments[i].name);
    EXPECT_EQ(again->segments[i].kind, r->segments[i].kind);
    EXPECT_EQ(again->segments[i].use, r->segments[i].use);
    EXPECT_NEAR((again->segments[i].value - r->segments[i].value).norm(), 0, 1e-9);
  }
}
