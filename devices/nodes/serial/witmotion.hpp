#pragma once
// WitMotion's standard serial protocol (the "0x55" protocol of the WT901, HWT901B, JY901 and their
// kin, from WitMotion's protocol document): 11-byte frames
//   0x55 | type | 8 data bytes (four little-endian int16) | sum
// with sum = the low byte of the sum of the first ten. calbench reads three types:
//   0x50 time          YY MM DD hh mm ss ms(u16)          (the module's clock)
//   0x51 acceleration  ax ay az (a = raw / 32768 · 16 g)  T (raw / 100 °C)
//   0x52 angular rate  wx wy wz (w = raw / 32768 · 2000 °/s)  voltage or 0
// and skips the others (0x53 angles, 0x54 magnetic field, …), counted. One sample is an
// acceleration frame and the angular-rate frame after it (a module sends its frames of one output
// period together, in type order); the time frame before them, when the module sends one, times it.
// The raw int16 are the sample's values: what a calibration is of. The output rate and which frames
// are sent are the module's configuration, set with WitMotion's own tool; the node profile says
// what it was set to.
#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "devices/nodes/serial/serial_stream.hpp"

namespace calbench::devices::nodes::serial {

inline constexpr std::uint8_t kWitmotionHeader = 0x55;
inline constexpr std::size_t kWitmotionFrame = 11;
enum class WitmotionFrame : std::uint8_t { time = 0x50, acceleration = 0x51, angular_rate = 0x52, angle = 0x53 };

// One frame: the header, the type, the four words, the sum.
std::array<std::uint8_t, kWitmotionFrame> encode_witmotion(std::uint8_t type, const std::array<std::int16_t, 4>& words);
// The time frame of a time of day (seconds since midnight).
std::array<std::uint8_t, kWitmotionFrame> encode_witmotion_time(double seconds_of_day, int year = 26, int month = 1,
                                                                int day = 1);

class WitmotionDecoder final : public SerialDecoder {
 public:
  std::vector<SerialSample> push(std::span<const std::uint8_t> bytes) override;
  const SerialStreamStats& stats() const override { return stats_; }

 private:
  void frame(std::span<const std::uint8_t, kWitmotionFrame> f, std::vector<SerialSample>& out);

  std::vector<std::uint8_t> buf_;
  std::optional<std::array<std::int16_t, 4>> acc_;  // waiting for its angular rate
  std::optional<double> time_s_;                    // the last time frame, unwrapped over midnights
  double day_offset_s_ = 0;
  std::optional<double> last_raw_time_s_;
  SerialStreamStats stats_;
};

}  // namespace calbench::devices::nodes::serial
