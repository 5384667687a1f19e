// The bench end to end on the simulated bench: calibrations against the
// simulated truth, kill -9 and resume, faults mid-run, bad files.
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <chrono>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "bench/engine/engine.hpp"
#include "bench/engine/sim_bench.hpp"
#include "calib/calibration_file.hpp"
#include "calib/metrics.hpp"
#include "calib/recording.hpp"
#include "tests/held_out.hpp"
#include "tests/sim_bench.hpp"
#include "tests/support.hpp"

using namespace calbench;
using namespace std::chrono_literals;
using nlohmann::json;

namespace {}  // namespace

TEST(Run, PaperOnTheSimulatedBenchAgainstTheTruth) {
  test::TempDir tmp;
  const auto dir = tmp.path() / "s";
  auto r = test::run_calbench(fmt::format("run paper --out '{}' --sim 4 --seed 3", dir.string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto truth_file = bench::session_truth_from_json(json::parse(test::read_file(dir / "truth.json")), "truth.json");
  ASSERT_TRUE(truth_file) << truth_file.error().message;
  EXPECT_EQ(truth_file->schema, 1);
  for (int n = 1; n <= 4; ++n) {
    const std::string serial = fmt::format("SIM{:04}", n);
    for (const char* m : {"datasheet", "linear", "newton", "piecewise3", "piecewise5", "piecewise7", "full"})
      EXPECT_TRUE(std::filesystem::exists(dir / fmt::format("{}.{}.calib.json", serial, m))) << serial << " " << m;
    const auto cmp = json::parse(test::read_file(dir / (serial + ".comparison.json")));
    ASSERT_EQ(cmp["recommended"]["accel"]["method"], "full");
    // The recommended accelerometer (full) and gyroscope models on the held-out poses and rates.
    auto cal = test::load_calibration(dir / (serial + ".full.calib.json"));
    cal.gyro = test::load_calibration(
                   dir / calib::calibration_file_name(
                             serial, *calib::parse_method(cmp["recommended"]["gyro"]["method"].get<std::string>())))
                   .gyro;
    const auto s = test::held_out_scores(cal, dir, serial, test::paper_held_out_poses(), test::paper_held_out_spins());
    EXPECT_LT(s.tilt_rmse_deg, 0.1) << serial;
    EXPECT_LT(s.worst_rate_pct, 0.1) << serial;
    std::cout << "[run] " << serial << ": full accel tilt RMSE vs truth " << s.tilt_rmse_deg
              << "°, gyro worst held-out rate error vs truth " << s.worst_rate_pct << " %\n";
  }
  auto again = test::run_calbench(fmt::format("resume '{}'", dir.string()));
  EXPECT_EQ(again.exit_code, 1);
  EXPECT_EQ(again.err, fmt::format("error: {} is finished; nothing to resume\n", dir.string()));
  // A new run into it is not told to resume it.
  auto into = test::run_calbench(fmt::format("run quick --out '{}' --sim 1", dir.string()));
  EXPECT_EQ(into.exit_code, 1);
  EXPECT_EQ(into.err,
            fmt::format("error: {} is a finished session; choose a new --out (it stays as it is)\n", dir.string()));
}

TEST(Run, KilledAtSeveralPointsAndResumedGivesTheSameCalibration) {
  test::TempDir tmp;
  const auto whole = tmp.path() / "whole";
  ASSERT_EQ(test::run_calbench(fmt::format("run full-short --out '{}' --sim 2 --seed 9", whole.string())).exit_code, 0);
  for (std::size_t kill_after : {3u, 9u, 16u}) {
    const auto dir = tmp.path() / fmt::format("killed{}", kill_after);
    const pid_t pid = ::fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      const std::string cmd = fmt::format("exec '{}' run full-short --out '{}' --sim 2 --seed 9 >/dev/null 2>&1",
                                          test::calbench_binary().string(), dir.string());
      ::execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
      ::_exit(127);
    }
    // kill -9 once the journal holds `kill_after` finished steps.
    for (int i = 0; i < 2000; ++i) {
      if (std::filesystem::exists(dir / "journal.jsonl") && test::steps_done(dir) >= kill_after) break;
      std::this_thread::sleep_for(1ms);
    }
    ::kill(pid, SIGKILL);
    int status = 0;
    ::waitpid(pid, &status, 0);
    const auto before = test::steps_done(dir);
    auto r = test::run_calbench(fmt::format("resume '{}'", dir.string()));
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_EQ(test::steps_done(dir), test::steps_done(whole))
        << "no step lost or done twice (killed after " << before << ")";
    for (const char* f : {"SIM0001.full.calib.json", "SIM0002.full.calib.json", "SIM0002.linear.calib.json"}) {
      const auto a = json::parse(test::read_file(whole / f)), b = json::parse(test::read_file(dir / f));
      EXPECT_EQ(a["accel"]["model"], b["accel"]["model"]) << f << " killed after " << before;
      EXPECT_EQ(a["gyro"]["model"], b["gyro"]["model"]) << f << " killed after " << before;
    }
  }
}

TEST(Run, CtrlCEndsTheRunSafelyAndItResumes) {
  test::TempDir tmp;
  const auto dir = tmp.path() / "s";
  const auto err = tmp.path() / "err";
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    const std::string cmd = fmt::format("exec '{}' run paper --out '{}' --sim 2 >/dev/null 2>'{}'",
                                        test::calbench_binary().string(), dir.string(), err.string());
    ::execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  for (int i = 0; i < 3000; ++i) {
    if (std::filesystem::exists(dir / "journal.jsonl") && test::steps_done(dir) >= 10) break;
    std::this_thread::sleep_for(1ms);
  }
  ::kill(pid, SIGINT);
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 75);  // interrupted as asked: not an error
  const std::string text = test::read_file(err);
  EXPECT_EQ(text.find("error"), std::string::npos) << text;
  EXPECT_NE(text.find("warning: interrupted before step"), std::string::npos) << text;
  EXPECT_NE(
      text.find("stopped as asked; the turntable is stopped; continue with `calbench resume " + dir.string() + "`"),
      std::string::npos)
      << text;
  auto r = test::run_calbench(fmt::format("resume '{}'", dir.string()));
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(std::filesystem::exists(dir / "SIM0002.full.calib.json"));
}

namespace {
struct Faulty {
  test::TempDir tmp;
  std::unique_ptr<bench::SimBench> bench;
  std::optional<bench::Session> session;
  bench::Procedure proc;
  Faulty() {
    auto p = bench::parse_procedure(test::read_file(test::source_dir() / "fixtures/procedures/full-short.yaml"),
                                    "full-short.yaml");
    EXPECT_TRUE(p);
    proc = *p;
    bench::SimBenchOptions o;
    o.nodes = 2;
    bench = std::move(*bench::SimBench::create(o));
    session.emplace(std::move(*bench::Session::create(tmp.path() / "s", {{"procedure", "full-short"}})));
  }
  Expected<void> run_with(const std::string& at_step, const std::function<void()>& fault) {
    return bench::run_steps(proc, *bench, *session, [&](const bench::RunEvent& e) {
      if (const auto* s = std::get_if<bench::StepStarted>(&e); s && s->step == at_step) fault();
    });
  }
};
}  // namespace

TEST(Run, TurntableAlarmIsAnErrorTheTableStopsTheSessionResumes) {
  Faulty f;
  auto r = f.run_with("spin_y_p200", [&] { f.bench->turntable_sim->raise_alarm(0x30); });
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, ErrorKind::device_exception);
  EXPECT_NE(r.error().message.find("ERROR in step 'spin_y_p200' (spin, line"), std::string::npos) << r.error().message;
  EXPECT_NE(r.error().message.find("turntable alarm 48"), std::string::npos) << r.error().message;
  f.bench->virtual_clock->advance(2);
  EXPECT_NEAR(f.bench->turntable_sim->true_rate_dps(), 0, 1e-9);
  const auto done = f.session->completed_steps();
  EXPECT_TRUE(done.count("spin_x_p200"));  // what was done before is kept
  EXPECT_TRUE(std::filesystem::exists(f.tmp.path() / "s/captures/spin_x_p200/SIM0001.csv"));
  // A fresh bench (the alarm cleared) finishes the same session.
  bench::SimBenchOptions o;
  o.nodes = 2;
  auto fresh = bench::SimBench::create(o);
  ASSERT_TRUE(fresh);
  f.session.reset();  // the interrupted run's process has ended
  auto again = bench::Session::resume(f.tmp.path() / "s");
  ASSERT_TRUE(again);
  ASSERT_TRUE(bench::run_steps(f.proc, **fresh, *again, {}));
}

TEST(Run, InclinometerTimeoutIsAnErrorNamingTheInstrument) {
  Faulty f;
  auto r = f.run_with("y_up", [&] {
    devices::sim::FaultSpec all_dropped;
    all_dropped.drop = 1;
    f.bench->server->set_faults(all_dropped);
  });
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, ErrorKind::timeout);
  EXPECT_NE(r.error().message.find("ERROR in step 'y_up' (pose, line"), std::string::npos) << r.error().message;
  EXPECT_NE(r.error().message.find("unit 80: read"), std::string::npos) << r.error().message;
  EXPECT_NE(r.error().message.find("no reply (timed out)"), std::string::npos) << r.error().message;
}

TEST(Run, AnUnpluggedNodeIsAnErrorNamingTheNode) {
  Faulty f;
  auto r = f.run_with("z_up", [&] { f.bench->nodes[1]->unplug(); });
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("ERROR in step 'z_up' (pose, line"), std::string::npos) << r.error().message;
  EXPECT_NE(r.error().message.find("node SIM0002 (simulated): unplugged"), std::string::npos) << r.error().message;
  EXPECT_TRUE(std::filesystem::exists(f.tmp.path() / "s/captures/y_down/SIM0001.csv"));  // earlier data kept
}

TEST(Run, BadProcedureIsRefusedBeforeAnythingMoves) {
  test::TempDir tmp;
  test::write_file(tmp.path() / "bad.yaml", "procedure: bad\nsteps:\n  - spin: {name: s, rate_dps: 200, axis: q}\n");
  const auto out = tmp.path() / "never";
  auto r = test::run_calbench(fmt::format("run '{}' --out '{}'", (tmp.path() / "bad.yaml").string(), out.string()));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.err, fmt::format("error: {}:3: step 1 (spin).axis must be x, y or z, not 'q'\n",
                               (tmp.path() / "bad.yaml").string()));
  EXPECT_FALSE(std::filesystem::exists(out));
}

TEST(Run, ExportRecordingFitsLikeTheSession) {
  test::TempDir tmp;
  const auto dir = tmp.path() / "s";
  // --nodes is --sim's old spelling: it still works, for one release, and says so.
  auto r = test::run_calbench(fmt::format("run full-short --out '{}' --nodes 1", dir.string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err.rfind("warning: --nodes is now --sim; the old spelling goes in the next release\n", 0), 0u) << r.err;
  EXPECT_EQ(json::parse(test::read_file(dir / "manifest.json"))["nodes"].size(), 1u);
  auto e = test::run_calbench(
      fmt::format("export-recording '{}' --node SIM0001 --out '{}'", dir.string(), (tmp.path() / "x").string()));
  ASSERT_EQ(e.exit_code, 0) << e.err;
  auto c = test::run_calbench(
      fmt::format("compare '{0}/SIM0001.csv' --refs '{0}/SIM0001.refs.yaml' --json", (tmp.path() / "x").string()));
  ASSERT_EQ(c.exit_code, 0) << c.err;
  const auto mine = json::parse(c.out), theirs = json::parse(test::read_file(dir / "SIM0001.comparison.json"));
  EXPECT_EQ(mine["recommended"], theirs["recommended"]);
  auto none = test::run_calbench(
      fmt::format("export-recording '{}' --node NOPE --out '{}'", dir.string(), (tmp.path() / "y").string()));
  EXPECT_EQ(none.exit_code, 1);
  EXPECT_EQ(none.err, fmt::format("error: {} has no node 'NOPE'\n", dir.string()));
}

// `run --bench`: everything is checked before anything moves, and what is
// missing is named. (The real bench end to end runs in test_real_bench, under umockdev.)
TEST(RunBench, ABadBenchFileIsRefusedBeforeAnythingMoves) {
  test::TempDir tmp;
  const auto file = tmp.path() / "bench.yaml";
  test::write_file(file,
                   "bench: t\n"
                   "inclinometer: {profile: witmotion-hwt9073-485, port: \"tcp://127.0.0.1:1\"}\n"
                   "turntable: {profile: oriental-az, port: \"tcp://127.0.0.1:1\", gear: -3}\n");
  const auto out = tmp.path() / "never";
  auto r = test::run_calbench(fmt::format("run full-short --bench '{}' --out '{}'", file.string(), out.string()));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.err,
            fmt::format("error: {}:3: turntable.gear must be above 0 and at most 10000, not -3\n", file.string()));
  EXPECT_FALSE(std::filesystem::exists(out));
  auto missing = test::run_calbench(fmt::format("run full-short --bench '{}'", (tmp.path() / "nope.yaml").string()));
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_NE(missing.err.find("error: no bench file '" + (tmp.path() / "nope.yaml").string() + "'"), std::string::npos)
      << missing.err;
}

TEST(RunBench, SimulatedOnlyOptionsAreRefused) {
  auto r = test::run_calbench("run full-short --bench b.yaml --seed 3");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("--bench excludes --seed"), std::string::npos) << r.err;
}

TEST(RunBench, AnInstrumentThatIsNotThereIsNamed) {
  test::TempDir tmp;
  const auto file = tmp.path() / "bench.yaml";
  test::write_file(file,
                   "bench: t\n"
                   "inclinometer: {profile: witmotion-hwt9073-485, port: \"tcp://127.0.0.1:1\"}\n"
                   "turntable: {profile: oriental-az, port: \"tcp://127.0.0.1:1\"}\n");
  auto r = test::run_calbench(
      fmt::format("run full-short --bench '{}' --out '{}'", file.string(), (tmp.path() / "s").string()));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.err,
            fmt::format("error: {}: inclinometer: tcp://127.0.0.1:1 unit 80: cannot connect: Connection refused\n",
                        file.string()));
  EXPECT_FALSE(std::filesystem::exists(tmp.path() / "s"));
}

TEST(RunBench, NoNodesOnTheBusIsNamed) {
  test::SimBench sim("witmotion-hwt9073-485", "oriental-az", 0, 0);
  test::TempDir tmp;
  const auto file = tmp.path() / "bench.yaml";
  test::write_file(
      file, fmt::format("bench: t\n"
                        "inclinometer: {{profile: witmotion-hwt9073-485, port: \"tcp://127.0.0.1:{0}\", unit: {1}}}\n"
                        "turntable: {{profile: oriental-az, port: \"tcp://127.0.0.1:{0}\", unit: {2}}}\n"
                        "nodes: {{vid_pid: \"1209:0001\"}}\n",
                        sim.tcp_port, sim.inclinometer->unit(), sim.turntable->unit()));
  auto r = test::run_calbench(
      fmt::format("run full-short --bench '{}' --out '{}'", file.string(), (tmp.path() / "s").string()));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.err,
            "error: no sensor nodes with USB id 1209:0001 are connected; check the cables and the udev rule "
            "(docs/node-protocol.md)\n");
  EXPECT_FALSE(std::filesystem::exists(tmp.path() / "s"));
}

namespace {
struct Bumped {
  bench::Procedure proc;
  std::unique_ptr<bench::SimBench> bench;
  test::TempDir tmp;
  std::optional<bench::Session> session;
  Bumped() {
    proc =
        *bench::parse_procedure(test::read_file(test::source_dir() / "fixtures/procedures/paper.yaml"), "paper.yaml");
    bench::SimBenchOptions o;
    o.nodes = 2;
    bench = std::move(*bench::SimBench::create(o));
    session.emplace(std::move(*bench::Session::create(tmp.path() / "s", {{"procedure", "paper"}})));
  }
  // Knocks the bracket 2° during y_up's capture, `times` times.
  Expected<void> run(int times) {
    int bumps = 0;
    return bench::run_steps(proc, *bench, *session, [&](const bench::RunEvent& e) {
      const auto* reading = std::get_if<bench::CaptureReading>(&e);
      if (reading && reading->step == "y_up" && bumps < times) {
        ++bumps;
        bench->set_world(
            Eigen::AngleAxisd(2.0 * bumps / 57.29577951308232, Eigen::Vector3d::UnitX()) * Eigen::Vector3d::UnitY(),
            Eigen::Vector3d::Zero());
      }
    });
  }
};
}  // namespace

TEST(Run, ANodeBumpedDuringACaptureIsMeasuredAndCapturedAgain) {
  Bumped b;
  ASSERT_TRUE(b.run(1));
  for (const auto& r : b.session->journal()) {
    if (r["step"] != "y_up") continue;
    EXPECT_EQ(r["recaptures"], 1) << r.dump();
    // The reference is where the bracket ended up (2° about x from +Y), not where it was.
    const Eigen::Vector3d ref(r["reference"]["static"][0].get<double>(), r["reference"]["static"][1].get<double>(),
                              r["reference"]["static"][2].get<double>());
    const Eigen::Vector3d now =
        Eigen::AngleAxisd(2.0 / 57.29577951308232, Eigen::Vector3d::UnitX()) * Eigen::Vector3d::UnitY();
    EXPECT_LT(std::acos(std::min(1.0, ref.dot(now))) * 57.3, 0.05);
  }
}

TEST(Run, ANodeThatNeverKeepsStillIsAnError) {
  Bumped b;
  auto r = b.run(1000);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find(
                "ERROR in step 'y_up' (pose, line 16): node SIM0001 did not keep still: its gravity moved "),
            std::string::npos)
      << r.error().message;
  EXPECT_NE(r.error().message.find("° during the capture (allowed 0.020° + "), std::string::npos) << r.error().message;
  EXPECT_NE(r.error().message.find("° of noise) for 30 s"), std::string::npos) << r.error().message;
}

// The closing line names what to do per node and a report command that works
// as printed: beside the session (a finished session is read-only), titled by
// the session's name even when --out ends in a slash.
TEST(Run, TheClosingLinesNameEachNodesNextStepAndAReportCommandThatWorks) {
  test::TempDir tmp;
  const std::string out = (tmp.path() / "s1").string() + "/";
  auto r = test::run_calbench(fmt::format("run full-short --sim 2 --seed 3 --out '{}'", out));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("node SIM0001: PASS — flash SIM0001.calib.json (accel "), std::string::npos) << r.out;
  const std::string s1 = (tmp.path() / "s1").string();
  const std::string suggested = fmt::format("report {} --html {}.report.html", s1, s1);
  EXPECT_NE(r.out.find(fmt::format("session {} finished: 2 to flash, 0 to recalibrate, 0 to reject; the report: "
                                   "`calbench {}`",
                                   s1, suggested)),
            std::string::npos)
      << r.out;
  auto report = test::run_calbench(suggested);
  ASSERT_EQ(report.exit_code, 0) << report.err;
  EXPECT_NE(test::read_file(s1 + ".report.html").find("<h1>Calibration report — session s1</h1>"), std::string::npos);
  auto md = test::run_calbench(fmt::format("report '{}' --markdown", out));
  EXPECT_EQ(md.out.rfind("# Calibration report — session s1\n", 0), 0u) << md.out.substr(0, 80);
}

// Issue 27, item 3: an adaptive capture restarts the node's stream per chunk, and its sequence with it; the
// restart is not a loss. Simulated nodes lose nothing, so every `streams` event must say so.
TEST(Run, StreamsOfNodesThatLoseNothingCountNoLostFrames) {
  test::TempDir tmp;
  auto r = test::run_calbench(
      fmt::format("run full-short --sim 2 --json --store none --out '{}'", (tmp.path() / "s").string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::istringstream in(r.out);
  std::string line;
  int events = 0;
  while (std::getline(in, line)) {
    const auto j = json::parse(line, nullptr, false);
    if (j.is_discarded() || j.value("event", "") != "streams") continue;
    ++events;
    for (const auto& n : j["nodes"]) {
      EXPECT_EQ(n["lost"], 0) << line;
    }
  }
  EXPECT_GT(events, 20);
}
