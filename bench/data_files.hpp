#pragma once
// Where calbench's built-in data is found — procedures and instrument
// profiles — one lookup for both, in this order:
//
//   1. next to the installed binary: BIN/../share/calbench/KIND   (cmake --install, the .deb)
//   2. $CALBENCH_DATA/KIND                                        (a copy anywhere)
//   3. the source tree this binary was built from: fixtures/KIND  (a build tree)
//
// ($CALBENCH_PROFILES, the older way to point at profiles, is still read,
// before these.) A name is looked for as NAME.yaml in each in turn.
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "core/error.hpp"

namespace calbench::bench {

enum class DataKind { procedures, profiles };
const char* to_string(DataKind kind);

// The folders searched for `kind`, in order (existing or not).
std::vector<std::filesystem::path> data_dirs(DataKind kind);
// NAME.yaml from the first folder that has it; otherwise an error naming
// what was looked for and where ("no procedure 'papr' (looked for papr.yaml in …)").
// `offered`, when given, says which of the names found a "did you mean" and the list may offer
// (an instrument command is not offered node profiles).
Expected<std::filesystem::path> find_data_file(DataKind kind, const std::string& name,
                                               const std::function<bool(const std::string&)>& offered = {});
// Every NAME (without .yaml) found, first occurrence of each, sorted.
std::vector<std::string> list_data(DataKind kind);

}  // namespace calbench::bench
