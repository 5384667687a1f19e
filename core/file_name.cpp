#include "core/file_name.hpp"

#include <fmt/format.h>

#include "core/text.hpp"

namespace calbench::core {

std::string file_name_problem(std::string_view name) {
  if (name.empty()) return "it is empty";
  if (name.size() > kMaxNameBytes) return fmt::format("it is {} bytes long (at most {})", name.size(), kMaxNameBytes);
  if (first_invalid_utf8(name)) return "it is not UTF-8 text";
  for (const char ch : name) {
    const auto c = static_cast<unsigned char>(ch);
    if (c == 0) return "it contains a NUL byte";
    if (c < 0x20 || c == 0x7F) return fmt::format("it contains the control character 0x{:02X}", c);
    if (std::string_view("/\\:*?\"<>|").find(ch) != std::string_view::npos) return fmt::format("it contains '{}'", ch);
  }
  if (name.front() == '.') return "it starts with '.'";
  if (name.front() == '-') return "it starts with '-'";
  if (name.back() == '.' || name.back() == ' ') return "it ends with '.' or a space";
  return {};
}

Expected<void> check_file_name(std::string_view name, std::string_view what) {
  const std::string problem = file_name_problem(name);
  if (problem.empty()) return {};
  return fail(ErrorKind::invalid_input, fmt::format("{} {} cannot be a file name: {}", what, quote(name), problem));
}

std::filesystem::path folder_path(const std::filesystem::path& typed) {
  auto p = typed.lexically_normal();
  if (p.filename().empty() && p.has_parent_path() && p != p.root_path()) p = p.parent_path();
  return p;
}

}  // namespace calbench::core
