#pragma once
// A simulated inclinometer and turntable served for one test, stopped when the
// test ends. Binds only to 127.0.0.1.
#include <gtest/gtest.h>

#include <memory>
#include <string>

#include "bench/profiles.hpp"
#include "devices/sim/modbus_server.hpp"

namespace calbench::test {

struct SimBench {
  std::shared_ptr<devices::sim::SimInclinometer> inclinometer;
  std::shared_ptr<devices::sim::SimTurntable> turntable;
  std::unique_ptr<devices::sim::ModbusServer> server;
  int tcp_port = 0;
  std::string pty;

  SimBench(const std::string& incl_profile, const std::string& table_profile, double tilt_x, double tilt_y,
           const devices::sim::FaultSpec& faults = {}) {
    auto ip = bench::load_profile(incl_profile);
    auto tp = bench::load_profile(table_profile);
    EXPECT_TRUE(ip && tp);
    inclinometer = std::make_shared<devices::sim::SimInclinometer>(*ip, devices::sim::InclinometerWorld{tilt_x, tilt_y},
                                                                   5, core::real_clock());
    turntable = std::make_shared<devices::sim::SimTurntable>(*tp, 6, core::real_clock());
    if (turntable->unit() == inclinometer->unit()) turntable->set_unit(inclinometer->unit() + 1);
    server = std::make_unique<devices::sim::ModbusServer>(
        std::vector<std::shared_ptr<devices::sim::SimDevice>>{inclinometer, turntable}, faults);
    auto port = server->listen_tcp("127.0.0.1", 0);
    EXPECT_TRUE(port) << port.error().message;
    tcp_port = *port;
    auto p = server->open_rtu();
    EXPECT_TRUE(p) << p.error().message;
    pty = *p;
    server->start();
  }
  ~SimBench() { server->stop(); }

  std::string tcp() const { return "tcp://127.0.0.1:" + std::to_string(tcp_port); }
  std::string rtu() const { return "rtu:" + pty; }
};

}  // namespace calbench::test
