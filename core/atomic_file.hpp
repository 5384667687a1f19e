#pragma once
// Files are written whole or not at all: a temporary file in the same folder
// (".NAME.XXXXXX"), flushed to disk, then renamed over the target. A crash
// leaves either the old file or the new one, never half of one.
//
// A target that exists and is not a regular file — a character device such as
// /dev/null or /dev/stdout, a FIFO, or a symlink to one — is written through
// instead: renaming over it would replace the device with a plain file. A
// symlink to a regular file is followed, and its target replaced atomically.
#include <filesystem>
#include <string>
#include <string_view>

#include "core/error.hpp"

namespace calbench::core {

// Durability: `now` flushes the file and its folder entry to disk before
// returning (fsync of both). `deferred` renames without flushing: the caller
// makes a batch of such files durable with one sync_filesystem() before it
// records that they exist (a session step: its captures, then the journal
// record). Until then a crash may leave such a file empty or absent, never a
// temporary one under its name.
enum class Durability { now, deferred };

Expected<void> write_file_atomically(const std::filesystem::path& path, std::string_view content,
                                     Durability durability = Durability::now);

// Flushes everything written to the file system holding `path` (syncfs(2)):
// one call for the deferred files of a batch.
Expected<void> sync_filesystem(const std::filesystem::path& path);

// The same for content too large to hold at once: written in pieces into the
// temporary file, renamed over the target by commit(). Destroyed without
// commit (an error, an exception), the temporary file is removed and the
// target is untouched.
class AtomicFileWriter {
 public:
  static Expected<AtomicFileWriter> open(const std::filesystem::path& path);
  AtomicFileWriter(AtomicFileWriter&& other) noexcept;
  AtomicFileWriter& operator=(AtomicFileWriter&&) = delete;
  AtomicFileWriter(const AtomicFileWriter&) = delete;
  ~AtomicFileWriter();

  Expected<void> write(std::string_view piece);  // buffered
  Expected<void> commit(Durability durability = Durability::now);
  const std::filesystem::path& path() const { return path_; }

 private:
  AtomicFileWriter() = default;
  Expected<void> flush_buffer();
  int fd_ = -1;
  bool through_ = false;  // a device or FIFO: written to directly, nothing to rename
  std::filesystem::path path_, temp_;
  std::string buffer_;
};
// True for the temporary files write_file_atomically leaves when it is killed
// between creating and renaming one: ".NAME.XXXXXX" (six characters of mkstemp).
bool is_atomic_temp_file(const std::filesystem::path& path);
// Removes such leftovers below `dir` (recursively); returns how many.
std::size_t remove_atomic_temp_files(const std::filesystem::path& dir);

}  // namespace calbench::core
