#pragma once
// A recording is what a node produced: raw ADC counts per sample, labelled with
// the segment (pose, spin, rotation) they belong to. It is the import format of
// docs/recording-format.md, so recordings made by any tool can be fitted.
#include <Eigen/Core>
#include <cstdint>
#include <iosfwd>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "core/error.hpp"
#include "core/huge_pages.hpp"
#include "core/text_lines.hpp"

namespace calbench::calib {

// A row is kept small (72 bytes): a recording of 10 000 samples per segment
// has 700 000 of them. Its segment is an index into its recording's names.
struct RecordingRow {
  double t = 0;                                   // seconds
  Eigen::Vector3d acc = Eigen::Vector3d::Zero();  // raw counts
  Eigen::Vector3d gyr = Eigen::Vector3d::Zero();  // raw counts; meaningless unless has_gyro
  double temp_c = 0;                              // meaningless unless has_temp
  std::uint32_t segment = 0;                      // Recording::segment_name(); 0: not labelled
  std::uint32_t line = 0;                         // 1-based line of the source, for messages
};

struct Recording {
  std::string source;  // file name, used in messages
  bool has_gyro = false;
  bool has_temp = false;
  std::vector<RecordingRow, core::HugePageAllocator<RecordingRow>> rows;

  // The name of a row's segment; empty: not labelled (motion, or not yet segmented).
  const std::string& segment_name(const RecordingRow& row) const { return segment_name(row.segment); }
  const std::string& segment_name(std::uint32_t id) const { return segment_table_.at(id); }
  // The index of a segment name (added when new); "" is 0.
  std::uint32_t segment_id(std::string_view name);
  // Adds a row labelled `segment`.
  void add_row(RecordingRow row, std::string_view segment);
  // Appends another recording's rows, their segments renamed into this one's.
  void append(const Recording& other);
  // Segment names in order of first appearance (unlabelled rows excluded).
  std::vector<std::string> segment_names() const;

 private:
  struct Hash {
    using is_transparent = void;
    std::size_t operator()(std::string_view s) const { return std::hash<std::string_view>{}(s); }
  };
  std::vector<std::string> segment_table_{std::string()};
  std::unordered_map<std::string, std::uint32_t, Hash, std::equal_to<>> segment_index_;
};

// How to read a CSV whose columns are not named as ours.
struct RecordingFormat {
  // our column -> the file's column, e.g. {"ax", "acc_x"}; applied before the
  // built-in aliases of docs/recording-format.md.
  std::map<std::string, std::string> columns;
  // When the file has a sample index instead of t: t = index / rate.
  std::optional<double> sample_rate_hz;

  std::optional<std::string> validate() const;
};

// Parses the CSV import format. Every failure names the source and line.
// Lines are read one at a time (core::TextLines): a file is parsed as it is
// read, at the cost of its rows plus one block.
Expected<Recording> parse_recording_csv(core::TextLines& lines, const std::string& source,
                                        const RecordingFormat& format = {});
Expected<Recording> parse_recording_csv(std::string_view text, const std::string& source,
                                        const RecordingFormat& format = {});

// Parses whitespace-separated "t x y z" files (imu_tk's ASCII .mat), one for the
// accelerometer and optionally one for the gyroscope with the same time stamps;
// the two are read side by side.
Expected<Recording> parse_xyz_columns(core::TextLines& acc, const std::string& acc_source, core::TextLines* gyr,
                                      const std::string& gyr_source);
Expected<Recording> parse_xyz_columns(std::string_view acc, const std::string& acc_source,
                                      std::optional<std::string_view> gyr, const std::string& gyr_source);

// The comment marks of the formats: '#' in the CSV import format, '#' and '%'
// (MATLAB's) in the xyz files.
inline constexpr std::string_view kCsvCommentMarks = "#";
inline constexpr std::string_view kXyzCommentMarks = "#%";
// The first line of `head` that is neither blank nor a comment of either
// format: what tells the formats apart (a comma: CSV). Empty if there is none.
std::string_view first_content_line(std::string_view head);

// Writes the CSV import format (the gyroscope and temperature columns only
// when the recording has them). Numbers keep full precision.
void write_recording_csv(std::ostream& out, const Recording& rec);
// The same a line at a time, for writers that stream rows as they come.
std::string recording_csv_header(bool has_gyro, bool has_temp);
void append_recording_csv_row(std::string& out, std::string_view segment, const RecordingRow& row, bool has_gyro,
                              bool has_temp);

}  // namespace calbench::calib
