// Fault campaign: thousands of transactions against simulated instruments that
// drop, delay, corrupt and refuse replies and cut connections. No wrong value
// may ever come back, every failure must be a named error that says where, and
// no call may outlive its timeout bound. The figures are printed for the note.
#include <gtest/gtest.h>

#include <chrono>
#include <map>

#include "devices/modbus/client.hpp"
#include "tests/sim_bench.hpp"

using namespace calbench;
using namespace calbench::devices;
using Clock = std::chrono::steady_clock;

namespace {

void campaign(const std::string& wire) {
  devices::sim::FaultSpec f;
  f.drop = f.late = f.corrupt = f.exception = f.disconnect = 0.05;  // 5 % of every kind
  f.late_ms = 30;
  f.seed = 11;
  test::SimBench sim("witmotion-wt901c-485", "oriental-az", 12.5, -3.25, f);
  // A noiseless, exact instrument: every good reply has one right value.
  auto prof = sim.inclinometer->profile();
  prof.simulation.noise_deg = 0;
  prof.simulation.accuracy_deg = 0;
  auto exact = std::make_shared<devices::sim::SimInclinometer>(prof, devices::sim::InclinometerWorld{12.5, -3.25}, 1,
                                                               core::real_clock());
  exact->set_unit(9);
  devices::sim::ModbusServer server({exact}, f);
  auto port_no = server.listen_tcp("127.0.0.1", 0);
  ASSERT_TRUE(port_no);
  auto pty = server.open_rtu();
  ASSERT_TRUE(pty);
  server.start();
  const std::string uri = wire == "tcp" ? "tcp://127.0.0.1:" + std::to_string(*port_no) : "rtu:" + *pty;
  modbus::ClientOptions o;
  o.unit = 9;
  o.response_timeout = std::chrono::milliseconds(20);
  o.byte_timeout = std::chrono::milliseconds(10);
  o.retries = 2;
  o.backoff = std::chrono::milliseconds(2);
  auto client = modbus::ModbusClient::open(*modbus::parse_port(uri), o);
  ASSERT_TRUE(client) << client.error().message;

  const auto* x = prof.reg("x_deg");
  const auto* y = prof.reg("y_deg");
  const double want_x = x->decode(x->encode(std::vector<double>{12.5}));
  const double want_y = y->decode(y->encode(std::vector<double>{-3.25}));
  const auto bound = o.call_bound() + std::chrono::milliseconds(250);  // + scheduling slack
  std::map<ErrorKind, int> errors;
  int ok = 0, wrong = 0, unnamed = 0, over = 0;
  double worst_ms = 0;
  const int n = 2000;
  for (int i = 0; i < n; ++i) {
    const auto* reg = (i % 2) ? y : x;  // alternate: a late x reply read as y would be a wrong value
    const auto t0 = Clock::now();
    auto r = (*client)->read(modbus::FunctionCode::read_holding_registers, reg->address, 1);
    const auto dt = Clock::now() - t0;
    worst_ms = std::max(worst_ms, std::chrono::duration<double, std::milli>(dt).count());
    if (dt > bound) ++over;
    if (r) {
      ++ok;
      if (reg->decode(*r) != ((i % 2) ? want_y : want_x)) ++wrong;
    } else {
      ++errors[r.error().kind];
      if (r.error().message.find(uri) == std::string::npos || r.error().message.find("unit 9") == std::string::npos)
        ++unnamed;
    }
  }
  server.stop();
  const auto& st = server.stats();
  std::cout << "[campaign " << wire << "] " << n << " transactions, " << st.requests
            << " requests served; faults: " << st.dropped << " dropped, " << st.late << " late, " << st.corrupted
            << " corrupted, " << st.exceptions << " exceptions, " << st.disconnects << " disconnects\n"
            << "[campaign " << wire << "] " << ok << " good values, " << wrong << " wrong, failures:";
  for (auto [k, v] : errors) std::cout << " " << to_string(k) << "=" << v;
  std::cout << "; retries " << (*client)->stats().retries << ", reconnects " << (*client)->stats().reconnects
            << "; slowest call " << worst_ms << " ms (bound " << o.call_bound().count() << " ms)\n";
  EXPECT_EQ(wrong, 0);
  EXPECT_EQ(unnamed, 0);
  EXPECT_EQ(over, 0);
  EXPECT_GT(ok, n * 9 / 10);  // retries recover almost every fault
  EXPECT_GT(st.dropped + st.late + st.corrupted + st.exceptions, 200u);
  for (auto [k, v] : errors)
    EXPECT_TRUE(k == ErrorKind::timeout || k == ErrorKind::device_exception || k == ErrorKind::protocol ||
                k == ErrorKind::connection)
        << to_string(k);
}

}  // namespace

TEST(FaultCampaign, ModbusTcp) {
  campaign("tcp");
}
TEST(FaultCampaign, ModbusRtuOnAPty) {
  campaign("rtu");
}
