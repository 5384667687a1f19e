#pragma once
// A recording's noise: the longest still stretch found, each sensor axis's
// Allan deviation on it and the IEEE Std 952 terms (allan.hpp), in the units
// the caller gives (a calibration's slope at the rest, a datasheet, or counts),
// and the same terms in IEEE's customary units and Kalibr's.
//
// Still: each unbroken run of the recording (t advancing by one step) is cut in 1 s blocks; a block is still when each
// axis's variance in it is at most 4× the median block's (a move, a knock or a turn shows as a block far noisier than
// the rest). The longest run of still blocks is analysed; a recording shorter than `min_still_s`, or whose longest
// still run is, is refused, saying which.
#include <Eigen/Core>
#include <array>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "calib/allan.hpp"
#include "calib/recording.hpp"
#include "calib/references.hpp"

namespace calbench::calib {

struct NoiseOptions {
  AllanOptions allan;
  double min_still_s = 4;  // τ up to 0.4 s: 1.6 decades at 100 Hz, enough for the white noise
  std::string validate() const;
};

// A recording's samples as the analysis reads them: a column of floats per
// channel (exact for counts below 2^24), the rows freed as they are taken, so a
// 3 h capture at 1 kHz costs 24 bytes a sample rather than the rows' 72.
struct NoiseSamples {
  std::string source;
  bool has_gyro = false, has_temp = false;
  double t_first = 0, t_last = 0;
  double rate_hz = 0;               // 1 / the median step of t
  std::vector<std::size_t> breaks;  // rows that do not follow the row before by one step (a gap, t going back)
  std::size_t size = 0;
  std::array<std::vector<float>, 6> channels;  // ax, ay, az, gx, gy, gz
  std::vector<float> temp_c;
};
NoiseSamples noise_samples(Recording&& rec);

// Counts to the sensor's unit near the rest: value ≈ J·counts (+ a constant, irrelevant to the noise).
struct NoiseUnits {
  std::optional<Eigen::Matrix3d> accel, gyro;  // none: counts
  std::string from;                            // "the calibration X (its slope at the rest)", …
};

// The slope of a calibration's sections at the rest (a numerical Jacobian of the
// model at the samples' mean counts and temperature), or a datasheet's 1/S.
struct CalibrationFile;
NoiseUnits units_from_calibration(const CalibrationFile& file, const NoiseSamples& samples, const std::string& from);
NoiseUnits units_from_datasheet(const NodeInfo& node, const std::string& from);

struct AxisNoise {
  Sensor sensor = Sensor::accel;
  int axis = 0;
  std::string unit;  // "g", "deg/s" or "counts"
  std::vector<AllanPoint> curve;
  NoiseTerms terms;
  std::optional<double> datasheet_white{};  // the datasheet's noise density, u/√Hz (= N in u·√s), when it gives one
};

struct NoiseAnalysis {
  std::string source;
  double rate_hz = 0, seconds = 0;          // the recording's
  std::size_t first_row = 0, last_row = 0;  // the still stretch analysed (inclusive)
  double still_seconds = 0;
  bool whole = true;  // the stretch is the whole recording
  std::string units_from;
  std::optional<double> temp_mean_c, temp_span_c;
  std::vector<AxisNoise> axes;
};

Expected<NoiseAnalysis> analyse_noise(const NoiseSamples& samples, const NoiseUnits& units,
                                      const NoiseOptions& options = {});

// One term in the customary units: IEEE Std 952's (°/√h, °/h, °/h/√h; m/s/√h, mg, m/s/h^1.5) and Kalibr's
// (rad/s/√Hz, rad/s²/√Hz; m/s²/√Hz, m/s³/√Hz). `gravity` m/s² per g.
struct TermInUnits {
  double value = 0;
  std::string unit;  // spelled out: "deg/sqrt(h)", "rad/s/sqrt(Hz)", …
};
struct NoiseFigures {
  TermInUnits white_ieee, instability_ieee, random_walk_ieee;
  std::optional<TermInUnits> white_kalibr, random_walk_kalibr;  // none for counts
};
NoiseFigures noise_figures(Sensor sensor, const std::string& unit, double N, double B, double K, double gravity);

// The analysis as `calbench noise --json` and a session's SERIAL.noise.json give it: the still
// stretch, each axis's curve, the terms read and fitted, in IEEE's units and Kalibr's, and
// Kalibr's four fields (the largest axis's of each sensor).
nlohmann::json to_json(const NoiseAnalysis& analysis, double gravity);

// SERIAL.noise.json read back (the report's Allan plots): errors name `source` and the field.
Expected<NoiseAnalysis> noise_analysis_from_json(const nlohmann::json& j, const std::string& source);

// The fitted terms as a calibration file's `noise` section; refused for an axis in counts.
struct NoiseRecord;
Expected<NoiseRecord> noise_record(const NoiseAnalysis& analysis, const std::string& recording);

}  // namespace calbench::calib
