// The noise procedure on the simulated bench (issue 30): a long still capture
// streamed to disk, the simulated nodes' stochastic truth in truth.json, the
// analysis at the finish checked against it, `calbench noise SESSION`, and
// what Ctrl-C and a resume do to a noise step.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "bench/engine/engine.hpp"
#include "bench/engine/sim_bench.hpp"
#include "bench/procedure/procedure.hpp"
#include "bench/session/session.hpp"
#include "tests/support.hpp"

using namespace calbench;
using nlohmann::json;

namespace {

// quick's calibration (the units of the noise: each node's slope at the rest), then `noise`.
std::filesystem::path quick_then_noise(const std::filesystem::path& dir, const std::string& noise_step) {
  std::string text = test::read_file(test::source_dir() / "fixtures" / "procedures" / "quick.yaml");
  text.replace(text.find("procedure: quick"), 16, "procedure: quick-noise");
  text += "  - noise: " + noise_step + "\n";
  const auto path = dir / "quick-noise.yaml";
  std::ofstream(path) << text;
  return path;
}

json read_json(const std::filesystem::path& p) {
  return json::parse(test::read_file(p));
}

double ratio(double got, double want) {
  return got / want;
}

}  // namespace

TEST(NoiseProcedure, NoiseStepsParseAndTheirMistakesAreNamed) {
  const std::string head = "procedure: n\nsteps:\n  - noise: ";
  auto p =
      bench::parse_procedure(head + "{name: still, gravity: [0, 0, 1], seconds: 3600, min_seconds: 300}\n", "n.yaml");
  ASSERT_TRUE(p) << p.error().message;
  const auto& ns = std::get<bench::NoiseStep>(p->steps[0].kind);
  EXPECT_EQ(ns.seconds, 3600);
  EXPECT_EQ(ns.min_seconds, 300);
  EXPECT_EQ(ns.live_every_s, 60);
  EXPECT_STREQ(p->steps[0].kind_name(), "noise");
  // The defaults: 2 h, kept from 10 min on.
  p = bench::parse_procedure(head + "{gravity: [0, 0, 1]}\n", "n.yaml");
  ASSERT_TRUE(p);
  EXPECT_EQ(std::get<bench::NoiseStep>(p->steps[0].kind).seconds, 7200);
  EXPECT_EQ(std::get<bench::NoiseStep>(p->steps[0].kind).min_seconds, 600);
  const std::pair<const char*, const char*> bad[] = {
      {"{gravity: unknown}", "a noise capture needs a known gravity"},
      {"{gravity: [0, 0, 1], seconds: 200000}", "seconds"},
      {"{gravity: [0, 0, 1], seconds: 100, min_seconds: 200}", "min_seconds"},
      {"{gravity: [0, 0, 1], live_every_s: 0.5}", "live_every_s"},
      {"{gravity: [0, 0, 1], rate_dps: 3}", "rate_dps"},
  };
  for (const auto& [step, says] : bad) {
    auto r = bench::parse_procedure(head + step + "\n", "n.yaml");
    ASSERT_FALSE(r) << step;
    EXPECT_NE(r.error().message.find(says), std::string::npos) << step << ": " << r.error().message;
    EXPECT_NE(r.error().message.find("n.yaml:3"), std::string::npos) << r.error().message;
  }
  // The shipped procedure parses, and plans its 2 h.
  const auto text = test::read_file(test::source_dir() / "fixtures" / "procedures" / "noise.yaml");
  p = bench::parse_procedure(text, "noise.yaml");
  ASSERT_TRUE(p) << p.error().message;
  const auto r = test::run_calbench("run noise --sim 2 --plan");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("still_z_up"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("7200"), std::string::npos) << r.out;
}

// 20 min at 1 kHz of 2 nodes after quick: white noise within 5 % of the truth on every axis (the
// calibration's slope at the rest gives the units), the bias instability within 40 % (20 min
// holds the flat minimum a few times over), the terms in the node's file and its Kalibr export.
TEST(NoiseProcedure, TwentyMinutesAt1kHzMatchTheSimulatedTruth) {
  test::TempDir tmp;
  const auto proc =
      quick_then_noise(tmp.path(), "{name: still_z_up, gravity: [0, 0, 1], seconds: 1200, min_seconds: 60}");
  const auto s = tmp.path() / "s";
  auto r = test::run_calbench(
      fmt::format("run '{}' --sim 2 --rate 1000 --seed 3 --json --out '{}'", proc.string(), s.string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // The live curve every minute, the time left going down to 0.
  std::vector<double> left;
  for (std::size_t at = 0, end; (end = r.out.find('\n', at)) != std::string::npos; at = end + 1) {
    const auto e = json::parse(r.out.substr(at, end - at));
    if (e["event"] != "noise") continue;
    left.push_back(e["left_s"].get<double>());
    ASSERT_EQ(e["nodes"].size(), 2u);
    if (left.size() == 5) {  // 5 min in: τ from 1 s to 30 s
      const auto& ax = e["nodes"][0]["axes"][3];
      EXPECT_EQ(ax["sensor"], "gyro");
      EXPECT_EQ(ax["unit"], "deg/s");
      EXPECT_DOUBLE_EQ(ax["tau_s"][0].get<double>(), 1);
      EXPECT_NEAR(ax["tau_s"].back().get<double>(), 30, 1);
    }
  }
  ASSERT_GE(left.size(), 20u);
  EXPECT_NEAR(left.front(), 1140, 1);
  EXPECT_EQ(left.back(), 0);
  const auto truth = read_json(s / "truth.json");
  for (const char* serial : {"SIM0001", "SIM0002"}) {
    const auto csv = s / "noise" / "still_z_up" / (std::string(serial) + ".csv");
    ASSERT_TRUE(std::filesystem::exists(csv));
    EXPECT_NE(test::read_file(csv).substr(0, 200).find("temp_c"), std::string::npos);  // the temperature logged
    const auto a = read_json(s / "noise" / "still_z_up" / (std::string(serial) + ".noise.json"));
    EXPECT_NE(a["units_from"].get<std::string>().find(std::string(serial) + ".calib.json"), std::string::npos);
    EXPECT_NEAR(a["still"]["seconds"].get<double>(), 1200, 1);
    const auto& t = truth["noise"][serial]["still_z_up"];
    EXPECT_EQ(t["rate_hz"], 1000);
    for (const auto& ax : a["axes"]) {
      const std::string sensor = ax["sensor"];
      const int i = ax["axis"] == "x" ? 0 : ax["axis"] == "y" ? 1 : 2;
      const double N = ax["fit"]["N"], B = ax["fit"]["B"];
      EXPECT_NEAR(ratio(N, t[sensor]["white"][i]), 1, 0.05) << serial << " " << sensor << " " << i;
      EXPECT_NEAR(ratio(B, t[sensor]["instability"][i]), 1, 0.4) << serial << " " << sensor << " " << i;
      EXPECT_NEAR(ax["tau_s"]["max"].get<double>(), 120, 1);  // a tenth of the capture
    }
    // Into the node's file (schema 3), and from there into Kalibr's fields.
    const auto cal = read_json(s / (std::string(serial) + ".calib.json"));
    EXPECT_EQ(cal["schema"], "calbench.calibration/3");
    ASSERT_TRUE(cal.contains("noise"));
    double gyro_n = 0;
    for (int i = 0; i < 3; ++i) gyro_n = std::max(gyro_n, cal["noise"]["gyro"]["white"][i].get<double>());
    r = test::run_calbench(
        fmt::format("export '{}' --format kalibr -o -", (s / (std::string(serial) + ".calib.json")).string()));
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const auto at = r.out.find("gyroscope_noise_density: ");
    ASSERT_NE(at, std::string::npos) << r.out;
    EXPECT_NEAR(std::stod(r.out.substr(at + 25)), gyro_n * M_PI / 180, 1e-6 * gyro_n);
  }
  // The summary and the report name each node's noise.
  const auto summary = read_json(s / "summary.json");
  EXPECT_EQ(summary["nodes"][0]["noise"][0], "noise/still_z_up/SIM0001.noise.json");

  // The report: the fleet's terms and spread, per node a table and each axis's log–log plot.
  r = test::run_calbench(
      fmt::format("report '{}' --html '{}' --markdown", s.string(), (tmp.path() / "r.html").string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("**Noise: each node's still capture, IEEE Std 952 (the five-term fit)**"), std::string::npos);
  EXPECT_NE(r.out.find("**Noise: the fleet's spread of each term (every node and axis)**"), std::string::npos);
  EXPECT_NE(r.out.find("| gyro | white noise N | deg/sqrt(h) |"), std::string::npos) << r.out;
  const std::string html = test::read_file(tmp.path() / "r.html");
  std::size_t plots = 0;
  for (auto at = html.find("σ(τ), still_z_up (1200 s, 1000 Hz)"); at != std::string::npos;
       at = html.find("σ(τ), still_z_up (1200 s, 1000 Hz)", at + 1))
    ++plots;
  EXPECT_EQ(plots, 2u * 6 * 2);  // 2 nodes × 6 axes, each title in its SVG's label and its text
  for (const char* series :
       {"σ(τ)", "± one standard error", "five-term fit", "N/√τ (−½)", "0.664·B (flat)", "read off the curve"})
    EXPECT_NE(html.find(fmt::format("data-series=\"{}\"", series)), std::string::npos) << series;
  EXPECT_NE(html.find(">100</text>"), std::string::npos);  // a decade tick (τ up to 120 s)

  // `calbench noise SESSION` gives what the finish wrote.
  r = test::run_calbench(fmt::format("noise '{}' --json", s.string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto all = json::parse(r.out);
  ASSERT_EQ(all["nodes"].size(), 2u);
  const auto finish = read_json(s / "noise" / "still_z_up" / "SIM0002.noise.json");
  EXPECT_EQ(all["nodes"][1]["serial"], "SIM0002");
  EXPECT_EQ(all["nodes"][1]["step"], "still_z_up");
  EXPECT_DOUBLE_EQ(all["nodes"][1]["axes"][4]["fit"]["N"].get<double>(), finish["axes"][4]["fit"]["N"].get<double>());
  r = test::run_calbench(fmt::format("noise '{}' --node SIM0001", s.string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("SIM0001, step still_z_up: noise of"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("SIM0002"), std::string::npos) << r.out;
  // What a session refuses, by name.
  r = test::run_calbench(fmt::format("noise '{}' --node SIM0009", s.string()));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("has no noise capture of node SIM0009"), std::string::npos) << r.err;
  r = test::run_calbench(fmt::format("noise '{}' --into x.calib.json", s.string()));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("is a session: its nodes' units come from its own calibration files"), std::string::npos)
      << r.err;
  r = test::run_calbench(
      fmt::format("noise '{}' --node SIM0001", (s / "noise" / "still_z_up" / "SIM0001.csv").string()));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--node picks a node of a session"), std::string::npos) << r.err;
}

// A session that only characterises: no calibration, each node's noise reported on its own.
TEST(NoiseProcedure, ANoiseOnlySessionIsReportedWithoutACalibration) {
  test::TempDir tmp;
  const auto proc = tmp.path() / "n.yaml";
  std::ofstream(proc) << "procedure: n\nsteps:\n  - noise: {name: rest, gravity: [0, 0, 1], seconds: 300}\n";
  const auto s = tmp.path() / "s";
  auto r = test::run_calbench(fmt::format("run '{}' --sim 2 --out '{}'", proc.string(), s.string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("node SIM0001: PASS — no calibration fitted: the procedure captures nothing to fit; noise in "
                       "noise/rest/SIM0001.noise.json"),
            std::string::npos)
      << r.out;
  EXPECT_FALSE(std::filesystem::exists(s / "SIM0001.calib.json"));
  const auto a = read_json(s / "noise" / "rest" / "SIM0001.noise.json");
  EXPECT_EQ(a["units_from"], "the node's datasheet (the session's manifest)");
  r = test::run_calbench(fmt::format("report '{}' --markdown", s.string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("- nodes: 2"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("**Every node**"), std::string::npos) << r.out;  // no calibration fleet
  EXPECT_NE(r.out.find("no calibration in this session: its noise only"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("Noise terms (rest), fitted and read off the curve"), std::string::npos) << r.out;
}

TEST(NoiseProcedure, ASessionWithoutANoiseStepIsRefusedSayingHowToGetOne) {
  test::TempDir tmp;
  const auto s = tmp.path() / "s";
  auto r = test::run_calbench(fmt::format("run quick --sim 1 --out '{}'", s.string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = test::run_calbench(fmt::format("noise '{}'", s.string()));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("has no noise step done: a noise procedure (`calbench run noise`)"), std::string::npos) << r.err;
}

namespace {

// A noise procedure run in process, stopped (Ctrl-C) once the bench clock passes `stop_at_s`.
struct StoppedRun {
  Expected<void> result;
  std::unique_ptr<bench::Session> session;
};
StoppedRun run_until(const std::filesystem::path& dir, const bench::Procedure& p, double stop_at_s, bool resume) {
  bench::SimBenchOptions o;
  o.nodes = 1;
  o.rate_hz = 100;
  auto b = bench::SimBench::create(o);
  EXPECT_TRUE(b) << b.error().message;
  auto s = resume ? bench::Session::resume(dir) : bench::Session::create(dir, {{"procedure", p.name}});
  EXPECT_TRUE(s) << s.error().message;
  auto clock = (*b)->clock();
  auto r = bench::run_steps(p, **b, *s, {}, [&] { return clock->now_s() > stop_at_s; });
  return {r, std::make_unique<bench::Session>(std::move(*s))};
}

}  // namespace

// Ctrl-C during a noise step: past min_seconds the step is done with what arrived; short of it the
// step is captured again on resume, the unfinished capture kept beside it.
TEST(NoiseProcedure, CtrlCKeepsALongEnoughCaptureAndRedoesAShortOneKeepingItAside) {
  test::TempDir tmp;
  auto p = bench::parse_procedure(
      "procedure: n\nsteps:\n  - noise: {name: still, gravity: [0, 0, 1], seconds: 600, min_seconds: 100}\n", "n.yaml");
  ASSERT_TRUE(p) << p.error().message;
  {
    auto run = run_until(tmp.path() / "long", *p, 200, false);
    ASSERT_TRUE(run.result) << run.result.error().message;
    const auto& done = run.session->steps().back();
    ASSERT_TRUE(done.still);
    EXPECT_TRUE(done.still->stopped_early);
    EXPECT_NEAR(done.still->seconds_of.at("SIM0001"), 200, 2);
    EXPECT_EQ(done.still->seconds, 600);
  }
  auto run = run_until(tmp.path() / "short", *p, 50, false);
  ASSERT_FALSE(run.result);
  EXPECT_NE(run.result.error().message.find("short of its min_seconds 100 s: it is captured again on resume"),
            std::string::npos)
      << run.result.error().message;
  EXPECT_TRUE(run.session->steps().empty());
  run.session.reset();  // its lock
  run = run_until(tmp.path() / "short", *p, 1e9, true);
  ASSERT_TRUE(run.result) << run.result.error().message;
  EXPECT_TRUE(std::filesystem::exists(tmp.path() / "short" / "noise" / "still.interrupted-1" / "SIM0001.csv"));
  EXPECT_NEAR(run.session->steps().back().still->seconds_of.at("SIM0001"), 600, 1);
}

// The paper's Figure 3 on the simulated bench: one node's samples 20 ms late, found by the swing
// step within 1 ms, the curve's minimum at it within one sample (5 ms at 200 Hz); a node without a
// lag sits at zero within one sample: the clock translation leaves nothing a gyroscope can see.
TEST(SyncProcedure, AnInjected20msLagIsFoundWithin1msAndAnUnlaggedNodeSitsAtZero) {
  test::TempDir tmp;
  const auto s = tmp.path() / "s";
  auto r = test::run_calbench(fmt::format("run sync --sim 3 --sim-lag SIM0002=20 --out '{}'", s.string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("its samples lag SIM0001's by +20."), std::string::npos) << r.out;
  const auto sync = read_json(s / "sync" / "swing_z.json");
  EXPECT_EQ(sync["reference"], "SIM0001");
  EXPECT_EQ(sync["motion"]["amplitude_dps"], 100);
  ASSERT_EQ(sync["nodes"].size(), 2u);
  const auto& late = sync["nodes"][0];
  const auto& on_time = sync["nodes"][1];
  EXPECT_EQ(late["serial"], "SIM0002");
  EXPECT_EQ(late["axis"], "z");
  EXPECT_EQ(late["angle_unit"], "deg");
  const double sample = 1 / late["rate_hz"].get<double>();
  EXPECT_NEAR(late["lag_s"].get<double>(), 0.020, 0.001);
  EXPECT_NEAR(late["minimum_at_s"].get<double>(), 0.020, sample);
  EXPECT_GT(late["correlation"].get<double>(), 0.999);
  EXPECT_NEAR(on_time["lag_s"].get<double>(), 0, 0.001);
  EXPECT_NEAR(on_time["minimum_at_s"].get<double>(), 0, sample);
  // Figure 3: from −2 s to +2 s every millisecond, under 1° for a few ms around the lag at ~125 °/s.
  EXPECT_EQ(late["curve"].size(), 4001u);
  ASSERT_TRUE(late["under_1deg_s"].is_number());
  EXPECT_GT(late["under_1deg_s"].get<double>(), 0.002);
  EXPECT_LT(late["under_1deg_s"].get<double>(), 0.05);
  EXPECT_NEAR(read_json(s / "truth.json")["lag_s"]["SIM0002"].get<double>(), 0.020, 1e-12);
  EXPECT_NEAR(read_json(s / "summary.json")["nodes"][1]["sync"]["lag_s"].get<double>(), 0.020, 0.001);
  r = test::run_calbench(fmt::format("report '{}' --markdown", s.string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("**Sync: each node's lag behind the first node's on a swing (gyroscope cross-correlation)**"),
            std::string::npos)
      << r.out;
  EXPECT_NE(r.out.find("| swing\\_z | SIM0002 | SIM0001 | z | 20.0"), std::string::npos) << r.out;
  // What --sim-lag refuses, by name.
  r = test::run_calbench(fmt::format("run sync --sim 2 --sim-lag SIM0009=20 --out '{}'", (tmp.path() / "x").string()));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("--sim-lag names SIM0009, which is none of the simulated bench's USB nodes"), std::string::npos)
      << r.err;
  r = test::run_calbench("run sync --sim 2 --sim-lag SIM0002 --plan");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--sim-lag SIM0002: give SERIAL=MS"), std::string::npos) << r.err;
}

TEST(SyncProcedure, SwingStepsParseAndTheirMistakesAreNamed) {
  const std::string head = "procedure: s\nsteps:\n  - swing: ";
  auto p =
      bench::parse_procedure(head + "{name: sw, axis: x, amplitude_dps: 50, period_s: 1, seconds: 10}\n", "s.yaml");
  ASSERT_TRUE(p) << p.error().message;
  const auto& sw = std::get<bench::SwingStep>(p->steps[0].kind);
  EXPECT_EQ(sw.axis, Eigen::Vector3d::UnitX());
  EXPECT_DOUBLE_EQ(sw.rate_at(0), 0);  // from rest
  EXPECT_NEAR(sw.rate_at(0.25), 50 * (1 + 0.25 * std::sin(2 * M_PI * 0.25 / M_E)), 1e-9);
  const std::pair<const char*, const char*> bad[] = {
      {"{seconds: 3, period_s: 2}", "is under two periods"},
      {"{amplitude_dps: 1700}", "amplitude_dps"},
      {"{period_s: 0.1}", "period_s"},
      {"{axis: w}", "axis"},
  };
  for (const auto& [step, says] : bad) {
    auto r = bench::parse_procedure(head + step + "\n", "s.yaml");
    ASSERT_FALSE(r) << step;
    EXPECT_NE(r.error().message.find(says), std::string::npos) << step << ": " << r.error().message;
  }
}
