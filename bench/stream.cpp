#include "bench/stream.hpp"

#include <fmt/format.h>

#include <cmath>
#include <fstream>

#include "bench/node_rows.hpp"
#include "core/atomic_file.hpp"
#include "core/file_name.hpp"

namespace calbench::bench {
namespace fs = std::filesystem;
using devices::nodes::Sample;

std::optional<std::string> StreamOptions::validate() const {
  if (rate_hz < 1 || rate_hz > 10000) return fmt::format("--rate {} Hz must be 1-10000", rate_hz);
  if (!(seconds > 0) || seconds > 7 * 86400.0)
    return fmt::format("--seconds {:.6g} must be above 0 and at most a week (604800)", seconds);
  return std::nullopt;
}

namespace {

// The journal of one node read back frame by frame, in pieces: constant memory.
Expected<void> journal_to_csv(const fs::path& journal, const devices::nodes::NodeCapture& c, double t0,
                              const fs::path& csv, std::size_t& rows) {
  std::ifstream in(journal, std::ios::binary);
  if (!in) return fail(ErrorKind::io, fmt::format("cannot read {}", journal.string()));
  auto out = core::AtomicFileWriter::open(csv);
  if (!out) return tl::unexpected(out.error());
  if (auto w = out->write(calib::recording_csv_header(true, true)); !w) return w;
  devices::nodes::StreamParser parser;
  std::vector<std::uint8_t> buf(std::size_t{1} << 16);
  std::string text;
  rows = 0;
  while (in) {
    in.read(reinterpret_cast<char*>(buf.data()), static_cast<std::streamsize>(buf.size()));
    const auto n = static_cast<std::size_t>(in.gcount());
    if (n == 0) break;
    text.clear();
    for (const Sample& s : parser.push(std::span<const std::uint8_t>(buf.data(), n))) {
      calib::append_recording_csv_row(text, "", recording_row(s, c.host_time(s.node_ticks) - t0), true, true);
      ++rows;
    }
    if (auto w = out->write(text); !w) return w;
  }
  return out->commit();
}

}  // namespace

Expected<std::vector<StreamedNode>> stream_to_folder(const std::vector<devices::nodes::NodeLink*>& links,
                                                     const StreamOptions& o, std::shared_ptr<core::BenchClock> clock) {
  if (auto bad = o.validate()) return fail(ErrorKind::invalid_input, *bad);
  if (links.empty()) return fail(ErrorKind::invalid_input, "no nodes to stream from");
  std::error_code ec;
  fs::create_directories(o.out, ec);
  if (ec) return fail(ErrorKind::io, fmt::format("cannot create {}: {}", o.out.string(), ec.message()));
  std::vector<StreamedNode> nodes(links.size());
  std::vector<std::ofstream> journals(links.size());
  for (std::size_t i = 0; i < links.size(); ++i) {
    auto id = links[i]->identity();
    if (!id) return tl::unexpected(id.error());
    if (auto ok = core::check_file_name(id->serial, fmt::format("{}: the serial", links[i]->describe())); !ok)
      return tl::unexpected(ok.error());
    nodes[i].serial = id->serial;
    nodes[i].csv = o.out / (id->serial + ".csv");
    nodes[i].journal = o.out / ("." + id->serial + ".journal");
    journals[i].open(nodes[i].journal, std::ios::binary | std::ios::trunc);
    if (!journals[i]) return fail(ErrorKind::io, fmt::format("cannot create {}", nodes[i].journal.string()));
  }
  devices::nodes::CaptureOptions co;
  co.rate_hz = o.rate_hz;
  co.samples = static_cast<std::size_t>(std::llround(o.seconds * o.rate_hz));
  co.keep_samples = false;
  co.stop = o.stop;
  if (auto bad = co.validate()) return fail(ErrorKind::invalid_input, *bad);
  // Raw frames as they arrive, flushed every 100: a crash loses nothing the OS was given.
  std::vector<std::size_t> since_flush(links.size(), 0);
  auto caps = devices::nodes::capture(
      links, co,
      [&](std::size_t i, const Sample& s) {
        const auto f = devices::nodes::encode_frame(s);
        journals[i].write(reinterpret_cast<const char*>(f.data()), static_cast<std::streamsize>(f.size()));
        if (++since_flush[i] >= 100) {
          journals[i].flush();
          since_flush[i] = 0;
        }
      },
      clock);
  for (auto& j : journals) j.close();
  // Times count from the first node's first sample: the earliest stream start.
  double t0 = INFINITY;
  for (const auto& c : caps)
    if (!c.error && c.received) {
      std::ifstream in(o.out / ("." + c.identity.serial + ".journal"), std::ios::binary);
      std::vector<std::uint8_t> head(4096);
      in.read(reinterpret_cast<char*>(head.data()), static_cast<std::streamsize>(head.size()));
      head.resize(static_cast<std::size_t>(in.gcount()));
      devices::nodes::StreamParser p;
      const auto first = p.push(head);
      if (!first.empty()) t0 = std::min(t0, c.host_time(first.front().node_ticks));
    }
  if (!std::isfinite(t0)) t0 = 0;
  for (std::size_t i = 0; i < caps.size(); ++i) {
    auto& n = nodes[i];
    const auto& c = caps[i];
    n.stats = c.stats;
    n.stale_dropped = c.stale_dropped;
    n.clock = c.clock;
    n.stopped_early = c.stopped_early;
    n.samples = c.received;
    if (c.error) {
      n.error = c.error;
      continue;
    }
    std::size_t rows = 0;
    if (auto w = journal_to_csv(n.journal, c, t0, n.csv, rows); !w) {
      n.error = w.error();
      continue;
    }
    n.samples = rows;
    fs::remove(n.journal, ec);
  }
  return nodes;
}

}  // namespace calbench::bench
