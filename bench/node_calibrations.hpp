#pragma once
// The calibration in the node (docs/node-protocol.md, "The calibration in the node"):
// `calbench flash` writes each node kit the record of its SERIAL.calib.json and proves it (the
// record read back byte for byte, the identity naming the file's checksum, and the node's own
// calibrated stream against the file applied on the host to the same counts); `calbench nodes`
// says which calibration each node carries and whether it is the store's current one.
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "calib/calibration_file.hpp"
#include "core/error.hpp"
#include "devices/nodes/link.hpp"
#include "store/store.hpp"

namespace calbench::bench {

struct FlashOptions {
  std::filesystem::path source;  // a session folder (SERIAL.calib.json each) or one calibration file
  bool any_serial = false;       // write a file made for another serial (--any-serial)
  int verify_rate_hz = 100;      // the calibrated stream the proof reads
  double verify_seconds = 1.0;
  std::optional<std::string> validate() const;
};

// How far the node's own calibrated values may be from the host's: the kit computes in float from
// float parameters, the host in double from the file's. Per axis, 2.5e-7 of the counts' magnitude
// (at least 4096: a thousandth of a count; what one count changes that axis's value by, at this
// sample) and 2e-6 of the value: far below anything a sensor resolves, and above what float rounding
// gives (docs/firmware.md has the figures).
inline constexpr double kVerifyCountsRelative = 2.5e-7;
inline constexpr double kVerifyRelative = 2e-6;
// `value`: the section applied to `raw`; `per_count`: value_per_count there.
Eigen::Vector3d kit_tolerance(const Eigen::Vector3d& raw, const Eigen::Vector3d& value,
                              const Eigen::Vector3d& per_count);
// The value of one ADC count on each axis at this sample (the largest of its Jacobian's row);
// `value`: the section applied to `raw` at temp_c, which the caller has.
Eigen::Vector3d value_per_count(const calib::SensorCalibration& section, const Eigen::Vector3d& raw, double temp_c,
                                const Eigen::Vector3d& value);

struct FlashedNode {
  std::string serial;
  std::filesystem::path file;
  std::string checksum;  // the file's, as the node's identity now gives it
  std::size_t record_bytes = 0;
  std::size_t verified_samples = 0;
  std::size_t stale_dropped = 0;                       // calibrated frames of an earlier stream, left out of the proof
  double accel_max_diff_g = 0, gyro_max_diff_dps = 0;  // node's calibrated values against the host's
  double max_diff_counts = 0;                          // the same in ADC counts (value_per_count)
  bool written = false;                                // committed: the node holds the record now
  std::optional<std::string> problem;                  // why this node was not flashed, or failed its proof
  bool ok() const { return !problem; }
};

// Every node of `links` (each once): its file written, read back and verified. A node the source has
// no file for, or one that cannot hold a calibration (identity version 1, a serial node), is named
// with its reason and left as it is; the others go on.
Expected<std::vector<FlashedNode>> flash_nodes(const std::vector<devices::nodes::NodeLink*>& links,
                                               const FlashOptions& options);

// What a node carries.
struct CarriedCalibration {
  bool can_hold = false;                // identity version 2 with the calibration capability
  std::optional<std::string> checksum;  // of the file the node applies
  std::string for_serial;               // the serial the record was made for
  std::string session_id;
  // Against the store: "the store's current", "not the store's current (sha256:…)", "no store",
  // "the store has no calibration of SERIAL".
  std::string against_store;
  bool current = false;
  std::string line() const;  // what `calbench nodes` prints
};
Expected<CarriedCalibration> carried_calibration(devices::nodes::NodeLink& link,
                                                 const devices::nodes::Identity& identity, store::Store* store);

}  // namespace calbench::bench
