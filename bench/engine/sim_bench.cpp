#include "bench/engine/sim_bench.hpp"

#include <cmath>
#include <numbers>

#include <fmt/format.h>

#include "bench/instrument_options.hpp"

namespace calbench::bench {

namespace {
constexpr double kDeg = 180.0 / std::numbers::pi;
}

void gravity_to_tilt(const Eigen::Vector3d& g, double& x_deg, double& y_deg) {
  const Eigen::Vector3d n = g.normalized();
  x_deg = std::atan2(n[1], n[2]) * kDeg;
  y_deg = std::atan2(-n[0], std::hypot(n[1], n[2])) * kDeg;
}

Eigen::Vector3d tilt_to_gravity(double x_deg, double y_deg) {
  const double r = x_deg / kDeg, p = y_deg / kDeg;
  return Eigen::Vector3d(-std::sin(p), std::cos(p) * std::sin(r), std::cos(p) * std::cos(r));
}

Expected<std::unique_ptr<SimBench>> SimBench::create(const SimBenchOptions& o) {
  auto b = std::unique_ptr<SimBench>(new SimBench());
  b->options = o;
  b->clock = std::make_shared<devices::VirtualClock>(0);
  auto ip = load_profile(o.inclinometer);
  if (!ip) return tl::unexpected(ip.error());
  auto tp = load_profile(o.turntable);
  if (!tp) return tl::unexpected(tp.error());
  b->inclinometer_sim = std::make_shared<devices::sim::SimInclinometer>(*ip, devices::sim::InclinometerWorld{0, 0}, o.seed, b->clock);
  b->turntable_sim = std::make_shared<devices::sim::SimTurntable>(*tp, o.seed + 1, b->clock);
  if (b->turntable_sim->unit() == b->inclinometer_sim->unit()) b->turntable_sim->set_unit(b->inclinometer_sim->unit() + 1);
  b->server = std::make_unique<devices::sim::ModbusServer>(
      std::vector<std::shared_ptr<devices::sim::SimDevice>>{b->inclinometer_sim, b->turntable_sim});
  auto port = b->server->listen_tcp("127.0.0.1", 0);
  if (!port) return tl::unexpected(port.error());
  b->server->start();
  const auto uri = *devices::modbus::parse_port(fmt::format("tcp://127.0.0.1:{}", *port));
  auto incl = devices::Inclinometer::open(*ip, uri, devices::modbus::ClientOptions::within(std::chrono::seconds(1), 2, b->inclinometer_sim->unit()), b->clock);
  if (!incl) return tl::unexpected(incl.error());
  b->inclinometer.emplace(std::move(*incl));
  auto table = devices::Turntable::open(*tp, uri, devices::modbus::ClientOptions::within(std::chrono::seconds(1), 2, b->turntable_sim->unit()), b->clock);
  if (!table) return tl::unexpected(table.error());
  b->turntable = std::move(*table);
  auto* self = b.get();
  b->nodes = devices::sim::make_sim_nodes(o.nodes, o.seed, [self] { return self->clock->now_s(); });
  // The nodes feel the bench's world: rebuild them with the world function.
  std::vector<std::shared_ptr<devices::sim::SimNode>> rebuilt;
  for (auto& n : b->nodes) {
    auto opt = n->options();
    opt.world = [self](double, Eigen::Vector3d& g, Eigen::Vector3d& w) {
      std::lock_guard lock(self->m_);
      g = self->gravity_;
      w = self->spin_axis_.squaredNorm() > 0 ? Eigen::Vector3d(self->spin_axis_ * self->turntable_sim->true_rate_dps())
                                              : Eigen::Vector3d::Zero();
    };
    rebuilt.push_back(std::make_shared<devices::sim::SimNode>(opt, [self] { return self->clock->now_s(); }));
  }
  b->nodes = std::move(rebuilt);
  for (auto& n : b->nodes) b->links.push_back(n->link());
  return b;
}

SimBench::~SimBench() {
  if (turntable) (void)turntable->stop();
  if (server) server->stop();
}

void SimBench::place(const Eigen::Vector3d& gravity, const Eigen::Vector3d& spin_axis) {
  {
    std::lock_guard lock(m_);
    gravity_ = gravity.normalized();
    spin_axis_ = spin_axis;
  }
  double x = 0, y = 0;
  gravity_to_tilt(gravity, x, y);
  inclinometer_sim->set_tilt(x, y);
}

void SimBench::reseed(std::uint64_t step) {
  const std::uint64_t base = options.seed * 1000003ull + step * 7919ull;
  inclinometer_sim->reseed(base + 1);
  for (std::size_t i = 0; i < nodes.size(); ++i) nodes[i]->reseed(base + 17 + i);
}

}  // namespace calbench::bench
