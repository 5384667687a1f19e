#pragma once
// The files a page may start a run with: what the operator allowed when the
// station was started, and nothing else. A page's `bench` or `procedure` that
// is a path is resolved (links followed, `..` taken) without opening it, and
// refused unless it is
//
//   bench:      the --bench file, or a file in a --benches folder;
//   procedure:  a built-in procedure's name, or a file in the procedure
//               search path (bench/data_files.hpp) or in a --benches folder.
//
// A refusal names what was asked and where the station looks, never whether
// the file exists or what it holds.
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/error.hpp"

namespace calbench::serve {

class AllowedFiles {
 public:
  // `bench_file`: the station's --bench ("" for none); `folders`: its --benches.
  // A --benches folder that is not a folder is an error.
  static Expected<AllowedFiles> make(const std::string& bench_file, const std::vector<std::string>& folders);
  AllowedFiles() = default;

  // The bench file to open for `asked` ("" passes: the simulated bench), or why not.
  Expected<std::string> bench(const std::string& asked) const;
  // The procedure to load for `asked` (a built-in name passes as it is), or why not.
  Expected<std::string> procedure(const std::string& asked) const;
  // What the Start page may offer: {"files": the --bench file and the YAML files
  // of the --benches folders (not links out of them), "procedures": the
  // built-in procedures' names}.
  nlohmann::json listing() const;

 private:
  std::optional<std::filesystem::path> bench_file_;  // canonical
  std::vector<std::filesystem::path> folders_;       // canonical
  std::vector<std::filesystem::path> procedure_dirs_;
  bool inside_any(const std::filesystem::path& file, const std::vector<std::filesystem::path>& dirs) const;
};

}  // namespace calbench::serve
