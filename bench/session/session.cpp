#include "bench/session/session.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <sstream>

#include "core/atomic_file.hpp"
#include "core/file_name.hpp"
#include "core/json_fields.hpp"
#include "core/read_file.hpp"

namespace calbench::bench {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {
constexpr const char* kManifest = "manifest.json";
constexpr const char* kJournal = "journal.jsonl";
constexpr const char* kLock = ".calbench.lock";

std::string session_name(const fs::path& dir) {
  return fmt::format("session {}", dir.string());
}

}  // namespace

namespace {

// Why a record cannot be one calbench wrote ("" if it can); a step_done
// record's typed form goes to `step`, so it is read once.
std::string check_record(const json& r, std::optional<StepDone>& step) {
  if (!r.is_object()) return "it is not a JSON object";
  if (!r.contains("event") || !r["event"].is_string()) return "it has no \"event\" string";
  if (r.contains("clock_s") && !r["clock_s"].is_number()) return "its clock_s is not a number";
  if (r["event"] != "step_done") return {};
  auto parsed = step_done_from_json(r, "the step_done record");
  if (!parsed) return parsed.error().message;
  step = std::move(*parsed);
  return {};
}

}  // namespace

std::string journal_record_problem(const json& r) {
  std::optional<StepDone> step;
  return check_record(r, step);
}

Expected<JournalText> parse_journal(std::string_view text, const std::string& source) {
  JournalText out;
  std::size_t lineno = 0;
  for (std::size_t pos = 0; pos < text.size();) {
    const std::size_t nl = text.find('\n', pos);
    const bool complete = nl != std::string_view::npos;
    const std::string_view line = text.substr(pos, complete ? nl - pos : std::string_view::npos);
    pos = complete ? nl + 1 : text.size();
    ++lineno;
    if (line.empty()) continue;
    const std::string where = fmt::format("{}:{}", source, lineno);
    auto rec = core::parse_json(line, where);
    if (!rec && !complete) {
      // The write a crash interrupted: that record never completed, so its step is not done.
      out.torn_tail_note = where + ": dropped a record cut short by an interruption";
      break;
    }
    if (!rec)
      return fail(ErrorKind::integrity,
                  fmt::format("{}: the journal line is not a JSON record; the session is damaged", where));
    std::optional<StepDone> step;
    if (const auto problem = check_record(*rec, step); !problem.empty())
      return fail(
          ErrorKind::integrity,
          fmt::format("{}: the journal record is not one calbench wrote: {}; the session is damaged", where, problem));
    if ((*rec)["event"] == "finished") out.finished = true;
    if (step) out.steps.push_back(std::move(*step));
    out.records.push_back(std::move(*rec));
  }
  return out;
}

void Session::set_manifest(nlohmann::json manifest) {
  manifest_ = std::move(manifest);
  serials_.clear();
  if (manifest_.contains("nodes") && manifest_["nodes"].is_array())
    for (const auto& n : manifest_["nodes"])
      serials_.push_back(
          n.is_object() && n.contains("serial") && n["serial"].is_string() ? n["serial"].get<std::string>() : "");
}

Expected<Session> Session::create(const fs::path& dir, const json& manifest) {
  if (!manifest.is_object()) return fail(ErrorKind::invalid_input, "a session manifest must be a JSON object");
  std::error_code ec;
  if (fs::exists(dir, ec) && !(fs::is_directory(dir, ec) && fs::is_empty(dir, ec))) {
    // Say what is there: a finished session is not resumed, an interrupted one is.
    if (fs::exists(dir / kManifest, ec)) {
      auto there = read(dir, false);
      if (there && there->finished())
        return fail(ErrorKind::invalid_input,
                    fmt::format("{} is a finished session; choose a new --out (it stays as it is)", dir.string()));
      if (there)
        return fail(ErrorKind::invalid_input,
                    fmt::format("{} is an interrupted session; continue it with `calbench resume {}`, or choose a "
                                "new --out",
                                dir.string(), dir.string()));
    }
    return fail(ErrorKind::invalid_input,
                fmt::format("{} already exists and is not an empty folder; choose a new --out", dir.string()));
  }
  fs::create_directories(dir / "captures", ec);
  if (ec) return fail(ErrorKind::io, fmt::format("cannot create {}: {}", dir.string(), ec.message()));
  Session s;
  s.dir_ = dir;
  s.set_manifest(manifest);
  auto lock = core::ProcessLock::acquire(dir / kLock, session_name(dir));
  if (!lock) return tl::unexpected(lock.error());
  s.lock_ = std::move(*lock);
  // Another process may have created it between our check and our lock.
  if (fs::exists(dir / kManifest, ec))
    return fail(ErrorKind::invalid_input,
                fmt::format("{} was created by another calbench meanwhile; resume it", dir.string()));
  if (auto w = core::write_file_atomically(dir / kJournal, ""); !w) return tl::unexpected(w.error());
  // The manifest last: a folder with a manifest is a session.
  if (auto w = core::write_file_atomically(dir / kManifest, core::dump_json(manifest, 2) + "\n"); !w)
    return tl::unexpected(w.error());
  return s;
}

Expected<Session> Session::open(const fs::path& dir) {
  return read(dir, false);
}

Expected<Session> Session::resume(const fs::path& dir) {
  std::error_code ec;
  if (!fs::exists(dir / kManifest, ec)) {
    // A run that is starting holds the lock before its manifest is written:
    // "in use" is the answer then, not "not a session".
    if (fs::exists(dir / kLock, ec))
      if (auto held = core::ProcessLock::acquire(dir / kLock, session_name(dir)); !held)
        return tl::unexpected(held.error());
    return fail(ErrorKind::io, fmt::format("{} is not a session: it has no {}", dir.string(), kManifest));
  }
  auto lock = core::ProcessLock::acquire(dir / kLock, session_name(dir));
  if (!lock) return tl::unexpected(lock.error());
  auto s = read(dir, true);
  if (!s) return s;
  s->lock_ = std::move(*lock);
  return s;
}

Expected<Session> Session::read(const fs::path& dir, bool repair) {
  auto m = core::read_text_file(dir / kManifest);
  if (!m) return fail(ErrorKind::io, fmt::format("{} is not a session: {}", dir.string(), m.error().message));
  Session s;
  s.dir_ = dir;
  auto manifest = core::parse_json(*m, (dir / kManifest).string());
  if (!manifest) return tl::unexpected(manifest.error());
  if (!manifest->is_object())
    return fail(ErrorKind::integrity, fmt::format("{}: the manifest is not a JSON object", (dir / kManifest).string()));
  s.set_manifest(std::move(*manifest));
  const auto journal_path = dir / kJournal;
  auto j = core::read_text_file(journal_path, core::kMaxRecordingBytes);
  if (!j) return tl::unexpected(j.error());
  auto parsed = parse_journal(*j, journal_path.string());
  if (!parsed) return tl::unexpected(parsed.error());
  s.journal_ = std::move(parsed->records);
  s.steps_ = std::move(parsed->steps);
  s.finished_ = parsed->finished;
  s.recovery_note_ = std::move(parsed->torn_tail_note);
  if (repair && !s.finished_) {
    if (!s.recovery_note_.empty()) {
      // Rewrite the journal without the torn tail so appends start on a clean line.
      std::string clean;
      for (const auto& r : s.journal_) clean += core::dump_json(r) + "\n";
      if (auto w = core::write_file_atomically(journal_path, clean); !w) return tl::unexpected(w.error());
    }
    // A write that was killed between its temporary file and the rename.
    if (const std::size_t n = core::remove_atomic_temp_files(dir))
      s.recovery_note_ += fmt::format("{}{}: removed {} temporary file{} an interrupted write left",
                                      s.recovery_note_.empty() ? "" : "; ", dir.string(), n, n == 1 ? "" : "s");
  }
  return s;
}

Expected<void> Session::writable() const {
  if (finished_) return fail(ErrorKind::invalid_input, fmt::format("{} is finished and read-only", dir_.string()));
  if (!lock_.held())
    return fail(ErrorKind::invalid_input,
                fmt::format("{} was opened to be read; resume it to change it", dir_.string()));
  return {};
}

Expected<void> Session::append(const json& record) {
  if (auto w = writable(); !w) return w;
  std::optional<StepDone> step;
  if (const auto problem = check_record(record, step); !problem.empty())
    return fail(ErrorKind::invalid_input,
                fmt::format("a journal record must be one calbench can read back: {}", problem));
  if (unsynced_files_) {
    if (auto f = core::sync_filesystem(dir_); !f) return f;
    unsynced_files_ = false;
  }
  const std::string line = core::dump_json(record) + "\n";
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
  if (step) steps_.push_back(std::move(*step));
  if (record["event"] == "finished") finished_ = true;
  return {};
}

Expected<void> Session::append_step(const StepDone& step) {
  return append(to_json(step));
}

std::set<std::string> Session::completed_steps() const {
  std::set<std::string> done;
  for (const auto& r : steps_) done.insert(r.step);
  return done;
}

Expected<void> Session::write_file(const fs::path& relative, const std::string& content) {
  if (auto w = writable(); !w) return w;
  if (relative.is_absolute() || relative.lexically_normal().string().rfind("..", 0) == 0)
    return fail(ErrorKind::invalid_input, fmt::format("'{}' is not a path inside the session", relative.string()));
  std::error_code ec;
  fs::create_directories((dir_ / relative).parent_path(), ec);
  if (ec)
    return fail(ErrorKind::io,
                fmt::format("cannot create {}: {}", (dir_ / relative).parent_path().string(), ec.message()));
  auto w = core::write_file_atomically(dir_ / relative, content, core::Durability::deferred);
  if (w) unsynced_files_ = true;
  return w;
}

Expected<void> Session::write_capture(const std::string& step, const std::string& serial, calib::Recording capture) {
  std::ostringstream os;
  calib::write_recording_csv(os, capture);
  if (auto w = write_file(fs::path("captures") / step / (serial + ".csv"), os.str()); !w) return w;
  captures_[{step, serial}] = std::move(capture);
  return {};
}

Expected<calib::Recording> Session::capture(const std::string& step, const std::string& serial) const {
  if (const auto it = captures_.find({step, serial}); it != captures_.end()) return it->second;
  const auto path = dir_ / "captures" / step / (serial + ".csv");
  auto lines = core::FileLines::open(path, core::kMaxRecordingBytes);
  if (!lines) return tl::unexpected(lines.error());
  return calib::parse_recording_csv(*lines, path.string());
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
