#include "core/shared_library.hpp"

#include <dlfcn.h>
#include <fmt/format.h>

namespace calbench::core {

Expected<SharedLibrary> SharedLibrary::open(const char* soname, const std::string& needed_by, const char* package) {
  SharedLibrary lib;
  lib.soname_ = soname;
  lib.package_ = package;
  lib.handle_ = ::dlopen(soname, RTLD_NOW | RTLD_LOCAL);
  if (!lib.handle_) {
    const char* why = ::dlerror();
    return fail(ErrorKind::io, fmt::format("{} needs {}, which cannot be loaded: {}; on Debian: apt-get install {}",
                                           needed_by, soname, why ? why : "not found", package));
  }
  return lib;
}

void* SharedLibrary::symbol(const char* name) {
  void* f = ::dlsym(handle_, name);
  if (!f) missing_ += (missing_.empty() ? "" : ", ") + std::string(name);
  return f;
}

Expected<void> SharedLibrary::complete() const {
  if (missing_.empty()) return {};
  return fail(ErrorKind::io, fmt::format("the {} loaded lacks {}; install Debian's {}", soname_, missing_, package_));
}

}  // namespace calbench::core
