#include "core/module.hpp"

#include <dlfcn.h>
#include <fmt/format.h>
#include <fmt/ranges.h>

#include <cstdlib>
#include <map>
#include <mutex>

namespace calbench::core {
namespace fs = std::filesystem;

std::vector<fs::path> module_paths(const std::string& name) {
  const std::string file = "libcalbench_" + name + ".so";
  if (const char* env = std::getenv("CALBENCH_MODULE_DIR"); env && *env) return {fs::path(env) / file};
  std::vector<fs::path> paths;
  std::error_code ec;
  if (const auto exe = fs::read_symlink("/proc/self/exe", ec); !ec)
    paths.push_back((exe.parent_path() / CALBENCH_MODULE_RELDIR / file).lexically_normal());
  paths.push_back(fs::path(CALBENCH_BUILD_MODULE_DIR) / file);
  return paths;
}

Expected<const void*> module_api(const std::string& name, const std::string& what) {
  static std::mutex mutex;
  static std::map<std::string, Expected<const void*>> loaded;
  std::lock_guard lock(mutex);
  if (auto it = loaded.find(name); it != loaded.end()) return it->second;
  const auto load = [&]() -> Expected<const void*> {
    std::vector<std::string> tried;
    for (const auto& path : module_paths(name)) {
      std::error_code ec;
      if (!fs::exists(path, ec)) {
        tried.push_back(path.string() + ": not there");
        continue;
      }
      void* handle = ::dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
      if (!handle) {
        const char* why = ::dlerror();
        tried.push_back(why ? why : path.string() + ": cannot be loaded");
        continue;
      }
      const std::string symbol = "calbench_" + name + "_api";
      using Entry = const void* (*)();
      auto entry = reinterpret_cast<Entry>(::dlsym(handle, symbol.c_str()));
      if (!entry) {
        tried.push_back(fmt::format("{}: has no {}", path.string(), symbol));
        continue;
      }
      return entry();
    }
    return fail(ErrorKind::io, fmt::format("{} (libcalbench_{}.so) cannot be loaded ({}); reinstall calbench, or set "
                                           "CALBENCH_MODULE_DIR to the folder that holds it",
                                           what, name, fmt::join(tried, "; ")));
  };
  return loaded.emplace(name, load()).first->second;
}

}  // namespace calbench::core
