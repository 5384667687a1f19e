#include "bench/session_noise.hpp"

#include <fmt/format.h>

#include "bench/inputs.hpp"

namespace calbench::bench {

std::vector<SessionStill> session_still_captures(const Session& s) {
  std::vector<SessionStill> out;
  for (const auto& r : s.steps()) {
    if (!r.still) continue;
    for (const auto& [serial, rows] : r.still->samples) {
      if (rows == 0) continue;
      const auto span = r.still->seconds_of.find(serial);
      const auto truth = r.still->truth.find(serial);
      out.push_back({r.step, serial, s.dir() / r.still->folder / (serial + ".csv"),
                     span == r.still->seconds_of.end() ? 0.0 : span->second,
                     truth == r.still->truth.end() ? std::nullopt : std::optional<NodeNoiseTruth>(truth->second)});
    }
  }
  return out;
}

std::filesystem::path SessionStill::analysis_file() const {
  return std::filesystem::path("noise") / step / (serial + ".noise.json");
}

Expected<calib::NoiseAnalysis> analyse_still(const SessionStill& still, const ManifestNode& node,
                                             const calib::CalibrationFile* calibration,
                                             const calib::NoiseOptions& options) {
  RecordingOptions ro;
  ro.path = still.csv.string();
  ro.format = "csv";
  auto rec = load_recording(ro);
  if (!rec) return tl::unexpected(rec.error());
  const auto samples = calib::noise_samples(std::move(*rec));
  calib::NodeInfo info;
  info.serial = node.serial;
  info.accel_datasheet = node.accel;
  info.gyro_datasheet = node.gyro;
  const auto datasheet = calib::units_from_datasheet(info, "the node's datasheet (the session's manifest)");
  calib::NoiseUnits units = datasheet;
  if (calibration && (calibration->accel || calibration->gyro)) {
    // A sensor the calibration has no section for takes the datasheet's units.
    units = calib::units_from_calibration(*calibration, samples,
                                          fmt::format("{}.calib.json (its slope at the rest)", node.serial));
    if (!units.accel) units.accel = datasheet.accel;
    if (!units.gyro) units.gyro = datasheet.gyro;
    if (!calibration->accel || !calibration->gyro)
      units.from +=
          fmt::format("; the {} from the node's datasheet", calibration->accel ? "gyroscope" : "accelerometer");
  }
  return calib::analyse_noise(samples, units, options);
}

}  // namespace calbench::bench
