#pragma once
// Loading what `fit`, `compare` and `apply` are given: a recording in any of the
// import formats (docs/recording-format.md) and its references.
#include <optional>
#include <string>
#include <vector>

#include "calib/observations.hpp"
#include "calib/static_detection.hpp"

namespace calbench::bench {

struct RecordingOptions {
  std::string path;
  std::string format = "auto";       // csv | xyz | auto
  std::string gyro_file;             // xyz: the gyroscope's file
  std::vector<std::string> columns;  // "ours=theirs"
  std::optional<double> sample_rate_hz;
};

struct InputOptions {
  RecordingOptions recording;
  std::string refs;
  std::string serial;  // with --detect-static and no refs
  bool detect_static = false;
  calib::StaticDetectionOptions detection;
  // Take the recording's SHA-256 (LoadedInput::recording_sha256): for the
  // commands whose files record it, not for `compare`, which writes none.
  bool recording_sha256 = true;
};

struct LoadedInput {
  calib::Recording recording;
  calib::References references;
  calib::Observations observations;
  std::string recording_sha256;
};

Expected<calib::Recording> load_recording(const RecordingOptions& options, std::string* sha256 = nullptr);
Expected<LoadedInput> load_input(const InputOptions& options);

}  // namespace calbench::bench
