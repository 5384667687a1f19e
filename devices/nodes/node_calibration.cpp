#include "devices/nodes/node_calibration.hpp"

#include <fmt/format.h>

#include <algorithm>

#include "devices/nodes/calibration_record.hpp"

namespace calbench::devices::nodes {
namespace {

// The node's CAL_STATUS: its last result and the length it holds.
Expected<std::pair<int, std::size_t>> cal_status_of(NodeLink& link) {
  auto s = link.request_in(Request::cal_status, 0, 3);
  if (!s) return tl::unexpected(s.error());
  if (s->size() != 3)
    return fail(ErrorKind::protocol,
                fmt::format("{}: CAL_STATUS returned {} bytes, 3 expected", link.describe(), s->size()));
  return std::pair{static_cast<int>((*s)[0]), static_cast<std::size_t>((*s)[1] | ((*s)[2] << 8))};
}

// A request's failure, with the node's reason when it stalled.
Error refused(NodeLink& link, Request r, const Error& e) {
  if (e.kind != ErrorKind::device_exception) return e;
  auto s = cal_status_of(link);
  if (!s) return e;
  return Error{ErrorKind::device_exception,
               fmt::format("{}: {} refused: {}", link.describe(), request_name(r), cal_result_text(s->first))};
}

}  // namespace

Expected<void> write_calibration(NodeLink& link, std::span<const std::uint8_t> record) {
  if (record.size() > 0xFFFF)
    return fail(ErrorKind::invalid_input, fmt::format("a calibration record of {} bytes", record.size()));
  if (auto r = link.request_out(Request::cal_begin, static_cast<std::uint16_t>(record.size()), {}); !r)
    return tl::unexpected(refused(link, Request::cal_begin, r.error()));
  for (std::size_t at = 0; at < record.size(); at += kRecordChunk) {
    const auto chunk = record.subspan(at, std::min(kRecordChunk, record.size() - at));
    std::vector<std::uint8_t> data(chunk.begin(), chunk.end());
    const std::uint16_t crc = crc16_ccitt(chunk);
    data.push_back(static_cast<std::uint8_t>(crc & 0xFF));
    data.push_back(static_cast<std::uint8_t>(crc >> 8));
    if (auto r = link.request_out(Request::cal_write, static_cast<std::uint16_t>(at), data); !r)
      return tl::unexpected(refused(link, Request::cal_write, r.error()));
  }
  if (auto r = link.request_out(Request::cal_commit, 0, {}); !r)
    return tl::unexpected(refused(link, Request::cal_commit, r.error()));
  return {};
}

Expected<std::optional<std::vector<std::uint8_t>>> read_calibration(NodeLink& link) {
  auto s = cal_status_of(link);
  if (!s) return tl::unexpected(s.error());
  if (s->second == 0) return std::optional<std::vector<std::uint8_t>>{};
  std::vector<std::uint8_t> record;
  while (record.size() < s->second) {
    const auto want = static_cast<std::uint16_t>(std::min(kRecordChunk, s->second - record.size()));
    auto part = link.request_in(Request::cal_read, static_cast<std::uint16_t>(record.size()), want);
    if (!part) return tl::unexpected(refused(link, Request::cal_read, part.error()));
    if (part->empty() || part->size() > want)
      return fail(ErrorKind::protocol, fmt::format("{}: CAL_READ at {} returned {} bytes, {} asked", link.describe(),
                                                   record.size(), part->size(), want));
    record.insert(record.end(), part->begin(), part->end());
  }
  return std::optional<std::vector<std::uint8_t>>{std::move(record)};
}

Expected<CalibratedCapture> capture_calibrated(NodeLink& link, int rate_hz, std::chrono::milliseconds duration) {
  // The node's clock before the stream: a frame stamped earlier is of a stream before this one (still
  // in the node's FIFO or a transfer completed after its STOP; docs/node-protocol.md), made with
  // whatever the node held then.
  auto clock = link.request_in(Request::get_clock, 0, 4);
  if (!clock) return tl::unexpected(clock.error());
  const auto start_ticks = decode_clock(*clock);
  if (!start_ticks)
    return fail(ErrorKind::protocol,
                fmt::format("{}: GET_CLOCK returned {} bytes, 4 expected", link.describe(), clock->size()));
  const std::uint32_t t0 = *start_ticks;
  if (auto r = link.start_calibrated(rate_hz); !r)
    return tl::unexpected(refused(link, Request::start_calibrated, r.error()));
  StreamParser parser;
  CalibratedCapture out;
  const auto end = std::chrono::steady_clock::now() + duration;
  while (std::chrono::steady_clock::now() < end) {
    auto bytes = link.receive(std::chrono::milliseconds(50));
    if (!bytes) {
      (void)link.stop();
      return tl::unexpected(bytes.error());
    }
    (void)parser.push(*bytes);
    for (auto& c : parser.take_calibrated()) {
      if (static_cast<std::int32_t>(c.sample.node_ticks - t0) < 0) {  // wraps every 71.6 min: compared mod 2^32
        ++out.stale_dropped;
        continue;
      }
      out.samples.push_back(c);
    }
  }
  if (auto r = link.stop(); !r) return tl::unexpected(r.error());
  out.stats = parser.stats();
  return out;
}

}  // namespace calbench::devices::nodes
