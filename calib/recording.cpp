#include "calib/recording.hpp"

#include <fmt/format.h>

#include <array>
#include <charconv>
#include <cmath>
#include <iterator>
#include <ostream>
#include <set>

#include "core/file_name.hpp"
#include "core/text.hpp"

namespace calbench::calib {
namespace {

// (By hand rather than find_first_not_of(" \t\r\n"), which looks each byte
// up in the set with a call: a third of the time of loading a file.)
constexpr bool is_blank(char c) {
  return c == ' ' || c == '\t' || c == '\r' || c == '\n';
}

std::size_t first_non_blank(std::string_view s, std::size_t from = 0) {
  while (from < s.size() && is_blank(s[from])) ++from;
  return from;
}
std::size_t first_blank(std::string_view s, std::size_t from) {
  while (from < s.size() && !is_blank(s[from])) ++from;
  return from;
}

// A field without the blanks around it, and without the quotes around it when
// it is quoted.
std::string_view trim(std::string_view s) {
  const auto b = first_non_blank(s);
  auto e = s.size();
  while (e > b && is_blank(s[e - 1])) --e;
  s = s.substr(b, e - b);
  if (s.size() >= 2 && s.front() == '"' && s.back() == '"') s = s.substr(1, s.size() - 2);
  return s;
}

bool blank_or_comment(std::string_view line, std::string_view comment_marks) {
  const auto b = first_non_blank(line);
  return b == line.size() || comment_marks.find(line[b]) != std::string_view::npos;
}

// Splits at the commas outside quotes, into views of `line` (reused between lines).
void split_csv(std::string_view line, std::vector<std::string_view>& out) {
  out.clear();
  if (line.find('"') == std::string_view::npos) {
    for (std::size_t b = 0;;) {
      const auto c = line.find(',', b);
      out.push_back(trim(line.substr(b, c == std::string_view::npos ? std::string_view::npos : c - b)));
      if (c == std::string_view::npos) return;
      b = c + 1;
    }
  }
  bool quoted = false;
  std::size_t b = 0;
  for (std::size_t i = 0; i < line.size(); ++i) {
    if (line[i] == '"') quoted = !quoted;
    if (line[i] == ',' && !quoted) {
      out.push_back(trim(line.substr(b, i - b)));
      b = i + 1;
    }
  }
  out.push_back(trim(line.substr(b)));
}

// Where a message points: "SOURCE:LINE", formatted only when there is a message.
struct Place {
  const std::string& source;
  std::size_t line;
};

Error bad_number(std::string_view text, Place at, std::string_view column) {
  const auto where = fmt::format("{}:{}", at.source, at.line);
  if (text.empty()) return {ErrorKind::invalid_input, fmt::format("{}: column '{}' is empty", where, column)};
  std::string lower;
  for (char c : text.substr(0, 8)) lower.push_back(static_cast<char>(std::tolower(static_cast<unsigned char>(c))));
  if (text.size() <= 4 && (lower == "nan" || lower == "-nan" || lower == "inf" || lower == "-inf"))
    return {ErrorKind::invalid_input,
            fmt::format("{}: column '{}' is {} (not a finite number)", where, core::clip(column, 40), text)};
  return {ErrorKind::invalid_input,
          fmt::format("{}: column '{}' value {} is not a number", where, core::clip(column, 40), core::quote(text))};
}

// The numbers recordings hold — at most 15 significant digits and a power of
// ten within ±22, such as imu_tk's "3.3108000e+04" — exactly, in one
// multiplication or division of two exactly representable doubles (Clinger's
// fast path, the first thing std::from_chars tries too, here without its
// general machinery: half the time of loading such a file). False for anything
// else, which std::from_chars then parses; the result is the same either way
// (tested against it).
bool parse_simple_decimal(const char* b, const char* e, double& out) {
  static constexpr double kPow10[] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,  1e8,  1e9,  1e10, 1e11,
                                      1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};
  const bool negative = b < e && *b == '-';
  if (negative) ++b;
  std::uint64_t mantissa = 0;
  int significant = 0, exponent = 0;
  bool any = false;
  const auto digit = [&](char c, bool after_point) {
    any = true;
    if (mantissa == 0 && c == '0') {  // a leading zero: no significant digit
      exponent -= after_point;
      return true;
    }
    if (++significant > 15) return false;
    mantissa = mantissa * 10 + static_cast<std::uint64_t>(c - '0');
    exponent -= after_point;
    return true;
  };
  for (; b < e && *b >= '0' && *b <= '9'; ++b)
    if (!digit(*b, false)) return false;
  if (b < e && *b == '.')
    for (++b; b < e && *b >= '0' && *b <= '9'; ++b)
      if (!digit(*b, true)) return false;
  if (!any) return false;
  if (b < e && (*b == 'e' || *b == 'E')) {
    ++b;
    const bool minus = b < e && *b == '-';
    if (b < e && (*b == '-' || *b == '+')) ++b;
    int x = 0, n = 0;
    for (; b < e && *b >= '0' && *b <= '9' && n < 4; ++b, ++n) x = x * 10 + (*b - '0');
    if (n == 0 || n == 4) return false;
    exponent += minus ? -x : x;
  }
  if (b != e) return false;
  double v = static_cast<double>(mantissa);  // exact: below 10^15 < 2^53
  if (mantissa != 0) {
    if (exponent < -22 || exponent > 22) return false;
    v = exponent >= 0 ? v * kPow10[exponent] : v / kPow10[-exponent];
  }
  out = negative ? -v : v;
  return true;
}

// Parses a finite number in place; NaN and infinities are refused because a
// fit over them silently yields NaN parameters.
Expected<double> parse_number(std::string_view text, Place at, std::string_view column) {
  double v = 0;
  const char* b = text.data();
  const char* e = text.data() + text.size();
  if (!text.empty() && *b == '+') ++b;
  if (b < e && *b != '+' && parse_simple_decimal(b, e, v)) return v;
  const auto [p, ec] = std::from_chars(b, e, v);
  if (text.empty() || ec != std::errc() || p != e) return tl::unexpected(bad_number(text, at, column));
  if (!std::isfinite(v))
    return fail(ErrorKind::invalid_input, fmt::format("{}:{}: column '{}' is {} (not a finite number)", at.source,
                                                      at.line, core::clip(column, 40), core::clip(text, 40)));
  return v;
}

// Names and numbers end up in JSON and messages: the text must be UTF-8.
std::optional<Error> not_utf8(std::string_view line, Place at) {
  const auto bad = core::first_invalid_utf8(line);
  if (!bad) return std::nullopt;
  return Error{ErrorKind::invalid_input,
               fmt::format("{}:{}: not UTF-8 text (byte 0x{:02X} at column {}); save the file as UTF-8", at.source,
                           at.line, static_cast<unsigned char>(line[*bad]), *bad + 1)};
}

// Reserves the rows of the whole text once a sample of lines shows their length,
// so that a large file's rows are allocated once, not doubled as they come.
class RowReserve {
 public:
  using Rows = decltype(Recording::rows);
  RowReserve(const core::TextLines& lines, Rows& rows) : lines_(lines), rows_(rows) {}
  // After each row.
  void row_added() {
    if (rows_.size() != kSample || !lines_.size_bytes()) return;
    const double per_row = static_cast<double>(lines_.consumed_bytes()) / static_cast<double>(kSample);
    rows_.reserve(static_cast<std::size_t>(1.02 * static_cast<double>(*lines_.size_bytes()) / per_row) + kSample);
  }

 private:
  static constexpr std::size_t kSample = 1024;
  const core::TextLines& lines_;
  Rows& rows_;
};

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

std::uint32_t line_of(const core::TextLines& lines) {
  return static_cast<std::uint32_t>(std::min<std::size_t>(lines.line_number(), UINT32_MAX));
}

}  // namespace

std::uint32_t Recording::segment_id(std::string_view name) {
  if (name.empty()) return 0;
  if (const auto it = segment_index_.find(name); it != segment_index_.end()) return it->second;
  const auto id = static_cast<std::uint32_t>(segment_table_.size());
  segment_table_.emplace_back(name);
  segment_index_.emplace(segment_table_.back(), id);
  return id;
}

void Recording::add_row(RecordingRow row, std::string_view segment) {
  row.segment = segment_id(segment);
  rows.push_back(row);
}

void Recording::append(const Recording& other) {
  std::vector<std::uint32_t> to(other.segment_table_.size());
  for (std::size_t i = 0; i < to.size(); ++i) to[i] = segment_id(other.segment_table_[i]);
  rows.reserve(rows.size() + other.rows.size());
  for (auto row : other.rows) {
    row.segment = to.at(row.segment);
    rows.push_back(row);
  }
}

std::vector<std::string> Recording::segment_names() const {
  std::vector<std::string> names;
  std::vector<bool> seen(segment_table_.size(), false);
  for (const auto& r : rows)
    if (r.segment != 0 && !seen.at(r.segment)) {
      seen[r.segment] = true;
      names.push_back(segment_table_[r.segment]);
    }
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

Expected<Recording> parse_recording_csv(std::string_view text, const std::string& source,
                                        const RecordingFormat& format) {
  core::MemoryLines lines(text);
  return parse_recording_csv(lines, source, format);
}

Expected<Recording> parse_recording_csv(core::TextLines& lines, const std::string& source,
                                        const RecordingFormat& format) {
  if (auto bad = format.validate()) return fail(ErrorKind::invalid_input, *bad);
  auto at = [&] { return Place{source, lines.line_number()}; };
  // Skip blank and '#' comment lines before the header.
  std::optional<std::string_view> line;
  while ((line = lines.next())) {
    if (auto e = not_utf8(*line, at())) return tl::unexpected(*e);
    if (!blank_or_comment(*line, kCsvCommentMarks)) break;
  }
  if (auto e = lines.error()) return tl::unexpected(*e);
  if (!line)
    return fail(ErrorKind::invalid_input, fmt::format("{}: the file is empty (expected a header line "
                                                      "'segment,t,ax,ay,az,gx,gy,gz')",
                                                      source));
  const std::size_t lineno = lines.line_number();
  std::vector<std::string_view> fields;
  split_csv(*line, fields);
  const std::vector<std::string> header(fields.begin(), fields.end());
  std::map<std::string, int, std::less<>> col;  // file column name -> index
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
  const auto header_text = [&] { return core::clip(fmt::format("{}", fmt::join(header, ",")), 120); };

  enum Column { kSegment, kT, kAx, kAy, kAz, kGx, kGy, kGz, kTemp, kIndex, kColumns };
  const std::array<std::string, kColumns> names = {"segment", "t",  "ax", "ay",     "az",
                                                   "gx",      "gy", "gz", "temp_c", "index"};
  std::array<int, kColumns> idx{};
  for (int n = 0; n < kColumns; ++n) {
    idx[n] = find(names[n]);
    if (idx[n] == -2)
      return fail(ErrorKind::invalid_input,
                  fmt::format("{}: column mapping {}={} names a column the header does not have (header: {})", source,
                              names[n], format.columns.at(names[n]), header_text()));
  }
  for (int n : {kAx, kAy, kAz})
    if (idx[n] < 0)
      return fail(ErrorKind::invalid_input,
                  fmt::format("{}:{}: header has no column '{}' (header: {}); name the file's column with "
                              "--column {}=NAME",
                              source, lineno, names[n], header_text(), names[n]));
  const int gyro_cols = (idx[kGx] >= 0) + (idx[kGy] >= 0) + (idx[kGz] >= 0);
  if (gyro_cols != 0 && gyro_cols != 3)
    return fail(
        ErrorKind::invalid_input,
        fmt::format("{}:{}: header has only some gyroscope columns; give all of gx, gy, gz or none", source, lineno));
  const bool time_from_index = idx[kT] < 0;
  if (time_from_index) {
    if (idx[kIndex] < 0)
      return fail(ErrorKind::invalid_input,
                  fmt::format("{}:{}: header has no column 't' (seconds) and no sample index column", source, lineno));
    if (!format.sample_rate_hz)
      return fail(ErrorKind::invalid_input,
                  fmt::format("{}:{}: header has no column 't' but a sample index '{}'; give --sample-rate HZ to "
                              "turn it into time",
                              source, lineno, core::clip(header[static_cast<std::size_t>(idx[kIndex])], 40)));
  }

  Recording rec;
  rec.source = source;
  rec.has_gyro = gyro_cols == 3;
  rec.has_temp = idx[kTemp] >= 0;
  RowReserve reserve(lines, rec.rows);
  while ((line = lines.next())) {
    if (blank_or_comment(*line, kCsvCommentMarks)) continue;
    if (auto e = not_utf8(*line, at())) return tl::unexpected(*e);
    split_csv(*line, fields);
    if (fields.size() < header.size())
      return fail(ErrorKind::invalid_input, fmt::format("{}:{}: line has {} fields, the header has {}", source,
                                                        lines.line_number(), fields.size(), header.size()));
    RecordingRow row;
    row.line = line_of(lines);
    if (idx[kSegment] >= 0) {
      const auto name = fields[static_cast<std::size_t>(idx[kSegment])];
      if (name.size() > core::kMaxNameBytes)
        return fail(ErrorKind::invalid_input,
                    fmt::format("{}:{}: segment name {} is {} bytes long; at most {}", source, lines.line_number(),
                                core::quote(name), name.size(), core::kMaxNameBytes));
      row.segment = !name.empty() && !rec.rows.empty() && rec.segment_name(rec.rows.back()) == name
                        ? rec.rows.back().segment
                        : rec.segment_id(name);
    }
    const auto num = [&](int n) -> Expected<double> {
      const auto i = static_cast<std::size_t>(idx[n]);
      return parse_number(fields[i], at(), header[i]);
    };
    const auto t = num(time_from_index ? kIndex : kT);
    if (!t) return tl::unexpected(t.error());
    row.t = time_from_index ? *t / *format.sample_rate_hz : *t;
    for (int a = 0; a < 3; ++a) {
      const auto v = num(kAx + a);
      if (!v) return tl::unexpected(v.error());
      row.acc[a] = *v;
      if (rec.has_gyro) {
        const auto g = num(kGx + a);
        if (!g) return tl::unexpected(g.error());
        row.gyr[a] = *g;
      }
    }
    if (rec.has_temp) {
      const auto v = num(kTemp);
      if (!v) return tl::unexpected(v.error());
      row.temp_c = *v;
    }
    // Time may restart between segments (files grouped by segment), but not
    // within one: that would make a rotation's integral meaningless.
    if (!rec.rows.empty() && row.t < rec.rows.back().t && row.segment == rec.rows.back().segment)
      return fail(
          ErrorKind::invalid_input,
          fmt::format("{}:{}: time goes backwards within segment '{}' ({} s after {} s on line {})", source,
                      lines.line_number(), rec.segment_name(row), row.t, rec.rows.back().t, rec.rows.back().line));
    rec.rows.push_back(row);
    reserve.row_added();
  }
  if (auto e = lines.error()) return tl::unexpected(*e);
  if (rec.rows.empty())
    return fail(ErrorKind::invalid_input, fmt::format("{}: the file has a header but no samples", source));
  return rec;
}

namespace {

struct XyzRow {
  double t = 0;
  Eigen::Vector3d v = Eigen::Vector3d::Zero();
};

// The next sample of an xyz file: nullopt at its end, an error for a bad line.
// A line of four plain numbers (every line of such a file), parsed in one
// pass; false sends the line to the general path, which names what is wrong.
bool plain_xyz_line(std::string_view line, XyzRow& r) {
  const char* p = line.data();
  const char* const e = p + line.size();
  double v[4];
  int n = 0;
  while (true) {
    while (p < e && is_blank(*p)) ++p;
    if (p == e) break;
    if (n == 4) return false;
    const char* q = p;
    while (q < e && !is_blank(*q)) ++q;
    if (!parse_simple_decimal(p, q, v[n++])) return false;
    p = q;
  }
  if (n != 4) return false;
  r.t = v[0];
  r.v = Eigen::Vector3d(v[1], v[2], v[3]);
  return true;
}

Expected<std::optional<XyzRow>> next_xyz(core::TextLines& lines, const std::string& source) {
  while (const auto line = lines.next()) {
    if (XyzRow r; plain_xyz_line(*line, r)) return std::optional<XyzRow>(r);
    if (blank_or_comment(*line, kXyzCommentMarks)) continue;
    std::array<std::string_view, 4> f;
    std::size_t n = 0, i = 0;
    while (true) {
      i = first_non_blank(*line, i);
      if (i == line->size()) break;
      const auto e = first_blank(*line, i);
      if (n < f.size()) f[n] = line->substr(i, e - i);
      ++n;
      i = e;
    }
    const Place at{source, lines.line_number()};
    if (n < 4)
      return fail(ErrorKind::invalid_input,
                  fmt::format("{}:{}: expected 4 columns 't x y z', found {}", source, at.line, n));
    XyzRow r;
    constexpr std::array<std::string_view, 4> cols = {"t", "x", "y", "z"};
    for (std::size_t c = 0; c < 4; ++c) {
      const auto v = parse_number(f[c], at, cols[c]);
      if (!v) return tl::unexpected(v.error());
      (c == 0 ? r.t : r.v[static_cast<int>(c - 1)]) = *v;
    }
    return std::optional<XyzRow>(r);
  }
  if (auto e = lines.error()) return tl::unexpected(*e);
  return std::optional<XyzRow>();
}

// Samples left in a file after the other ended: for the message that says both counts.
Expected<std::size_t> count_rest(core::TextLines& lines, const std::string& source) {
  std::size_t n = 0;
  while (true) {
    auto r = next_xyz(lines, source);
    if (!r) return tl::unexpected(r.error());
    if (!*r) return n;
    ++n;
  }
}

}  // namespace

Expected<Recording> parse_xyz_columns(std::string_view acc, const std::string& acc_source,
                                      std::optional<std::string_view> gyr, const std::string& gyr_source) {
  core::MemoryLines a(acc);
  if (!gyr) return parse_xyz_columns(a, acc_source, nullptr, gyr_source);
  core::MemoryLines g(*gyr);
  return parse_xyz_columns(a, acc_source, &g, gyr_source);
}

Expected<Recording> parse_xyz_columns(core::TextLines& acc, const std::string& acc_source, core::TextLines* gyr,
                                      const std::string& gyr_source) {
  Recording rec;
  rec.source = acc_source;
  rec.has_gyro = gyr != nullptr;
  RowReserve reserve(acc, rec.rows);
  std::optional<double> last_t[2];
  while (true) {
    auto a = next_xyz(acc, acc_source);
    if (!a) return tl::unexpected(a.error());
    Expected<std::optional<XyzRow>> g = std::optional<XyzRow>();
    if (gyr) {
      g = next_xyz(*gyr, gyr_source);
      if (!g) return tl::unexpected(g.error());
    }
    if (!*a && (!gyr || !*g)) break;
    if (gyr && (!*a || !*g)) {
      // One file ended first: count the other's rest for the message.
      auto rest = count_rest(*a ? acc : *gyr, *a ? acc_source : gyr_source);
      if (!rest) return tl::unexpected(rest.error());
      const std::size_t shorter = rec.rows.size(), longer = rec.rows.size() + 1 + *rest;
      return fail(ErrorKind::invalid_input,
                  fmt::format("{} has {} samples but {} has {}; the two files must be sampled together", acc_source,
                              *a ? longer : shorter, gyr_source, *a ? shorter : longer));
    }
    const XyzRow* rows[2] = {&**a, gyr ? &**g : nullptr};
    core::TextLines* files[2] = {&acc, gyr};
    const std::string* sources[2] = {&acc_source, &gyr_source};
    for (int k = 0; k < (gyr ? 2 : 1); ++k) {
      if (last_t[k] && rows[k]->t < *last_t[k])
        return fail(ErrorKind::invalid_input, fmt::format("{}:{}: time goes backwards ({} s after {} s)", *sources[k],
                                                          files[k]->line_number(), rows[k]->t, *last_t[k]));
      last_t[k] = rows[k]->t;
    }
    RecordingRow r;
    r.t = rows[0]->t;
    r.acc = rows[0]->v;
    r.line = line_of(acc);
    if (gyr) {
      if (std::abs(rows[1]->t - r.t) > 1e-6)
        return fail(ErrorKind::invalid_input,
                    fmt::format("{}:{}: time {} s differs from {}:{} ({} s); the files must share time stamps",
                                gyr_source, gyr->line_number(), rows[1]->t, acc_source, r.line, r.t));
      r.gyr = rows[1]->v;
    }
    rec.rows.push_back(r);
    reserve.row_added();
  }
  if (rec.rows.empty()) return fail(ErrorKind::invalid_input, fmt::format("{}: no samples", acc_source));
  return rec;
}

std::string recording_csv_header(bool has_gyro, bool has_temp) {
  std::string h = "segment,t,ax,ay,az";
  if (has_gyro) h += ",gx,gy,gz";
  if (has_temp) h += ",temp_c";
  return h + "\n";
}

void append_recording_csv_row(std::string& out, std::string_view segment, const RecordingRow& r, bool has_gyro,
                              bool has_temp) {
  auto it = std::back_inserter(out);
  fmt::format_to(it, "{},{},{},{},{}", segment, r.t, r.acc[0], r.acc[1], r.acc[2]);
  if (has_gyro) fmt::format_to(it, ",{},{},{}", r.gyr[0], r.gyr[1], r.gyr[2]);
  if (has_temp) fmt::format_to(it, ",{}", r.temp_c);
  out += '\n';
}

void write_recording_csv(std::ostream& out, const Recording& rec) {
  out << recording_csv_header(rec.has_gyro, rec.has_temp);
  std::string line;
  for (const auto& r : rec.rows) {
    line.clear();
    append_recording_csv_row(line, rec.segment_name(r), r, rec.has_gyro, rec.has_temp);
    out << line;
  }
}

std::string_view first_content_line(std::string_view head) {
  while (!head.empty()) {
    const auto nl = head.find('\n');
    const auto line = head.substr(0, nl);
    if (!blank_or_comment(line, kXyzCommentMarks)) return line;
    if (nl == std::string_view::npos) break;
    head.remove_prefix(nl + 1);
  }
  return {};
}

}  // namespace calbench::calib
