#pragma once
// Calibration exports for firmware and other tools, and reading them back.
//
//   json      the calibration file itself (schema calbench.calibration/2)
//   yaml      the same document in block YAML, checksum included: reading it
//             back gives the JSON whose checksum it carries, number for number
//   csv       the models only, one parameter a row (section,parameter,value),
//             full precision, closed by a SHA-256 of the rows before it
//   c-header  a `static const calbench_calibration_t calbench_<serial>` with the
//             serial, the checksum and the models, and a C99 function that
//             applies them — the maths of sensor_model.hpp, nothing else
//             (calib/c_header.hpp: many nodes' headers go into one build)
//
// `calbench apply` reads json, yaml and csv alike (read_calibration).
//
// A fleet export holds every node of a session in one document:
//   json/yaml {"schema": "calbench.fleet/1", "session": NAME, "nodes": [calibration file, ...]}
//   csv       serial,section,parameter,value: each node's CSV export led by its serial
//   c-header  every node's object, an array of them and a lookup by serial
#include <string>
#include <utility>
#include <vector>

#include "calib/calibration_file.hpp"

namespace calbench::calib {

enum class ExportFormat { json, yaml, csv, c_header };

Expected<ExportFormat> parse_export_format(const std::string& name);
inline constexpr const char* kFleetSchema = "calbench.fleet/1";

// `symbol` names the C header's object (empty: calbench_<serial>); other formats ignore it.
std::string export_calibration(const CalibrationFile& file, ExportFormat format, const std::string& symbol = "");
// The nodes' calibration files (each checked), in the order given.
Expected<std::string> export_fleet(const std::vector<CalibrationFile>& nodes, const std::string& session,
                                   ExportFormat format, const std::string& symbol = "");

// Any of json, yaml, csv (by content); checksums verified; messages name `source`.
Expected<CalibrationFile> read_calibration(const std::string& text, const std::string& source);

}  // namespace calbench::calib
