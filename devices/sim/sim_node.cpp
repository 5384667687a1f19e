#include "devices/sim/sim_node.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <thread>

namespace calbench::devices::sim {
using namespace nodes;

HostClock steady_host_clock() {
  const auto t0 = std::chrono::steady_clock::now();
  return [t0] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
}

SimNode::SimNode(SimNodeOptions options, HostClock clock)
    : opt_(std::move(options)), clock_(std::move(clock)), rng_(opt_.seed) {
  if (!opt_.world)
    opt_.world = [](double, Eigen::Vector3d& g, Eigen::Vector3d& w) {
      g = Eigen::Vector3d::UnitZ();
      w.setZero();
    };
}

double SimNode::delay_s() {
  std::exponential_distribution<double> e(1.0 / std::max(1e-9, opt_.delay_jitter_ms));
  return (opt_.delay_min_ms + (opt_.delay_jitter_ms > 0 ? e(rng_) : 0.0)) * 1e-3;
}

class SimNodeLink : public NodeLink {
 public:
  explicit SimNodeLink(SimNode* n) : n_(n) {}
  Expected<Identity> identity() override {
    if (auto e = gone()) return tl::unexpected(*e);
    const auto& t = n_->opt_.truth;
    Identity id;
    id.serial = t.serial;
    id.model = t.model;
    id.firmware = t.firmware;
    id.adc_bits = 12;
    id.accel = {t.accel_datasheet.sensitivity, t.accel_datasheet.offset};
    id.gyro = {t.gyro_datasheet.sensitivity, t.gyro_datasheet.offset};
    // Through the wire format, as the USB driver would see it.
    auto back = decode_identity(encode_identity(id));
    if (back) back->serial = id.serial;
    return back;
  }
  Expected<ClockExchange> exchange_clock() override {
    if (auto e = gone()) return tl::unexpected(*e);
    ClockExchange x;
    x.host_send_s = n_->clock_();
    const double at_node = x.host_send_s + n_->delay_s();
    const auto ticks =
        static_cast<std::uint32_t>(static_cast<std::uint64_t>(std::floor(n_->opt_.clock.node_time(at_node) * 1e6)));
    x.node_s = unwrap_.unwrap(ticks) * 1e-6;
    x.host_receive_s = at_node + n_->delay_s() + n_->opt_.reply_delay_ms * 1e-3;
    return x;
  }
  Expected<void> start(int rate_hz) override {
    if (auto e = gone()) return tl::unexpected(*e);
    if (rate_hz < 1 || rate_hz > 10000)
      return fail(ErrorKind::invalid_input, fmt::format("{}: rate {} Hz out of 1-10000", describe(), rate_hz));
    n_->streaming_ = true;
    n_->rate_hz_ = rate_hz;
    n_->start_node_s_ = n_->opt_.clock.node_time(n_->clock_());
    n_->next_ = 0;
    return {};
  }
  Expected<void> stop() override {
    if (auto e = gone()) return tl::unexpected(*e);
    n_->streaming_ = false;
    return {};
  }
  Expected<std::vector<std::uint8_t>> receive(std::chrono::milliseconds timeout) override {
    if (auto e = gone()) return tl::unexpected(*e);
    std::vector<std::uint8_t> out;
    if (!n_->streaming_) return out;
    const double now = n_->clock_();
    const auto& truth = n_->opt_.truth;
    // Emit every sample whose node time has come and whose delayed arrival is past.
    while (true) {
      const double node_s = n_->start_node_s_ + static_cast<double>(n_->next_) / n_->rate_hz_;
      const double host_s = n_->opt_.clock.host_time(node_s);
      if (host_s + n_->opt_.delay_min_ms * 1e-3 > now) break;
      Eigen::Vector3d g, w;
      if (n_->opt_.sample_lag_s == 0)
        n_->opt_.world(host_s, g, w);
      else if (n_->opt_.lagged_world)
        n_->opt_.lagged_world(host_s, n_->opt_.sample_lag_s, g, w);
      else
        n_->opt_.world(host_s - n_->opt_.sample_lag_s, g, w);
      const double temp = n_->opt_.temperature ? n_->opt_.temperature(host_s) : truth.accel.thermal.reference_c;
      const double x = n_->hysteresis_.update(temp);
      Eigen::Vector3d drift_a, drift_g;
      n_->noise_.next(truth, n_->rate_hz_, drift_a, drift_g);
      const Eigen::Vector3d a = truth.accel.sample(g, n_->rng_, temp, x, drift_a),
                            r = truth.gyro.sample(w, n_->rng_, temp, x, drift_g);
      Sample s;
      s.seq = static_cast<std::uint16_t>(n_->next_);
      s.node_ticks = static_cast<std::uint32_t>(static_cast<std::uint64_t>(std::llround(node_s * 1e6)));
      for (int i = 0; i < 3; ++i) {
        s.raw[static_cast<std::size_t>(i)] = static_cast<std::int16_t>(a[i]);
        s.raw[static_cast<std::size_t>(3 + i)] = static_cast<std::int16_t>(r[i]);
      }
      s.temp_centi_c = static_cast<std::int16_t>(std::clamp(std::lround(temp * 100), -32768l, 32767l));
      const auto f = encode_frame(s);
      out.insert(out.end(), f.begin(), f.end());
      ++n_->next_;
    }
    if (out.empty() && timeout.count() > 0)
      std::this_thread::sleep_for(std::min(timeout, std::chrono::milliseconds(1)));
    return out;
  }
  std::string describe() const override { return fmt::format("node {} (simulated)", n_->opt_.truth.serial); }

 private:
  std::optional<Error> gone() const {
    if (n_->unplugged_) return Error{ErrorKind::connection, fmt::format("{}: unplugged", describe())};
    return std::nullopt;
  }
  SimNode* n_;
  TickUnwrapper unwrap_;
};

std::unique_ptr<NodeLink> SimNode::link() {
  return std::make_unique<SimNodeLink>(this);
}

std::vector<std::shared_ptr<SimNode>> make_sim_nodes(int count, std::uint64_t seed, HostClock clock, bool hysteresis) {
  std::vector<std::shared_ptr<SimNode>> out;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int i = 0; i < count; ++i) {
    SimNodeOptions o;
    o.truth = paper_node(seed * 1000 + static_cast<std::uint64_t>(i), fmt::format("SIM{:04}", i + 1));
    draw_thermal(o.truth, seed * 1000 + static_cast<std::uint64_t>(i), hysteresis);
    draw_noise(o.truth, seed * 1000 + static_cast<std::uint64_t>(i));
    o.clock.offset_s = 100 + 50 * u(rng);  // nodes booted at different times
    o.clock.drift_ppm = 50 * u(rng);
    o.seed = seed * 7919 + static_cast<std::uint64_t>(i);
    out.push_back(std::make_shared<SimNode>(o, clock));
  }
  return out;
}

}  // namespace calbench::devices::sim
