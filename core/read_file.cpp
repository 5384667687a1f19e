#include "core/read_file.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <utility>

namespace calbench::core {
namespace fs = std::filesystem;

Expected<ReadableFile> ReadableFile::open(const fs::path& path, std::size_t max_bytes) {
  ReadableFile f;
  f.path_ = path;
  f.max_bytes_ = max_bytes;
  f.fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NOCTTY);
  if (f.fd_ < 0) return fail(ErrorKind::io, fmt::format("cannot open {}: {}", path.string(), std::strerror(errno)));
  struct stat st {};
  if (::fstat(f.fd_, &st) == 0) {
    if (S_ISDIR(st.st_mode)) return fail(ErrorKind::io, fmt::format("{} is a folder, not a file", path.string()));
    if (S_ISREG(st.st_mode)) {
      f.size_ = static_cast<std::size_t>(st.st_size);
      if (*f.size_ > max_bytes) return tl::unexpected(f.too_big());
    }
  }
  return f;
}

ReadableFile::ReadableFile(ReadableFile&& o) noexcept
    : fd_(std::exchange(o.fd_, -1)),
      path_(std::move(o.path_)),
      max_bytes_(o.max_bytes_),
      read_(o.read_),
      size_(o.size_) {}

ReadableFile& ReadableFile::operator=(ReadableFile&& o) noexcept {
  if (this != &o) {
    if (fd_ >= 0) ::close(fd_);
    fd_ = std::exchange(o.fd_, -1);
    path_ = std::move(o.path_);
    max_bytes_ = o.max_bytes_;
    read_ = o.read_;
    size_ = o.size_;
  }
  return *this;
}

ReadableFile::~ReadableFile() {
  if (fd_ >= 0) ::close(fd_);
}

Error ReadableFile::too_big() const {
  return Error{ErrorKind::io, fmt::format("{} is larger than {} MiB; this is not a file calbench reads", path_.string(),
                                          max_bytes_ >> 20)};
}

Expected<std::size_t> ReadableFile::read(char* into, std::size_t n) {
  while (true) {
    const ssize_t got = ::read(fd_, into, n);
    if (got < 0) {
      if (errno == EINTR) continue;
      return fail(ErrorKind::io, fmt::format("cannot read {}: {}", path_.string(), std::strerror(errno)));
    }
    read_ += static_cast<std::size_t>(got);
    if (read_ > max_bytes_) return tl::unexpected(too_big());
    return static_cast<std::size_t>(got);
  }
}

Expected<std::string> read_text_file(const fs::path& path, std::size_t max_bytes) {
  auto file = ReadableFile::open(path, max_bytes);
  if (!file) return tl::unexpected(file.error());
  std::string text;
  if (file->size()) text.reserve(*file->size());
  // A regular file in one read into a buffer sized from it; a pipe or device as it comes.
  char buf[1 << 16];
  while (true) {
    auto n = file->read(buf, sizeof buf);
    if (!n) return tl::unexpected(n.error());
    if (*n == 0) return text;
    text.append(buf, *n);
  }
}

}  // namespace calbench::core
