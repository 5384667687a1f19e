#include <fmt/format.h>

#include <chrono>
#include <thread>

#include "store/database.hpp"
#include "store/libsqlite.hpp"

namespace calbench::store {
namespace {

class SqliteDatabase : public Database {
 public:
  SqliteDatabase(const Libsqlite& sq, sqlite3* db, std::string path) : sq_(sq), db_(db), path_(std::move(path)) {}
  ~SqliteDatabase() override { sq_.close_v2(db_); }
  std::string dialect() const override { return "sqlite"; }
  std::string describe() const override { return "sqlite:" + path_; }

  Expected<Rows> query(const std::string& sql, const std::vector<Value>& params) override {
    sqlite3_stmt* st = nullptr;
    if (sq_.prepare_v2(db_, sql.c_str(), static_cast<int>(sql.size()), &st, nullptr) != SQLITE_OK) return error();
    struct Finalize {
      const Libsqlite& sq;
      sqlite3_stmt* s;
      ~Finalize() { sq.finalize(s); }
    } finalize{sq_, st};
    for (std::size_t i = 0; i < params.size(); ++i) {
      const int at = static_cast<int>(i) + 1;
      const int rc =
          params[i] ? sq_.bind_text(st, at, params[i]->data(), static_cast<int>(params[i]->size()), SQLITE_TRANSIENT)
                    : sq_.bind_null(st, at);
      if (rc != SQLITE_OK) return error();
    }
    Rows rows;
    while (true) {
      const int rc = sq_.step(st);
      if (rc == SQLITE_DONE) break;
      if (rc != SQLITE_ROW) return error();
      Row row;
      for (int c = 0; c < sq_.column_count(st); ++c) {
        if (sq_.column_type(st, c) == SQLITE_NULL) {
          row.emplace_back(std::nullopt);
          continue;
        }
        const auto* text = reinterpret_cast<const char*>(sq_.column_text(st, c));
        row.emplace_back(std::string(text, static_cast<std::size_t>(sq_.column_bytes(st, c))));
      }
      rows.push_back(std::move(row));
    }
    return rows;
  }
  Expected<void> begin() override { return exec("BEGIN IMMEDIATE"); }
  Expected<void> commit() override { return exec("COMMIT"); }
  void rollback() override { (void)exec("ROLLBACK"); }

 private:
  Expected<void> exec(const char* sql) {
    if (sq_.exec(db_, sql, nullptr, nullptr, nullptr) != SQLITE_OK) return error();
    return {};
  }
  tl::unexpected<Error> error() const {
    const int code = sq_.errcode(db_);
    const ErrorKind kind = code == SQLITE_NOTADB || code == SQLITE_CORRUPT ? ErrorKind::integrity : ErrorKind::io;
    return tl::unexpected(Error{kind, fmt::format("{}: {}", path_, sq_.errmsg(db_))});
  }
  const Libsqlite& sq_;
  sqlite3* db_;
  std::string path_;
};

}  // namespace

Expected<std::unique_ptr<Database>> open_sqlite(const std::string& path) {
  auto loaded = libsqlite();
  if (!loaded) return tl::unexpected(loaded.error());
  const Libsqlite& sq = **loaded;
  sqlite3* db = nullptr;
  const int rc =
      sq.open_v2(path.c_str(), &db, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX, nullptr);
  if (rc != SQLITE_OK) {
    Error e{ErrorKind::io, fmt::format("cannot open the store {}: {}", path, db ? sq.errmsg(db) : "out of memory")};
    sq.close_v2(db);
    return tl::unexpected(e);
  }
  // Another process holding the write lock is waited for, up to 30 s.
  sq.busy_timeout(db, 30000);
  auto out = std::make_unique<SqliteDatabase>(sq, db, path);
  // WAL: readers do not block the writer, nor the writer them. A file that is
  // not a database fails here, with SQLite's own words.
  auto wal = out->query("PRAGMA journal_mode=WAL", {});
  if (!wal) return tl::unexpected(wal.error());
  if (auto fk = out->query("PRAGMA foreign_keys=ON", {}); !fk) return tl::unexpected(fk.error());
  return std::unique_ptr<Database>(std::move(out));
}

}  // namespace calbench::store
