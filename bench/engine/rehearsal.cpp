#include "bench/engine/rehearsal.hpp"

namespace calbench::bench {

class RehearsalNodes::WatchedInclinometer : public Inclinometer {
 public:
  WatchedInclinometer(std::unique_ptr<Inclinometer> plug, RehearsalNodes& world)
      : plug_(std::move(plug)), world_(world) {}
  Expected<devices::StableTilt> read_stable(int samples, std::chrono::milliseconds interval) override {
    auto r = plug_->read_stable(samples, interval);
    if (r) world_.tilt_read(r->mean.x_deg.value_or(0), r->mean.y_deg.value_or(0));
    return r;
  }

 private:
  std::unique_ptr<Inclinometer> plug_;
  RehearsalNodes& world_;
};

class RehearsalNodes::WatchedTurntable : public Turntable {
 public:
  WatchedTurntable(std::unique_ptr<Turntable> plug, RehearsalNodes& world) : plug_(std::move(plug)), world_(world) {}
  Expected<void> set_rate(double dps) override {
    auto r = plug_->set_rate(dps);
    if (r) world_.rate_commanded(dps);
    return r;
  }
  Expected<void> stop() override {
    world_.rate_commanded(0);  // whatever the table answers, the nodes are told it stops
    return plug_->stop();
  }
  Expected<devices::TurntableState> wait_stable(double target_dps, const devices::SettleOptions& options) override {
    return plug_->wait_stable(target_dps, options);
  }
  Expected<devices::TurntableState> read() override { return plug_->read(); }

 private:
  std::unique_ptr<Turntable> plug_;
  RehearsalNodes& world_;
};

class RehearsalNodes::WatchedChamber : public Chamber {
 public:
  WatchedChamber(std::unique_ptr<Chamber> plug, RehearsalNodes& world) : plug_(std::move(plug)), world_(world) {}
  Expected<devices::ChamberReading> read() override { return seen(plug_->read()); }
  Expected<double> set(double celsius) override { return plug_->set(celsius); }
  Expected<devices::ChamberReading> wait_settled(double target_c, const devices::SoakOptions& options) override {
    return seen(plug_->wait_settled(target_c, options));
  }
  Expected<void> leave() override { return plug_->leave(); }
  bool was_set() const override { return plug_->was_set(); }
  const devices::ChamberLimits& limits() const override { return plug_->limits(); }

 private:
  Expected<devices::ChamberReading> seen(Expected<devices::ChamberReading> r) {
    if (r) world_.air_read(r->air_c);
    return r;
  }
  std::unique_ptr<Chamber> plug_;
  RehearsalNodes& world_;
};

Expected<std::unique_ptr<RehearsalNodes>> RehearsalNodes::create(const SimulatedNodeMix& mix, std::uint64_t seed,
                                                                 const Eigen::Matrix3d& node_to_fixture,
                                                                 std::shared_ptr<core::BenchClock> clock) {
  auto r = std::unique_ptr<RehearsalNodes>(new RehearsalNodes(node_to_fixture));
  auto* self = r.get();
  r->host_ = [clock] { return clock->now_s(); };
  const auto world = [self](double, Eigen::Vector3d& g, Eigen::Vector3d& w) {
    std::lock_guard lock(self->m_);
    g = self->gravity_;
    w = self->spin_axis_ * self->rate_dps_;
  };
  const auto temperature = [self](double) {
    std::lock_guard lock(self->m_);
    return self->temp_c_;
  };
  for (auto& n : devices::sim::make_sim_nodes(usb_nodes(mix), seed, r->host_)) {
    auto opt = n->options();
    opt.world = world;
    opt.temperature = temperature;
    r->nodes_.push_back(std::make_shared<devices::sim::SimNode>(opt, r->host_));
  }
  auto serial = make_serial_nodes(mix, seed, r->host_, world, temperature);
  if (!serial) return tl::unexpected(serial.error());
  r->serial_nodes_ = std::move(*serial);
  return r;
}

std::vector<std::unique_ptr<devices::nodes::NodeStream>> RehearsalNodes::streams() {
  std::vector<std::unique_ptr<devices::nodes::NodeStream>> out;
  for (auto& n : nodes_) {
    links_.push_back(n->link());
    out.push_back(std::make_unique<devices::nodes::UsbNodeStream>(*links_.back()));
  }
  for (auto& n : serial_nodes_) out.push_back(stream_of(*n, host_));
  return out;
}

std::unique_ptr<Inclinometer> RehearsalNodes::watch(std::unique_ptr<Inclinometer> plug) {
  return std::make_unique<WatchedInclinometer>(std::move(plug), *this);
}

std::unique_ptr<Turntable> RehearsalNodes::watch(std::unique_ptr<Turntable> plug) {
  return std::make_unique<WatchedTurntable>(std::move(plug), *this);
}

std::unique_ptr<Chamber> RehearsalNodes::watch(std::unique_ptr<Chamber> plug) {
  return std::make_unique<WatchedChamber>(std::move(plug), *this);
}

void RehearsalNodes::air_read(double celsius) {
  std::lock_guard lock(m_);
  temp_c_ = celsius;
}

void RehearsalNodes::placed(const Placement& where) {
  std::lock_guard lock(m_);
  if (where.spin_axis.squaredNorm() > 0) {
    spin_axis_ = where.spin_axis.normalized();
    gravity_ = spin_axis_;  // the axis turned about points up
  } else {
    spin_axis_ = Eigen::Vector3d::Zero();  // off the turntable; the inclinometer says where
  }
}

void RehearsalNodes::tilt_read(double x_deg, double y_deg) {
  std::lock_guard lock(m_);
  if (spin_axis_.squaredNorm() == 0)
    gravity_ = (node_to_fixture_.transpose() * tilt_to_gravity(x_deg, y_deg)).normalized();
}

void RehearsalNodes::rate_commanded(double dps) {
  std::lock_guard lock(m_);
  rate_dps_ = dps;
}

}  // namespace calbench::bench
