// The thermal chamber (issue 15, its first part): the simulated chamber's
// first-order lags against a step integrated by hand, and the driver over
// Modbus TCP on loopback — set points clamped to the bench's range, the soak,
// the error naming the chamber when it never settles, and the safe set point
// on the way out.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>

#include "bench/profiles.hpp"
#include "devices/instruments/chamber.hpp"
#include "devices/sim/instruments.hpp"
#include "devices/sim/modbus_server.hpp"

using namespace calbench;
using namespace calbench::devices;
using namespace std::chrono_literals;

namespace {

// The same lags by small Euler steps: an independent check of the closed form.
std::pair<double, double> by_hand(double set, double air, double node, double seconds, double ta, double tn) {
  const int n = 200000;
  const double dt = seconds / n;
  for (int i = 0; i < n; ++i) {
    const double da = (set - air) / ta, dn = (air - node) / tn;
    air += da * dt;
    node += dn * dt;
  }
  return {air, node};
}

struct ChamberOnLoopback {
  std::shared_ptr<core::VirtualClock> clock = std::make_shared<core::VirtualClock>();
  modbus::Profile profile;
  std::shared_ptr<sim::SimChamber> chamber;
  std::unique_ptr<sim::ModbusServer> server;
  std::string port;
  explicit ChamberOnLoopback(const std::string& model) {
    profile = *bench::load_profile(model);
    chamber = std::make_shared<sim::SimChamber>(profile, clock);
    server = std::make_unique<sim::ModbusServer>(std::vector<std::shared_ptr<sim::SimDevice>>{chamber});
    port = "tcp://127.0.0.1:" + std::to_string(*server->listen_tcp("127.0.0.1", 0));
    server->start();
  }
  ~ChamberOnLoopback() { server->stop(); }
  Expected<std::unique_ptr<Chamber>> open(const ChamberLimits& limits) {
    modbus::ClientOptions o;
    o.unit = chamber->unit();
    return Chamber::open(profile, *modbus::parse_port(port, profile.serial), o, limits, clock);
  }
};

}  // namespace

TEST(SimChamber, AirAndNodesFollowTheSetPointAsFirstOrderLags) {
  auto clock = std::make_shared<core::VirtualClock>();
  auto profile = bench::load_profile("watlow-ez-zone-pm");
  ASSERT_TRUE(profile) << profile.error().message;
  sim::SimChamber c(*profile, clock);
  EXPECT_DOUBLE_EQ(c.air_c(), 22);  // ambient
  // 45 °C as the controller's manual encodes it: 0x42340000, low word first, at 2160.
  const std::uint16_t sp[2] = {0x0000, 0x4234};
  ASSERT_FALSE(c.write(2160, sp));
  EXPECT_DOUBLE_EQ(c.set_point_c(), 45);
  clock->advance(120);  // one air time constant
  const auto [air, node] = by_hand(45, 22, 22, 120, 120, 300);
  EXPECT_NEAR(c.air_c(), 22 + 23 * (1 - std::exp(-1.0)), 1e-9);
  EXPECT_NEAR(c.air_c(), air, 1e-3);
  EXPECT_NEAR(c.node_c(), node, 1e-3);
  EXPECT_LT(c.node_c(), c.air_c());  // the nodes lag the air
  // The process value register says the air temperature.
  auto regs = c.read(modbus::FunctionCode::read_holding_registers, 360, 2);
  ASSERT_TRUE(std::holds_alternative<std::vector<std::uint16_t>>(regs));
  EXPECT_NEAR(profile->reg("process_value")->decode(std::get<std::vector<std::uint16_t>>(regs)), air, 1e-3);
}

TEST(Chamber, SetPointsAreClampedTheSoakEndsAndTheSafeSetPointIsLeft) {
  for (const std::string model : {"watlow-ez-zone-pm", "eurotherm-3200"}) {
    SCOPED_TRACE(model);
    ChamberOnLoopback bench(model);
    {
      auto ch = bench.open({10, 45, 25});
      ASSERT_TRUE(ch) << ch.error().message;
      auto set = (*ch)->set(60);  // above the bench's range
      ASSERT_TRUE(set) << set.error().message;
      EXPECT_DOUBLE_EQ(*set, 45);
      EXPECT_NEAR(bench.chamber->set_point_c(), 45, 0.05);
      SoakOptions so;
      so.tolerance_c = 0.5;
      so.hold = 60s;
      so.max_wait = 7200s;
      so.poll = 5s;
      const double t0 = bench.clock->now_s();
      auto soaked = (*ch)->wait_settled(45, so);
      ASSERT_TRUE(soaked) << soaked.error().message;
      EXPECT_NEAR(soaked->air_c, 45, 0.5);
      // Within 0.5 of a 23 °C step takes τ·ln(23 / 0.5) = 459 s, then the 60 s hold.
      EXPECT_NEAR(bench.clock->now_s() - t0, 120 * std::log(23 / 0.5) + 60, 10);
    }  // out of scope: the safe set point
    EXPECT_NEAR(bench.chamber->set_point_c(), 25, 0.05);
  }
}

TEST(Chamber, ASoakThatNeverSettlesIsAnErrorNamingTheChamber) {
  ChamberOnLoopback bench("watlow-ez-zone-pm");
  auto ch = bench.open({10, 45, 25});
  ASSERT_TRUE(ch) << ch.error().message;
  ASSERT_TRUE((*ch)->set(40));
  SoakOptions so;
  so.max_wait = 60s;  // far less than the chamber needs
  so.poll = 5s;
  auto r = (*ch)->wait_settled(40, so);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, ErrorKind::bench);
  EXPECT_NE(r.error().message.find(bench.port.substr(6)), std::string::npos) << r.error().message;
  EXPECT_NE(r.error().message.find("the chamber did not settle at 40 ± 0.5 °C within 60 s (it reads "),
            std::string::npos)
      << r.error().message;
  // Bad limits and a turntable profile are refused before anything is written.
  EXPECT_EQ(bench.open({30, 20, 25}).error().message,
            "the chamber's range 30..20 °C must be two numbers, the first below the second");
  EXPECT_EQ(bench.open({10, 45, 50}).error().message,
            "the chamber's safe set point 50 °C must be within its range 10..45 °C");
  auto table = bench::load_profile("oriental-az");
  EXPECT_NE(Chamber::open(*table, *modbus::parse_port(bench.port), {}, {}, bench.clock)
                .error()
                .message.find("profile oriental-az is a turntable, not a chamber"),
            std::string::npos);
}

// Run/stop where the profile has it (the Watlow's loop control mode): stopped,
// the air drifts back to ambient whatever the set point; the next set point
// runs the loop again. A profile without it (the Eurotherm) says so by name.
TEST(Chamber, AStoppedLoopLetsTheAirGoToAmbientAndASetPointRunsItAgain) {
  ChamberOnLoopback bench("watlow-ez-zone-pm");
  auto ch = bench.open({0, 60, 25});
  ASSERT_TRUE(ch) << ch.error().message;
  ASSERT_TRUE((*ch)->can_run_stop());
  ASSERT_TRUE((*ch)->set(45));
  bench.clock->advance(1200);  // ten air time constants
  auto warm = (*ch)->read();
  ASSERT_TRUE(warm) << warm.error().message;
  EXPECT_NEAR(warm->air_c, 45, 0.01);
  EXPECT_EQ(warm->running, true);
  auto stopped = (*ch)->stop();
  ASSERT_TRUE(stopped) << stopped.error().message;
  EXPECT_FALSE(bench.chamber->running());
  bench.clock->advance(120);  // one time constant toward ambient (22 °C)
  auto cooling = (*ch)->read();
  ASSERT_TRUE(cooling);
  EXPECT_EQ(cooling->running, false);
  EXPECT_NEAR(cooling->air_c, 22 + 23 * std::exp(-1.0), 0.01);
  EXPECT_NEAR(*cooling->set_point_c, 45, 0.01);  // the set point is kept, the loop is off
  ASSERT_TRUE((*ch)->set(30));
  EXPECT_TRUE(bench.chamber->running());
  bench.clock->advance(1200);
  EXPECT_NEAR((*ch)->read()->air_c, 30, 0.01);

  ChamberOnLoopback euro("eurotherm-3200");
  auto e = euro.open({0, 60, 25});
  ASSERT_TRUE(e);
  EXPECT_FALSE((*e)->can_run_stop());
  auto refused = (*e)->stop();
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().kind, ErrorKind::invalid_input);
  EXPECT_NE(refused.error().message.find(": profile eurotherm-3200 has no run/stop (it holds the chamber by its set "
                                         "point)"),
            std::string::npos)
      << refused.error().message;
  EXPECT_FALSE((*e)->read()->running);  // not known
}
