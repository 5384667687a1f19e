#pragma once
// A system library opened when a command first needs it (dlopen), not by
// every start of the program (core/module.hpp says why start-up matters).
// Its functions are bound by name into a table of pointers typed from the
// library's own header (decltype(&sqlite3_open_v2)), so every call is checked
// by the compiler as if the library were linked. The library stays loaded
// until the process ends.
#include <mutex>
#include <string>

#include "core/error.hpp"

namespace calbench::core {

class SharedLibrary {
 public:
  // `needed_by` and `package` make the message: "a PostgreSQL store needs libpq.so.5, which cannot be
  // loaded: …; on Debian: apt-get install libpq5".
  static Expected<SharedLibrary> open(const char* soname, const std::string& needed_by, const char* package);

  // Binds `name` into `into`; a name the library lacks is remembered for complete().
  template <class F>
  void bind(const char* name, F& into) {
    into = reinterpret_cast<F>(symbol(name));
  }
  // An error naming every function bind() did not find.
  Expected<void> complete() const;

 private:
  SharedLibrary() = default;
  void* symbol(const char* name);
  void* handle_ = nullptr;
  std::string soname_, package_, missing_;
};

// The table T of a library's functions, opened and bound (`bind_all(lib, table)`)
// by the first call, thread-safe; every later call returns the same table or error.
template <class T, class BindAll>
Expected<const T*> library_table(const char* soname, const std::string& needed_by, const char* package,
                                 BindAll bind_all) {
  static T table;
  static Expected<void> loaded;
  static std::once_flag once;
  std::call_once(once, [&] {
    auto lib = SharedLibrary::open(soname, needed_by, package);
    if (!lib) {
      loaded = tl::unexpected(lib.error());
      return;
    }
    bind_all(*lib, table);
    loaded = lib->complete();
  });
  if (!loaded) return tl::unexpected(loaded.error());
  return &table;
}

}  // namespace calbench::core
