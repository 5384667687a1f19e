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

RehearsalNodes::RehearsalNodes(int count, std::uint64_t seed, const Eigen::Matrix3d& node_to_fixture,
                               std::shared_ptr<core::BenchClock> clock)
    : node_to_fixture_(node_to_fixture) {
  const devices::sim::HostClock host = [clock] { return clock->now_s(); };
  for (auto& n : devices::sim::make_sim_nodes(count, seed, host)) {
    auto opt = n->options();
    opt.world = [this](double, Eigen::Vector3d& g, Eigen::Vector3d& w) {
      std::lock_guard lock(m_);
      g = gravity_;
      w = spin_axis_ * rate_dps_;
    };
    opt.temperature = [this](double) {
      std::lock_guard lock(m_);
      return temp_c_;
    };
    nodes_.push_back(std::make_shared<devices::sim::SimNode>(opt, host));
  }
}

std::vector<std::unique_ptr<devices::nodes::NodeLink>> RehearsalNodes::links() {
  std::vector<std::unique_ptr<devices::nodes::NodeLink>> out;
  for (auto& n : nodes_) out.push_back(n->link());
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
