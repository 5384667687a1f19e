#include "bench/session/session.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <sstream>

#include <fmt/format.h>

#include "core/atomic_file.hpp"

namespace calbench::bench {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {
constexpr const char* kManifest = "manifest.json";
constexpr const char* kJournal = "journal.jsonl";
}  // namespace

Expected<Session> Session::create(const fs::path& dir, const json& manifest) {
  std::error_code ec;
  if (fs::exists(dir, ec) && !(fs::is_directory(dir, ec) && fs::is_empty(dir, ec)))
    return fail(ErrorKind::invalid_input,
                fmt::format("{} already exists and is not an empty folder; choose a new --out, or resume it", dir.string()));
  fs::create_directories(dir / "captures", ec);
  if (ec) return fail(ErrorKind::io, fmt::format("cannot create {}: {}", dir.string(), ec.message()));
  if (!manifest.is_object()) return fail(ErrorKind::invalid_input, "a session manifest must be a JSON object");
  Session s;
  s.dir_ = dir;
  s.manifest_ = manifest;
  if (auto w = core::write_file_atomically(dir / kManifest, manifest.dump(2) + "\n"); !w) return tl::unexpected(w.error());
  if (auto w = core::write_file_atomically(dir / kJournal, ""); !w) return tl::unexpected(w.error());
  return s;
}

Expected<Session> Session::open(const fs::path& dir) {
  auto m = core::read_text_file(dir / kManifest);
  if (!m) return fail(ErrorKind::io, fmt::format("{} is not a session: {}", dir.string(), m.error().message));
  Session s;
  s.dir_ = dir;
  try {
    s.manifest_ = json::parse(*m);
  } catch (const json::parse_error&) {
    return fail(ErrorKind::integrity, fmt::format("{}: the manifest is not valid JSON", (dir / kManifest).string()));
  }
  auto j = core::read_text_file(dir / kJournal);
  if (!j) return tl::unexpected(j.error());
  std::istringstream in(*j);
  std::string line;
  std::size_t lineno = 0;
  const bool ends_clean = j->empty() || j->back() == '\n';
  while (std::getline(in, line)) {
    ++lineno;
    if (line.empty()) continue;
    try {
      json rec = json::parse(line);
      if (!rec.is_object() || !rec.contains("event")) throw json::parse_error::create(101, 0, "no event", nullptr);
      if (rec["event"] == "finished") s.finished_ = true;
      s.journal_.push_back(std::move(rec));
    } catch (const json::exception&) {
      const bool last = in.peek() == EOF;
      if (last && !ends_clean) {
        // The write a crash interrupted: that record never completed, so its step is not done.
        s.recovery_note_ = fmt::format("{}:{}: dropped a record cut short by an interruption", (dir / kJournal).string(), lineno);
        break;
      }
      return fail(ErrorKind::integrity, fmt::format("{}:{}: the journal line is not a JSON record; the session is damaged",
                                                    (dir / kJournal).string(), lineno));
    }
  }
  if (!s.recovery_note_.empty()) {
    // Rewrite the journal without the torn tail so appends start on a clean line.
    std::string clean;
    for (const auto& r : s.journal_) clean += r.dump() + "\n";
    if (auto w = core::write_file_atomically(dir / kJournal, clean); !w) return tl::unexpected(w.error());
  }
  return s;
}

Expected<void> Session::append(const json& record) {
  if (finished_) return fail(ErrorKind::invalid_input, fmt::format("{} is finished and read-only", dir_.string()));
  if (!record.is_object() || !record.contains("event")) return fail(ErrorKind::invalid_input, "a journal record needs an \"event\"");
  const std::string line = record.dump() + "\n";
  const auto path = dir_ / kJournal;
  const int fd = ::open(path.c_str(), O_WRONLY | O_APPEND | O_CLOEXEC);
  if (fd < 0) return fail(ErrorKind::io, fmt::format("cannot append to {}: {}", path.string(), std::strerror(errno)));
  std::size_t done = 0;
  while (done < line.size()) {
    const ssize_t n = ::write(fd, line.data() + done, line.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      const int e = errno;
      ::close(fd);
      return fail(ErrorKind::io, fmt::format("cannot append to {}: {}", path.string(), std::strerror(e)));
    }
    done += static_cast<std::size_t>(n);
  }
  const bool synced = ::fsync(fd) == 0;
  ::close(fd);
  if (!synced) return fail(ErrorKind::io, fmt::format("cannot flush {} to disk", path.string()));
  journal_.push_back(record);
  if (record["event"] == "finished") finished_ = true;
  return {};
}

std::set<std::string> Session::completed_steps() const {
  std::set<std::string> done;
  for (const auto& r : journal_)
    if (r["event"] == "step_done" && r.contains("step") && r["step"].is_string()) done.insert(r["step"].get<std::string>());
  return done;
}

Expected<void> Session::write_file(const fs::path& relative, const std::string& content) {
  if (finished_) return fail(ErrorKind::invalid_input, fmt::format("{} is finished and read-only", dir_.string()));
  if (relative.is_absolute() || relative.lexically_normal().string().rfind("..", 0) == 0)
    return fail(ErrorKind::invalid_input, fmt::format("'{}' is not a path inside the session", relative.string()));
  std::error_code ec;
  fs::create_directories((dir_ / relative).parent_path(), ec);
  if (ec) return fail(ErrorKind::io, fmt::format("cannot create {}: {}", (dir_ / relative).parent_path().string(), ec.message()));
  return core::write_file_atomically(dir_ / relative, content);
}

Expected<void> Session::finish() {
  if (auto a = append({{"event", "finished"}}); !a) return a;
  std::error_code ec;
  for (auto it = fs::recursive_directory_iterator(dir_, ec); !ec && it != fs::recursive_directory_iterator(); ++it)
    fs::permissions(it->path(), it->is_directory() ? fs::perms(0555) : fs::perms(0444), fs::perm_options::replace, ec);
  fs::permissions(dir_, fs::perms(0555), fs::perm_options::replace, ec);
  return {};
}

}  // namespace calbench::bench
