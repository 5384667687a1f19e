#pragma once
// The parts of calbench that bring heavy libraries with them are shared
// modules, loaded the first time a command uses them rather than by every
// start of the program: the full model's solver (Ceres and the twenty
// libraries it needs: SuiteSparse, LAPACK, BLAS, OpenMP, glog) and the station
// (the HTTP server and OpenSSL). `calbench --version` or `procedures` loads
// neither; docs/notes/start-up.md has the figures.
//
// A module NAME is the file libcalbench_NAME.so, looked for in
//   $CALBENCH_MODULE_DIR             when set (and then only there),
//   BIN/../libexec/calbench          beside the installed binary,
//   the build tree's modules/ folder (a binary run from the build).
// Each module exports one function, calbench_NAME_api(), returning a table of
// entry points whose first field is its ABI number (calib/full_api.hpp,
// serve/station_api.hpp), checked by the caller.
#include <filesystem>
#include <string>
#include <vector>

#include "core/error.hpp"

namespace calbench::core {

// The module's entry (calbench_NAME_api's result), loaded once and kept until
// the process ends (thread-safe). `what` names it in an error: "the full model's
// solver". The error says where it looked and why it could not load it.
Expected<const void*> module_api(const std::string& name, const std::string& what);

// Where NAME would be looked for, in order.
std::vector<std::filesystem::path> module_paths(const std::string& name);

}  // namespace calbench::core
