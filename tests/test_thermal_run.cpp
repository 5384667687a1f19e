// `thermal` on the simulated bench (issue 15): the nodes' bias and scale move
// with their temperature (node_truth.hpp); at the held-out temperature the
// thermal-full calibration is judged against the truth next to `full` fitted
// and verified at that one temperature, `full` fitted at 25 °C, and
// thermal-bias (bias only, as ArduPilot and PX4).
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "calib/metrics.hpp"
#include "calib/recording.hpp"
#include "devices/sim/sim_node.hpp"
#include "tests/held_out.hpp"
#include "tests/support.hpp"

using namespace calbench;
using nlohmann::json;

namespace {

constexpr double kHeldOutC = 17.5;

// quick's steps after one soak at `celsius`: `full` fitted and verified at one temperature.
std::string quick_at(double celsius) {
  std::string text = test::read_file(std::filesystem::path(CALBENCH_SOURCE_DIR) / "fixtures/procedures/quick.yaml");
  const auto name = text.find("procedure: quick");
  text.replace(name, 16, "procedure: quick-at-one-temperature");
  const auto steps = text.find("steps:\n") + 7;
  text.insert(steps, fmt::format("  - soak: {{name: soak, set_point_c: {}, hold_s: 900}}\n", celsius));
  return text;
}

struct Pooled {
  double tilt_ss = 0, worst_rate = 0;
  int nodes = 0;
  void add(const test::HeldOutScores& s) {
    tilt_ss += s.tilt_rmse_deg * s.tilt_rmse_deg;
    worst_rate = std::max(worst_rate, s.worst_rate_pct);
    ++nodes;
  }
  double tilt() const { return std::sqrt(tilt_ss / nodes); }
};

}  // namespace

// Seed 3; CALBENCH_THERMAL_SEED runs it on other nodes (docs/notes/thermal.md has seeds 1-6).
TEST(Thermal, ThermalFullAtTheHeldOutTemperatureIsAsGoodAsAFitThere) {
  const char* env = std::getenv("CALBENCH_THERMAL_SEED");
  const std::uint64_t seed = env ? std::stoull(env) : 3;
  test::TempDir tmp;
  const auto thermal = tmp.path() / "thermal", one = tmp.path() / "one";
  auto t = test::run_calbench(fmt::format("run thermal --out '{}' --sim 4 --seed {}", thermal.string(), seed));
  ASSERT_EQ(t.exit_code, 0) << t.err;
  EXPECT_NE(t.out.find("chamber back at its safe set point 25.00 °C"), std::string::npos) << t.out;
  test::write_file(tmp.path() / "one.yaml", quick_at(kHeldOutC));
  auto o = test::run_calbench(
      fmt::format("run '{}' --out '{}' --sim 4 --seed {}", (tmp.path() / "one.yaml").string(), one.string(), seed));
  ASSERT_EQ(o.exit_code, 0) << o.err;
  // The calibrations' own errors at the held-out temperature: the true node's
  // noise-free counts at 17.5 °C, for paper's held-out directions and rates.
  const auto nodes = devices::sim::make_sim_nodes(4, seed, [] { return 0.0; });
  Pooled thermal_full, one_temperature, full_at_25, thermal_bias;
  for (int n = 1; n <= 4; ++n) {
    const std::string serial = fmt::format("SIM{:04}", n);
    SCOPED_TRACE(serial);
    const auto& truth = nodes[static_cast<std::size_t>(n - 1)]->options().truth;
    auto judge = [&](const std::filesystem::path& file) {
      return test::calibration_error_alone(test::load_calibration(file), truth, test::paper_held_out_gravity(),
                                           test::paper_held_out_rates(), kHeldOutC);
    };
    const auto tf = judge(thermal / (serial + ".thermal-full.calib.json"));
    const auto one_t = judge(one / (serial + ".full.calib.json"));
    const auto f25 = judge(thermal / (serial + ".full.calib.json"));
    const auto tb = judge(thermal / (serial + ".thermal-bias.calib.json"));
    std::cout << fmt::format(
        "[thermal] {}: tilt RMSE thermal-full {:.4f}°, full at 17.5 °C {:.4f}°, full at 25 °C {:.4f}°, "
        "thermal-bias {:.4f}°; worst rate thermal-full {:.3f} %, at 17.5 °C {:.3f} %, at 25 °C {:.3f} %, "
        "thermal-bias {:.3f} %\n",
        serial, tf.tilt_rmse_deg, one_t.tilt_rmse_deg, f25.tilt_rmse_deg, tb.tilt_rmse_deg, tf.worst_rate_pct,
        one_t.worst_rate_pct, f25.worst_rate_pct, tb.worst_rate_pct);
    thermal_full.add(tf);
    one_temperature.add(one_t);
    full_at_25.add(f25);
    thermal_bias.add(tb);
    // The thermal model corrects the scale that bias-only compensation leaves.
    EXPECT_LT(tf.worst_rate_pct, tb.worst_rate_pct);
  }
  // Over the four nodes: within 1.2x of a fit at that temperature; the model fitted at 25 °C at least 5x worse.
  EXPECT_LE(thermal_full.tilt(), 1.2 * one_temperature.tilt());
  EXPECT_LE(thermal_full.worst_rate, 1.2 * one_temperature.worst_rate);
  EXPECT_GE(full_at_25.tilt(), 5 * thermal_full.tilt());
  EXPECT_GE(full_at_25.worst_rate, 5 * thermal_full.worst_rate);
  // thermal-bias in between on the gyroscope: its bias follows temperature, its scale does not.
  EXPECT_GT(thermal_bias.worst_rate, thermal_full.worst_rate);
  EXPECT_LT(thermal_bias.worst_rate, full_at_25.worst_rate);
  std::cout << fmt::format(
      "[thermal] over 4 nodes at {} °C: tilt RMSE thermal-full {:.4f}°, full at {} °C {:.4f}°, full at 25 °C "
      "{:.4f}°, thermal-bias {:.4f}°; worst rate {:.3f} %, {:.3f} %, {:.3f} %, {:.3f} %\n",
      kHeldOutC, thermal_full.tilt(), kHeldOutC, one_temperature.tilt(), full_at_25.tilt(), thermal_bias.tilt(),
      thermal_full.worst_rate, one_temperature.worst_rate, full_at_25.worst_rate, thermal_bias.worst_rate);
}

namespace {

std::vector<json> journal(const std::filesystem::path& session) {
  std::istringstream in(test::read_file(session / "journal.jsonl"));
  std::vector<json> out;
  for (std::string line; std::getline(in, line);) {
    auto j = json::parse(line, nullptr, false);
    if (j.is_object()) out.push_back(std::move(j));
  }
  return out;
}

}  // namespace

TEST(Thermal, AfterKillNineResumeSoaksAgainBeforeTheNextCapture) {
  test::TempDir tmp;
  std::string proc = "procedure: soak-then-poses\nsteps:\n  - soak: {name: warm, set_point_c: 40, hold_s: 900}\n";
  for (int i = 0; i < 60; ++i)
    proc += fmt::format("  - pose: {{name: p{:02}, gravity: [0, 0, 1]}}\n  - capture: {{seconds: 2}}\n", i);
  test::write_file(tmp.path() / "p.yaml", proc);
  const auto dir = tmp.path() / "s";
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    const std::string cmd =
        fmt::format("exec '{}' run '{}' --out '{}' --sim 2 >/dev/null 2>&1", test::calbench_binary().string(),
                    (tmp.path() / "p.yaml").string(), dir.string());
    ::execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  // kill -9 once the soak and two poses are done: the chamber is left at 40 °C, the process gone.
  for (int i = 0; i < 5000; ++i) {
    if (std::filesystem::exists(dir / "journal.jsonl") && test::steps_done(dir) >= 3) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  ::kill(pid, SIGKILL);
  ::waitpid(pid, nullptr, 0);
  ASSERT_FALSE(std::filesystem::exists(dir / "summary.json")) << "the run finished before it was killed";
  const std::size_t before = test::steps_done(dir);
  auto r = test::run_calbench(fmt::format("resume '{}'", dir.string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("soaking again at 40.00 °C before the next capture: the temperature a stopped run left is "
                       "not trusted"),
            std::string::npos)
      << r.out;
  // The journal: the soak done once, soaked again on resume, and every capture after it at 40 °C
  // (a fresh simulated chamber starts at 25 °C: without the soak they would be there).
  int soaks = 0, again = 0;
  std::size_t seen = 0;
  for (const auto& j : journal(dir)) {
    if (j.value("event", "") == "soak_again") ++again;
    if (j.value("event", "") != "step_done") continue;
    ++seen;
    if (j["step"] == "warm") ++soaks;
    if (seen <= before || !j.contains("stats")) continue;
    for (const auto& [serial, st] : j["stats"].items())
      EXPECT_NEAR(st["temperature_c"].get<double>(), 40, 0.5) << j["step"] << " " << serial;
  }
  EXPECT_EQ(soaks, 1);
  EXPECT_EQ(again, 1);
  EXPECT_EQ(seen, 61u);
}

namespace {

// Over the nodes and axes, the mean of what the gyroscope's thermal-full compensation leaves at
// 25 °C on the first soak minus what it leaves on the last (reached by cooling), in counts,
// read from the report's table.
double left_at_25_first_minus_cooling(const std::filesystem::path& session) {
  auto r = test::run_calbench(fmt::format("report '{}' --json", session.string()));
  EXPECT_EQ(r.exit_code, 0) << r.err;
  const auto j = json::parse(r.out);
  double sum = 0;
  int n = 0;
  for (const auto& node : j["nodes"])
    for (const auto& t : node["tables"]) {
      if (t["id"] != "gyro_thermal") continue;
      const json *first = nullptr, *cooled = nullptr;
      for (const auto& row : t["rows"]) {
        if (std::abs(row[0].get<double>() - 25) > 1) continue;
        (row[1] == "first" ? first : cooled) = &row;
      }
      EXPECT_TRUE(first && cooled) << t.dump();
      if (!first || !cooled) continue;
      for (int a = 0; a < 3; ++a, ++n) sum += (*first)[9 + a].get<double>() - (*cooled)[9 + a].get<double>();
    }
  return n ? sum / n : NAN;
}

}  // namespace

TEST(Thermal, WithAHysteresisTheReportShowsWhatNoPolynomialRemoves) {
  test::TempDir tmp;
  const auto plain = tmp.path() / "plain", hyst = tmp.path() / "hysteresis";
  ASSERT_EQ(test::run_calbench(fmt::format("run thermal --out '{}' --sim 2", plain.string())).exit_code, 0);
  auto h = test::run_calbench(fmt::format("run thermal --out '{}' --sim 2 --hysteresis", hyst.string()));
  ASSERT_EQ(h.exit_code, 0) << h.err;
  // The simulated gyroscopes' bias is 0.10-0.14 counts higher after warming than after cooling:
  // 25 °C reached from the room and from 45 °C differ by about that, after the compensation.
  const double with = left_at_25_first_minus_cooling(hyst), without = left_at_25_first_minus_cooling(plain);
  std::cout << fmt::format(
      "[thermal] left at 25 °C, first soak minus after cooling: {:.3f} counts with the "
      "hysteresis, {:.3f} without\n",
      with, without);
  EXPECT_GT(with, 0.08);
  EXPECT_LT(std::abs(without), 0.05);
  // The HTML report draws it: a residual plot per axis, a series per way the soak was reached.
  auto html =
      test::run_calbench(fmt::format("report '{}' --html '{}'", hyst.string(), (tmp.path() / "h.html").string()));
  ASSERT_EQ(html.exit_code, 0) << html.err;
  const std::string page = test::read_file(tmp.path() / "h.html");
  for (const char* axis : {"x", "y", "z"})
    EXPECT_NE(page.find(fmt::format("aria-label=\"Gyroscope {}: left after compensation\"", axis)), std::string::npos)
        << axis;
  EXPECT_NE(page.find("data-series=\"after cooling\""), std::string::npos);
  EXPECT_NE(page.find("data-series=\"after warming\""), std::string::npos);
  EXPECT_NE(page.find("Gyroscope: bias against temperature (thermal-full)"), std::string::npos);
  EXPECT_NE(page.find("x ±1σ"), std::string::npos);
}

TEST(Thermal, ARampCapturesTheStillNodesWhileTheTemperatureMoves) {
  test::TempDir tmp;
  // quick at 25 °C, then a warm-up from 10 to 40 °C at 1 °C/min, z up, a capture every 2 min.
  std::string text = quick_at(25);
  text +=
      "  - ramp: {name: warm_up, gravity: [0, 0, 1], from_c: 10, to_c: 40, rate_c_per_min: 1, every_s: 120, "
      "capture_s: 5}\n";
  test::write_file(tmp.path() / "ramp.yaml", text);
  const auto dir = tmp.path() / "s";
  auto r =
      test::run_calbench(fmt::format("run '{}' --out '{}' --sim 2", (tmp.path() / "ramp.yaml").string(), dir.string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // One step, 16 captures of its own, each at the nodes' temperature then: behind the air (still
  // cooling from 25 °C when the air has reached 10 °C), then rising with the ramp.
  std::vector<std::string> parts;
  for (const auto& j : journal(dir))
    if (j.value("step", "") == "warm_up") parts = j["parts"].get<std::vector<std::string>>();
  ASSERT_EQ(parts.size(), 16u);
  EXPECT_EQ(parts.front(), "warm_up.01");
  std::vector<double> temps;
  for (const auto& part : parts) {
    const auto csv = test::read_file(dir / "captures" / part / "SIM0001.csv");
    const auto rec = calib::parse_recording_csv(csv, part);
    ASSERT_TRUE(rec) << rec.error().message;
    ASSERT_TRUE(rec->has_temp);
    temps.push_back(rec->rows.front().temp_c);
  }
  const auto coldest = std::min_element(temps.begin(), temps.end());
  for (auto it = coldest + 1; it != temps.end(); ++it) EXPECT_GT(*it, *(it - 1));
  EXPECT_GT(temps.back() - *coldest, 15);
  // The ramp's segments are in the fit: the recording spans enough for the thermal models, and the
  // gyroscope's bias learned from them (bias only, as ArduPilot does on a warm-up) follows the truth.
  const auto nodes = devices::sim::make_sim_nodes(2, 1, [] { return 0.0; });
  const auto cal = test::load_calibration(dir / "SIM0001.thermal-bias.calib.json");
  ASSERT_TRUE(cal.gyro && cal.gyro->thermal);
  const auto& t = *cal.gyro->thermal;
  const auto& truth = nodes[0]->options().truth.gyro.thermal;
  for (double temp = std::ceil(t.min_c); temp <= t.max_c; temp += 2)
    for (int a = 0; a < 3; ++a)
      EXPECT_NEAR(t.axes[static_cast<std::size_t>(a)].bias.at(temp - t.reference_c),
                  truth.bias_shift(temp, 0)[a] - truth.bias_shift(t.reference_c, 0)[a], 0.1)
          << "axis " << a << " at " << temp << " °C";
}
