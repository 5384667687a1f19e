#include "bench/stream.hpp"

#include <fmt/format.h>

#include <array>
#include <charconv>
#include <cmath>
#include <fstream>
#include <iterator>

#include "bench/node_rows.hpp"
#include "core/atomic_file.hpp"
#include "core/file_name.hpp"

namespace calbench::bench {
namespace fs = std::filesystem;
using devices::nodes::StreamSample;

std::optional<std::string> StreamOptions::validate() const {
  if (rate_hz < 1 || rate_hz > 10000) return fmt::format("--rate {} Hz must be 1-10000", rate_hz);
  if (!(seconds > 0) || seconds > 7 * 86400.0)
    return fmt::format("--seconds {:.6g} must be above 0 and at most a week (604800)", seconds);
  return std::nullopt;
}

namespace {

// A journal line: the node's time, the six counts and the temperature (empty: none), each as
// the shortest text that reads back to the same double.
void append_journal_line(std::string& out, const StreamSample& s) {
  fmt::format_to(std::back_inserter(out), "{},{},{},{},{},{},{},", s.node_s, s.counts[0], s.counts[1], s.counts[2],
                 s.counts[3], s.counts[4], s.counts[5]);
  if (s.temp_c) fmt::format_to(std::back_inserter(out), "{}", *s.temp_c);
  out += '\n';
}

std::optional<StreamSample> read_journal_line(const std::string& line) {
  StreamSample s;
  std::array<double, 7> v{};
  const char* p = line.data();
  const char* end = line.data() + line.size();
  for (std::size_t k = 0; k < 7; ++k) {
    const auto [next, ec] = std::from_chars(p, end, v[k]);
    if (ec != std::errc() || next == end || *next != ',') return std::nullopt;
    p = next + 1;
  }
  s.node_s = v[0];
  for (std::size_t k = 0; k < 6; ++k) s.counts[k] = v[k + 1];
  if (p != end) {
    double t = 0;
    const auto [next, ec] = std::from_chars(p, end, t);
    if (ec != std::errc() || next != end) return std::nullopt;
    s.temp_c = t;
  }
  return s;
}

// The journal of one node read back a line at a time: constant memory.
Expected<void> journal_to_csv(const fs::path& journal, const devices::nodes::NodeCapture& c, double t0,
                              const fs::path& csv, std::size_t& rows) {
  std::ifstream in(journal, std::ios::binary);
  if (!in) return fail(ErrorKind::io, fmt::format("cannot read {}", journal.string()));
  auto out = core::AtomicFileWriter::open(csv);
  if (!out) return tl::unexpected(out.error());
  if (auto w = out->write(calib::recording_csv_header(true, c.has_temperature)); !w) return w;
  std::string line, text;
  rows = 0;
  std::size_t number = 0;
  while (std::getline(in, line)) {
    ++number;
    const auto s = read_journal_line(line);
    if (!s) return fail(ErrorKind::io, fmt::format("{}:{}: not a journal line", journal.string(), number));
    calib::append_recording_csv_row(text, "", recording_row(*s, c.host_time(*s) - t0), true, c.has_temperature);
    ++rows;
    if (text.size() > (std::size_t{1} << 16)) {
      if (auto w = out->write(text); !w) return w;
      text.clear();
    }
  }
  if (auto w = out->write(text); !w) return w;
  return out->commit();
}

// The first journal line's sample, if any.
std::optional<StreamSample> first_sample(const fs::path& journal) {
  std::ifstream in(journal, std::ios::binary);
  std::string line;
  if (!std::getline(in, line)) return std::nullopt;
  return read_journal_line(line);
}

}  // namespace

Expected<std::vector<StreamedNode>> stream_to_folder(const std::vector<devices::nodes::NodeStream*>& links,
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
    nodes[i].describe = links[i]->describe();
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
  // Samples as they arrive, flushed every 100: a crash loses nothing the OS was given.
  std::vector<std::size_t> since_flush(links.size(), 0);
  std::string line;
  auto caps = devices::nodes::capture(
      links, co,
      [&](std::size_t i, const StreamSample& s) {
        line.clear();
        append_journal_line(line, s);
        journals[i].write(line.data(), static_cast<std::streamsize>(line.size()));
        if (++since_flush[i] >= 100) {
          journals[i].flush();
          since_flush[i] = 0;
        }
        if (o.on_sample) o.on_sample(i, s);
      },
      clock);
  for (auto& j : journals) j.close();
  // Times count from the first node's first sample: the earliest stream start.
  double t0 = INFINITY;
  for (std::size_t i = 0; i < caps.size(); ++i)
    if (!caps[i].error && caps[i].received)
      if (const auto first = first_sample(nodes[i].journal)) t0 = std::min(t0, caps[i].host_time(*first));
  if (!std::isfinite(t0)) t0 = 0;
  for (std::size_t i = 0; i < caps.size(); ++i) {
    auto& n = nodes[i];
    const auto& c = caps[i];
    n.stats = c.stats;
    n.timing = c.timing;
    n.clock = c.clock;
    n.stopped_early = c.stopped_early;
    n.samples = c.received;
    n.wanted = c.wanted;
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
