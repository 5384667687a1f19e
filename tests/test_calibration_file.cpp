#include <gtest/gtest.h>

#include "calib/calibration_file.hpp"
#include "core/sha256.hpp"
#include "tests/support.hpp"

using namespace calbench;
using namespace calbench::calib;

namespace {
struct Made {
  NodeFit fit;
  Observations obs;
};
Made make() {
  const auto node = devices::sim::paper_node(3, "N&'0001 ü");
  auto obs = test::synth_obs(node, devices::sim::paper_protocol());
  return {fit_node(obs, node.info(), all_methods()), obs};
}
}  // namespace

TEST(CalibrationFile, RoundTripsEveryMethod) {
  const auto m = make();
  for (const auto& o : m.fit.methods) {
    if (!o.fitted_any()) continue;
    const auto file = make_calibration(m.fit, o, "2026-12-12T08:00:00Z", {{"recording", "rec.csv"}});
    const std::string text = to_text(file);
    auto back = parse_calibration(text, "f.json");
    ASSERT_TRUE(back) << back.error().message;
    EXPECT_EQ(back->serial, "N&'0001 ü");
    EXPECT_EQ(back->method, o.method.name());
    ASSERT_EQ(bool(back->accel), bool(o.accel.fit));
    const Eigen::Vector3d raw(2400, 1900, 2100);
    if (o.accel.fit) {
      EXPECT_EQ(calibrate(back->accel->model, raw), calibrate(o.accel.fit->model, raw)) << o.method.name();
      EXPECT_EQ(back->accel->method, o.method.name());
    }
    if (o.gyro.fit) {
      EXPECT_EQ(calibrate(back->gyro->model, raw), calibrate(o.gyro.fit->model, raw)) << o.method.name();
    }
    // Writing what was read gives the same bytes but for nothing.
    EXPECT_EQ(to_text(*back), text);
  }
}

TEST(CalibrationFile, ANoiseSectionNeedsSchema3AndRoundTrips) {
  const auto m = make();
  auto file = make_calibration(m.fit, m.fit.methods.back(), "2026-12-12T08:00:00Z", {});
  NoiseRecord n;
  n.recording = "still.csv";
  n.seconds = 600, n.rate_hz = 200;
  n.gyro = SensorNoise{"deg/s", Eigen::Vector3d(0.01, 0.02, 0.03), Eigen::Vector3d(1e-3, 2e-3, 3e-3),
                       Eigen::Vector3d(1e-4, 2e-4, 3e-4)};
  file.noise = n;
  // Written with the schema the file says it has: 2 cannot hold it.
  auto refused = parse_calibration(to_text(file), "n.json");
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().message,
            "n.json: field 'noise' needs schema calbench.calibration/3; this file says calbench.calibration/2");
  file.schema_version = kNoiseCalibrationSchema;
  const std::string text = to_text(file);
  auto back = parse_calibration(text, "n.json");
  ASSERT_TRUE(back) << back.error().message;
  ASSERT_TRUE(back->noise && back->noise->gyro && !back->noise->accel);
  EXPECT_EQ(back->noise->gyro->random_walk[2], 3e-4);
  EXPECT_EQ(to_text(*back), text);
}

TEST(CalibrationFile, NamesShowNodeAndMethod) {
  EXPECT_EQ(calibration_file_name("N0001", *parse_method("piecewise:5")), "N0001.piecewise5.calib.json");
  // Serials are checked where they enter (core::check_file_name): the name is the serial.
  EXPECT_EQ(calibration_file_name("N-1 ü", *parse_method("full")), "N-1 ü.full.calib.json");
}

TEST(CalibrationFile, CarriesWhatTheSchemaPromises) {
  const auto m = make();
  const auto file = make_calibration(m.fit, m.fit.methods.back(), "2026-12-12T08:00:00Z", {});
  const auto j = nlohmann::json::parse(to_text(file));
  EXPECT_EQ(j["schema"], "calbench.calibration/2");
  EXPECT_EQ(j["node"]["serial"], "N&'0001 ü");
  EXPECT_EQ(j["method"], "full");
  EXPECT_EQ(j["accel"]["model"]["kind"], "matrix");
  EXPECT_TRUE(j["accel"]["uncertainty"].contains("bias[0]"));
  EXPECT_TRUE(j["accel"]["residuals"].contains("rms"));
  EXPECT_TRUE(j["accel"]["verification"]["held_out"].get<bool>());
  EXPECT_FALSE(j["accel"]["references"].empty());
  EXPECT_TRUE(j["software"].contains("version"));
  EXPECT_EQ(j["created"], "2026-12-12T08:00:00Z");
  EXPECT_EQ(j["checksum"].get<std::string>().rfind("sha256:", 0), 0u);
}

TEST(CalibrationFile, TamperingIsCaught) {
  const auto m = make();
  std::string text = to_text(make_calibration(m.fit, m.fit.methods[1], "2026-12-12T08:00:00Z", {}));
  auto j = nlohmann::json::parse(text);
  j["accel"]["model"]["offset"][0] = 2000.0;
  auto r = parse_calibration(j.dump(2), "N1.linear.calib.json");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, ErrorKind::integrity);
  EXPECT_EQ(r.error().message.rfind("N1.linear.calib.json: checksum mismatch: the content was changed after calbench "
                                    "wrote it (stored sha256:",
                                    0),
            0u)
      << r.error().message;
}

TEST(CalibrationFile, ReformattingKeepsTheChecksumValid) {
  const auto m = make();
  const auto text = to_text(make_calibration(m.fit, m.fit.methods[1], "2026-12-12T08:00:00Z", {}));
  EXPECT_TRUE(parse_calibration(nlohmann::json::parse(text).dump(), "compact.json"));
}

TEST(CalibrationFile, LoadErrorsSayWhatIsWrong) {
  const auto cut = parse_calibration("{\"schema\": \"calbench.calibration/1\", \"node\": ", "cut.json");
  ASSERT_FALSE(cut);
  EXPECT_EQ(cut.error().message.rfind("cut.json:1: not valid JSON (byte ", 0), 0u) << cut.error().message;
  EXPECT_NE(cut.error().message.find("): the file is damaged or cut short"), std::string::npos);
  EXPECT_EQ(parse_calibration("{\"a\": 1}", "x.json").error().message,
            "x.json: no 'schema' field; this is not a calbench calibration file");
  EXPECT_EQ(parse_calibration("{\"schema\": \"calbench.calibration/9\"}", "x.json").error().message,
            "x.json: schema is \"calbench.calibration/9\"; this calbench reads calbench.calibration/1 to "
            "calbench.calibration/3");
  EXPECT_EQ(parse_calibration("{\"schema\": \"calbench.calibration/1\"}", "x.json").error().message,
            "x.json: no 'checksum' field");
  // A well-formed checksum over content that lacks a field: the field is named.
  nlohmann::json j = {{"schema", "calbench.calibration/1"}, {"node", {{"serial", "a"}, {"model", ""}}}};
  j["checksum"] = "sha256:" + core::sha256_hex(j.dump());
  EXPECT_EQ(parse_calibration(j.dump(), "x.json").error().message, "x.json: missing field 'node.firmware'");
}

namespace {
// Re-signs edited content as calbench would, so the check after the checksum is reached.
std::string resigned(nlohmann::json j) {
  j.erase("checksum");
  j["checksum"] = "sha256:" + core::sha256_hex(j.dump());
  return j.dump(2);
}
}  // namespace

TEST(CalibrationFile, DetailsAreTypedFieldsOfTheFit) {
  const auto m = make();
  const auto& o = m.fit.methods.back();  // full
  auto back = parse_calibration(to_text(make_calibration(m.fit, o, "2026-12-12T08:00:00Z", {})), "f.json");
  ASSERT_TRUE(back) << back.error().message;
  ASSERT_TRUE(back->accel && back->accel->details);
  const auto& d = *back->accel->details;
  EXPECT_EQ(d.unit, "g");
  EXPECT_EQ(d.references, o.accel.fit->references);
  EXPECT_EQ(d.solver.solver, o.accel.fit->solver.solver);
  EXPECT_EQ(d.solver.iterations, o.accel.fit->solver.iterations);
  EXPECT_EQ(d.residuals.count, o.accel.fit->residuals.count);
  EXPECT_EQ(d.residuals.rms, o.accel.fit->residuals.rms);
  EXPECT_EQ(d.uncertainty, o.accel.fit->uncertainty);
  EXPECT_EQ(d.verification.tilt_count, o.accel.scores.tilt_count);
  EXPECT_EQ(d.verification.tilt_rmse_deg, o.accel.scores.tilt_rmse_deg);
  ASSERT_EQ(d.verification.accel.size(), o.accel.scores.accel.size());
  EXPECT_EQ(d.verification.accel.front().tilt_error_deg, o.accel.scores.accel.front().tilt_error_deg);
  ASSERT_TRUE(back->gyro && back->gyro->details);
  EXPECT_EQ(back->gyro->details->unit, "deg/s");
  ASSERT_EQ(back->gyro->details->verification.gyro.size(), o.gyro.scores.gyro.size());
  EXPECT_EQ(back->gyro->details->verification.rate_rmse_dps, o.gyro.scores.rate_rmse_dps);
}

TEST(CalibrationFile, ContentBeyondTheSchemaIsRefusedByName) {
  const auto m = make();
  const auto j = nlohmann::json::parse(to_text(make_calibration(m.fit, m.fit.methods[1], "2026-12-12T08:00:00Z", {})));
  // A field this calbench does not know: an export of it could not keep the checksum.
  auto extra = j;
  extra["accel"]["solver"]["trust_region"] = "dogleg";
  EXPECT_EQ(parse_calibration(resigned(extra), "x.json").error().message,
            "x.json: the content has fields this calbench does not read, or fields of another type (schema "
            "calbench.calibration/2 written by another calbench?)");
  // A detail of the wrong type is named.
  auto wrong = j;
  wrong["accel"]["residuals"]["count"] = "many";
  EXPECT_EQ(parse_calibration(resigned(wrong), "x.json").error().message,
            "x.json: field 'accel.residuals.count' must be a whole number from 0 to 18446744073709551615");
  auto missing = j;
  missing["gyro"].erase("verification");
  EXPECT_EQ(parse_calibration(resigned(missing), "x.json").error().message,
            "x.json: missing field 'gyro.verification'");
}
