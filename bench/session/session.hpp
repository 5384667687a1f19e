#pragma once
// A session on disk: one run of a procedure on a bench.
//
//   SESSION/manifest.json        bench, procedure (name, file, SHA-256), nodes, software, seed
//   SESSION/journal.jsonl        append-only; one JSON object a line, fsync'd as written
//   SESSION/captures/STEP/SERIAL.csv   raw captures, each written atomically
//   SESSION/.calbench.lock       who runs the session (an flock: one process at a time)
//   SESSION/...                  references, fits, calibration files (written atomically)
//
// The journal is the truth about progress: a step is done when its
// `step_done` record is on disk. Files are written atomically but flushed as
// a batch: the next journal record first makes every file written since the
// last one durable (one syncfs), then itself (one fsync) — a step's captures
// cost two flushes, not one per node, and a record never names a file that a
// crash could still take away. A crash (even kill -9) can cut only the last
// line short; resuming drops such a tail and says so, while a broken line
// before the end is an integrity error. A finished session is read-only.
//
// A session that runs (create, resume) is owned by one process: an OS lock
// on SESSION/.calbench.lock, which the kernel drops when the holder dies,
// kill -9 included. A second `run` or `resume` of it is refused naming the
// holder (pid, host, since when). `open` only reads: reports and exports may
// look at a session while it runs.
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

#include "bench/session/journal_records.hpp"
#include "calib/recording.hpp"
#include "core/error.hpp"
#include "core/process_lock.hpp"

namespace calbench::bench {

class Session {
 public:
  // Creates SESSION (which must not exist, or be an empty folder) with its
  // manifest, and takes its lock.
  static Expected<Session> create(const std::filesystem::path& dir, const nlohmann::json& manifest);
  // Takes the lock of an existing session to run the rest of it: drops a
  // record cut short by a crash and the temporary files an interrupted write
  // left, then reads manifest and journal.
  static Expected<Session> resume(const std::filesystem::path& dir);
  // Reads an existing session without changing anything (and without its lock).
  static Expected<Session> open(const std::filesystem::path& dir);

  const std::filesystem::path& dir() const { return dir_; }
  const nlohmann::json& manifest() const { return manifest_; }
  // The nodes' serials in the bracket's order, as the manifest lists them (read once, when it is).
  const std::vector<std::string>& serials() const { return serials_; }
  const std::vector<nlohmann::json>& journal() const { return journal_; }
  // The journal's step_done records, typed, in order.
  const std::vector<StepDone>& steps() const { return steps_; }
  bool finished() const { return finished_; }
  // Notes about what resuming found and mended (a cut-short last line,
  // leftover temporary files), empty if nothing.
  const std::string& recovery_note() const { return recovery_note_; }

  // Appends one record (an object with an "event" field) and flushes it to
  // disk, after the files written since the last record.
  Expected<void> append(const nlohmann::json& record);
  Expected<void> append_step(const StepDone& step);
  // Steps whose `step_done` record is in the journal.
  std::set<std::string> completed_steps() const;
  // Writes a file inside the session atomically (relative path); durable
  // once the next record is appended.
  Expected<void> write_file(const std::filesystem::path& relative, const std::string& content);
  // Files written inside the session by another writer (a noise step's
  // stream, atomically): made durable with the next record, as write_file's are.
  void wrote_files() { unsynced_files_ = true; }
  // A node's capture of a step: written to captures/STEP/SERIAL.csv (the
  // recording format) and kept in memory, so the finish of this run fits
  // from what it captured rather than parsing it back.
  Expected<void> write_capture(const std::string& step, const std::string& serial, calib::Recording capture);
  // A capture from memory when this process wrote it, else read from its file.
  Expected<calib::Recording> capture(const std::string& step, const std::string& serial) const;
  // Appends `finished` and makes the session read-only.
  Expected<void> finish();

 private:
  static Expected<Session> read(const std::filesystem::path& dir, bool repair);
  Expected<void> writable() const;

  std::filesystem::path dir_;
  nlohmann::json manifest_;
  std::vector<std::string> serials_;
  void set_manifest(nlohmann::json manifest);
  std::vector<nlohmann::json> journal_;
  std::vector<StepDone> steps_;
  std::map<std::pair<std::string, std::string>, calib::Recording> captures_;  // (step, serial), this process's
  bool finished_ = false;
  bool unsynced_files_ = false;  // written since the last record, not yet flushed
  std::string recovery_note_;
  core::ProcessLock lock_;
};

// The journal's text read back: its records in order, whether it holds a
// `finished` record, and a note when its last line was cut short by a crash
// (that record is dropped). A broken line before the end, or a record calbench
// could not have written, is an integrity error naming `source:line`.
struct JournalText {
  std::vector<nlohmann::json> records;
  std::vector<StepDone> steps;  // the step_done records among them, typed
  bool finished = false;
  std::string torn_tail_note;
};
Expected<JournalText> parse_journal(std::string_view text, const std::string& source);

// Why a journal record cannot be one calbench wrote ("" if it can): an event
// name, and for a step_done record what step_done_from_json refuses.
std::string journal_record_problem(const nlohmann::json& record);

}  // namespace calbench::bench
