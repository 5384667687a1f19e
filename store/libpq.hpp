#pragma once
// libpq, loaded when a PostgreSQL store is first opened, not when calbench
// starts: the client library brings Kerberos, LDAP, SASL and GnuTLS with it
// (17 libraries and their initialisers), which a command that never names a
// postgresql:// store should not pay for. The Debian package still depends on
// libpq5 (CMakeLists.txt: CPACK_DEBIAN_PACKAGE_DEPENDS).
//
// The types and the functions' signatures are libpq-fe.h's, so the compiler
// checks every call as if it were linked.
#include <libpq-fe.h>

#include "core/error.hpp"

namespace calbench::store {

struct Libpq {
  decltype(&::PQconnectdb) connectdb;
  decltype(&::PQfinish) finish;
  decltype(&::PQstatus) status;
  decltype(&::PQerrorMessage) error_message;
  decltype(&::PQdb) db;
  decltype(&::PQhost) host;
  decltype(&::PQport) port;
  decltype(&::PQsetNoticeProcessor) set_notice_processor;
  decltype(&::PQexecParams) exec_params;
  decltype(&::PQresultStatus) result_status;
  decltype(&::PQresultErrorMessage) result_error_message;
  decltype(&::PQclear) clear;
  decltype(&::PQntuples) ntuples;
  decltype(&::PQnfields) nfields;
  decltype(&::PQgetisnull) getisnull;
  decltype(&::PQgetvalue) getvalue;
  decltype(&::PQgetlength) getlength;
};

// The library, loaded once (thread-safe); kept loaded until the process ends.
// An error says what is missing and how to install it.
Expected<const Libpq*> libpq();

}  // namespace calbench::store
