#pragma once
// What `calbench export` projects a calibration with, besides the file: the
// captures its loss and noise are measured on and the node's datasheet its
// input conversion uses, found where the file lives:
//   - a session folder (manifest.json and journal): each node's captures, as the
//     session's finish assembled them, and the datasheet the node reported;
//   - a `calbench fit --out` folder: SERIAL.datasheet.calib.json, if fitted, gives
//     the datasheet (the captures are elsewhere: give the recording);
//   - a recording given on the command line, with its references.
// And the one reader of every calibration form `apply` and `export` take: the
// calibration file, its yaml and csv exports, and the kalibr, openvins, ros and
// imu-tk exports (imu-tk's two .calib files found from either).
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "bench/inputs.hpp"
#include "calib/calibration_file.hpp"
#include "calib/observations.hpp"
#include "calib/target_projection.hpp"

namespace calbench::bench {

struct ExportSource {
  calib::CalibrationFile file;
  std::filesystem::path path;  // the calibration file
  std::optional<calib::Observations> captures;
  std::string captures_from;  // "session S", "recording R", or "" (none)
  std::optional<calib::Datasheet> accel_datasheet, gyro_datasheet;
  std::string datasheet_from;
};

// `base` with the source's datasheet (and where it came from): what a tool's projection reads counts through.
calib::ProjectionOptions projection_options(const ExportSource& src, calib::ProjectionOptions base = {});

// Any form `calbench apply` reads, by content and name; messages name the file.
Expected<calib::CalibrationFile> read_any_calibration(const std::filesystem::path& path);

// One calibration file and what its folder holds (or `recording`, when given, for the captures).
Expected<ExportSource> export_source_for_file(const std::filesystem::path& path, const InputOptions* recording);
// Every node's calibration (SERIAL.calib.json) of a session or fit folder, each with its captures and
// datasheet unless `files_only`.
Expected<std::vector<ExportSource>> export_sources_for_folder(const std::filesystem::path& dir,
                                                              bool files_only = false);

}  // namespace calbench::bench
