#include "store/libpq.hpp"

#include "core/shared_library.hpp"

namespace calbench::store {

// libpq's ABI has been 5 since PostgreSQL 8.0.
Expected<const Libpq*> libpq() {
  return core::library_table<Libpq>("libpq.so.5", "a PostgreSQL store", "libpq5",
                                    [](core::SharedLibrary& lib, Libpq& pq) {
                                      lib.bind("PQconnectdb", pq.connectdb);
                                      lib.bind("PQfinish", pq.finish);
                                      lib.bind("PQstatus", pq.status);
                                      lib.bind("PQerrorMessage", pq.error_message);
                                      lib.bind("PQdb", pq.db);
                                      lib.bind("PQhost", pq.host);
                                      lib.bind("PQport", pq.port);
                                      lib.bind("PQsetNoticeProcessor", pq.set_notice_processor);
                                      lib.bind("PQexecParams", pq.exec_params);
                                      lib.bind("PQresultStatus", pq.result_status);
                                      lib.bind("PQresultErrorMessage", pq.result_error_message);
                                      lib.bind("PQclear", pq.clear);
                                      lib.bind("PQntuples", pq.ntuples);
                                      lib.bind("PQnfields", pq.nfields);
                                      lib.bind("PQgetisnull", pq.getisnull);
                                      lib.bind("PQgetvalue", pq.getvalue);
                                      lib.bind("PQgetlength", pq.getlength);
                                    });
}

}  // namespace calbench::store
