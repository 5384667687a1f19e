#pragma once
// SHA-256 as lower-case hex (Nettle's, which loads in a fraction of the time
// libcrypto takes: docs/notes/start-up.md): of a byte string at once,
// or of text that arrives in pieces (a file read block by block).
#include <memory>
#include <string>
#include <string_view>

namespace calbench::core {

std::string sha256_hex(std::string_view data);

class Sha256 {
 public:
  Sha256();
  ~Sha256();
  Sha256(Sha256&&) noexcept;
  Sha256& operator=(Sha256&&) noexcept;
  void update(std::string_view data);
  // The digest of everything given so far; the hash can go on after it.
  std::string hex() const;

 private:
  struct Context;
  std::unique_ptr<Context> ctx_;
};

}  // namespace calbench::core
