#include "bench/data_files.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cstdlib>
#include <set>

#include "core/did_you_mean.hpp"

namespace calbench::bench {
namespace fs = std::filesystem;

const char* to_string(DataKind kind) {
  return kind == DataKind::procedures ? "procedures" : "profiles";
}

std::vector<fs::path> data_dirs(DataKind kind) {
  const std::string k = to_string(kind);
  std::vector<fs::path> dirs;
  if (kind == DataKind::profiles)
    if (const char* env = std::getenv("CALBENCH_PROFILES"); env && *env) dirs.emplace_back(env);
  std::error_code ec;
  if (const auto exe = fs::read_symlink("/proc/self/exe", ec); !ec)
    dirs.push_back(exe.parent_path().parent_path() / "share" / "calbench" / k);
  if (const char* env = std::getenv("CALBENCH_DATA"); env && *env) dirs.push_back(fs::path(env) / k);
  dirs.push_back(fs::path(CALBENCH_SOURCE_DIR) / "fixtures" / k);
  return dirs;
}

Expected<fs::path> find_data_file(DataKind kind, const std::string& name,
                                  const std::function<bool(const std::string&)>& offered) {
  const auto dirs = data_dirs(kind);
  std::error_code ec;
  for (const auto& d : dirs)
    if (fs::is_regular_file(d / (name + ".yaml"), ec)) return d / (name + ".yaml");
  std::vector<std::string> where;
  for (const auto& d : dirs) where.push_back(d.string());
  const char* what = kind == DataKind::procedures ? "procedure" : "profile";
  auto known = list_data(kind);
  if (offered)  // only the names of the kind asked for are suggested
    known.erase(std::remove_if(known.begin(), known.end(), [&](const std::string& n) { return !offered(n); }),
                known.end());
  const auto near = core::nearest_name(name, known);
  return fail(ErrorKind::invalid_input,
              fmt::format("no {} '{}'{}; there are: {} (`calbench {}s` lists them with where each is; looked for "
                          "{}.yaml in {})",
                          what, name, near ? fmt::format(" (did you mean '{}'?)", *near) : "",
                          known.empty() ? "none" : fmt::format("{}", fmt::join(known, ", ")), what, name,
                          fmt::join(where, ", ")));
}

std::vector<std::string> list_data(DataKind kind) {
  std::set<std::string> names;
  std::error_code ec;
  for (const auto& d : data_dirs(kind)) {
    for (auto it = fs::directory_iterator(d, ec); !ec && it != fs::directory_iterator(); it.increment(ec))
      if (it->path().extension() == ".yaml") names.insert(it->path().stem().string());
    ec.clear();
  }
  return {names.begin(), names.end()};
}

}  // namespace calbench::bench
