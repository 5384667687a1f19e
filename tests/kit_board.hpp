#pragma once
// A board running the node kit (firmware/, built for the host), for the tests that drive it: its
// identity, clock, sampling callbacks, ring and calibration storage, and the counts a test gives it.
#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <cstring>
#include <vector>

extern "C" {
#include "calbench/node.h"
}

namespace calbench::test {

struct Board {
  calbench_identity_t identity{};
  std::vector<calbench_sample_t> ring;
  calbench_node_t node{};
  std::uint32_t now_us = 123456;
  int started_at = 0, stops = 0;
  bool refuse = false;
  bool storage_fails = false;        // the store callback refuses
  std::vector<std::uint8_t> stored;  // what it keeps (the node's flash)

  explicit Board(std::uint16_t frames = 64) : ring(frames) {
    identity.adc_bits = 12;
    for (int i = 0; i < 3; ++i) {
      identity.accel_sensitivity[i] = 410.5f + static_cast<float>(i);
      identity.accel_offset[i] = 2048.25f;
      identity.gyro_sensitivity[i] = 0.25f * static_cast<float>(i + 1);
      identity.gyro_offset[i] = -3.5f;
    }
    std::strncpy(identity.model, "kit-test", sizeof identity.model);
    std::memcpy(identity.firmware, "0123456789abcdef", 16);  // all 16 bytes: no NUL
    calbench_node_config_t c{};
    c.identity = &identity;
    c.clock_us = [](void* user) { return static_cast<Board*>(user)->now_us; };
    c.start = [](void* user, std::uint16_t hz) {
      auto* b = static_cast<Board*>(user);
      if (b->refuse) return 1;
      b->started_at = hz;
      return 0;
    };
    c.stop = [](void* user) { ++static_cast<Board*>(user)->stops; };
    c.user = this;
    c.ring = ring.data();
    c.ring_frames = frames;
    c.store_calibration = [](void* user, const std::uint8_t* record, std::uint16_t length) {
      auto* b = static_cast<Board*>(user);
      if (b->storage_fails) return 1;
      b->stored.assign(record, record + length);
      return 0;
    };
    EXPECT_EQ(calbench_node_init(&node, &c), 0);
  }
  int control(std::uint8_t request, std::uint16_t value, std::vector<std::uint8_t>* data = nullptr) {
    std::uint8_t buf[256];
    const int n = calbench_node_control(&node, request, value, buf, sizeof buf);
    if (data && n > 0) data->assign(buf, buf + n);
    return n;
  }
  std::vector<std::uint8_t> drain(std::size_t chunk = 4096) {
    std::vector<std::uint8_t> out, buf(chunk);
    while (std::size_t n = calbench_node_read(&node, buf.data(), buf.size()))
      out.insert(out.end(), buf.begin(), buf.begin() + n);
    return out;
  }
};

inline std::array<std::int16_t, 6> counts_of(int i) {
  return {static_cast<std::int16_t>(i),          static_cast<std::int16_t>(-i),
          static_cast<std::int16_t>(i * 7),      static_cast<std::int16_t>(32767 - i),
          static_cast<std::int16_t>(-32768 + i), static_cast<std::int16_t>(i % 5)};
}

}  // namespace calbench::test
