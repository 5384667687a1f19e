#pragma once
// How the report's tables write a cell: text, a number to a precision, or a
// number in general form; each keeps the number behind it for CSV.
#include <fmt/format.h>

#include <string>

#include "reports/report.hpp"

namespace calbench::reports {

inline Cell text(std::string s, CellTone tone = CellTone::plain) {
  return Cell{std::move(s), std::nullopt, tone, {}};
}
// Red when `needs_action`, else plain.
inline Cell text(std::string s, bool needs_action) {
  return text(std::move(s), needs_action ? CellTone::action : CellTone::plain);
}
// A method's name, with its marker in its plots' colour.
inline Cell method_cell(const std::string& method) {
  if (method.empty() || method == "-") return Cell{method.empty() ? "-" : method, std::nullopt, CellTone::plain, {}};
  return Cell{method, std::nullopt, CellTone::plain, method};
}
inline Cell number(double v, int precision) {
  return Cell{fmt::format("{:.{}f}", v, precision), v, CellTone::plain, {}};
}
inline Cell general(double v) {
  return Cell{fmt::format("{:.6g}", v), v, CellTone::plain, {}};
}

// The node's temperature plots and tables (report_thermal.cpp): none unless a calibration is thermal.
void thermal_part(const NodeReport& node, NodeSection& section);

// The noise steps (report_noise.cpp): the fleet's table of terms and their spread, and per node
// each axis's Allan deviation; a node with a noise step and no calibration gets a section of its own.
void noise_part(const ReportInput& input, Report& report);

// The swing steps (report_noise.cpp): each node's lag behind the first node's and the paper's
// Figure 3 — the RMS angle between the two against an applied lag — in the fleet.
void sync_part(const ReportInput& input, Report& report);

}  // namespace calbench::reports
