#pragma once
// Static-interval detection for recordings without labels: a sample is static
// when the variance of the accelerometer (and gyroscope, when present) over a
// centred window is below `threshold_factor` times the recording's noise floor,
// taken as the 10th percentile of all window variances. This needs no tuning as
// long as the node rests for at least a tenth of the recording. It assumes the
// node is at rest between moves, not spinning at a constant rate.
#include <optional>
#include <string>
#include <vector>

#include "calib/recording.hpp"
#include "calib/references.hpp"
#include "core/error.hpp"

namespace calbench::calib {

struct StaticDetectionOptions {
  double window_s = 0.5;        // variance window
  double min_duration_s = 1.0;  // shorter still stretches are not used
  double threshold_factor = 4.0;
  std::optional<std::string> validate() const;
};

struct StaticInterval {
  std::size_t first_row = 0, last_row = 0;  // inclusive row indices
};

Expected<std::vector<StaticInterval>> detect_static(const Recording& rec, const StaticDetectionOptions& options = {});

// Relabels the rows: "static_001"... for the intervals and, when the recording
// has a gyroscope, "move_001"... for the motion between two intervals (a
// transition reference); "" elsewhere. Adds the references to `refs`, whose own
// segments must be empty.
void label_static(Recording& rec, References& refs, const std::vector<StaticInterval>& intervals);

}  // namespace calbench::calib
