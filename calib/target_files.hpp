#pragma once
// The files of a projection (target_projection.hpp), each in its tool's own
// format, and reading back those a tool's formula can be checked on:
//
//   kalibr     SERIAL.imu.yaml               Kalibr's IMU configuration, model scale-misalignment
//   openvins   SERIAL.kalibr_imu_chain.yaml  OpenVINS's IMU chain (%YAML:1.0, OpenCV's FileStorage)
//   px4        SERIAL.px4.params             QGroundControl's parameter file (tab-separated)
//   ardupilot  SERIAL.ardupilot.parm         NAME VALUE lines (MAVProxy, Mission Planner)
//   imu-tk     SERIAL_acc.calib, SERIAL_gyro.calib (numbers only: imu_tk's loader reads
//              nothing else) and SERIAL.imu-tk.yaml beside them, with what the others
//              cannot say
//   ros        SERIAL.ros.yaml               imu_calib's SM and bias, sensor_msgs/Imu covariances
//
// Each file says, in comments (or for imu-tk, in its YAML beside), what it was
// made from, its frame, units, input conversion and reference temperature, what
// the target could not hold and the loss measured. Those that can be read back
// carry a `calbench` block with the input conversions, so `calbench apply` gives
// what the tool computes: in the tool's frame, in g and °/s.
#include <string>
#include <vector>

#include "calib/target_projection.hpp"

namespace calbench::calib {

struct ExportedFile {
  std::string name;  // file name for a node (SERIAL…); with -o, the suffix after the prefix matters for imu-tk
  std::string text;
};

// The files for one projection. `accel_id`, `gyro_id`: PX4's device ids (CAL_ACCn_ID…), 0 when unknown.
std::vector<ExportedFile> target_files(const Projection& p, long accel_id = 0, long gyro_id = 0);

// Whether `text` (from a file named `source`) is an export of one of the readable targets.
bool is_target_export(const std::string& text, const std::string& source);
// Reads kalibr, openvins or ros exports; imu-tk from its two .calib files and (when given) the YAML beside.
Expected<CalibrationFile> read_target_export(const std::string& text, const std::string& source);
Expected<CalibrationFile> read_imu_tk(const std::string* acc_text, const std::string* gyro_text,
                                      const std::string* notes_text, const std::string& source);

}  // namespace calbench::calib
