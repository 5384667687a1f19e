// Thermal models on synthetic recordings of nodes with known temperature
// coefficients (node_truth.hpp): what is fitted against the truth, the orders
// BIC picks, the refusals, and the calibration file that keeps the correction.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>

#include "calib/calibration_file.hpp"
#include "calib/methods.hpp"
#include "calib/metrics.hpp"
#include "calib/node_fit.hpp"
#include "calib/thermal_model.hpp"
#include "devices/sim/synthetic_recording.hpp"
#include "tests/support.hpp"

using namespace calbench;
using namespace calbench::calib;
using devices::sim::NodeTruth;
using devices::sim::SegmentPlan;

namespace {

// The paper's protocol fitted at each of `temps`, its held-out segments at `held_c`.
std::vector<SegmentPlan> plan_at(const std::vector<double>& temps, double held_c) {
  std::vector<SegmentPlan> fit, held;
  for (const auto& s : devices::sim::paper_protocol(1.0)) {
    if (s.kind == ReferenceKind::rotation) continue;  // the thermal fit uses spins and rests
    (s.use == SegmentUse::fit ? fit : held).push_back(s);
  }
  auto plan = devices::sim::at_temperatures(fit, temps);
  for (auto& s : devices::sim::at_temperatures(held, {held_c})) plan.push_back(s);
  return plan;
}

NodeTruth thermal_node(std::uint64_t seed) {
  NodeTruth t = devices::sim::paper_node(seed);
  devices::sim::draw_thermal(t, seed, false);
  return t;
}

Observations observed(const NodeTruth& t, const std::vector<SegmentPlan>& plan) {
  devices::sim::SynthesisOptions o;
  o.seed = 11;
  const auto s = devices::sim::synthesize(t, plan, o);
  auto obs = observe(s.recording, s.references);
  EXPECT_TRUE(obs) << obs.error().message;
  return *obs;
}

Expected<FitResult> fit(const std::string& method, Sensor sensor, const Observations& obs, const NodeTruth& t) {
  return fit_method(*parse_method(method), sensor, obs, t.info());
}

}  // namespace

TEST(Thermal, FullRecoversBiasAndScaleAgainstTemperature) {
  const NodeTruth t = thermal_node(7);
  const auto obs = observed(t, plan_at({10, 25, 35, 45}, 17.5));
  ASSERT_TRUE(spans_temperatures(obs));
  for (const auto sensor : {Sensor::accel, Sensor::gyro}) {
    SCOPED_TRACE(to_string(sensor));
    const auto r = fit("thermal-full", sensor, obs, t);
    ASSERT_TRUE(r) << r.error().message;
    ASSERT_TRUE(r->thermal);
    const auto& c = *r->thermal;
    std::cout << "[thermal] " << to_string(sensor) << ": " << r->notes.back() << "\n";
    EXPECT_NEAR(c.reference_c, 25, 1e-9);
    EXPECT_NEAR(c.min_c, 10, 1e-9);
    EXPECT_NEAR(c.max_c, 45, 1e-9);
    const auto& truth = sensor == Sensor::accel ? t.accel : t.gyro;
    // Over the fitted range, the bias and scale the correction takes out are the truth's, to what four
    // temperatures tell: the accelerometer's scale curvature (≤ 8e-4 at the ends) is below what BIC
    // can tell from its noise on some axes, and is left as a straight line.
    for (double temp = 10; temp <= 45; temp += 2.5) {
      const Eigen::Vector3d bias = truth.thermal.bias_shift(temp, 0), scale = truth.thermal.scale_shift(temp);
      for (int a = 0; a < 3; ++a) {
        const auto& ax = c.axes[static_cast<std::size_t>(a)];
        EXPECT_NEAR(ax.bias.at(temp - 25), bias[a], sensor == Sensor::accel ? 0.12 : 0.08)
            << "axis " << a << " at " << temp << " °C";
        EXPECT_NEAR(ax.scale.at(temp - 25), scale[a], sensor == Sensor::accel ? 6e-4 : 2.5e-4)
            << "axis " << a << " at " << temp << " °C";
      }
    }
    EXPECT_EQ(r->notes.back().rfind("temperature compensated from 10.0 to 45.0 °C about 25.0 °C: bias ", 0), 0u)
        << r->notes.back();
  }
  // At 17.5 °C, held out: thermal-full reads as a calibration does, `full` at 25 °C does not.
  const auto node = fit_node(obs, t.info(), methods_for(obs));
  const auto scores_of = [&](const std::string& name) {
    for (const auto& m : node.methods)
      if (m.method.name() == name) return std::pair{m.accel.scores, m.gyro.scores};
    ADD_FAILURE() << name << " not fitted";
    return std::pair<Scores, Scores>{};
  };
  const auto [thermal_accel, thermal_gyro] = scores_of("thermal-full");
  const auto [full_accel, full_gyro] = scores_of("full");
  EXPECT_TRUE(thermal_accel.held_out);
  EXPECT_LT(thermal_accel.tilt_rmse_deg, 0.03);
  EXPECT_GT(full_accel.tilt_rmse_deg, 5 * thermal_accel.tilt_rmse_deg);
  EXPECT_LT(thermal_gyro.rate_rms_pct, 0.06);
  EXPECT_GT(full_gyro.rate_rms_pct, 3 * thermal_gyro.rate_rms_pct);
  ASSERT_FALSE(node.notes.empty());
  EXPECT_EQ(node.notes[0],
            "the recording spans 10.0..45.0 °C: methods without a thermal model are fitted at 25.0 °C (the 42 fit "
            "segments within 2.5 °C of it), as at a bench without a chamber, and scored like the others");
}

TEST(Thermal, BicPicksTheOrdersTheTruthHas) {
  NodeTruth t = devices::sim::paper_node(5);
  // Bias: a straight line on x, a parabola on y, nothing on z; scale: a line on x only.
  for (auto* s : {&t.accel, &t.gyro}) {
    const double unit = s == &t.accel ? 1.0 : 0.2;
    s->thermal.bias_tc[0] = Eigen::Vector3d(0.3, 0.1, 0) * unit;
    s->thermal.bias_tc[1] = Eigen::Vector3d(0, 0.02, 0) * unit;
    s->thermal.scale_tc[0] = Eigen::Vector3d(5e-4, 0, 0);
  }
  const auto obs = observed(t, plan_at({5, 15, 25, 35, 45}, 20));
  for (const auto sensor : {Sensor::accel, Sensor::gyro}) {
    SCOPED_TRACE(to_string(sensor));
    const auto r = fit("thermal-full", sensor, obs, t);
    ASSERT_TRUE(r) << r.error().message;
    EXPECT_EQ(r->statistics.at("thermal_bias_order_x"), 1);
    EXPECT_EQ(r->statistics.at("thermal_bias_order_y"), 2);
    EXPECT_EQ(r->statistics.at("thermal_bias_order_z"), 0);
    EXPECT_EQ(r->statistics.at("thermal_scale_order_x"), 1);
    EXPECT_EQ(r->statistics.at("thermal_scale_order_y"), 0);
    EXPECT_EQ(r->statistics.at("thermal_scale_order_z"), 0);
    // Each coefficient carries its uncertainty, and the truth is within 4 of them.
    const auto& x = r->thermal->axes[0];
    ASSERT_EQ(x.bias.uncertainty.size(), 1u);
    EXPECT_NEAR(x.bias.coefficients[0], 0.3 * (sensor == Sensor::accel ? 1.0 : 0.2), 4 * x.bias.uncertainty[0]);
    EXPECT_NEAR(x.scale.coefficients[0], 5e-4, 4 * x.scale.uncertainty[0]);
  }
}

TEST(Thermal, BiasOnlyKeepsTheReferenceTemperaturesScale) {
  const NodeTruth t = thermal_node(7);
  const auto obs = observed(t, plan_at({10, 25, 35, 45}, 17.5));
  const auto r = fit("thermal-bias", Sensor::gyro, obs, t);
  ASSERT_TRUE(r) << r.error().message;
  for (const auto& ax : r->thermal->axes) {
    EXPECT_EQ(ax.bias.order(), 3);
    EXPECT_EQ(ax.scale.order(), 0);
  }
  EXPECT_NE(r->notes.back().find("bias only, as ArduPilot and PX4"), std::string::npos) << r->notes.back();
}

TEST(Thermal, ASpanUnderTenDegreesIsRefusedByName) {
  const NodeTruth t = thermal_node(7);
  const auto obs = observed(t, plan_at({20, 25, 28}, 22));
  EXPECT_FALSE(spans_temperatures(obs));
  // `all` leaves the thermal models out; asked by name, each says why.
  EXPECT_EQ(methods_for(obs).size(), all_methods().size());
  for (const char* m : {"thermal-full", "thermal-linear", "thermal-bias"}) {
    const auto r = fit(m, Sensor::accel, obs, t);
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().message,
              fmt::format("{}: the fitted segments' temperatures span 8.0 °C (20.0..28.0 °C); a thermal model needs "
                          "at least 10 °C, or its coefficients are noise",
                          m));
  }
}

TEST(Thermal, ARecordingWithoutTemperaturesIsRefusedByName) {
  const NodeTruth t = thermal_node(7);
  auto s = devices::sim::synthesize(t, devices::sim::paper_protocol(1.0));
  auto obs = observe(s.recording, s.references);
  ASSERT_TRUE(obs);
  const auto r = fit("thermal-full", Sensor::gyro, *obs, t);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().message,
            "thermal-full: synthetic:SIM0001 has no temperature column (temp_c); a thermal model needs each sample's "
            "temperature");
}

TEST(Thermal, TheCalibrationFileKeepsTheCorrectionAndClampsOutsideItsRange) {
  const NodeTruth t = thermal_node(7);
  const auto obs = observed(t, plan_at({10, 25, 35, 45}, 17.5));
  const auto node = fit_node(obs, t.info(), {*parse_method("thermal-full")});
  const auto file = make_calibration(node, node.methods[0], "2026-12-21T00:00:00Z", nlohmann::json::object());
  ASSERT_TRUE(is_thermal(file));
  const std::string text = to_text(file);
  EXPECT_NE(text.find("\"schema\": \"calbench.calibration/2\""), std::string::npos);
  auto back = parse_calibration(text, "t.calib.json");
  ASSERT_TRUE(back) << back.error().message;
  EXPECT_EQ(to_text(*back), text);
  ASSERT_TRUE(back->accel->thermal);
  // Applied at a row's temperature; outside 10..45 °C as at the nearest end.
  const Eigen::Vector3d raw(2100, 2000, 2400);
  EXPECT_EQ(apply_section(*back->accel, raw, 60), apply_section(*back->accel, raw, 45));
  EXPECT_EQ(apply_section(*back->accel, raw, -5), apply_section(*back->accel, raw, 10));
  EXPECT_NE(apply_section(*back->accel, raw, 40), apply_section(*back->accel, raw, 45));
  // A thermal section in a file of schema 1 is refused by name; a schema-1 file without one still loads.
  auto old = *back;
  old.schema_version = 1;
  const auto refused = parse_calibration(to_text(old), "old.calib.json");
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().message,
            "old.calib.json: field 'accel.thermal' needs schema calbench.calibration/2; this file says "
            "calbench.calibration/1");
  old.accel->thermal.reset();
  old.gyro->thermal.reset();
  const auto loaded = parse_calibration(to_text(old), "old.calib.json");
  ASSERT_TRUE(loaded) << loaded.error().message;
  EXPECT_EQ(loaded->schema_version, 1);
  EXPECT_EQ(to_text(*loaded), to_text(old));
}
