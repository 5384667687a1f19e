#include "store/libpq.hpp"

#include <dlfcn.h>
#include <fmt/format.h>

#include <mutex>
#include <string>

namespace calbench::store {
namespace {

// libpq's soname: its ABI has been 5 since PostgreSQL 8.0.
constexpr const char* kSoname = "libpq.so.5";

template <class F>
bool bind(void* handle, const char* name, F& into, std::string& missing) {
  into = reinterpret_cast<F>(::dlsym(handle, name));
  if (!into) missing += (missing.empty() ? "" : ", ") + std::string(name);
  return into != nullptr;
}

}  // namespace

Expected<const Libpq*> libpq() {
  static Libpq lib;
  static std::string error;
  static std::once_flag once;
  std::call_once(once, [] {
    void* h = ::dlopen(kSoname, RTLD_NOW | RTLD_LOCAL);
    if (!h) {
      const char* why = ::dlerror();
      error = fmt::format(
          "a PostgreSQL store needs libpq ({}), which cannot be loaded: {}; on Debian: apt-get install "
          "libpq5",
          kSoname, why ? why : "not found");
      return;
    }
    std::string missing;
    bind(h, "PQconnectdb", lib.connectdb, missing);
    bind(h, "PQfinish", lib.finish, missing);
    bind(h, "PQstatus", lib.status, missing);
    bind(h, "PQerrorMessage", lib.error_message, missing);
    bind(h, "PQdb", lib.db, missing);
    bind(h, "PQhost", lib.host, missing);
    bind(h, "PQport", lib.port, missing);
    bind(h, "PQsetNoticeProcessor", lib.set_notice_processor, missing);
    bind(h, "PQexecParams", lib.exec_params, missing);
    bind(h, "PQresultStatus", lib.result_status, missing);
    bind(h, "PQresultErrorMessage", lib.result_error_message, missing);
    bind(h, "PQclear", lib.clear, missing);
    bind(h, "PQntuples", lib.ntuples, missing);
    bind(h, "PQnfields", lib.nfields, missing);
    bind(h, "PQgetisnull", lib.getisnull, missing);
    bind(h, "PQgetvalue", lib.getvalue, missing);
    bind(h, "PQgetlength", lib.getlength, missing);
    if (!missing.empty())
      error = fmt::format("the libpq loaded ({}) lacks {}; install Debian's libpq5", kSoname, missing);
  });
  if (!error.empty()) return fail(ErrorKind::connection, error);
  return &lib;
}

}  // namespace calbench::store
