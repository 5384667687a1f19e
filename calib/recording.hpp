#pragma once
// A recording is what a node produced: raw ADC counts per sample, labelled with
// the segment (pose, spin, rotation) they belong to. It is the import format of
// docs/recording-format.md, so recordings made by any tool can be fitted.
#include <Eigen/Core>
#include <iosfwd>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "core/error.hpp"

namespace calbench::calib {

struct RecordingRow {
  std::string segment;                            // empty: not labelled (motion, or not yet segmented)
  double t = 0;                                   // seconds
  Eigen::Vector3d acc = Eigen::Vector3d::Zero();  // raw counts
  Eigen::Vector3d gyr = Eigen::Vector3d::Zero();  // raw counts; meaningless unless has_gyro
  double temp_c = 0;                              // meaningless unless has_temp
  std::size_t line = 0;                           // 1-based line of the source, for messages
};

struct Recording {
  std::string source;  // file name, used in messages
  bool has_gyro = false;
  bool has_temp = false;
  std::vector<RecordingRow> rows;

  // Segment names in order of first appearance (unlabelled rows excluded).
  std::vector<std::string> segment_names() const;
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
Expected<Recording> parse_recording_csv(std::istream& in, const std::string& source,
                                        const RecordingFormat& format = {});

// Parses whitespace-separated "t x y z" files (imu_tk's ASCII .mat), one for the
// accelerometer and optionally one for the gyroscope with the same time stamps.
Expected<Recording> parse_xyz_columns(std::istream& acc, const std::string& acc_source, std::istream* gyr,
                                      const std::string& gyr_source);

// Writes the CSV import format (the gyroscope and temperature columns only
// when the recording has them). Numbers keep full precision.
void write_recording_csv(std::ostream& out, const Recording& rec);
// The same a line at a time, for writers that stream rows as they come.
std::string recording_csv_header(bool has_gyro, bool has_temp);
void append_recording_csv_row(std::string& out, const RecordingRow& row, bool has_gyro, bool has_temp);

}  // namespace calbench::calib
