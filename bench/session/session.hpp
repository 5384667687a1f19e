#pragma once
// A session on disk: one run of a procedure on a bench.
//
//   SESSION/manifest.json        bench, procedure (name, file, SHA-256), nodes, software, seed
//   SESSION/journal.jsonl        append-only; one JSON object a line, fsync'd as written
//   SESSION/captures/STEP/SERIAL.csv   raw captures, each written atomically
//   SESSION/...                  references, fits, calibration files (written atomically)
//
// The journal is the truth about progress: a step is done when its
// `step_done` record is on disk. A crash (even kill -9) can cut only the last
// line short; opening a session drops such a tail and says so, while a broken
// line before the end is an integrity error. A finished session is read-only.
#include <filesystem>
#include <set>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/error.hpp"

namespace calbench::bench {

class Session {
 public:
  // Creates SESSION (which must not exist, or be an empty folder) with its manifest.
  static Expected<Session> create(const std::filesystem::path& dir, const nlohmann::json& manifest);
  // Opens an existing session, reading its manifest and journal.
  static Expected<Session> open(const std::filesystem::path& dir);

  const std::filesystem::path& dir() const { return dir_; }
  const nlohmann::json& manifest() const { return manifest_; }
  const std::vector<nlohmann::json>& journal() const { return journal_; }
  bool finished() const { return finished_; }
  // A note about what opening found (a cut-short last line), empty if nothing.
  const std::string& recovery_note() const { return recovery_note_; }

  // Appends one record (an object with an "event" field) and flushes it to disk.
  Expected<void> append(const nlohmann::json& record);
  // Steps whose `step_done` record is in the journal.
  std::set<std::string> completed_steps() const;
  // Writes a file inside the session atomically (relative path).
  Expected<void> write_file(const std::filesystem::path& relative, const std::string& content);
  // Appends `finished` and makes the session read-only.
  Expected<void> finish();

 private:
  std::filesystem::path dir_;
  nlohmann::json manifest_;
  std::vector<nlohmann::json> journal_;
  bool finished_ = false;
  std::string recovery_note_;
};

}  // namespace calbench::bench
