#pragma once
// Calibration exports for firmware and other tools, and reading them back.
//
//   json      the calibration file itself (schema calbench.calibration/1)
//   yaml      the same document in block YAML, checksum included: reading it
//             back gives the JSON whose checksum it carries, number for number
//   csv       the models only, one parameter a row (section,parameter,value),
//             full precision, closed by a SHA-256 of the rows before it
//   c-header  a `static const` struct with the serial, the checksum and the
//             models, and a C99 function that applies them — the maths of
//             sensor_model.hpp, nothing else
//
// `calbench apply` reads json, yaml and csv alike (read_calibration).
#include <string>

#include "calib/calibration_file.hpp"

namespace calbench::calib {

enum class ExportFormat { json, yaml, csv, c_header };

Expected<ExportFormat> parse_export_format(const std::string& name);
std::string export_calibration(const CalibrationFile& file, ExportFormat format);

// Any of json, yaml, csv (by content); checksums verified; messages name `source`.
Expected<CalibrationFile> read_calibration(const std::string& text, const std::string& source);

}  // namespace calbench::calib
