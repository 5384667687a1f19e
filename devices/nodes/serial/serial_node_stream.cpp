#include "devices/nodes/serial/serial_node_stream.hpp"

#include <fmt/format.h>

#include <cmath>

#include "devices/nodes/serial/serial_port.hpp"

namespace calbench::devices::nodes::serial {

namespace {
class PortSource final : public SerialByteSource {
 public:
  explicit PortSource(std::unique_ptr<SerialPort> p) : port_(std::move(p)) {}
  Expected<std::vector<std::uint8_t>> read(std::chrono::milliseconds timeout) override { return port_->read(timeout); }
  std::string describe() const override { return port_->device(); }

 private:
  std::unique_ptr<SerialPort> port_;
};
}  // namespace

std::unique_ptr<SerialByteSource> port_source(std::unique_ptr<SerialPort> port) {
  return std::make_unique<PortSource>(std::move(port));
}

SerialNodeStream::SerialNodeStream(NodeProfile profile, std::unique_ptr<SerialByteSource> source,
                                   std::function<double()> host_clock)
    : profile_(std::move(profile)),
      source_(std::move(source)),
      clock_now_(std::move(host_clock)),
      decoder_(make_decoder(profile_)) {}

Expected<std::size_t> SerialNodeStream::poll(std::chrono::milliseconds timeout) {
  auto bytes = source_->read(timeout);
  if (!bytes) return tl::unexpected(bytes.error());
  const double now = clock_now_();
  const auto got = decoder_->push(*bytes);
  for (const auto& s : got) {
    received_.push_back({s, now});
    if (s.device_time_s) {
      stamped_ = true;
      clock_.add(*s.device_time_s, now);
    }
  }
  return got.size();
}

std::vector<TimedSerialSample> SerialNodeStream::timed() const {
  std::vector<TimedSerialSample> out;
  out.reserve(received_.size());
  const auto line = clock_.line();
  // Without stamps: a sample was made before its bytes crossed the line.
  const double carry_s = profile_.bytes_per_sample() / profile_.line.bytes_per_s();
  for (const auto& r : received_) {
    TimedSerialSample t;
    t.host_s =
        stamped_ && line && r.sample.device_time_s ? line->host_time(*r.sample.device_time_s) : r.receive_s - carry_s;
    for (std::size_t k = 0; k < 6; ++k)
      t.counts[k] = r.sample.values[k] * (k < 3 ? profile_.accel_scale : profile_.gyro_scale);
    t.temp_c = r.sample.temp_c;
    out.push_back(t);
  }
  return out;
}

std::optional<double> SerialNodeStream::measured_rate_hz() const {
  if (received_.size() < 2) return std::nullopt;
  const auto& a = received_.front();
  const auto& b = received_.back();
  const double span = stamped_ && a.sample.device_time_s && b.sample.device_time_s
                          ? *b.sample.device_time_s - *a.sample.device_time_s
                          : b.receive_s - a.receive_s;
  if (!(span > 0)) return std::nullopt;
  return static_cast<double>(received_.size() - 1) / span;
}

std::optional<std::string> SerialNodeStream::rate_mismatch(const std::string& serial) const {
  const auto rate = measured_rate_hz();
  if (!rate || std::abs(*rate / profile_.rate_hz - 1) <= 0.10) return std::nullopt;
  return fmt::format(
      "{} streams at {:.0f} Hz, not the {:g} Hz its profile {} says ({:+.0f} %): set the node's rate, "
      "or `rate_hz` in the profile, to what it sends{}",
      serial, *rate, profile_.rate_hz, profile_.model, 100 * (*rate / profile_.rate_hz - 1),
      *rate < profile_.rate_hz && profile_.rate_hz > 0.9 * profile_.max_rate_hz()
          ? fmt::format(" (its line carries at most {:.0f} a second)", profile_.max_rate_hz())
          : "");
}

}  // namespace calbench::devices::nodes::serial
