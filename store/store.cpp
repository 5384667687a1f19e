#include "store/store.hpp"

#include <fmt/chrono.h>
#include <fmt/format.h>

#include <chrono>
#include <cstdlib>
#include <ctime>

#include "core/sha256.hpp"
#include "core/version.hpp"

namespace calbench::store {
namespace {

// The SQL of each schema version, in order; `{id}` is the dialect's
// auto-numbered key.
const std::vector<std::vector<std::string>> kMigrations = {
    {},  // version 0: nothing
    {
        R"(CREATE TABLE records (
             id {id},
             session_id TEXT NOT NULL, serial TEXT NOT NULL, model TEXT NOT NULL, firmware TEXT NOT NULL,
             station TEXT NOT NULL, operator TEXT NOT NULL, procedure TEXT NOT NULL,
             procedure_sha256 TEXT NOT NULL, instruments TEXT NOT NULL, software TEXT NOT NULL,
             started_utc TEXT NOT NULL, finished_utc TEXT NOT NULL, outcome TEXT NOT NULL,
             accel_method TEXT NOT NULL, gyro_method TEXT NOT NULL, detail TEXT NOT NULL,
             recorded_utc TEXT NOT NULL,
             UNIQUE (session_id, serial, outcome)))",
        "CREATE INDEX records_by_serial ON records (serial, finished_utc)",
        R"(CREATE TABLE calibration_files (
             record_id BIGINT NOT NULL REFERENCES records (id),
             name TEXT NOT NULL, method TEXT NOT NULL, content TEXT NOT NULL, sha256 TEXT NOT NULL,
             PRIMARY KEY (record_id, name)))",
        R"(CREATE TABLE withdrawals (
             id {id},
             record_id BIGINT NOT NULL REFERENCES records (id),
             reason TEXT NOT NULL, operator TEXT NOT NULL, withdrawn_utc TEXT NOT NULL))",
        "CREATE INDEX withdrawals_by_record ON withdrawals (record_id)",
    },
};

std::string dialect_sql(const Database& db, std::string sql) {
  const std::string id = db.dialect() == "sqlite" ? "INTEGER PRIMARY KEY AUTOINCREMENT" : "BIGSERIAL PRIMARY KEY";
  for (std::size_t at; (at = sql.find("{id}")) != std::string::npos;) sql.replace(at, 4, id);
  return sql;
}

// The columns of a record, in the order read_record() takes them.
constexpr const char* kRecordColumns =
    "r.session_id, r.serial, r.model, r.firmware, r.station, r.operator, r.procedure, r.procedure_sha256, "
    "r.instruments, r.software, r.started_utc, r.finished_utc, r.outcome, r.accel_method, r.gyro_method, "
    "r.detail, r.recorded_utc, (SELECT MIN(w.reason) FROM withdrawals w WHERE w.record_id = r.id)";
constexpr std::size_t kRecordColumnCount = 18;

NodeRecord read_record(const Row& row) {
  auto s = [&](std::size_t i) { return row[i].value_or(""); };
  NodeRecord r;
  r.session_id = s(0);
  r.serial = s(1);
  r.model = s(2);
  r.firmware = s(3);
  r.station = s(4);
  r.operator_name = s(5);
  r.procedure = s(6);
  r.procedure_sha256 = s(7);
  r.instruments = s(8);
  r.software = s(9);
  r.started_utc = s(10);
  r.finished_utc = s(11);
  r.outcome = s(12);
  r.accel_method = s(13);
  r.gyro_method = s(14);
  r.detail = s(15);
  r.recorded_utc = s(16);
  r.withdrawn = row[17];
  return r;
}

// Runs `body` in one write transaction: committed when it succeeds, rolled back otherwise.
template <typename F>
auto in_transaction(Database& db, F&& body) -> decltype(body()) {
  if (auto b = db.begin(); !b) return tl::unexpected(b.error());
  auto r = body();
  if (!r) {
    db.rollback();
    return r;
  }
  if (auto c = db.commit(); !c) {
    db.rollback();
    return tl::unexpected(c.error());
  }
  return r;
}

long long count(Database& db, const char* sql) {
  auto r = db.query(sql);
  return r && !r->empty() && (*r)[0][0] ? std::atoll((*r)[0][0]->c_str()) : 0;
}

}  // namespace

std::filesystem::path data_dir() {
  std::filesystem::path data;
  if (const char* x = std::getenv("XDG_DATA_HOME"); x && *x)
    data = x;
  else if (const char* home = std::getenv("HOME"); home && *home)
    data = std::filesystem::path(home) / ".local" / "share";
  else
    data = ".";
  return data / "calbench";
}

std::optional<std::string> store_uri(const std::string& option) {
  std::string uri = option;
  if (uri.empty())
    if (const char* env = std::getenv("CALBENCH_STORE"); env && *env) uri = env;
  if (uri.empty()) uri = "sqlite:" + (data_dir() / "calbench.db").string();
  if (uri == "none") return std::nullopt;
  return uri;
}

Expected<std::unique_ptr<Store>> Store::open(const std::string& uri) {
  Expected<std::unique_ptr<Database>> db = nullptr;
  if (uri.rfind("sqlite:", 0) == 0) {
    const std::filesystem::path path = uri.substr(7);
    if (path.empty()) return fail(ErrorKind::invalid_input, "the store 'sqlite:' names no file (sqlite:PATH)");
    std::error_code ec;
    if (path.has_parent_path()) std::filesystem::create_directories(path.parent_path(), ec);
    if (std::filesystem::is_directory(path, ec))
      return fail(ErrorKind::invalid_input, fmt::format("the store {} is a folder, not a SQLite file", path.string()));
    db = open_sqlite(path.string());
  } else if (uri.rfind("postgresql://", 0) == 0 || uri.rfind("postgres://", 0) == 0 ||
             uri.find('=') != std::string::npos) {
    db = open_postgresql(uri);
  } else {
    // Shown without what may be a password: user:password@ and anything past 100 bytes.
    std::string shown = uri.substr(0, 100);
    if (const auto scheme = shown.find("://"); scheme != std::string::npos)
      if (const auto at = shown.find('@', scheme); at != std::string::npos)
        shown = shown.substr(0, scheme + 3) + "…" + shown.substr(at);
    return fail(ErrorKind::invalid_input,
                fmt::format("the store '{}' is neither sqlite:PATH, postgresql://… (or a libpq connection string "
                            "such as 'service=NAME'), nor none",
                            shown));
  }
  if (!db) {
    if (db.error().kind == ErrorKind::integrity)
      return fail(ErrorKind::integrity,
                  fmt::format("the store {} cannot be read ({}): is it a calbench store?", uri, db.error().message));
    return tl::unexpected(db.error());
  }
  auto s = std::make_unique<Store>(std::move(*db));
  if (auto m = s->migrate(); !m) {
    // SQLite's words for a file that is not (or no longer) a database.
    if (m.error().message.find("not a database") != std::string::npos ||
        m.error().message.find("malformed") != std::string::npos)
      return fail(ErrorKind::integrity, fmt::format("the store {} cannot be read ({}): is it a calbench store?",
                                                    s->db_->describe(), m.error().message));
    return tl::unexpected(m.error());
  }
  return s;
}

Expected<void> Store::migrate() {
  return in_transaction(*db_, [&]() -> Expected<void> {
    // Two benches opening a new shared store at once: one creates it, the other waits.
    if (db_->dialect() == "postgresql")
      if (auto l = db_->query("SELECT pg_advisory_xact_lock(84700001)"); !l) return tl::unexpected(l.error());
    if (auto c = db_->query("CREATE TABLE IF NOT EXISTS calbench_schema (version INTEGER NOT NULL, software TEXT NOT "
                            "NULL)");
        !c)
      return tl::unexpected(c.error());
    auto rows = db_->query("SELECT version, software FROM calbench_schema");
    if (!rows) return tl::unexpected(rows.error());
    int version = 0;
    std::string by;
    for (const auto& r : *rows)
      if (r[0] && std::atoi(r[0]->c_str()) > version) {
        version = std::atoi(r[0]->c_str());
        by = r[1].value_or("?");
      }
    if (version > kStoreSchema)
      return fail(ErrorKind::integrity,
                  fmt::format("the store {} is at schema version {} (written by calbench {}); this calbench reads "
                              "versions up to {}: use a newer calbench",
                              db_->describe(), version, by, kStoreSchema));
    if (version == kStoreSchema) return {};
    for (int v = version + 1; v <= kStoreSchema; ++v)
      for (const auto& sql : kMigrations[static_cast<std::size_t>(v)])
        if (auto r = db_->query(dialect_sql(*db_, sql)); !r) return tl::unexpected(r.error());
    const std::string v = std::to_string(kStoreSchema);
    auto w =
        rows->empty()
            ? db_->query("INSERT INTO calbench_schema (version, software) VALUES (?, ?)", {v, core::software_version()})
            : db_->query("UPDATE calbench_schema SET version = ?, software = ?", {v, core::software_version()});
    if (!w) return tl::unexpected(w.error());
    return {};
  });
}

Expected<int> Store::record(const std::vector<NodeRecord>& nodes) {
  const std::string now = utc_now();
  return in_transaction(*db_, [&]() -> Expected<int> {
    int added = 0;
    for (const auto& n : nodes) {
      auto id = db_->query(
          "INSERT INTO records (session_id, serial, model, firmware, station, operator, procedure, "
          "procedure_sha256, instruments, software, started_utc, finished_utc, outcome, accel_method, gyro_method, "
          "detail, recorded_utc) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?) "
          "ON CONFLICT (session_id, serial, outcome) DO NOTHING RETURNING id",
          {n.session_id, n.serial, n.model, n.firmware, n.station, n.operator_name, n.procedure, n.procedure_sha256,
           n.instruments, n.software, n.started_utc, n.finished_utc, n.outcome, n.accel_method, n.gyro_method, n.detail,
           now});
      if (!id) return tl::unexpected(id.error());
      if (id->empty()) continue;  // recorded before: one record per session and node
      for (const auto& f : n.files)
        if (auto r = db_->query(
                "INSERT INTO calibration_files (record_id, name, method, content, sha256) VALUES (?, ?, ?, ?, ?)",
                {(*id)[0][0], f.name, f.method, f.content, core::sha256_hex(f.content)});
            !r)
          return tl::unexpected(r.error());
      ++added;
    }
    return added;
  });
}

Expected<std::vector<NodeRecord>> Store::history(const std::string& serial) {
  auto rows = db_->query(
      fmt::format("SELECT {} FROM records r WHERE r.serial = ? ORDER BY r.finished_utc, r.id", kRecordColumns),
      {serial});
  if (!rows) return tl::unexpected(rows.error());
  std::vector<NodeRecord> out;
  for (const auto& row : *rows) out.push_back(read_record(row));
  return out;
}

Expected<std::optional<NodeRecord>> Store::calibration_at(const std::string& serial, const std::string& at_utc,
                                                          const std::string& method) {
  auto rows = db_->query(
      fmt::format("SELECT {}, f.name, f.method, f.content, f.sha256 FROM records r JOIN calibration_files f ON "
                  "f.record_id = r.id WHERE r.serial = ? AND r.finished_utc <= ? AND f.method = ? AND NOT EXISTS "
                  "(SELECT 1 FROM withdrawals w WHERE w.record_id = r.id) ORDER BY r.finished_utc DESC, r.id DESC "
                  "LIMIT 1",
                  kRecordColumns),
      {serial, at_utc, method});
  if (!rows) return tl::unexpected(rows.error());
  if (rows->empty()) return std::optional<NodeRecord>{};
  const auto& row = (*rows)[0];
  NodeRecord r = read_record(row);
  const std::size_t k = kRecordColumnCount;
  r.files.push_back({row[k].value_or(""), row[k + 1].value_or(""), row[k + 2].value_or(""), row[k + 3].value_or("")});
  return std::optional<NodeRecord>{std::move(r)};
}

Expected<void> Store::withdraw(const std::string& serial, const std::string& session_id, const std::string& reason,
                               const std::string& operator_name) {
  if (reason.empty()) return fail(ErrorKind::invalid_input, "a withdrawal needs a reason (--reason TEXT)");
  return in_transaction(*db_, [&]() -> Expected<void> {
    auto id = db_->query("SELECT id FROM records WHERE serial = ? AND session_id = ? AND outcome <> 'ERROR'",
                         {serial, session_id});
    if (!id) return tl::unexpected(id.error());
    if (id->empty())
      return fail(ErrorKind::invalid_input, fmt::format("the store {} has no calibration of {} from session {}",
                                                        db_->describe(), serial, session_id));
    // Once: a second withdrawal says when and why the first was, and records nothing.
    auto before = db_->query("SELECT withdrawn_utc, reason FROM withdrawals WHERE record_id = ? ORDER BY withdrawn_utc",
                             {(*id)[0][0]});
    if (!before) return tl::unexpected(before.error());
    if (!before->empty())
      return fail(ErrorKind::invalid_input,
                  fmt::format("the calibration of {} from session {} is already withdrawn: on {} (reason: {})", serial,
                              session_id, (*before)[0][0].value_or("?"), (*before)[0][1].value_or("")));
    auto w = db_->query("INSERT INTO withdrawals (record_id, reason, operator, withdrawn_utc) VALUES (?, ?, ?, ?)",
                        {(*id)[0][0], reason, operator_name, utc_now()});
    if (!w) return tl::unexpected(w.error());
    return {};
  });
}

Expected<std::vector<NodeRecord>> Store::all_records() {
  auto rows =
      db_->query(fmt::format("SELECT {} FROM records r ORDER BY r.serial, r.finished_utc, r.id", kRecordColumns));
  if (!rows) return tl::unexpected(rows.error());
  std::vector<NodeRecord> out;
  for (const auto& row : *rows) out.push_back(read_record(row));
  return out;
}

Expected<StoreInfo> Store::info() {
  StoreInfo i;
  i.where = db_->describe();
  i.schema = static_cast<int>(count(*db_, "SELECT MAX(version) FROM calbench_schema"));
  i.records = count(*db_, "SELECT COUNT(*) FROM records");
  i.nodes = count(*db_, "SELECT COUNT(DISTINCT serial) FROM records");
  i.sessions = count(*db_, "SELECT COUNT(DISTINCT session_id) FROM records");
  i.files = count(*db_, "SELECT COUNT(*) FROM calibration_files");
  i.withdrawals = count(*db_, "SELECT COUNT(DISTINCT record_id) FROM withdrawals");
  return i;
}

std::string utc_text(std::chrono::system_clock::time_point t) {
  const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(t.time_since_epoch()).count() % 1000;
  return fmt::format("{:%Y-%m-%dT%H:%M:%S}.{:03}Z", fmt::gmtime(std::chrono::system_clock::to_time_t(t)), ms);
}

std::string utc_now() {
  return utc_text(std::chrono::system_clock::now());
}

Expected<std::string> parse_utc(const std::string& text) {
  auto bad = [&] {
    return fail(ErrorKind::invalid_input,
                fmt::format("'{}' is not a date: give ISO 8601, e.g. 2026-12-15 (the end of that day), "
                            "2026-12-15T22:45:00Z or 2026-12-15T23:45:00+01:00",
                            text));
  };
  int y = 0, mo = 0, d = 0, h = 23, mi = 59, s = 59, ms = 999;
  std::size_t i = 0;
  auto digits = [&](int n, int& out) {
    if (i + static_cast<std::size_t>(n) > text.size()) return false;
    out = 0;
    for (int k = 0; k < n; ++k, ++i) {
      if (text[i] < '0' || text[i] > '9') return false;
      out = out * 10 + (text[i] - '0');
    }
    return true;
  };
  auto expect = [&](char c) { return i < text.size() && text[i] == c ? (++i, true) : false; };
  if (!digits(4, y) || !expect('-') || !digits(2, mo) || !expect('-') || !digits(2, d)) return bad();
  int offset_min = 0;
  if (i < text.size()) {
    if (!expect('T') && !expect(' ')) return bad();
    s = 0;
    ms = 0;
    if (!digits(2, h) || !expect(':') || !digits(2, mi)) return bad();
    if (expect(':')) {
      if (!digits(2, s)) return bad();
      if (expect('.')) {
        int frac = 0, n = 0;
        while (i < text.size() && text[i] >= '0' && text[i] <= '9') {
          if (n < 3) frac = frac * 10 + (text[i] - '0');
          ++n;
          ++i;
        }
        if (n == 0) return bad();
        for (int k = n; k < 3; ++k) frac *= 10;
        ms = frac;
      }
    }
    if (expect('Z')) {
    } else if (i < text.size() && (text[i] == '+' || text[i] == '-')) {
      const int sign = text[i++] == '-' ? -1 : 1;
      int oh = 0, om = 0;
      if (!digits(2, oh)) return bad();
      expect(':');
      if (!digits(2, om) || oh > 23 || om > 59) return bad();
      offset_min = sign * (oh * 60 + om);
    }
    if (i != text.size()) return bad();
  }
  if (mo < 1 || mo > 12 || d < 1 || d > 31 || h > 23 || mi > 59 || s > 60) return bad();
  std::tm tm{};
  tm.tm_year = y - 1900;
  tm.tm_mon = mo - 1;
  tm.tm_mday = d;
  tm.tm_hour = h;
  tm.tm_min = mi;
  tm.tm_sec = s;
  const std::time_t t = timegm(&tm);
  std::tm back{};
  gmtime_r(&t, &back);
  if (back.tm_mday != d || back.tm_mon != mo - 1) return bad();  // 2026-02-30
  const std::time_t utc = t - offset_min * 60;
  return utc_text(std::chrono::system_clock::from_time_t(utc) + std::chrono::milliseconds(ms));
}

}  // namespace calbench::store
