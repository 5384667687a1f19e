#include <fmt/format.h>

#include "store/database.hpp"
#include "store/libpq.hpp"

namespace calbench::store {
namespace {

// `?` placeholders become PostgreSQL's numbered ones, $1 and $2 and on (the
// store's SQL has no `?` inside string literals).
std::string numbered(const std::string& sql) {
  std::string out;
  int n = 0;
  for (char c : sql) {
    if (c == '?')
      out += fmt::format("${}", ++n);
    else
      out += c;
  }
  return out;
}

class PostgresDatabase : public Database {
 public:
  PostgresDatabase(const Libpq& pq, PGconn* c, std::string where) : pq_(pq), conn_(c), where_(std::move(where)) {}
  ~PostgresDatabase() override { pq_.finish(conn_); }
  std::string dialect() const override { return "postgresql"; }
  std::string describe() const override { return where_; }

  Expected<Rows> query(const std::string& sql, const std::vector<Value>& params) override {
    std::vector<const char*> values;
    for (const auto& p : params) values.push_back(p ? p->c_str() : nullptr);
    PGresult* r = pq_.exec_params(conn_, numbered(sql).c_str(), static_cast<int>(values.size()), nullptr, values.data(),
                                  nullptr, nullptr, 0);
    struct Clear {
      const Libpq& pq;
      PGresult* r;
      ~Clear() { pq.clear(r); }
    } clear{pq_, r};
    const auto status = pq_.result_status(r);
    if (status != PGRES_COMMAND_OK && status != PGRES_TUPLES_OK)
      return tl::unexpected(Error{pq_.status(conn_) == CONNECTION_BAD ? ErrorKind::connection : ErrorKind::io,
                                  fmt::format("{}: {}", where_, trimmed(pq_.result_error_message(r)))});
    Rows rows;
    for (int i = 0; i < pq_.ntuples(r); ++i) {
      Row row;
      for (int c = 0; c < pq_.nfields(r); ++c)
        row.emplace_back(pq_.getisnull(r, i, c) ? Value{}
                                                : Value{std::string(pq_.getvalue(r, i, c), pq_.getlength(r, i, c))});
      rows.push_back(std::move(row));
    }
    return rows;
  }
  Expected<void> begin() override {
    if (auto r = query("BEGIN", {}); !r) return tl::unexpected(r.error());
    return {};
  }
  Expected<void> commit() override {
    if (auto r = query("COMMIT", {}); !r) return tl::unexpected(r.error());
    return {};
  }
  void rollback() override { (void)query("ROLLBACK", {}); }

  static std::string trimmed(std::string s) {
    while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
    return s;
  }

 private:
  const Libpq& pq_;
  PGconn* conn_;
  std::string where_;
};

}  // namespace

Expected<std::unique_ptr<Database>> open_postgresql(const std::string& conninfo) {
  auto loaded = libpq();
  if (!loaded) return tl::unexpected(loaded.error());
  const Libpq& pq = **loaded;
  PGconn* c = pq.connectdb(conninfo.c_str());
  // Named by what the connection reached, never by the string given (it may hold a password).
  auto where = [&] {
    const char* db = c ? pq.db(c) : nullptr;
    const char* host = c ? pq.host(c) : nullptr;
    const char* port = c ? pq.port(c) : nullptr;
    return fmt::format("postgresql database {} on {}:{}", db ? db : "?", host ? host : "?", port ? port : "?");
  };
  if (!c || pq.status(c) != CONNECTION_OK) {
    Error e{ErrorKind::connection, fmt::format("cannot reach the store ({}): {}", where(),
                                               PostgresDatabase::trimmed(c ? pq.error_message(c) : "out of memory"))};
    pq.finish(c);
    return tl::unexpected(e);
  }
  auto out = std::make_unique<PostgresDatabase>(pq, c, where());
  // Notices (e.g. "relation already exists, skipping") are not the user's business.
  pq.set_notice_processor(
      c, [](void*, const char*) {}, nullptr);
  return std::unique_ptr<Database>(std::move(out));
}

}  // namespace calbench::store
