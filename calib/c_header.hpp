#pragma once
// The C header export: what firmware compiles in. One node's header
//
//   #ifndef CALBENCH_SIM0006_H ... static const calbench_calibration_t calbench_sim0006 = {...};
//
// carries the node's serial in its guard and symbol (or `symbol`, given), so
// the headers of many nodes go into one build; the shared types and
// calbench_apply() are guarded apart (CALBENCH_CALIBRATION_TYPES). A fleet
// header holds every node of a session, each in its own node guard, an array
// of them and a lookup by serial. Including a node's header and a fleet header
// that holds the same calibration defines it once; two different calibrations
// of one node in one build stop the compiler (#error), as does a node with
// more piecewise knots than the first header sized CALBENCH_MAX_KNOTS for.
#include <string>
#include <utility>
#include <vector>

#include "calib/calibration_file.hpp"
#include "core/error.hpp"

namespace calbench::calib {

// "calbench_sim0006": the serial in lower case, anything but letters and digits as '_'.
std::string c_symbol_of(const std::string& serial);
// Empty when `name` can be a C symbol (letters, digits, '_', not starting with
// a digit, at most 63 characters); else why not.
std::string c_symbol_problem(const std::string& name);

// One node; `symbol` empty: c_symbol_of(serial). `checksum` is the file's.
std::string c_header(const CalibrationFile& file, const std::string& checksum, const std::string& symbol = "");

// Every node of a session; `symbol` names the array ("calbench_fleet" when
// empty), with SYMBOL_count and SYMBOL_find(serial). Two serials with one C
// symbol are an error.
Expected<std::string> c_fleet_header(const std::vector<std::pair<CalibrationFile, std::string>>& nodes,
                                     const std::string& session, const std::string& symbol = "");

}  // namespace calbench::calib
