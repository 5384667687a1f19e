// The engine on an in-process fake bench: no Modbus and no simulated
// operator — instruments that answer at once with what was placed, nodes from
// the simulator that feel it. The engine cannot tell it from the others.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <mutex>

#include "bench/engine/engine.hpp"
#include "bench/procedure/procedure.hpp"
#include "core/clock.hpp"
#include "devices/sim/sim_node.hpp"
#include "tests/support.hpp"

using namespace calbench;
using namespace calbench::bench;

namespace {

// What the nodes feel: set by the fakes below, read by the nodes.
struct World {
  std::mutex m;
  Eigen::Vector3d gravity = Eigen::Vector3d::UnitZ(), spin_axis = Eigen::Vector3d::Zero();
  double rate_dps = 0;
};

class FakeInclinometer : public Inclinometer {
 public:
  explicit FakeInclinometer(World& w) : w_(w) {}
  Expected<devices::StableTilt> read_stable(int samples, std::chrono::milliseconds) override {
    std::lock_guard lock(w_.m);
    double x = 0, y = 0;
    gravity_to_tilt(w_.gravity, x, y);
    devices::StableTilt t;
    t.mean.x_deg = x;
    t.mean.y_deg = y;
    t.std_dev.x_deg = 0;
    t.std_dev.y_deg = 0;
    t.samples = samples;
    ++reads;
    return t;
  }
  int reads = 0;

 private:
  World& w_;
};

class FakeTurntable : public Turntable {
 public:
  explicit FakeTurntable(World& w) : w_(w) {}
  Expected<void> set_rate(double dps) override {
    std::lock_guard lock(w_.m);
    w_.rate_dps = dps;
    rates.push_back(dps);
    return {};
  }
  Expected<void> stop() override { return set_rate(0); }
  Expected<devices::TurntableState> wait_stable(double target, const devices::SettleOptions&) override {
    devices::TurntableState s;
    s.rate_dps = target;
    s.running = target != 0;
    return s;
  }
  Expected<devices::TurntableState> read() override {
    std::lock_guard lock(w_.m);
    devices::TurntableState s;
    s.rate_dps = reading ? reading(w_.rate_dps, reads) : w_.rate_dps;
    s.running = w_.rate_dps != 0;
    ++reads;
    return s;
  }
  std::vector<double> rates;
  // What a read says, given the true rate and how many reads came before (default: the truth).
  std::function<double(double, int)> reading;
  int reads = 0;

 private:
  World& w_;
};

class FakeBench : public Bench {
 public:
  // `reply_delay_ms`: the second node's clock exchanges answer that much slower than they ask.
  explicit FakeBench(double reply_delay_ms = 0)
      : clock_(std::make_shared<core::VirtualClock>()), inclinometer_(world_), turntable_(world_) {
    auto c = clock_;
    for (auto& n : devices::sim::make_sim_nodes(2, 9, [c] { return c->now_s(); })) {
      auto o = n->options();
      if (!nodes_.empty()) o.reply_delay_ms = reply_delay_ms;
      o.world = [this](double, Eigen::Vector3d& g, Eigen::Vector3d& w) {
        std::lock_guard lock(world_.m);
        g = world_.gravity;
        w = world_.spin_axis * world_.rate_dps;
      };
      nodes_.push_back(std::make_shared<devices::sim::SimNode>(o, [c] { return c->now_s(); }));
      links_.push_back(nodes_.back()->link());
      streams_.push_back(std::make_unique<devices::nodes::UsbNodeStream>(*links_.back()));
    }
  }
  std::shared_ptr<core::BenchClock> clock() override { return clock_; }
  Inclinometer& inclinometer() override { return inclinometer_; }
  Turntable& turntable() override { return turntable_; }
  std::vector<devices::nodes::NodeStream*> streams() override {
    std::vector<devices::nodes::NodeStream*> out;
    for (auto& l : streams_) out.push_back(l.get());
    return out;
  }
  int rate_hz() const override { return 200; }
  Expected<void> place(const Placement& where) override {
    std::lock_guard lock(world_.m);
    world_.spin_axis = where.spin_axis;
    world_.gravity = where.spin_axis.squaredNorm() > 0 ? where.spin_axis : where.gravity.normalized();
    ++placements;
    return {};
  }
  Expected<void> prompt(const std::string&, const std::string&) override { return {}; }

  int placements = 0;
  World world_;
  std::shared_ptr<core::VirtualClock> clock_;
  FakeInclinometer inclinometer_;
  FakeTurntable turntable_;
  std::vector<std::shared_ptr<devices::sim::SimNode>> nodes_;
  std::vector<std::unique_ptr<devices::nodes::NodeLink>> links_;
  std::vector<std::unique_ptr<devices::nodes::NodeStream>> streams_;
};

constexpr const char* kProcedure =
    "procedure: fake\n"
    "steps:\n"
    "  - prompt: \"clamp the nodes\"\n"
    "  - pose: {name: z_up, gravity: [0, 0, 1], limits: {noise_counts: {max: 50}}}\n"
    "  - capture: {seconds: 0.5}\n"
    "  - spin: {name: spin_z, rate_dps: 90, axis: z}\n"
    "  - capture: {seconds: 0.5}\n"
    "  - rotate: {name: turn_z, turns: 1, rate_dps: 180, axis: z}\n"
    "  - verify: {name: quiet, text: \"noise\", limits: {noise_counts: {max: 50}}}\n";

}  // namespace

TEST(EnginePlugs, AProcedureRunsOnInProcessFakeInstruments) {
  test::TempDir tmp;
  auto proc = parse_procedure(kProcedure, "fake.yaml");
  ASSERT_TRUE(proc) << proc.error().message;
  FakeBench b;
  auto session = Session::create(tmp.path() / "s", {{"procedure", "fake"}});
  ASSERT_TRUE(session) << session.error().message;
  ASSERT_TRUE(run_steps(*proc, b, *session, {})) << "the run failed";
  // Every step is journaled once, typed, with what the fakes reported.
  const auto& steps = session->steps();
  ASSERT_EQ(steps.size(), 5u);  // prompt, z_up, spin_z, turn_z, quiet (captures are part of their step)
  EXPECT_EQ(steps[1].step, "z_up");
  ASSERT_TRUE(steps[1].reference);
  EXPECT_EQ(steps[1].reference->kind, calib::ReferenceKind::static_known);
  EXPECT_NEAR(steps[1].reference->value.z(), 1.0, 1e-12);  // the fake inclinometer saw the pose exactly
  EXPECT_EQ(steps[1].samples, (std::vector<std::size_t>{100, 100}));
  EXPECT_EQ(steps[2].reference->kind, calib::ReferenceKind::rate);
  EXPECT_NEAR(steps[2].reference->value.z(), 90, 1e-12);
  EXPECT_EQ(steps[3].reference->kind, calib::ReferenceKind::rotation);
  EXPECT_NEAR(steps[3].reference->value.z(), 180 * 399 / 200.0, 0.01);  // 400 samples: 399 intervals at 180 °/s
  EXPECT_FALSE(steps[1].truth) << "no simulation hooks: no truth";
  ASSERT_TRUE(steps[4].checks);
  EXPECT_EQ(steps[4].checks->size(), 2u);  // one list per node
  for (const auto& [serial, verdicts] : *steps[4].checks) {
    ASSERT_EQ(verdicts.size(), 1u) << serial;
    EXPECT_EQ(verdicts[0].verdict, "PASS") << serial;
  }
  // The table was driven and stopped after each spin; nothing else moved it.
  EXPECT_EQ(b.turntable_.rates, (std::vector<double>{90, 0, 180, 0}));
  EXPECT_EQ(b.placements, 3);
  EXPECT_GE(b.inclinometer_.reads, 2);  // settled: two still windows in a row
}

// Two nodes' clocks are aligned only to a sync's accuracy. A rotation's
// reference is the angle turned over a node's own samples, so a sync that
// stamps the second node's samples 60 ms off must not lengthen it (it did:
// by 60 ms, 10.8° at 180 °/s, when it was the span of all nodes together).
TEST(EnginePlugs, ARotationsReferenceIsTheAngleOverEachNodesOwnSamples) {
  test::TempDir tmp;
  auto proc = parse_procedure(kProcedure, "fake.yaml");
  ASSERT_TRUE(proc) << proc.error().message;
  FakeBench b(120);  // the second node's sync errs by half of it
  auto session = Session::create(tmp.path() / "s", {{"procedure", "fake"}});
  ASSERT_TRUE(session) << session.error().message;
  ASSERT_TRUE(run_steps(*proc, b, *session, {}));
  const auto& turn = session->steps()[3];
  ASSERT_EQ(turn.step, "turn_z");
  EXPECT_NEAR(turn.reference->value.z(), 180 * 399 / 200.0, 0.01);
  // The skew is there: the two nodes' first samples are stamped about 60 ms apart.
  std::vector<double> first;
  for (const auto& serial : {"SIM0001", "SIM0002"}) {
    const auto csv = test::read_file(tmp.path() / "s/captures/turn_z" / (std::string(serial) + ".csv"));
    const auto line = csv.substr(csv.find('\n') + 1);
    first.push_back(std::stod(line.substr(line.find(',') + 1)));
  }
  EXPECT_NEAR(std::abs(first[0] - first[1]), 0.060, 0.005);
}

TEST(EnginePlugs, APoseThatIsNeverReachedIsAskedAgainThenAnError) {
  test::TempDir tmp;
  auto proc = parse_procedure(
      "procedure: fake\nsteps:\n  - pose: {name: tilted, gravity: [0, 0.5, 0.866], tolerance_deg: 0.5}\n"
      "  - capture: {seconds: 0.5}\n",
      "fake.yaml");
  ASSERT_TRUE(proc) << proc.error().message;
  // A bracket that always lands flat: the inclinometer says 30° off.
  class FlatBench : public FakeBench {
   public:
    Expected<void> place(const Placement& where) override {
      Placement flat = where;
      flat.gravity = Eigen::Vector3d::UnitZ();
      corrections.push_back(where.correction);
      return FakeBench::place(flat);
    }
    std::vector<std::string> corrections;
  } b;
  auto session = Session::create(tmp.path() / "s", {{"procedure", "fake"}});
  ASSERT_TRUE(session);
  RunOptions o;
  o.pose_attempts = 2;
  auto r = run_steps(*proc, b, *session, {}, {}, {}, o);
  ASSERT_FALSE(r);
  EXPECT_EQ(
      r.error().message,
      "ERROR in step 'tilted' (pose, line 3): the pose is not reached: the bracket is 30.00° from the wanted pose "
      "(tolerance 0.50°); adjust it");
  ASSERT_EQ(b.corrections.size(), 2u);  // asked twice, the second time with how far it missed
  EXPECT_EQ(b.corrections[0], "");
  EXPECT_EQ(b.corrections[1], "the bracket is 30.00° from the wanted pose (tolerance 0.50°); adjust it");
  o.pose_attempts = 0;
  EXPECT_EQ(run_steps(*proc, b, *session, {}, {}, {}, o).error().message, "pose attempts 0 must be 1-100");
}

// ±100 and 200 deg/s about z, then 100 about x: the table goes from one z rate to
// the next without stopping, and each spin's reference is the mean of the table's
// readings over the hold and the capture.
TEST(EnginePlugs, ASweepKeepsTheTableTurningAndTheReferenceIsTheMeanOverTheCapture) {
  test::TempDir tmp;
  auto proc = parse_procedure(
      "procedure: fake\nsteps:\n"
      "  - spin: {name: z_100, rate_dps: 100, axis: z}\n  - capture: {seconds: 0.5}\n"
      "  - spin: {name: z_200, rate_dps: 200, axis: z}\n  - capture: {seconds: 0.5}\n"
      "  - spin: {name: x_100, rate_dps: 100, axis: x}\n  - capture: {seconds: 0.5}\n",
      "fake.yaml");
  ASSERT_TRUE(proc) << proc.error().message;
  FakeBench b;
  b.turntable_.reading = [](double rate, int) { return rate + 0.3; };  // reads 0.3 deg/s high, within tolerance
  auto session = Session::create(tmp.path() / "s", {{"procedure", "fake"}});
  ASSERT_TRUE(session);
  ASSERT_TRUE(run_steps(*proc, b, *session, {}));
  EXPECT_EQ(b.turntable_.rates, (std::vector<double>{100, 200, 0, 100, 0}));
  // A capture of 0.5 s read every 50 ms: about 10 readings of rate + 0.3 and the hold's mean (the fake's: the rate).
  const int per_capture = b.turntable_.reads / 3;
  EXPECT_GE(per_capture, 8);
  EXPECT_LE(per_capture, 11);
  const double want = 0.3 * per_capture / (per_capture + 1.0);
  const auto& steps = session->steps();
  ASSERT_EQ(steps.size(), 3u);
  EXPECT_NEAR(steps[0].reference->value.z(), 100 + want, 0.3 / 50);
  EXPECT_NEAR(steps[1].reference->value.z(), 200 + want, 0.3 / 50);
  EXPECT_NEAR(steps[2].reference->value.x(), 100 + want, 0.3 / 50);
  for (const auto& s : steps) EXPECT_EQ(s.recaptures, 0) << s.step;
}

TEST(EnginePlugs, ATableThatLeavesItsRateDuringTheCaptureIsCapturedAgainThenAnError) {
  test::TempDir tmp;
  auto proc = parse_procedure(
      "procedure: fake\nsteps:\n"
      "  - spin: {name: z_100, rate_dps: 100, axis: z, settle: {timeout_s: 2}}\n  - capture: {seconds: 0.5}\n",
      "fake.yaml");
  ASSERT_TRUE(proc) << proc.error().message;
  {
    FakeBench b;
    b.turntable_.reading = [](double rate, int n) { return n == 3 ? rate - 2 : rate; };  // one bad reading
    auto session = Session::create(tmp.path() / "once", {{"procedure", "fake"}});
    ASSERT_TRUE(session);
    ASSERT_TRUE(run_steps(*proc, b, *session, {}));
    EXPECT_EQ(session->steps()[0].recaptures, 1);
    EXPECT_NEAR(session->steps()[0].reference->value.z(), 100, 1e-9);   // the bad reading is not in it
    EXPECT_EQ(b.turntable_.rates, (std::vector<double>{100, 100, 0}));  // settled again, then stopped
  }
  FakeBench b;
  b.turntable_.reading = [](double rate, int) { return rate - 2; };  // never within 0.5 deg/s
  auto session = Session::create(tmp.path() / "never", {{"procedure", "fake"}});
  ASSERT_TRUE(session);
  auto r = run_steps(*proc, b, *session, {});
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().message,
            "ERROR in step 'z_100' (spin, line 3): the turntable did not hold 100 deg/s while the nodes were "
            "captured: it read 98.000 deg/s (tolerance 0.5 deg/s) for 2 s");
  EXPECT_EQ(b.turntable_.rates.back(), 0);  // the table stopped
}
