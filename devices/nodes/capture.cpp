#include "devices/nodes/capture.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

namespace calbench::devices::nodes {

std::optional<std::string> CaptureOptions::validate() const {
  if (rate_hz < 1 || rate_hz > 10000) return fmt::format("rate {} Hz must be 1-10000", rate_hz);
  if (samples < 1) return "capture at least one sample";
  if (sync_exchanges < 2) return "at least 2 clock exchanges before and after";
  if (idle_wait <= std::chrono::microseconds(0) || idle_wait > std::chrono::milliseconds(100))
    return "the idle wait must be more than 0 and at most 100 ms";
  return std::nullopt;
}

double NodeCapture::host_time(std::uint32_t node_ticks) const {
  // Ticks count from the first exchange's stamp, modulo 2^32 µs (71 min), so a
  // counter that wraps between the two still lines up.
  const auto ref_ticks = static_cast<std::uint32_t>(static_cast<std::uint64_t>(std::llround(ref_node_s * 1e6)));
  const std::uint32_t delta = node_ticks - ref_ticks;
  const double signed_delta =
      delta < 0x80000000u ? static_cast<double>(delta) : static_cast<double>(delta) - 4294967296.0;
  return clock.host_time(ref_node_s + signed_delta * 1e-6);
}

std::vector<NodeCapture> capture(std::vector<NodeLink*> links, const CaptureOptions& o, const SampleSink& sink,
                                 const std::shared_ptr<core::BenchClock>& clock) {
  std::vector<NodeCapture> out(links.size());
  std::vector<std::vector<ClockExchange>> exchanges(links.size());
  std::vector<StreamParser> parsers(links.size());
  std::vector<bool> active(links.size(), true);
  auto fail_node = [&](std::size_t i, const Error& e) {
    out[i].error = e;
    active[i] = false;
  };
  auto sync = [&](std::size_t i, int n) {
    for (int k = 0; k < n && active[i]; ++k) {
      auto x = links[i]->exchange_clock();
      if (!x)
        fail_node(i, x.error());
      else
        exchanges[i].push_back(*x);
    }
  };
  for (std::size_t i = 0; i < links.size(); ++i) {
    auto id = links[i]->identity();
    if (!id) {
      fail_node(i, id.error());
      continue;
    }
    out[i].identity = *id;
    if (o.keep_samples) out[i].samples.reserve(std::min<std::size_t>(o.samples, std::size_t{1} << 22));
    sync(i, o.sync_exchanges);
  }
  // Frames stamped before the stream started are left over from an earlier
  // stream (a device FIFO, transfers completed after the last stop): dropped.
  std::vector<std::uint32_t> start_ticks(links.size(), 0);
  for (std::size_t i = 0; i < links.size(); ++i)
    if (active[i] && !exchanges[i].empty())
      start_ticks[i] =
          static_cast<std::uint32_t>(static_cast<std::uint64_t>(std::llround(exchanges[i].back().node_s * 1e6)));
  auto stale = [&](std::size_t i, std::uint32_t ticks) {
    return exchanges[i].empty() ? false : static_cast<std::uint32_t>(ticks - start_ticks[i]) >= 0x80000000u;
  };
  for (std::size_t i = 0; i < links.size(); ++i)
    if (active[i])
      if (auto s = links[i]->start(o.rate_hz); !s) fail_node(i, s.error());
  const double timeout_s = std::chrono::duration<double>(o.timeout).count();
  const double sync_every_s = std::chrono::duration<double>(o.sync_every).count();
  std::vector<double> last_data(links.size(), clock->now_s()), last_sync(links.size(), clock->now_s());
  auto streaming = [&] {
    for (std::size_t i = 0; i < links.size(); ++i)
      if (active[i] && out[i].received < o.samples) return true;
    return false;
  };
  // One link: its receive waits for data. Several: each is asked without
  // waiting, and a pass that brought nothing sleeps `idle_wait` before the
  // next, so an idle bench does not spin a core (on a virtual clock the sleep
  // is what makes simulated time pass).
  const bool one_blocking_link = links.size() == 1 && !clock->is_virtual();
  const auto receive_wait =
      one_blocking_link ? std::chrono::ceil<std::chrono::milliseconds>(o.idle_wait) : std::chrono::milliseconds(0);
  while (streaming()) {
    if (o.stop && o.stop()) {
      for (auto& c : out) c.stopped_early = true;
      break;
    }
    bool any = false;
    for (std::size_t i = 0; i < links.size(); ++i) {
      if (!active[i] || out[i].received >= o.samples) continue;
      auto bytes = links[i]->receive(receive_wait);
      if (!bytes) {
        fail_node(i, bytes.error());
        continue;
      }
      for (const auto& s : parsers[i].push(*bytes)) {
        if (out[i].received >= o.samples) break;  // beyond the declared count: not ours
        if (stale(i, s.node_ticks)) {
          ++out[i].stale_dropped;
          continue;
        }
        ++out[i].received;
        if (o.keep_samples) out[i].samples.push_back(s);
        if (sink) sink(i, s);
      }
      const double now = clock->now_s();
      if (!bytes->empty()) {
        last_data[i] = now;
        any = true;
      }
      if (now - last_data[i] > timeout_s)
        fail_node(i, Error{ErrorKind::timeout,
                           fmt::format("{}: no data for {} ms", links[i]->describe(), o.timeout.count())});
      if (active[i] && now - last_sync[i] > sync_every_s) {
        sync(i, 1);
        last_sync[i] = now;
      }
    }
    if (!any && !one_blocking_link) clock->sleep_for(o.idle_wait);
  }
  for (std::size_t i = 0; i < links.size(); ++i) {
    if (!active[i]) {
      out[i].stats = parsers[i].stats();
      continue;
    }
    if (auto s = links[i]->stop(); !s) {
      fail_node(i, s.error());
      continue;
    }
    sync(i, o.sync_exchanges);
    out[i].stats = parsers[i].stats();
    auto fit = fit_clock(exchanges[i]);
    if (!fit) {
      fail_node(i, fit.error());
      continue;
    }
    out[i].clock = *fit;
    out[i].ref_node_s = exchanges[i].front().node_s;
    out[i].host_s.reserve(out[i].samples.size());
    for (const auto& s : out[i].samples) out[i].host_s.push_back(out[i].host_time(s.node_ticks));
  }
  return out;
}

}  // namespace calbench::devices::nodes
