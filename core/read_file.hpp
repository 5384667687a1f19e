#pragma once
// One way to open a file for reading, for every reader in calbench: opened
// close-on-exec and never as a controlling terminal, a folder refused, and a
// size bound (so /dev/zero or a wrong file cannot exhaust memory) checked
// against a regular file's size up front and against what a pipe or device
// delivers as it is read — with the same messages wherever a file is read.
#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>

#include "core/error.hpp"

namespace calbench::core {

// Small files by default; recordings pass the larger bound.
inline constexpr std::size_t kMaxTextFileBytes = std::size_t{64} << 20;
inline constexpr std::size_t kMaxRecordingBytes = std::size_t{2} << 30;

class ReadableFile {
 public:
  // "cannot open P: …", "P is a folder, not a file", or too_big().
  static Expected<ReadableFile> open(const std::filesystem::path& path, std::size_t max_bytes);
  ReadableFile(ReadableFile&& other) noexcept;
  ReadableFile& operator=(ReadableFile&& other) noexcept;
  ReadableFile(const ReadableFile&) = delete;
  ReadableFile& operator=(const ReadableFile&) = delete;
  ~ReadableFile();

  // read(2) of up to `n` bytes, retried on EINTR; counts what it returns, and
  // fails with too_big() once more than max_bytes have come.
  Expected<std::size_t> read(char* into, std::size_t n);
  // A regular file's size, known before reading; nullopt for a pipe or device.
  std::optional<std::size_t> size() const { return size_; }
  const std::filesystem::path& path() const { return path_; }
  int fd() const { return fd_; }
  // "P is larger than N MiB; this is not a file calbench reads"
  Error too_big() const;

 private:
  ReadableFile() = default;
  int fd_ = -1;
  std::filesystem::path path_;
  std::size_t max_bytes_ = 0, read_ = 0;
  std::optional<std::size_t> size_;
};

// The whole file as text (one read into a buffer sized from the file).
Expected<std::string> read_text_file(const std::filesystem::path& path, std::size_t max_bytes = kMaxTextFileBytes);

}  // namespace calbench::core
