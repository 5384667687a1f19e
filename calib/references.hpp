#pragma once
// The references file says what each segment of a recording was: a static pose
// with a known (or unknown) gravity direction, a known constant rate, or a known
// angle turned; and whether the segment is fitted or held out for verification.
// Format: docs/references-format.md.
#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "core/error.hpp"

namespace calbench::calib {

enum class Sensor { accel, gyro };
const char* to_string(Sensor s);

// Eq. 6 of the paper: M = (V - O) / S, per axis.
struct Datasheet {
  Eigen::Vector3d sensitivity = Eigen::Vector3d::Ones();  // counts per g, or per deg/s
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();       // counts
};

// Inclusive range of counts the ADC can produce; a sample on either rail is
// saturated and says nothing about the true value.
struct AdcRange {
  double min = 0;
  double max = 0;
};

struct NodeInfo {
  std::string serial;
  std::string model;
  std::string firmware;
  std::optional<Datasheet> accel_datasheet;
  std::optional<Datasheet> gyro_datasheet;
  std::optional<AdcRange> adc;
  // The datasheet's white-noise density per axis (node.datasheet.accel.noise_density in g/√Hz,
  // .gyro's in °/s/√Hz), shown beside the measured one (docs/noise.md); none when it gives none.
  std::optional<Eigen::Vector3d> accel_noise_density{}, gyro_noise_density{};
};

enum class ReferenceKind {
  static_known,    // value: expected accelerometer reading in g, sensor axes
  static_unknown,  // only |a| = 1 g is known
  rate,            // value: constant rate in deg/s, sensor axes
  rotation,        // value: angle turned during the segment in deg, sensor axes
  transition,      // the node turns from static segment `from` to static segment `to`;
                   // the angle is unknown, gravity before and after is measured
};
const char* to_string(ReferenceKind k);

enum class SegmentUse { fit, verify };

struct SegmentReference {
  std::string name;
  std::size_t line = 0;  // line in the references file, for messages
  ReferenceKind kind = ReferenceKind::static_unknown;
  Eigen::Vector3d value = Eigen::Vector3d::Zero();
  SegmentUse use = SegmentUse::fit;
  int tilt_axis = 0;     // axis whose eq. 1 tilt angle scores a static verification segment
  std::string from, to;  // transition: the static segments before and after

  bool is_static() const { return kind == ReferenceKind::static_known || kind == ReferenceKind::static_unknown; }
};

struct References {
  std::string source;
  NodeInfo node;
  std::vector<SegmentReference> segments;

  const SegmentReference* find(const std::string& name) const;
};

// Parses the YAML references file; every error names source, line and field.
Expected<References> parse_references(const std::string& yaml_text, const std::string& source);

// Serialises references back to YAML (used by export and by --detect-static
// to show what it found).
std::string to_yaml(const References& refs);

}  // namespace calbench::calib
