// The real drivers against the simulated instruments, over Modbus TCP and over
// Modbus RTU on a pseudo-terminal, for every profile.
#include <gtest/gtest.h>

#include <chrono>
#include <thread>

#include "devices/instruments/inclinometer.hpp"
#include "devices/instruments/turntable.hpp"
#include "tests/sim_bench.hpp"

using namespace calbench;
using namespace calbench::devices;
using namespace std::chrono_literals;

namespace {
struct Case {
  std::string inclinometer, turntable, wire;
};
void PrintTo(const Case& c, std::ostream* os) {
  *os << c.inclinometer << " + " << c.turntable << " over " << c.wire;
}
std::string name(const ::testing::TestParamInfo<Case>& i) {
  std::string n = i.param.inclinometer + "_" + i.param.turntable + "_" + i.param.wire;
  for (auto& c : n)
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  return n;
}
}  // namespace

class Drivers : public ::testing::TestWithParam<Case> {};

TEST_P(Drivers, InclinometerReadsTheTrueTilt) {
  const auto& c = GetParam();
  test::SimBench sim(c.inclinometer, c.turntable, 12.5, -3.25);
  auto port = modbus::parse_port(c.wire == "tcp" ? sim.tcp() : sim.rtu(), sim.inclinometer->profile().serial);
  ASSERT_TRUE(port);
  modbus::ClientOptions o;
  o.unit = sim.inclinometer->unit();
  auto dev = Inclinometer::open(sim.inclinometer->profile(), *port, o, core::real_clock());
  ASSERT_TRUE(dev) << dev.error().message;
  auto stable = dev->read_stable(20, 1ms);
  ASSERT_TRUE(stable) << stable.error().message;
  const auto& sp = sim.inclinometer->profile().simulation;
  // Within the instrument's accuracy plus what the noise leaves on a 20-sample mean.
  const double tol = sp.accuracy_deg + 4 * sp.noise_deg / std::sqrt(20.0) + 0.01;
  ASSERT_TRUE(stable->mean.x_deg);
  EXPECT_NEAR(*stable->mean.x_deg, 12.5, tol);
  if (sim.inclinometer->profile().reg("y_deg")) {
    EXPECT_NEAR(*stable->mean.y_deg, -3.25, tol);
  } else {
    EXPECT_FALSE(stable->mean.y_deg);
  }
  EXPECT_LT(*stable->std_dev.x_deg, 5 * sp.noise_deg + 0.01);
  if (sim.inclinometer->profile().reg("temperature_c")) {
    EXPECT_NEAR(*stable->mean.temperature_c, sp.temperature_c, 0.5);
  }
}

TEST_P(Drivers, TurntableTurnsSettlesAndStops) {
  const auto& c = GetParam();
  test::SimBench sim(c.inclinometer, c.turntable, 0, 0);
  auto port = modbus::parse_port(c.wire == "tcp" ? sim.tcp() : sim.rtu(), sim.turntable->profile().serial);
  ASSERT_TRUE(port);
  modbus::ClientOptions o;
  o.unit = sim.turntable->unit();
  auto dev = Turntable::open(sim.turntable->profile(), *port, o, core::real_clock());
  ASSERT_TRUE(dev) << dev.error().message;
  auto& tt = **dev;
  // -120 deg/s: a whole number of rpm for the rpm drive, so both drives can hit it.
  ASSERT_TRUE(tt.set_rate(-120));
  SettleOptions so;
  so.tolerance_dps = 1.0;
  so.hold = 300ms;
  // Generous: a drive without a speed register (the Leadshine) is read by its
  // differentiated position, which a loaded host's late polls make jumpy, so a
  // 300 ms hold may take several tries (CI saw 5 s run out at -119.84 °/s).
  so.timeout = 30s;
  auto s = tt.wait_stable(-120, so);
  ASSERT_TRUE(s) << s.error().message;
  EXPECT_NEAR(s->rate_dps, -120, 1.0);
  EXPECT_TRUE(s->running);
  EXPECT_FALSE(s->alarm);
  // The drive runs at the nearest rate its speed register can hold.
  EXPECT_NEAR(sim.turntable->true_rate_dps(), -120, tt.profile().turntable.from_device_speed(0.5) + 1e-9);
  // Position counts from the drive's zero and is not wrapped.
  EXPECT_LT(s->position_deg, -20);
  EXPECT_NEAR(s->turns, s->position_deg / 360, 1e-12);
  EXPECT_NEAR(s->position_deg, sim.turntable->true_position_deg(), 15);
  ASSERT_TRUE(tt.stop());
  std::this_thread::sleep_for(400ms);
  EXPECT_NEAR(sim.turntable->true_rate_dps(), 0, 1e-9);
  auto after = tt.read();
  ASSERT_TRUE(after);
  EXPECT_FALSE(after->running);
}

TEST_P(Drivers, AlarmIsReportedAndEndsSettling) {
  const auto& c = GetParam();
  test::SimBench sim(c.inclinometer, c.turntable, 0, 0);
  auto port = modbus::parse_port(c.wire == "tcp" ? sim.tcp() : sim.rtu(), sim.turntable->profile().serial);
  modbus::ClientOptions o;
  o.unit = sim.turntable->unit();
  auto dev = Turntable::open(sim.turntable->profile(), *port, o, core::real_clock());
  ASSERT_TRUE(dev);
  ASSERT_TRUE((*dev)->set_rate(60));
  sim.turntable->raise_alarm(0x30);
  SettleOptions so;
  so.timeout = 3s;
  auto s = (*dev)->wait_stable(60, so);
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error().kind, ErrorKind::device_exception);
  EXPECT_NE(s.error().message.find("turntable alarm 48 while settling at 60 deg/s"), std::string::npos)
      << s.error().message;
}

TEST(TurntableDriver, StopsWhenItGoesOutOfScope) {
  test::SimBench sim("witmotion-wt901c-485", "oriental-az", 0, 0);
  modbus::ClientOptions o;
  o.unit = sim.turntable->unit();
  {
    auto dev = Turntable::open(sim.turntable->profile(), *modbus::parse_port(sim.tcp()), o, core::real_clock());
    ASSERT_TRUE(dev);
    ASSERT_TRUE((*dev)->set_rate(100));
    std::this_thread::sleep_for(300ms);
    EXPECT_GT(std::abs(sim.turntable->true_rate_dps()), 10);
  }  // an error path that leaves the scope
  std::this_thread::sleep_for(400ms);
  EXPECT_NEAR(sim.turntable->true_rate_dps(), 0, 1e-9);
}

INSTANTIATE_TEST_SUITE_P(Profiles, Drivers,
                         ::testing::Values(Case{"witmotion-wt901c-485", "oriental-az", "tcp"},
                                           Case{"witmotion-wt901c-485", "oriental-az", "rtu"},
                                           Case{"witmotion-hwt9073-485", "leadshine-pr0", "tcp"},
                                           Case{"witmotion-hwt9073-485", "leadshine-pr0", "rtu"},
                                           Case{"balluff-bsi-r11a0", "oriental-az", "rtu"},
                                           Case{"balluff-bsi-r11a0", "leadshine-pr0", "tcp"}),
                         name);

TEST(VirtualClock, TheSimulatedBenchRunsOnSimulatedTime) {
  // One virtual clock for the simulated drive and the driver: settling a 2 s
  // hold takes no wall time, and the drive's position follows virtual time.
  auto clock = std::make_shared<core::VirtualClock>();
  auto profile = bench::load_profile("oriental-az");
  ASSERT_TRUE(profile);
  auto table = std::make_shared<devices::sim::SimTurntable>(*profile, 3, clock);
  devices::sim::ModbusServer server({table});
  auto port = server.listen_tcp("127.0.0.1", 0);
  ASSERT_TRUE(port);
  server.start();
  modbus::ClientOptions o;
  o.unit = table->unit();
  auto dev = Turntable::open(*profile, *modbus::parse_port("tcp://127.0.0.1:" + std::to_string(*port)), o, clock);
  ASSERT_TRUE(dev) << dev.error().message;
  ASSERT_TRUE((*dev)->set_rate(200));
  const double t0 = clock->now_s();
  SettleOptions so;
  so.tolerance_dps = 0.2;
  so.hold = 2s;
  so.timeout = 60s;
  auto s = (*dev)->wait_stable(200, so);
  ASSERT_TRUE(s) << s.error().message;
  const double elapsed = clock->now_s() - t0;
  // 200 deg/s at 600 deg/s² takes 1/3 s to reach, then the 2 s hold.
  EXPECT_GE(elapsed, 2.0 + 1.0 / 3 - 0.06);
  EXPECT_LT(elapsed, 2.0 + 1.0 / 3 + 0.2);
  // Position: the ramp's 200²/(2·600) = 33.3° plus 200 deg/s since.
  EXPECT_NEAR(table->true_position_deg(), 200.0 * 200 / 1200 + 200 * (clock->now_s() - t0 - 1.0 / 3), 1.0);
  ASSERT_TRUE((*dev)->stop());
  server.stop();
}

// Profiles share default unit ids; on one simulated bus each device moves to
// the next id no earlier device has, wrapping after 247.
TEST(SimBus, DevicesThatShareAUnitMoveToTheNextFreeOne) {
  auto clock = std::make_shared<core::VirtualClock>();
  auto profile = bench::load_profile("oriental-az");
  ASSERT_TRUE(profile);
  std::vector<std::shared_ptr<devices::sim::SimDevice>> bus;
  for (int unit : {5, 5, 6, 247, 247}) {
    bus.push_back(std::make_shared<devices::sim::SimTurntable>(*profile, 3, clock));
    bus.back()->set_unit(unit);
  }
  devices::sim::give_distinct_units(bus);
  std::vector<int> units;
  for (const auto& d : bus) units.push_back(d->unit());
  EXPECT_EQ(units, (std::vector<int>{5, 6, 7, 247, 1}));
}
