#include "devices/nodes/serial/witmotion.hpp"

#include <algorithm>
#include <cmath>

namespace calbench::devices::nodes::serial {

namespace {
std::uint8_t sum_of(std::span<const std::uint8_t> bytes) {
  unsigned s = 0;
  for (const auto b : bytes) s += b;
  return static_cast<std::uint8_t>(s & 0xFF);
}
std::int16_t word(std::span<const std::uint8_t> f, std::size_t k) {
  return static_cast<std::int16_t>(f[2 + 2 * k] | (f[3 + 2 * k] << 8));
}
bool known(std::uint8_t type) {
  return type >= 0x50 && type <= 0x5F;  // the protocol's output types
}
}  // namespace

std::array<std::uint8_t, kWitmotionFrame> encode_witmotion(std::uint8_t type, const std::array<std::int16_t, 4>& w) {
  std::array<std::uint8_t, kWitmotionFrame> f{kWitmotionHeader, type};
  for (std::size_t k = 0; k < 4; ++k) {
    const auto u = static_cast<std::uint16_t>(w[k]);
    f[2 + 2 * k] = static_cast<std::uint8_t>(u & 0xFF);
    f[3 + 2 * k] = static_cast<std::uint8_t>(u >> 8);
  }
  f[10] = sum_of(std::span(f).first(10));
  return f;
}

std::array<std::uint8_t, kWitmotionFrame> encode_witmotion_time(double seconds_of_day, int year, int month, int day) {
  const auto ms_total = static_cast<long>(std::llround(seconds_of_day * 1000)) % 86'400'000L;
  const auto ms = static_cast<std::uint16_t>(ms_total % 1000);
  const long s = ms_total / 1000;
  std::array<std::uint8_t, kWitmotionFrame> f{kWitmotionHeader,
                                              static_cast<std::uint8_t>(WitmotionFrame::time),
                                              static_cast<std::uint8_t>(year),
                                              static_cast<std::uint8_t>(month),
                                              static_cast<std::uint8_t>(day),
                                              static_cast<std::uint8_t>(s / 3600),
                                              static_cast<std::uint8_t>((s / 60) % 60),
                                              static_cast<std::uint8_t>(s % 60),
                                              static_cast<std::uint8_t>(ms & 0xFF),
                                              static_cast<std::uint8_t>(ms >> 8),
                                              0};
  f[10] = sum_of(std::span(f).first(10));
  return f;
}

std::vector<SerialSample> WitmotionDecoder::push(std::span<const std::uint8_t> bytes) {
  std::vector<SerialSample> out;
  buf_.insert(buf_.end(), bytes.begin(), bytes.end());
  std::size_t at = 0;
  while (buf_.size() - at >= 2) {
    if (buf_[at] != kWitmotionHeader || !known(buf_[at + 1])) {
      ++at;
      ++stats_.skipped_bytes;
      continue;
    }
    if (buf_.size() - at < kWitmotionFrame) break;
    const std::span<const std::uint8_t, kWitmotionFrame> f(buf_.data() + at, kWitmotionFrame);
    if (sum_of(f.first(10)) != f[10]) {
      ++stats_.bad_checksums;  // dropped; the search goes on from the next byte
      ++at;
      continue;
    }
    frame(f, out);
    at += kWitmotionFrame;
  }
  // A lone header byte at the end may begin a frame: kept.
  if (buf_.size() - at == 1 && buf_[at] != kWitmotionHeader) {
    ++at;
    ++stats_.skipped_bytes;
  }
  buf_.erase(buf_.begin(), buf_.begin() + static_cast<std::ptrdiff_t>(at));
  return out;
}

void WitmotionDecoder::frame(std::span<const std::uint8_t, kWitmotionFrame> f, std::vector<SerialSample>& out) {
  ++stats_.frames;
  switch (static_cast<WitmotionFrame>(f[1])) {
    case WitmotionFrame::time: {
      const double raw = f[5] * 3600.0 + f[6] * 60.0 + f[7] + (f[8] | (f[9] << 8)) / 1000.0;
      // Past midnight the module's time starts again: kept running.
      if (last_raw_time_s_ && raw < *last_raw_time_s_ - 43'200) day_offset_s_ += 86'400;
      last_raw_time_s_ = raw;
      time_s_ = raw + day_offset_s_;
      return;
    }
    case WitmotionFrame::acceleration:
      if (acc_) {  // its angular rate never came
        ++stats_.gaps;
        ++stats_.missing;
      }
      acc_ = std::array<std::int16_t, 4>{word(f, 0), word(f, 1), word(f, 2), word(f, 3)};
      return;
    case WitmotionFrame::angular_rate: {
      if (!acc_) {  // its acceleration never came
        ++stats_.gaps;
        ++stats_.missing;
        return;
      }
      SerialSample s;
      for (std::size_t k = 0; k < 3; ++k) {
        s.values[k] = (*acc_)[k];
        s.values[3 + k] = word(f, k);
      }
      s.temp_c = (*acc_)[3] / 100.0;
      s.device_time_s = time_s_;
      time_s_.reset();  // a time frame times the one sample after it
      acc_.reset();
      ++stats_.samples;
      out.push_back(s);
      return;
    }
    default:
      ++stats_.ignored_frames;
      return;
  }
}

}  // namespace calbench::devices::nodes::serial
