#include "store/libsqlite.hpp"

#include "core/shared_library.hpp"

namespace calbench::store {

Expected<const Libsqlite*> libsqlite() {
  return core::library_table<Libsqlite>("libsqlite3.so.0", "the calibration store", "libsqlite3-0",
                                        [](core::SharedLibrary& lib, Libsqlite& sq) {
                                          lib.bind("sqlite3_open_v2", sq.open_v2);
                                          lib.bind("sqlite3_close_v2", sq.close_v2);
                                          lib.bind("sqlite3_errmsg", sq.errmsg);
                                          lib.bind("sqlite3_errcode", sq.errcode);
                                          lib.bind("sqlite3_busy_timeout", sq.busy_timeout);
                                          lib.bind("sqlite3_exec", sq.exec);
                                          lib.bind("sqlite3_prepare_v2", sq.prepare_v2);
                                          lib.bind("sqlite3_finalize", sq.finalize);
                                          lib.bind("sqlite3_bind_text", sq.bind_text);
                                          lib.bind("sqlite3_bind_null", sq.bind_null);
                                          lib.bind("sqlite3_step", sq.step);
                                          lib.bind("sqlite3_column_count", sq.column_count);
                                          lib.bind("sqlite3_column_type", sq.column_type);
                                          lib.bind("sqlite3_column_text", sq.column_text);
                                          lib.bind("sqlite3_column_bytes", sq.column_bytes);
                                        });
}

}  // namespace calbench::store
