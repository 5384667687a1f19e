#pragma once
// Observations join a recording with its references: for every referenced
// segment, its samples and the statistics the fits need. Building them is where
// bad data is caught (missing segments, saturation, split rotations, time that
// jumps within a segment, reference rates no gyroscope measures, a rotation
// its own gyroscope contradicts), so every method can trust what it is given.
#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "calib/recording.hpp"
#include "calib/references.hpp"
#include "core/error.hpp"

namespace calbench::calib {

struct SegmentObservation {
  SegmentReference ref;
  std::size_t first_line = 0, last_line = 0;  // source lines, for messages
  std::vector<double> t;
  std::vector<Eigen::Vector3d> acc, gyr;  // raw counts per sample (gyr empty without gyro)
  Eigen::Vector3d acc_mean = Eigen::Vector3d::Zero(), acc_std = Eigen::Vector3d::Zero();
  Eigen::Vector3d gyr_mean = Eigen::Vector3d::Zero(), gyr_std = Eigen::Vector3d::Zero();
  // Trapezoidal integral of the raw gyro counts over the segment (paper eq. 3),
  // counts·s, and the segment's duration. integral/duration is the time-weighted
  // mean that matches a rotation's mean rate exactly under any linear model.
  Eigen::Vector3d gyr_integral = Eigen::Vector3d::Zero();
  double duration = 0;
  bool contiguous = true;  // one unbroken stretch of rows (else the integral is mean × duration)
  // The node's own temperature per sample, °C (empty when the recording has none), and its mean.
  std::vector<double> temp;
  std::optional<double> temp_mean;

  std::size_t size() const { return t.size(); }
  // Mean reference rate over the segment in deg/s (0 for static segments).
  Eigen::Vector3d mean_rate() const;
  // Time-weighted mean raw gyro counts (equals gyr_mean for even sampling).
  Eigen::Vector3d gyr_time_mean() const;
  std::string where() const;  // "segment 'x_up' (lines 2-1001)"
  // Means, spreads and the integral again, after the counts were changed (a thermal correction).
  void summarise();
};

struct Observations {
  std::string recording_source, references_source;
  bool has_gyro = false;
  bool has_temp = false;  // every segment has its temperatures
  std::vector<SegmentObservation> segments;
  std::vector<std::string> notes;  // what was ignored, and why
};

// What no gyroscope measures: a reference rate (or a rotation's mean rate)
// beyond this is a mistake in the references, refused by name.
inline constexpr double kMaxPlausibleRateDps = 10000;

Expected<Observations> observe(const Recording& rec, const References& refs);

}  // namespace calbench::calib
