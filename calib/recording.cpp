#include "calib/recording.hpp"

#include <fmt/format.h>

#include <array>
#include <charconv>
#include <cmath>
#include <istream>
#include <iterator>
#include <ostream>
#include <set>
#include <sstream>

#include "core/file_name.hpp"
#include "core/text.hpp"

namespace calbench::calib {
namespace {

std::string trim(std::string_view s) {
  const auto b = s.find_first_not_of(" \t\r\n");
  if (b == std::string_view::npos) return {};
  const auto e = s.find_last_not_of(" \t\r\n");
  std::string out(s.substr(b, e - b + 1));
  if (out.size() >= 2 && out.front() == '"' && out.back() == '"') out = out.substr(1, out.size() - 2);
  return out;
}

std::vector<std::string> split_csv(const std::string& line) {
  std::vector<std::string> out;
  std::string cur;
  bool quoted = false;
  for (char c : line) {
    if (c == '"') quoted = !quoted;
    if (c == ',' && !quoted) {
      out.push_back(trim(cur));
      cur.clear();
    } else {
      cur.push_back(c);
    }
  }
  out.push_back(trim(cur));
  return out;
}

// Parses a finite number; NaN and infinities are refused because a fit over
// them silently yields NaN parameters.
Expected<double> parse_number(const std::string& text, const std::string& where, const std::string& column) {
  double v = 0;
  const char* b = text.data();
  const char* e = text.data() + text.size();
  if (!text.empty() && *b == '+') ++b;
  auto [p, ec] = std::from_chars(b, e, v);
  if (text.empty()) return fail(ErrorKind::invalid_input, fmt::format("{}: column '{}' is empty", where, column));
  if (ec != std::errc() || p != e) {
    std::string lower;
    for (char c : text) lower.push_back(static_cast<char>(std::tolower(static_cast<unsigned char>(c))));
    if (lower == "nan" || lower == "-nan" || lower == "inf" || lower == "-inf")
      return fail(ErrorKind::invalid_input,
                  fmt::format("{}: column '{}' is {} (not a finite number)", where, column, text));
    return fail(ErrorKind::invalid_input, fmt::format("{}: column '{}' value {} is not a number", where,
                                                      core::clip(column, 40), core::quote(text)));
  }
  if (!std::isfinite(v))
    return fail(ErrorKind::invalid_input, fmt::format("{}: column '{}' is {} (not a finite number)", where,
                                                      core::clip(column, 40), core::clip(text, 40)));
  return v;
}

// Names other tools use for our columns (docs/recording-format.md).
const std::map<std::string, std::vector<std::string>>& aliases() {
  static const std::map<std::string, std::vector<std::string>> a = {
      {"segment", {"part", "label", "pose"}},
      {"t", {"time", "time_s", "timestamp"}},
      {"ax", {"acc_x", "accel_x", "acc_x_raw"}},
      {"ay", {"acc_y", "accel_y", "acc_y_raw"}},
      {"az", {"acc_z", "accel_z", "acc_z_raw"}},
      {"gx", {"gyr_x", "gyro_x", "gyr_x_raw"}},
      {"gy", {"gyr_y", "gyro_y", "gyr_y_raw"}},
      {"gz", {"gyr_z", "gyro_z", "gyr_z_raw"}},
      {"temp_c", {"temp", "temperature", "temperature_c"}},
      {"index", {"samples", "n_samples", "sample", "n"}},
  };
  return a;
}

}  // namespace

std::vector<std::string> Recording::segment_names() const {
  std::vector<std::string> names;
  std::set<std::string> seen;
  for (const auto& r : rows)
    if (!r.segment.empty() && seen.insert(r.segment).second) names.push_back(r.segment);
  return names;
}

std::optional<std::string> RecordingFormat::validate() const {
  static const std::set<std::string> ours = {"segment", "t", "ax", "ay", "az", "gx", "gy", "gz", "temp_c", "index"};
  for (const auto& [k, v] : columns) {
    if (!ours.count(k))
      return fmt::format("column mapping '{}={}': '{}' is not one of segment, t, ax, ay, az, gx, gy, gz, temp_c, index",
                         k, v, k);
    if (v.empty()) return fmt::format("column mapping '{}=': the file's column name is empty", k);
  }
  if (sample_rate_hz && !(*sample_rate_hz > 0 && std::isfinite(*sample_rate_hz)))
    return fmt::format("sample rate {} Hz must be a positive number", *sample_rate_hz);
  return std::nullopt;
}

Expected<Recording> parse_recording_csv(std::istream& in, const std::string& source, const RecordingFormat& format) {
  if (auto bad = format.validate()) return fail(ErrorKind::invalid_input, *bad);
  std::string line;
  std::size_t lineno = 0;
  // Names and numbers end up in JSON and messages: the text must be UTF-8.
  auto not_utf8 = [&](const std::string& l) -> std::optional<Error> {
    const auto bad = core::first_invalid_utf8(l);
    if (!bad) return std::nullopt;
    return Error{ErrorKind::invalid_input,
                 fmt::format("{}:{}: not UTF-8 text (byte 0x{:02X} at column {}); save the file "
                             "as UTF-8",
                             source, lineno, static_cast<unsigned char>(l[*bad]), *bad + 1)};
  };
  // Skip blank and '#' comment lines before the header.
  while (std::getline(in, line)) {
    ++lineno;
    if (auto e = not_utf8(line)) return tl::unexpected(*e);
    if (!trim(line).empty() && trim(line)[0] != '#') break;
    line.clear();
  }
  if (trim(line).empty())
    return fail(ErrorKind::invalid_input, fmt::format("{}: the file is empty (expected a header line "
                                                      "'segment,t,ax,ay,az,gx,gy,gz')",
                                                      source));
  const auto header = split_csv(line);
  std::map<std::string, int> col;  // file column name -> index
  for (std::size_t i = 0; i < header.size(); ++i) col.emplace(header[i], static_cast<int>(i));

  auto find = [&](const std::string& ours) -> int {
    if (auto it = format.columns.find(ours); it != format.columns.end()) {
      auto c = col.find(it->second);
      return c == col.end() ? -2 : c->second;  // -2: mapped to a column that is not there
    }
    if (auto c = col.find(ours); c != col.end()) return c->second;
    for (const auto& alt : aliases().at(ours))
      if (auto c = col.find(alt); c != col.end()) return c->second;
    return -1;
  };

  const std::array<std::string, 10> names = {"segment", "t", "ax", "ay", "az", "gx", "gy", "gz", "temp_c", "index"};
  std::map<std::string, int> idx;
  for (const auto& n : names) {
    idx[n] = find(n);
    if (idx[n] == -2)
      return fail(ErrorKind::invalid_input,
                  fmt::format("{}: column mapping {}={} names a column the header does not have (header: {})", source,
                              n, format.columns.at(n), core::clip(fmt::format("{}", fmt::join(header, ",")), 120)));
  }
  for (const char* n : {"ax", "ay", "az"})
    if (idx[n] < 0)
      return fail(ErrorKind::invalid_input,
                  fmt::format("{}:{}: header has no column '{}' (header: {}); name the file's column with "
                              "--column {}=NAME",
                              source, lineno, n, core::clip(fmt::format("{}", fmt::join(header, ",")), 120), n));
  const int gyro_cols = (idx["gx"] >= 0) + (idx["gy"] >= 0) + (idx["gz"] >= 0);
  if (gyro_cols != 0 && gyro_cols != 3)
    return fail(
        ErrorKind::invalid_input,
        fmt::format("{}:{}: header has only some gyroscope columns; give all of gx, gy, gz or none", source, lineno));
  const bool time_from_index = idx["t"] < 0;
  if (time_from_index) {
    if (idx["index"] < 0)
      return fail(ErrorKind::invalid_input,
                  fmt::format("{}:{}: header has no column 't' (seconds) and no sample index column", source, lineno));
    if (!format.sample_rate_hz)
      return fail(ErrorKind::invalid_input,
                  fmt::format("{}:{}: header has no column 't' but a sample index '{}'; give --sample-rate HZ to "
                              "turn it into time",
                              source, lineno, core::clip(header[static_cast<std::size_t>(idx["index"])], 40)));
  }

  Recording rec;
  rec.source = source;
  rec.has_gyro = gyro_cols == 3;
  rec.has_temp = idx["temp_c"] >= 0;
  while (std::getline(in, line)) {
    ++lineno;
    const std::string trimmed = trim(line);
    if (trimmed.empty() || trimmed[0] == '#') continue;
    if (auto e = not_utf8(line)) return tl::unexpected(*e);
    const auto f = split_csv(line);
    const std::string where = fmt::format("{}:{}", source, lineno);
    if (f.size() < header.size())
      return fail(ErrorKind::invalid_input,
                  fmt::format("{}: line has {} fields, the header has {}", where, f.size(), header.size()));
    RecordingRow row;
    row.line = lineno;
    if (idx["segment"] >= 0) {
      row.segment = f[static_cast<std::size_t>(idx["segment"])];
      if (row.segment.size() > core::kMaxNameBytes)
        return fail(ErrorKind::invalid_input,
                    fmt::format("{}: segment name {} is {} bytes long; at most {}", where, core::quote(row.segment),
                                row.segment.size(), core::kMaxNameBytes));
    }
    auto num = [&](const char* n) -> Expected<double> {
      return parse_number(f[static_cast<std::size_t>(idx[n])], where, header[static_cast<std::size_t>(idx[n])]);
    };
    if (time_from_index) {
      auto v = num("index");
      if (!v) return tl::unexpected(v.error());
      row.t = *v / *format.sample_rate_hz;
    } else {
      auto v = num("t");
      if (!v) return tl::unexpected(v.error());
      row.t = *v;
    }
    for (int a = 0; a < 3; ++a) {
      auto v = num(std::array{"ax", "ay", "az"}[static_cast<std::size_t>(a)]);
      if (!v) return tl::unexpected(v.error());
      row.acc[a] = *v;
      if (rec.has_gyro) {
        auto g = num(std::array{"gx", "gy", "gz"}[static_cast<std::size_t>(a)]);
        if (!g) return tl::unexpected(g.error());
        row.gyr[a] = *g;
      }
    }
    if (rec.has_temp) {
      auto v = num("temp_c");
      if (!v) return tl::unexpected(v.error());
      row.temp_c = *v;
    }
    // Time may restart between segments (files grouped by segment), but not
    // within one: that would make a rotation's integral meaningless.
    if (!rec.rows.empty() && row.t < rec.rows.back().t && row.segment == rec.rows.back().segment)
      return fail(ErrorKind::invalid_input,
                  fmt::format("{}: time goes backwards within segment '{}' ({} s after {} s on line {})", where,
                              row.segment, row.t, rec.rows.back().t, rec.rows.back().line));
    rec.rows.push_back(std::move(row));
  }
  if (rec.rows.empty())
    return fail(ErrorKind::invalid_input, fmt::format("{}: the file has a header but no samples", source));
  return rec;
}

namespace {

struct XyzRow {
  double t;
  Eigen::Vector3d v;
  std::size_t line;
};

Expected<std::vector<XyzRow>> read_xyz(std::istream& in, const std::string& source) {
  std::vector<XyzRow> rows;
  std::string line;
  std::size_t lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    const auto t = trim(line);
    if (t.empty() || t[0] == '#' || t[0] == '%') continue;
    std::istringstream ss(t);
    std::vector<std::string> f;
    for (std::string w; ss >> w;) f.push_back(w);
    const std::string where = fmt::format("{}:{}", source, lineno);
    if (f.size() < 4)
      return fail(ErrorKind::invalid_input, fmt::format("{}: expected 4 columns 't x y z', found {}", where, f.size()));
    XyzRow r{0, Eigen::Vector3d::Zero(), lineno};
    const std::array<const char*, 4> cols = {"t", "x", "y", "z"};
    for (std::size_t i = 0; i < 4; ++i) {
      auto v = parse_number(f[i], where, cols[i]);
      if (!v) return tl::unexpected(v.error());
      if (i == 0)
        r.t = *v;
      else
        r.v[static_cast<int>(i - 1)] = *v;
    }
    if (!rows.empty() && r.t < rows.back().t)
      return fail(ErrorKind::invalid_input,
                  fmt::format("{}: time goes backwards ({} s after {} s)", where, r.t, rows.back().t));
    rows.push_back(r);
  }
  if (rows.empty()) return fail(ErrorKind::invalid_input, fmt::format("{}: no samples", source));
  return rows;
}

}  // namespace

Expected<Recording> parse_xyz_columns(std::istream& acc, const std::string& acc_source, std::istream* gyr,
                                      const std::string& gyr_source) {
  auto a = read_xyz(acc, acc_source);
  if (!a) return tl::unexpected(a.error());
  Recording rec;
  rec.source = acc_source;
  std::vector<XyzRow> g;
  if (gyr) {
    auto gg = read_xyz(*gyr, gyr_source);
    if (!gg) return tl::unexpected(gg.error());
    g = std::move(*gg);
    if (g.size() != a->size())
      return fail(ErrorKind::invalid_input,
                  fmt::format("{} has {} samples but {} has {}; the two files must be sampled together", acc_source,
                              a->size(), gyr_source, g.size()));
    rec.has_gyro = true;
  }
  rec.rows.reserve(a->size());
  for (std::size_t i = 0; i < a->size(); ++i) {
    RecordingRow r;
    r.t = (*a)[i].t;
    r.acc = (*a)[i].v;
    r.line = (*a)[i].line;
    if (rec.has_gyro) {
      if (std::abs(g[i].t - r.t) > 1e-6)
        return fail(ErrorKind::invalid_input,
                    fmt::format("{}:{}: time {} s differs from {}:{} ({} s); the files must share time stamps",
                                gyr_source, g[i].line, g[i].t, acc_source, r.line, r.t));
      r.gyr = g[i].v;
    }
    rec.rows.push_back(r);
  }
  return rec;
}

std::string recording_csv_header(bool has_gyro, bool has_temp) {
  std::string h = "segment,t,ax,ay,az";
  if (has_gyro) h += ",gx,gy,gz";
  if (has_temp) h += ",temp_c";
  return h + "\n";
}

void append_recording_csv_row(std::string& out, const RecordingRow& r, bool has_gyro, bool has_temp) {
  auto it = std::back_inserter(out);
  fmt::format_to(it, "{},{},{},{},{}", r.segment, r.t, r.acc[0], r.acc[1], r.acc[2]);
  if (has_gyro) fmt::format_to(it, ",{},{},{}", r.gyr[0], r.gyr[1], r.gyr[2]);
  if (has_temp) fmt::format_to(it, ",{}", r.temp_c);
  out += '\n';
}

void write_recording_csv(std::ostream& out, const Recording& rec) {
  out << recording_csv_header(rec.has_gyro, rec.has_temp);
  std::string line;
  for (const auto& r : rec.rows) {
    line.clear();
    append_recording_csv_row(line, r, rec.has_gyro, rec.has_temp);
    out << line;
  }
}

}  // namespace calbench::calib
