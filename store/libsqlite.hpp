#pragma once
// SQLite, loaded when a store is first opened rather than when calbench starts
// (its library alone took 0.75 ms of every start: docs/notes/start-up.md), as
// libpq is (libpq.hpp). The Debian package still depends on libsqlite3-0
// (CMakeLists.txt: CPACK_DEBIAN_PACKAGE_DEPENDS).
#include <sqlite3.h>

#include "core/error.hpp"

namespace calbench::store {

struct Libsqlite {
  decltype(&::sqlite3_open_v2) open_v2;
  decltype(&::sqlite3_close_v2) close_v2;
  decltype(&::sqlite3_errmsg) errmsg;
  decltype(&::sqlite3_errcode) errcode;
  decltype(&::sqlite3_busy_timeout) busy_timeout;
  decltype(&::sqlite3_exec) exec;
  decltype(&::sqlite3_prepare_v2) prepare_v2;
  decltype(&::sqlite3_finalize) finalize;
  decltype(&::sqlite3_bind_text) bind_text;
  decltype(&::sqlite3_bind_null) bind_null;
  decltype(&::sqlite3_step) step;
  decltype(&::sqlite3_column_count) column_count;
  decltype(&::sqlite3_column_type) column_type;
  decltype(&::sqlite3_column_text) column_text;
  decltype(&::sqlite3_column_bytes) column_bytes;
};

// Loaded once (thread-safe) and kept until the process ends.
Expected<const Libsqlite*> libsqlite();

}  // namespace calbench::store
