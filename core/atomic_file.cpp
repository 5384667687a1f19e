#include "core/atomic_file.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace calbench::core {
namespace fs = std::filesystem;

namespace {

Expected<void> write_all(int fd, std::string_view content, const fs::path& path) {
  std::size_t done = 0;
  while (done < content.size()) {
    const ssize_t n = ::write(fd, content.data() + done, content.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      return fail(ErrorKind::io, fmt::format("cannot write {}: {}", path.string(), std::strerror(errno)));
    }
    done += static_cast<std::size_t>(n);
  }
  return {};
}

}  // namespace

Expected<AtomicFileWriter> AtomicFileWriter::open(const fs::path& given) {
  AtomicFileWriter w;
  w.path_ = given;
  struct stat st {};
  if (::stat(given.c_str(), &st) == 0) {
    if (S_ISDIR(st.st_mode)) return fail(ErrorKind::io, fmt::format("cannot write {}: it is a folder", given.string()));
    if (!S_ISREG(st.st_mode)) {
      // A device, FIFO or socket (or a symlink to one): written to, never replaced.
      w.fd_ = ::open(given.c_str(), O_WRONLY | O_CLOEXEC | O_NOCTTY);
      if (w.fd_ < 0)
        return fail(ErrorKind::io, fmt::format("cannot open {} for writing: {}", given.string(), std::strerror(errno)));
      w.through_ = true;
      return w;
    }
    // A symlink to a regular file: replace the file it points to, keep the link.
    std::error_code ec;
    if (fs::is_symlink(given, ec)) {
      const auto target = fs::canonical(given, ec);
      if (!ec) w.path_ = target;
    }
  }
  const auto dir = w.path_.has_parent_path() ? w.path_.parent_path() : fs::path(".");
  // Built by appending: GCC 12's -Wrestrict misfires on "." + name + ".XXXXXX" at -O3 (GCC bug 105329).
  std::string name = ".";
  name.append(w.path_.filename().string()).append(".XXXXXX");
  std::string tmpl = (dir / name).string();
  w.fd_ = ::mkstemp(tmpl.data());
  if (w.fd_ < 0)
    return fail(ErrorKind::io, fmt::format("cannot create a file in {}: {}", dir.string(), std::strerror(errno)));
  w.temp_ = tmpl;
  return w;
}

AtomicFileWriter::AtomicFileWriter(AtomicFileWriter&& o) noexcept
    : fd_(o.fd_),
      through_(o.through_),
      path_(std::move(o.path_)),
      temp_(std::move(o.temp_)),
      buffer_(std::move(o.buffer_)) {
  o.fd_ = -1;
  o.temp_.clear();
}

AtomicFileWriter::~AtomicFileWriter() {
  if (fd_ >= 0) ::close(fd_);
  if (!temp_.empty()) ::unlink(temp_.c_str());
}

Expected<void> AtomicFileWriter::flush_buffer() {
  if (fd_ < 0) return fail(ErrorKind::io, fmt::format("cannot write {}: the file is closed", path_.string()));
  auto w = write_all(fd_, buffer_, path_);
  buffer_.clear();
  return w;
}

Expected<void> AtomicFileWriter::write(std::string_view piece) {
  constexpr std::size_t kBuffer = std::size_t{1} << 20;
  if (buffer_.size() + piece.size() > kBuffer)
    if (auto f = flush_buffer(); !f) return f;
  if (piece.size() > kBuffer) return write_all(fd_, piece, path_);
  buffer_.append(piece);
  return {};
}

Expected<void> AtomicFileWriter::commit(Durability durability) {
  if (auto f = flush_buffer(); !f) return f;
  const auto fail_errno = [&](const char* what) {
    return fail(ErrorKind::io,
                fmt::format("cannot write {}: {} failed: {}", path_.string(), what, std::strerror(errno)));
  };
  if (through_) {
    const int rc = ::close(fd_);
    fd_ = -1;
    if (rc != 0) return fail_errno("close");
    return {};
  }
  if (::fchmod(fd_, 0644) != 0) return fail_errno("chmod");
  if (durability == Durability::now && ::fsync(fd_) != 0) return fail_errno("fsync");
  const int rc = ::close(fd_);
  fd_ = -1;
  if (rc != 0) return fail_errno("close");
  if (::rename(temp_.c_str(), path_.c_str()) != 0) return fail_errno("rename");
  temp_.clear();
  if (durability == Durability::deferred) return {};
  // Make the rename itself durable.
  const auto dir = path_.has_parent_path() ? path_.parent_path() : fs::path(".");
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
  return {};
}

Expected<void> write_file_atomically(const fs::path& path, std::string_view content, Durability durability) {
  auto w = AtomicFileWriter::open(path);
  if (!w) return tl::unexpected(w.error());
  if (auto r = w->write(content); !r) return r;
  return w->commit(durability);
}

Expected<void> sync_filesystem(const fs::path& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0)
    return fail(ErrorKind::io,
                fmt::format("cannot open {} to flush it to disk: {}", path.string(), std::strerror(errno)));
  const int rc = ::syncfs(fd);
  const int e = errno;
  ::close(fd);
  if (rc != 0) return fail(ErrorKind::io, fmt::format("cannot flush {} to disk: {}", path.string(), std::strerror(e)));
  return {};
}

bool is_atomic_temp_file(const fs::path& path) {
  const std::string name = path.filename().string();
  // "." + NAME + "." + 6 characters
  if (name.size() < 9 || name[0] != '.' || name[name.size() - 7] != '.') return false;
  for (std::size_t i = name.size() - 6; i < name.size(); ++i)
    if (!std::isalnum(static_cast<unsigned char>(name[i]))) return false;
  return true;
}

std::size_t remove_atomic_temp_files(const fs::path& dir) {
  std::size_t removed = 0;
  std::error_code ec;
  for (auto it = fs::recursive_directory_iterator(dir, ec); !ec && it != fs::recursive_directory_iterator();
       it.increment(ec)) {
    if (it->is_regular_file(ec) && is_atomic_temp_file(it->path()) && fs::remove(it->path(), ec)) ++removed;
  }
  return removed;
}

}  // namespace calbench::core
