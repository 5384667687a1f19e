#include "devices/nodes/serial/mavlink2.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>

namespace calbench::devices::nodes::serial {

std::uint16_t mavlink_crc(std::span<const std::uint8_t> bytes, std::uint16_t crc) {
  for (const std::uint8_t b : bytes) {
    std::uint8_t t = b ^ static_cast<std::uint8_t>(crc & 0xFF);
    t ^= static_cast<std::uint8_t>(t << 4);
    crc = static_cast<std::uint16_t>((crc >> 8) ^ (t << 8) ^ (t << 3) ^ (t >> 4));
  }
  return crc;
}

std::optional<std::pair<std::uint8_t, std::size_t>> mavlink_message_info(std::uint32_t msgid) {
  switch (msgid) {
    case 26:
      return std::pair<std::uint8_t, std::size_t>{170, 24};
    case 27:
      return std::pair<std::uint8_t, std::size_t>{144, 29};
    case 105:
      return std::pair<std::uint8_t, std::size_t>{93, 63};
    case 116:
      return std::pair<std::uint8_t, std::size_t>{76, 24};
    default:
      return std::nullopt;
  }
}

namespace {

template <typename T>
T read_le(std::span<const std::uint8_t> p, std::size_t at) {
  T v{};
  if (at + sizeof(T) <= p.size()) std::memcpy(&v, p.data() + at, sizeof(T));  // the hosts calbench runs on are LE
  return v;
}

template <typename T>
void write_le(std::vector<std::uint8_t>& p, std::size_t at, T v) {
  if (p.size() < at + sizeof(T)) p.resize(at + sizeof(T), 0);
  std::memcpy(p.data() + at, &v, sizeof(T));
}

std::int16_t clamp16(double v) {
  return static_cast<std::int16_t>(std::clamp(std::lround(v), -32768L, 32767L));
}

std::uint16_t frame_crc(std::span<const std::uint8_t> header_and_payload, std::uint8_t crc_extra) {
  const std::uint8_t extra[1] = {crc_extra};
  return mavlink_crc(extra, mavlink_crc(header_and_payload));
}

}  // namespace

std::vector<std::uint8_t> encode_mavlink2(const MavlinkFrame& f, std::optional<std::uint8_t> crc_extra,
                                          const std::vector<std::uint8_t>* signature) {
  std::size_t len = std::min<std::size_t>(f.payload.size(), 255);
  while (len > 1 && f.payload[len - 1] == 0) --len;  // trailing zeros are trimmed (one byte is always sent)
  std::vector<std::uint8_t> out{kMavlink2Stx,
                                static_cast<std::uint8_t>(len),
                                static_cast<std::uint8_t>(signature ? 0x01 : 0x00),
                                0,
                                f.seq,
                                f.system_id,
                                f.component_id,
                                static_cast<std::uint8_t>(f.msgid & 0xFF),
                                static_cast<std::uint8_t>((f.msgid >> 8) & 0xFF),
                                static_cast<std::uint8_t>((f.msgid >> 16) & 0xFF)};
  out.insert(out.end(), f.payload.begin(), f.payload.begin() + static_cast<std::ptrdiff_t>(len));
  const auto info = mavlink_message_info(f.msgid);
  const std::uint8_t extra = crc_extra ? *crc_extra : info ? info->first : 0;
  const auto crc = frame_crc(std::span(out).subspan(1), extra);
  out.push_back(static_cast<std::uint8_t>(crc & 0xFF));
  out.push_back(static_cast<std::uint8_t>(crc >> 8));
  if (signature) {
    std::vector<std::uint8_t> s = *signature;
    s.resize(kMavlinkSignature, 0);
    out.insert(out.end(), s.begin(), s.end());
  }
  return out;
}

std::vector<std::uint8_t> encode_mavlink1(const MavlinkFrame& f, std::uint8_t crc_extra) {
  const std::size_t len = std::min<std::size_t>(f.payload.size(), 255);
  std::vector<std::uint8_t> out{kMavlink1Stx,   static_cast<std::uint8_t>(len),           f.seq, f.system_id,
                                f.component_id, static_cast<std::uint8_t>(f.msgid & 0xFF)};
  out.insert(out.end(), f.payload.begin(), f.payload.begin() + static_cast<std::ptrdiff_t>(len));
  const auto crc = frame_crc(std::span(out).subspan(1), crc_extra);
  out.push_back(static_cast<std::uint8_t>(crc & 0xFF));
  out.push_back(static_cast<std::uint8_t>(crc >> 8));
  return out;
}

std::vector<std::uint8_t> encode_imu_payload(MavlinkImuMessage message, const ImuFields& f) {
  std::vector<std::uint8_t> p;
  switch (message) {
    case MavlinkImuMessage::raw_imu:
      write_le<std::uint64_t>(p, 0, f.time_usec);
      for (int k = 0; k < 6; ++k) write_le<std::int16_t>(p, 8 + 2 * static_cast<std::size_t>(k), clamp16(f.values[k]));
      for (int k = 0; k < 3; ++k) write_le<std::int16_t>(p, 20 + 2 * static_cast<std::size_t>(k), clamp16(f.mag[k]));
      write_le<std::uint8_t>(p, 26, f.imu_id);
      write_le<std::int16_t>(p, 27, f.temp_c ? clamp16(*f.temp_c * 100) : std::int16_t{0});
      break;
    case MavlinkImuMessage::scaled_imu:
    case MavlinkImuMessage::scaled_imu2:
      write_le<std::uint32_t>(p, 0, static_cast<std::uint32_t>(f.time_usec / 1000));
      for (int k = 0; k < 6; ++k) write_le<std::int16_t>(p, 4 + 2 * static_cast<std::size_t>(k), clamp16(f.values[k]));
      for (int k = 0; k < 3; ++k) write_le<std::int16_t>(p, 16 + 2 * static_cast<std::size_t>(k), clamp16(f.mag[k]));
      write_le<std::int16_t>(p, 22, f.temp_c ? clamp16(*f.temp_c * 100) : std::int16_t{0});
      break;
    case MavlinkImuMessage::highres_imu: {
      write_le<std::uint64_t>(p, 0, f.time_usec);
      for (int k = 0; k < 6; ++k)
        write_le<float>(p, 8 + 4 * static_cast<std::size_t>(k), static_cast<float>(f.values[k]));
      for (int k = 0; k < 3; ++k)
        write_le<float>(p, 32 + 4 * static_cast<std::size_t>(k), static_cast<float>(f.mag[k]));
      write_le<float>(p, 44, 0.0f);  // abs_pressure
      write_le<float>(p, 48, 0.0f);  // diff_pressure
      write_le<float>(p, 52, 0.0f);  // pressure_alt
      write_le<float>(p, 56, static_cast<float>(f.temp_c.value_or(0)));
      // fields_updated: acc 0-2, gyro 3-5, mag 6-8, temperature 12.
      const std::uint16_t updated = static_cast<std::uint16_t>(0x01FF | (f.temp_c ? 1u << 12 : 0u));
      write_le<std::uint16_t>(p, 60, updated);
      write_le<std::uint8_t>(p, 62, f.imu_id);
      break;
    }
  }
  return p;
}

std::vector<SerialSample> Mavlink2Decoder::push(std::span<const std::uint8_t> bytes) {
  std::vector<SerialSample> out;
  buf_.insert(buf_.end(), bytes.begin(), bytes.end());
  while (start_ < buf_.size()) {
    const std::size_t used = take(out);
    if (used == 0) break;
    start_ += used;
  }
  // Keep what is unread at the front; a frame is at most 280 bytes, so this stays small.
  if (start_ > 0) {
    buf_.erase(buf_.begin(), buf_.begin() + static_cast<std::ptrdiff_t>(start_));
    start_ = 0;
  }
  return out;
}

std::size_t Mavlink2Decoder::take(std::vector<SerialSample>& out) {
  const std::span<const std::uint8_t> p(buf_.data() + start_, buf_.size() - start_);
  if (p[0] != kMavlink2Stx && p[0] != kMavlink1Stx) {
    const auto next =
        std::find_if(p.begin() + 1, p.end(), [](std::uint8_t b) { return b == kMavlink2Stx || b == kMavlink1Stx; });
    const auto n = static_cast<std::size_t>(next - p.begin());
    stats_.skipped_bytes += n;
    return n;
  }
  const bool v2 = p[0] == kMavlink2Stx;
  const std::size_t header = v2 ? kMavlink2Header : 6;
  if (p.size() < header) return 0;
  const std::size_t len = p[1];
  if (v2 && (p[2] & ~0x01) != 0) {  // an incompatibility flag this reader does not know: not a frame it can read
    ++stats_.skipped_bytes;
    return 1;
  }
  const std::size_t total = header + len + kMavlinkChecksum + (v2 && (p[2] & 0x01) ? kMavlinkSignature : 0);
  if (p.size() < total) return 0;
  const std::uint32_t msgid = v2 ? static_cast<std::uint32_t>(p[7] | (p[8] << 8) | (p[9] << 16)) : p[5];
  const std::uint8_t seq = v2 ? p[4] : p[2];
  const int sysid = v2 ? p[5] : p[3], compid = v2 ? p[6] : p[4];
  const auto info = mavlink_message_info(msgid);
  if (info) {
    const std::uint16_t wire = static_cast<std::uint16_t>(p[header + len] | (p[header + len + 1] << 8));
    if (len > info->second || frame_crc(p.subspan(1, header - 1 + len), info->first) != wire) {
      ++stats_.bad_checksums;  // dropped; the search goes on from the next byte
      return 1;
    }
  } else {
    // A message this reader has no CRC_EXTRA for cannot be checked: taken as a frame only when
    // another frame starts right after it (else its STX was garbage).
    if (p.size() < total + 1) return 0;
    if (p[total] != kMavlink2Stx && p[total] != kMavlink1Stx) {
      ++stats_.skipped_bytes;
      return 1;
    }
  }
  ++stats_.frames;
  accept(v2, seq, sysid, compid, msgid, p.subspan(header, len), out);
  return total;
}

void Mavlink2Decoder::accept(bool v2, std::uint8_t seq, int sysid, int compid, std::uint32_t msgid,
                             std::span<const std::uint8_t> wire_payload, std::vector<SerialSample>& out) {
  if (!v2) ++stats_.mavlink1_frames;  // skipped, but in its sender's sequence
  const bool wanted = v2 && msgid == static_cast<std::uint32_t>(filter_.message);
  const bool from_filter =
      (!filter_.system_id || *filter_.system_id == sysid) && (!filter_.component_id || *filter_.component_id == compid);
  if (!sender_ && wanted && from_filter) sender_ = std::pair{sysid, compid};
  if (!sender_ || *sender_ != std::pair{sysid, compid}) {
    ++stats_.ignored_frames;
    return;
  }
  // The sender's sequence counts every message it sends: a break is frames lost on the line.
  if (last_seq_ && seq != static_cast<std::uint8_t>(*last_seq_ + 1)) {
    ++stats_.gaps;
    stats_.missing += static_cast<std::uint8_t>(seq - *last_seq_ - 1);
  }
  last_seq_ = seq;
  if (!wanted) {
    ++stats_.ignored_frames;
    return;
  }
  // Zero-extended to the message's length (v2 trims trailing zeros).
  std::vector<std::uint8_t> payload(wire_payload.begin(), wire_payload.end());
  payload.resize(mavlink_message_info(msgid)->second, 0);
  const std::span<const std::uint8_t> pl(payload);
  SerialSample s;
  switch (filter_.message) {
    case MavlinkImuMessage::raw_imu:
      if (filter_.imu_id && pl[26] != *filter_.imu_id) {
        ++stats_.ignored_frames;
        return;
      }
      s.device_time_s = static_cast<double>(read_le<std::uint64_t>(pl, 0)) * 1e-6;
      for (std::size_t k = 0; k < 6; ++k) s.values[k] = read_le<std::int16_t>(pl, 8 + 2 * k);
      if (const auto t = read_le<std::int16_t>(pl, 27); t != 0) s.temp_c = t / 100.0;
      break;
    case MavlinkImuMessage::scaled_imu:
    case MavlinkImuMessage::scaled_imu2:
      s.device_time_s = static_cast<double>(read_le<std::uint32_t>(pl, 0)) * 1e-3;
      for (std::size_t k = 0; k < 6; ++k) s.values[k] = read_le<std::int16_t>(pl, 4 + 2 * k);
      if (const auto t = read_le<std::int16_t>(pl, 22); t != 0) s.temp_c = t / 100.0;
      break;
    case MavlinkImuMessage::highres_imu: {
      if (filter_.imu_id && pl[62] != *filter_.imu_id) {
        ++stats_.ignored_frames;
        return;
      }
      s.device_time_s = static_cast<double>(read_le<std::uint64_t>(pl, 0)) * 1e-6;
      for (std::size_t k = 0; k < 6; ++k) s.values[k] = read_le<float>(pl, 8 + 4 * k);
      const auto updated = read_le<std::uint16_t>(pl, 60);
      if (updated & (1u << 12)) s.temp_c = read_le<float>(pl, 56);
      break;
    }
  }
  ++stats_.samples;
  out.push_back(s);
}

}  // namespace calbench::devices::nodes::serial
