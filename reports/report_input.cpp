#include "reports/report_input.hpp"

namespace calbench::reports {

std::string NodeReport::recommended(const std::string& sensor) const {
  return comparison.recommended(sensor == "accel" ? calib::Sensor::accel : calib::Sensor::gyro).method;
}

const calib::SensorCalibration* NodeReport::recommended_calibration(const std::string& sensor) const {
  auto it = calibrations.find(recommended(sensor));
  if (it == calibrations.end()) return nullptr;
  const auto& s = sensor == "accel" ? it->second.accel : it->second.gyro;
  return s ? &*s : nullptr;
}

NodeReport node_report(calib::Comparison comparison, std::string comparison_file,
                       std::map<std::string, calib::CalibrationFile> calibrations) {
  NodeReport n;
  n.serial = comparison.serial;
  n.model = comparison.model;
  n.firmware = comparison.firmware;
  n.accel_datasheet = comparison.accel_datasheet;
  n.gyro_datasheet = comparison.gyro_datasheet;
  n.comparison = std::move(comparison);
  n.comparison_file = std::move(comparison_file);
  n.calibrations = std::move(calibrations);
  // Older comparisons carry no datasheet: the datasheet method's file holds it.
  if (auto it = n.calibrations.find("datasheet"); it != n.calibrations.end()) {
    auto from_file = [](const std::optional<calib::SensorCalibration>& s) -> std::optional<calib::Datasheet> {
      if (!s) return std::nullopt;
      const auto* m = std::get_if<calib::PerAxisLinear>(&s->model);
      if (!m) return std::nullopt;
      return calib::Datasheet{m->sensitivity, m->offset};
    };
    if (!n.accel_datasheet) n.accel_datasheet = from_file(it->second.accel);
    if (!n.gyro_datasheet) n.gyro_datasheet = from_file(it->second.gyro);
  }
  return n;
}

}  // namespace calbench::reports
