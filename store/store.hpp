#pragma once
// The calibration store: every node's calibrations over time, from every
// bench that records into it (a SQLite file on one bench, a PostgreSQL
// database shared by many). One schema and one set of queries for both
// (database.hpp); records are append-only — a calibration is withdrawn, never
// deleted — and a session recorded twice is one record (unique by session id,
// serial and outcome, inserted with ON CONFLICT DO NOTHING inside one
// transaction: a session that stopped with an ERROR and was resumed to its end
// has its ERROR record and then its PASS or FAIL one).
//
// Schema (version 1; `calbench_schema` holds the version, migrations run in
// order inside one transaction, a newer store is refused):
//   records            one per node per session: identity, station, operator,
//                      procedure, instruments, software, start and end (UTC,
//                      ISO 8601 with milliseconds: text that sorts as time),
//                      outcome, recommended methods, detail (JSON: the
//                      measurements, every method's scores, S and O of eq. 6)
//   calibration_files  every calibration file as written, with its SHA-256
//   withdrawals        a record's calibrations taken out of use, and why
#include <chrono>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "store/database.hpp"

namespace calbench::store {

inline constexpr int kStoreSchema = 1;

struct CalibrationFileRecord {
  std::string name;     // as in the session: SERIAL.calib.json, SERIAL.full.calib.json
  std::string method;   // the file's `method`: "recommended" for the node's file
  std::string content;  // byte for byte
  std::string sha256;   // of the content (the store computes it)
};

struct NodeRecord {
  std::string session_id, serial, model, firmware;
  std::string station, operator_name;
  std::string procedure, procedure_sha256;
  std::string instruments;  // JSON
  std::string software;
  std::string started_utc, finished_utc;
  std::string outcome;  // PASS, FAIL or ERROR
  std::string accel_method, gyro_method;
  std::string detail;  // JSON: measurements, scores, linear S and O
  std::vector<CalibrationFileRecord> files;
  // Read back only:
  std::string recorded_utc;
  std::optional<std::string> withdrawn;  // the reason, when withdrawn
};

struct StoreInfo {
  std::string where;
  int schema = 0;
  long long records = 0, nodes = 0, sessions = 0, files = 0, withdrawals = 0;
};

// calbench's data folder: $XDG_DATA_HOME/calbench, else ~/.local/share/calbench.
std::filesystem::path data_dir();

// Where the store is: `--store`, else CALBENCH_STORE, else
// sqlite:$XDG_DATA_HOME/calbench/calbench.db (~/.local/share/calbench/…).
// "none" turns it off (nullopt).
std::optional<std::string> store_uri(const std::string& option);

class Store {
 public:
  // sqlite:PATH, postgresql://… or postgres://…, or any libpq connection
  // string ("host=… dbname=…", "service=…"). Creates or migrates the schema.
  static Expected<std::unique_ptr<Store>> open(const std::string& uri);
  explicit Store(std::unique_ptr<Database> db) : db_(std::move(db)) {}

  // Records every node of one session in one transaction; a record already
  // there (same session id and serial) is left as it is. Returns how many were new.
  Expected<int> record(const std::vector<NodeRecord>& nodes);
  // Every record of a node, oldest first (by end time), without its files (calibration_at has them).
  Expected<std::vector<NodeRecord>> history(const std::string& serial);
  // The latest record of `serial` finished at or before `at_utc` and not
  // withdrawn that has a file of `method` ("recommended": the node's file).
  Expected<std::optional<NodeRecord>> calibration_at(const std::string& serial, const std::string& at_utc,
                                                     const std::string& method);
  Expected<void> withdraw(const std::string& serial, const std::string& session_id, const std::string& reason,
                          const std::string& operator_name);
  // Every record (without files), by serial, then oldest first: the fleet.
  Expected<std::vector<NodeRecord>> all_records();
  Expected<StoreInfo> info();
  Database& database() { return *db_; }

 private:
  Expected<void> migrate();
  std::unique_ptr<Database> db_;
};

// A time as the store writes times: 2026-12-18T02:31:18.123Z (UTC, milliseconds).
std::string utc_text(std::chrono::system_clock::time_point t);
std::string utc_now();
// ISO 8601 as a user types it — 2026-12-15 (the end of that day),
// 2026-12-15T22:45, 2026-12-15T22:45:00Z, …+01:00 — as the store writes times.
Expected<std::string> parse_utc(const std::string& text);

}  // namespace calbench::store
