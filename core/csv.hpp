#pragma once
// CSV as RFC 4180 has it: a field quoted when it holds a comma, a quote or a
// line break (quotes doubled), and text split back into rows of fields.
// (Recordings have their own, more forgiving reader: calib/recording.hpp.)
#include <string>
#include <vector>

namespace calbench::core {

std::string csv_field(const std::string& text);
std::vector<std::vector<std::string>> csv_rows(const std::string& text);

}  // namespace calbench::core
