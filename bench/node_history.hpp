#pragma once
// A node's calibration history from the store, as JSON: one writer for
// `calbench history --json` and the station's `GET /api/nodes`, so the page
// and a script read the same keys (docs/store.md, docs/station.md).
//
//   {"serial", "calibrations": [{session, started, finished, station, operator,
//     procedure, procedure_sha256, outcome, accel, gyro, held_out, linear,
//     change, withdrawn}, ...]}   oldest first
//
// `linear` is S and O of the paper's eq. 6 (M = (V - O)/S) from the record's
// linear fit; `change` is its difference from the record before (null for the first).
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "store/store.hpp"

namespace calbench::bench {

// S and O of the record's linear method ({} when it has none).
nlohmann::json linear_of(const store::NodeRecord& r);
// now - before for each sensor's sensitivity and offset both have.
nlohmann::json linear_change(const nlohmann::json& now, const nlohmann::json& before);
// The history, records oldest first as the store returns them.
nlohmann::json history_json(const std::string& serial, const std::vector<store::NodeRecord>& records);

// When `handed_out` (the calibration valid at `at`) is handed out only because a newer one,
// finished by `at`, was withdrawn: what to say ("SIM0001's newer calibration (session …, finished
// …) is withdrawn (dropped): this is the one before it, …; calibrate the node again"). One
// message for `calbench calibration`, `apply` from the store and the station's export.
std::optional<std::string> withdrawn_newer_note(const std::string& serial,
                                                const std::vector<store::NodeRecord>& history,
                                                const store::NodeRecord& handed_out, const std::string& at);

}  // namespace calbench::bench
