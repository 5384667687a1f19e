#include "core/text_lines.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <utility>

namespace calbench::core {

std::optional<std::string_view> MemoryLines::next() {
  if (pos_ >= text_.size()) return std::nullopt;
  const auto nl = text_.find('\n', pos_);
  const auto end = nl == std::string_view::npos ? text_.size() : nl;
  const auto line = text_.substr(pos_, end - pos_);
  consumed_ += end - pos_ + (nl == std::string_view::npos ? 0 : 1);
  pos_ = end + 1;
  ++line_;
  return line;
}

Expected<FileLines> FileLines::open(const std::filesystem::path& path, std::size_t max_bytes) {
  FileLines f;
  f.path_ = path;
  f.max_bytes_ = max_bytes;
  f.fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NOCTTY);
  if (f.fd_ < 0) return fail(ErrorKind::io, fmt::format("cannot open {}: {}", path.string(), std::strerror(errno)));
  struct stat st {};
  if (::fstat(f.fd_, &st) == 0) {
    if (S_ISDIR(st.st_mode)) return fail(ErrorKind::io, fmt::format("{} is a folder, not a file", path.string()));
    if (S_ISREG(st.st_mode)) {
      f.size_ = static_cast<std::size_t>(st.st_size);
      if (*f.size_ > max_bytes)
        return fail(ErrorKind::io, fmt::format("{} is larger than {} MiB; this is not a file calbench reads",
                                               path.string(), max_bytes >> 20));
      ::posix_fadvise(f.fd_, 0, 0, POSIX_FADV_SEQUENTIAL);
    }
  }
  f.buf_ = std::make_unique_for_overwrite<char[]>(kBlockBytes);
  f.capacity_ = kBlockBytes;
  return f;
}

FileLines::FileLines(FileLines&& o) noexcept
    : TextLines(o),
      fd_(std::exchange(o.fd_, -1)),
      path_(std::move(o.path_)),
      max_bytes_(o.max_bytes_),
      read_(o.read_),
      size_(o.size_),
      error_(std::move(o.error_)),
      buf_(std::move(o.buf_)),
      capacity_(o.capacity_),
      begin_(o.begin_),
      end_(o.end_),
      eof_(o.eof_),
      sha_(std::move(o.sha_)) {}

FileLines::~FileLines() {
  if (fd_ >= 0) ::close(fd_);
}

bool FileLines::fill() {
  if (eof_ || error_) return false;
  // Keep the unread bytes (a line cut by the block's end) at the front; grow
  // only for a line longer than the buffer.
  if (begin_ > 0) {
    std::memmove(buf_.get(), buf_.get() + begin_, end_ - begin_);
    end_ -= begin_;
    begin_ = 0;
  }
  if (end_ == capacity_) {
    auto bigger = std::make_unique_for_overwrite<char[]>(2 * capacity_);
    std::memcpy(bigger.get(), buf_.get(), end_);
    buf_ = std::move(bigger);
    capacity_ *= 2;
  }
  while (true) {
    const ssize_t n = ::read(fd_, buf_.get() + end_, capacity_ - end_);
    if (n < 0) {
      if (errno == EINTR) continue;
      error_ = Error{ErrorKind::io, fmt::format("cannot read {}: {}", path_.string(), std::strerror(errno))};
      return false;
    }
    if (n == 0) {
      eof_ = true;
      return false;
    }
    read_ += static_cast<std::size_t>(n);
    if (read_ > max_bytes_) {
      error_ = Error{ErrorKind::io, fmt::format("{} is larger than {} MiB; this is not a file calbench reads",
                                                path_.string(), max_bytes_ >> 20)};
      return false;
    }
    sha_.update(std::string_view(buf_.get() + end_, static_cast<std::size_t>(n)));
    end_ += static_cast<std::size_t>(n);
    return true;
  }
}

std::optional<std::string_view> FileLines::next() {
  while (true) {
    const std::string_view unread(buf_.get() + begin_, end_ - begin_);
    const auto nl = unread.find('\n');
    if (nl != std::string_view::npos) {
      begin_ += nl + 1;
      consumed_ += nl + 1;
      ++line_;
      return unread.substr(0, nl);
    }
    if (!fill()) {
      if (error_ || begin_ == end_) return std::nullopt;
      // The last line, without a newline.
      const std::string_view last(buf_.get() + begin_, end_ - begin_);
      begin_ = end_;
      consumed_ += last.size();
      ++line_;
      return last;
    }
  }
}

std::string_view FileLines::first_content_line() {
  if (begin_ == end_) fill();
  std::string_view rest(buf_.get() + begin_, end_ - begin_);
  while (!rest.empty()) {
    const auto nl = rest.find('\n');
    const auto line = rest.substr(0, nl);
    const auto b = line.find_first_not_of(" \t\r");
    if (b != std::string_view::npos && line[b] != '#' && line[b] != '%') return line;
    if (nl == std::string_view::npos) break;
    rest.remove_prefix(nl + 1);
  }
  return {};
}

}  // namespace calbench::core
