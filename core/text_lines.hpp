#pragma once
// Text read a line at a time without copying it: from memory, or from a file
// read in blocks of 256 KiB. A parser that takes TextLines therefore costs what
// it keeps (a recording's rows) plus one block, whatever the file's size, and
// reads at the speed of the disk: no stream, no line copied, and the line
// number counted, not formatted, until a message needs it.
#include <cstddef>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include "core/error.hpp"
#include "core/read_file.hpp"
#include "core/sha256.hpp"

namespace calbench::core {

class TextLines {
 public:
  virtual ~TextLines() = default;
  // The next line without its "\n" (a "\r" before it stays: parsers trim),
  // valid until the next call; nullopt at the end of the text, or when reading
  // failed (then error() says why).
  virtual std::optional<std::string_view> next() = 0;
  // 1-based number of the line next() returned last.
  std::size_t line_number() const { return line_; }
  // Bytes of the lines returned so far, their ends included.
  std::size_t consumed_bytes() const { return consumed_; }
  // The size of the whole text when it is known in advance (to reserve rows).
  virtual std::optional<std::size_t> size_bytes() const = 0;
  virtual std::optional<Error> error() const { return std::nullopt; }

 protected:
  std::size_t line_ = 0, consumed_ = 0;
};

class MemoryLines final : public TextLines {
 public:
  explicit MemoryLines(std::string_view text) : text_(text) {}
  std::optional<std::string_view> next() override;
  std::optional<std::size_t> size_bytes() const override { return text_.size(); }

 private:
  std::string_view text_;
  std::size_t pos_ = 0;
};

class FileLines final : public TextLines {
 public:
  // Large enough that reading costs a system call per 256 KiB, small enough
  // that the block's pages cost little to touch (a fresh page is a fault).
  static constexpr std::size_t kBlockBytes = std::size_t{256} << 10;
  // Whether the file's SHA-256 is taken as it is read: only for a file whose
  // digest is recorded (a fit's calibration files record the recording's),
  // since hashing costs as much as parsing a recording's numbers.
  enum class Digest { none, sha256 };
  // Refuses folders, and files (or pipes) longer than `max_bytes`.
  static Expected<FileLines> open(const std::filesystem::path& path, std::size_t max_bytes,
                                  Digest digest = Digest::none);
  FileLines(FileLines&& other) noexcept;
  FileLines& operator=(FileLines&&) = delete;
  FileLines(const FileLines&) = delete;
  ~FileLines() override;

  std::optional<std::string_view> next() override;
  std::optional<std::size_t> size_bytes() const override { return file_.size(); }
  std::optional<Error> error() const override { return error_; }
  // What is buffered and not yet consumed, the first block read if nothing
  // is (to tell formats apart without consuming anything).
  std::string_view head();
  // SHA-256 of what has been read so far (opened with Digest::sha256): of the
  // whole file once next() returned nullopt without an error.
  std::string sha256_hex() const { return sha_ ? sha_->hex() : std::string(); }

 private:
  explicit FileLines(ReadableFile file) : file_(std::move(file)) {}
  bool fill();  // reads one more block after what is buffered; false at the end or on error
  ReadableFile file_;
  std::optional<Error> error_;
  std::unique_ptr<char[]> buf_;  // not zero-filled: only what read() wrote is looked at
  std::size_t capacity_ = 0;
  std::size_t begin_ = 0, end_ = 0;  // unread bytes are buf_[begin_, end_)
  bool eof_ = false;
  std::optional<Sha256> sha_;
};

}  // namespace calbench::core
