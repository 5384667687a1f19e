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

Expected<FileLines> FileLines::open(const std::filesystem::path& path, std::size_t max_bytes, Digest digest) {
  auto file = ReadableFile::open(path, max_bytes);
  if (!file) return tl::unexpected(file.error());
  if (file->size()) ::posix_fadvise(file->fd(), 0, 0, POSIX_FADV_SEQUENTIAL);
  FileLines f(std::move(*file));
  f.buf_ = std::make_unique_for_overwrite<char[]>(kBlockBytes);
  f.capacity_ = kBlockBytes;
  if (digest == Digest::sha256) f.sha_.emplace();
  return f;
}

FileLines::FileLines(FileLines&& o) noexcept
    : TextLines(o),
      file_(std::move(o.file_)),
      error_(std::move(o.error_)),
      buf_(std::move(o.buf_)),
      capacity_(o.capacity_),
      begin_(o.begin_),
      end_(o.end_),
      eof_(o.eof_),
      sha_(std::move(o.sha_)) {}

FileLines::~FileLines() = default;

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
  auto n = file_.read(buf_.get() + end_, capacity_ - end_);
  if (!n) {
    error_ = n.error();
    return false;
  }
  if (*n == 0) {
    eof_ = true;
    return false;
  }
  if (sha_) sha_->update(std::string_view(buf_.get() + end_, *n));
  end_ += *n;
  return true;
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

std::string_view FileLines::head() {
  if (begin_ == end_) fill();
  return {buf_.get() + begin_, end_ - begin_};
}

}  // namespace calbench::core
