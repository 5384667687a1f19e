#pragma once
// Reading what `calbench report` reports on: a finished session (typed
// manifest and journal, bench/session/) or a `calbench fit` folder, its
// comparisons and calibration files, into the typed records reports/ builds from.
#include <filesystem>

#include "core/error.hpp"
#include "reports/report_input.hpp"

namespace calbench::bench {

Expected<reports::ReportInput> load_report_input(const std::filesystem::path& dir);

}  // namespace calbench::bench
