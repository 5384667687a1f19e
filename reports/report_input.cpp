#include "reports/report_input.hpp"

#include <fmt/format.h>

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

std::optional<calib::NodeDecision> NodeReport::decision() const {
  const bool recommends = !recommended("accel").empty() || !recommended("gyro").empty();
  if (!node_calibration && recommends) return std::nullopt;
  return calib::decide_node(comparison, node_calibration.has_value());
}

std::string NodeReport::to_do() const {
  const auto d = decision();
  if (!d)
    return fmt::format("no {} in the folder (an older calbench wrote it): fit it again to get the file to flash",
                       calib::node_calibration_file_name(serial));
  return calib::to_do_line(*d, node_calibration_file,
                           node_calibration ? calib::methods_summary(*node_calibration) : std::string());
}

NodeReport node_report(calib::Comparison comparison, std::string comparison_file,
                       std::map<std::string, calib::CalibrationFile> calibrations,
                       std::optional<std::pair<calib::CalibrationFile, std::string>> node_calibration) {
  NodeReport n;
  if (node_calibration) {
    n.node_calibration = std::move(node_calibration->first);
    n.node_calibration_file = std::move(node_calibration->second);
  }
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
