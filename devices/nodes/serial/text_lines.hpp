#pragma once
// Text lines, as an Arduino or ESP32 sketch prints raw counts: one sample per line, its fields
// split by a delimiter, read as the node profile's text format says —
//
//   i2cdevlib's MPU6050_raw example:  "a/g:\t-1032\t148\t16236\t-25\t41\t-12"   (prefix "a/g:", tabs)
//   a plain CSV with a header:        "t_ms,ax,ay,az,gx,gy,gz" then "1200,-1032,148,16236,-25,41,-12"
//   labelled fields (Adafruit_MPU6050's plotter example, the Arduino serial plotter's format):
//                                     "AccelX:0.12,AccelY:-0.30,AccelZ:9.79,GyroX:-0.01,GyroY:0.02,GyroZ:0.00"
//
// A channel is a column, by number (0 is the first field after the prefix) or by the header's
// name, or, with labelled fields (`labels`, the separator between a field's label and its value),
// by its label wherever it stands in the line; each has a scale (value = field · scale). A device time column, when
// there is one, is read in its unit (s, ms or us). Lines that do not begin with the prefix are another message of the
// sketch (its start-up banner): counted as ignored. Lines that begin with it but do not read (a field missing or not a
// number, a line longer than 512 bytes) are counted as unparsable. A "\r" before the "\n" is dropped. With a header, a
// line of no numbers that names every column read by name is the header again (the sketch restarted); one that does not
// is unparsable.
#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "devices/nodes/serial/serial_stream.hpp"

namespace calbench::devices::nodes::serial {

inline constexpr std::size_t kMaxTextLine = 512;

struct TextColumn {
  std::optional<int> index;  // a field number, or
  std::string name;          // the header's name for it
  double scale = 1;
};

struct TextLinesFormat {
  std::string delimiter = ",";            // one character, or "whitespace" (runs of spaces and tabs)
  std::string prefix;                     // each sample line starts with it ("" for none)
  bool header = false;                    // the first line after the prefix names the columns
  std::string labels;                     // each field is LABEL<labels>VALUE ("" none; e.g. ":")
  std::array<TextColumn, 6> channels;     // ax ay az gx gy gz
  std::optional<TextColumn> time;         // the device's time
  double time_unit_s = 1e-3;              // seconds per unit of the time column
  std::optional<TextColumn> temperature;  // °C after its scale

  // A message when the format cannot be read (a channel without a column, a bad delimiter).
  std::optional<std::string> validate() const;
};

class TextLinesDecoder final : public SerialDecoder {
 public:
  explicit TextLinesDecoder(TextLinesFormat format);
  std::vector<SerialSample> push(std::span<const std::uint8_t> bytes) override;
  const SerialStreamStats& stats() const override { return stats_; }
  // The header the columns were named by ("" until one came).
  const std::vector<std::string>& header() const { return names_; }

 private:
  void line(std::string_view text, std::vector<SerialSample>& out);
  std::optional<int> column_of(const TextColumn& c) const;

  TextLinesFormat format_;
  std::string partial_;
  bool overlong_ = false;  // the current line passed kMaxTextLine: skipped to its end
  std::vector<std::string> names_;
  SerialStreamStats stats_;
};

}  // namespace calbench::devices::nodes::serial
