#include "devices/sim/sim_serial_node.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

namespace calbench::devices::sim {
using namespace nodes::serial;

NodeTruth serial_node_truth(const NodeProfile& p, std::uint64_t seed, const std::string& serial) {
  NodeTruth t = paper_node(seed, serial);
  t.model = p.model;
  t.firmware = "sim";
  // The paper's node: 409.6 counts/g and 2.73 counts/(°/s) about 2048 counts, 12 bits.
  auto rescale = [&](SensorTruth& s, const nodes::NodeDatasheet& ds, double paper_sensitivity, calib::Datasheet& out) {
    for (int i = 0; i < 3; ++i) {
      const double k = ds.sensitivity[i] / paper_sensitivity;
      s.sensitivity[i] *= k;
      s.offset[i] = ds.offset[i] + (s.offset[i] - 2048) * k;
    }
    const double k = ds.sensitivity.mean() / paper_sensitivity;
    s.noise_counts *= std::max(1.0, k / 8);  // a 16-bit part's noise is a few of its finer counts
    const double half = std::ldexp(1.0, std::min(p.adc_bits, 31) - 1);
    s.adc_min = -half;
    s.adc_max = half - 1;
    out = {ds.sensitivity, ds.offset};
  };
  rescale(t.accel, p.accel, 409.6, t.accel_datasheet);
  rescale(t.gyro, p.gyro, 2.73, t.gyro_datasheet);
  return t;
}

SimSerialNodeOptions bench_serial_node(const NodeProfile& profile, int index, std::uint64_t seed) {
  const auto i = static_cast<std::uint64_t>(index);
  SimSerialNodeOptions so;
  so.profile = profile;
  so.truth = serial_node_truth(profile, seed * 1000 + i, fmt::format("SIM{:04}", index + 1));
  draw_noise(so.truth, seed * 1000 + i);
  std::mt19937_64 rng(seed * 31 + i);
  std::uniform_real_distribution<double> u(-1, 1);
  so.clock.offset_s = 100 + 50 * u(rng);  // booted at its own time
  so.clock.drift_ppm = 50 * u(rng);
  so.seed = seed * 7919 + i;
  so.keep_sent = false;
  return so;
}

SimSerialNode::SimSerialNode(SimSerialNodeOptions options, HostClock clock)
    : opt_(std::move(options)), clock_(std::move(clock)), rng_(opt_.seed) {
  if (opt_.rate_hz <= 0) opt_.rate_hz = opt_.profile.rate_hz;
}

void SimSerialNode::start() {
  started_ = true;
  start_host_s_ = clock_();
  line_free_s_ = start_host_s_;
  next_ = 0;
}

void SimSerialNode::reseed(std::uint64_t seed) {
  rng_.seed(seed);
  noise_.reseed(seed);
  if (!started_) return;
  const double now = clock_();
  next_ = static_cast<std::uint64_t>(std::max(0.0, std::ceil((now - start_host_s_) * opt_.rate_hz - 1e-9)));
  line_.clear();
  line_free_s_ = now;
}

void SimSerialNode::queue(std::vector<std::uint8_t> bytes, double at_s) {
  const double start = std::max(at_s, line_free_s_);
  line_free_s_ = start + static_cast<double>(bytes.size()) / opt_.profile.line.bytes_per_s();
  line_.push_back({std::move(bytes), start, 0});
}

void SimSerialNode::emit_until(double now) {
  if (!preamble_sent_) {
    preamble_sent_ = true;
    next_preamble_s_ = start_host_s_;
  }
  const auto& truth = opt_.truth;
  while (true) {
    const double host_s = start_host_s_ + static_cast<double>(next_) / opt_.rate_hz;
    if (host_s > now || host_s - start_host_s_ > opt_.faults.quiet_after_s) break;
    if (host_s >= next_preamble_s_) {
      if (auto pre = stream_preamble(opt_.profile); !pre.empty()) queue(std::move(pre), host_s);
      next_preamble_s_ = opt_.preamble_every_s > 0 ? host_s + opt_.preamble_every_s : 1e300;
    }
    Eigen::Vector3d g = Eigen::Vector3d::UnitZ(), w = Eigen::Vector3d::Zero();
    if (opt_.world) opt_.world(host_s, g, w);
    const double temp = opt_.temperature ? opt_.temperature(host_s) : truth.accel.thermal.reference_c;
    const double x = hysteresis_.update(temp);
    Eigen::Vector3d drift_a, drift_g;
    noise_.next(truth, opt_.rate_hz, drift_a, drift_g);
    const Eigen::Vector3d a = truth.accel.sample(g, rng_, temp, x, drift_a),
                          r = truth.gyro.sample(w, rng_, temp, x, drift_g);
    SerialSample s;
    for (int i = 0; i < 3; ++i) {
      s.values[static_cast<std::size_t>(i)] = a[i] / opt_.profile.accel_scale;
      s.values[static_cast<std::size_t>(3 + i)] = r[i] / opt_.profile.gyro_scale;
    }
    s.device_time_s = opt_.clock.node_time(host_s);
    s.temp_c = std::round(temp * 100) / 100;
    auto bytes = encode_sample(opt_.profile, s, static_cast<std::uint8_t>(next_));
    ++next_;
    // The transmit buffer: what is still queued for the line when this sample is made.
    const double backlog = std::max(0.0, line_free_s_ - host_s) * opt_.profile.line.bytes_per_s();
    if (backlog + static_cast<double>(bytes.size()) > static_cast<double>(opt_.tx_buffer)) {
      ++dropped_;
      continue;
    }
    Sent record{s, false, host_s};
    if (opt_.faults.flip_every > 0 && next_ % static_cast<std::uint64_t>(opt_.faults.flip_every) == 0) {
      // A binary frame gets a bit flipped (its checksum fails); a text line, which has no checksum,
      // a character garbled as a UART framing error shows it ('?'), so that it does not read.
      if (opt_.profile.format == SerialFormat::text_lines)
        bytes[bytes.size() / 2] = '?';
      else
        bytes[bytes.size() / 2] ^= 0x10;
      record.flipped = true;
    }
    if (opt_.keep_sent) sent_.push_back(record);
    queue(std::move(bytes), host_s);
    if (opt_.faults.garbage_every > 0 && next_ % static_cast<std::uint64_t>(opt_.faults.garbage_every) == 0) {
      garbage_bytes_ += opt_.faults.garbage.size();
      queue(opt_.faults.garbage, host_s);
    }
  }
}

namespace {
class SimSource final : public SerialByteSource {
 public:
  explicit SimSource(SimSerialNode* n) : n_(n) {}
  Expected<std::vector<std::uint8_t>> read(std::chrono::milliseconds) override { return n_->receive(); }
  std::string describe() const override { return fmt::format("simulated {}", n_->options().truth.serial); }

 private:
  SimSerialNode* n_;
};
}  // namespace

std::unique_ptr<SerialByteSource> SimSerialNode::source() {
  return std::make_unique<SimSource>(this);
}

std::vector<std::uint8_t> SimSerialNode::receive() {
  std::vector<std::uint8_t> out;
  if (!started_) return out;
  const double now = clock_();
  emit_until(now);
  std::size_t done = 0;
  for (auto& c : line_) {
    if (c.start_s > now) break;
    const auto can = static_cast<std::size_t>(std::floor((now - c.start_s) * opt_.profile.line.bytes_per_s() + 1e-9));
    const std::size_t upto = std::min(c.bytes.size(), can);
    if (upto > c.sent) {
      out.insert(out.end(), c.bytes.begin() + static_cast<std::ptrdiff_t>(c.sent),
                 c.bytes.begin() + static_cast<std::ptrdiff_t>(upto));
      c.sent = upto;
    }
    if (c.sent < c.bytes.size()) break;  // the line is still on this chunk
    ++done;
  }
  line_.erase(line_.begin(), line_.begin() + static_cast<std::ptrdiff_t>(done));
  return out;
}

}  // namespace calbench::devices::sim
