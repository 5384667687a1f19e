#include "serve/allowed_files.hpp"

#include <fmt/format.h>

#include <algorithm>

#include "bench/data_files.hpp"
#include "bench/run_session.hpp"

namespace calbench::serve {
namespace fs = std::filesystem;

namespace {

// `p` with every link followed and `..` taken, as far as it exists; nothing is opened.
std::optional<fs::path> resolved(const fs::path& p) {
  std::error_code ec;
  auto c = fs::weakly_canonical(fs::absolute(p, ec), ec);
  if (ec) return std::nullopt;
  return c;
}

bool is_inside(const fs::path& file, const fs::path& dir) {
  const auto rel = file.lexically_relative(dir);
  return !rel.empty() && *rel.begin() != ".." && rel != ".";
}

std::string folder_list(const std::vector<fs::path>& dirs) {
  std::string out;
  for (const auto& d : dirs) out += (out.empty() ? "" : ", ") + d.string();
  return out;
}

}  // namespace

Expected<AllowedFiles> AllowedFiles::make(const std::string& bench_file, const std::vector<std::string>& folders) {
  AllowedFiles a;
  if (!bench_file.empty()) a.bench_file_ = resolved(bench_file);
  for (const auto& f : folders) {
    std::error_code ec;
    if (!fs::is_directory(f, ec)) return fail(ErrorKind::invalid_input, fmt::format("--benches {}: not a folder", f));
    if (auto c = resolved(f)) a.folders_.push_back(*c);
  }
  for (const auto& d : bench::data_dirs(bench::DataKind::procedures)) {
    std::error_code ec;
    if (fs::is_directory(d, ec))
      if (auto c = resolved(d)) a.procedure_dirs_.push_back(*c);
  }
  return a;
}

bool AllowedFiles::inside_any(const fs::path& file, const std::vector<fs::path>& dirs) const {
  return std::any_of(dirs.begin(), dirs.end(), [&](const fs::path& d) { return is_inside(file, d); });
}

Expected<std::string> AllowedFiles::bench(const std::string& asked) const {
  if (asked.empty()) return asked;
  const auto c = resolved(asked);
  if (c && ((bench_file_ && *c == *bench_file_) || inside_any(*c, folders_))) return c->string();
  std::string where = bench_file_ ? fmt::format("its --bench file {}", bench_file_->string()) : "";
  if (!folders_.empty()) where += fmt::format("{}the files in {}", where.empty() ? "" : " and ", folder_list(folders_));
  return fail(ErrorKind::invalid_input,
              fmt::format("the bench file '{}' is not one this station may open: it opens {} (calbench serve "
                          "--bench FILE, --benches DIR)",
                          asked, where.empty() ? "the simulated bench only" : where));
}

Expected<std::string> AllowedFiles::procedure(const std::string& asked) const {
  // A built-in name, looked up in the procedure search path alone: the rule load_procedure reads it by.
  if (!bench::names_a_procedure_file(asked)) return asked;
  const auto c = resolved(asked);
  if (c && (inside_any(*c, procedure_dirs_) || inside_any(*c, folders_))) return c->string();
  auto dirs = procedure_dirs_;
  dirs.insert(dirs.end(), folders_.begin(), folders_.end());
  return fail(ErrorKind::invalid_input,
              fmt::format("the procedure '{}' is not one this station may open: it opens the built-in procedures "
                          "by name and the procedure files in {} (calbench serve --benches DIR)",
                          asked, dirs.empty() ? "no folder" : folder_list(dirs)));
}

nlohmann::json AllowedFiles::listing() const {
  nlohmann::json files = nlohmann::json::array();
  if (bench_file_) files.push_back(bench_file_->string());
  for (const auto& d : folders_) {
    std::error_code ec;
    std::vector<std::string> found;
    for (const auto& e : fs::directory_iterator(d, ec))
      if (e.path().extension() == ".yaml" && e.is_regular_file(ec))
        if (const auto c = resolved(e.path()); c && is_inside(*c, d))
          found.push_back(e.path().string());  // not a link out
    std::sort(found.begin(), found.end());
    for (const auto& f : found) files.push_back(f);
  }
  return {{"files", files}, {"procedures", bench::list_data(bench::DataKind::procedures)}};
}

}  // namespace calbench::serve
