#pragma once
// How the report's tables write a cell: text, a number to a precision, or a
// number in general form; each keeps the number behind it for CSV.
#include <fmt/format.h>

#include <string>

#include "reports/report.hpp"

namespace calbench::reports {

inline Cell text(std::string s, bool flag = false) {
  return Cell{std::move(s), std::nullopt, flag};
}
inline Cell number(double v, int precision) {
  return Cell{fmt::format("{:.{}f}", v, precision), v, false};
}
inline Cell general(double v) {
  return Cell{fmt::format("{:.6g}", v), v, false};
}

// The node's temperature plots and tables (report_thermal.cpp): none unless a calibration is thermal.
void thermal_part(const NodeReport& node, NodeSection& section);

}  // namespace calbench::reports
