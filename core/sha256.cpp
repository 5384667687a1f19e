#include "core/sha256.hpp"

#include <nettle/sha2.h>

namespace calbench::core {
namespace {

std::string to_hex(const std::uint8_t* md, std::size_t len) {
  static constexpr char kDigits[] = "0123456789abcdef";
  std::string hex(2 * len, '0');
  for (std::size_t i = 0; i < len; ++i) {
    hex[2 * i] = kDigits[md[i] >> 4];
    hex[2 * i + 1] = kDigits[md[i] & 0xf];
  }
  return hex;
}

}  // namespace

std::string sha256_hex(std::string_view data) {
  Sha256 h;
  h.update(data);
  return h.hex();
}

// Nettle's context is a plain struct: copied to take a digest without ending the hash.
struct Sha256::Context {
  sha256_ctx ctx;
};

Sha256::Sha256() : ctx_(std::make_unique<Context>()) {
  sha256_init(&ctx_->ctx);
}
Sha256::~Sha256() = default;
Sha256::Sha256(Sha256&&) noexcept = default;
Sha256& Sha256::operator=(Sha256&&) noexcept = default;

void Sha256::update(std::string_view data) {
  sha256_update(&ctx_->ctx, data.size(), reinterpret_cast<const std::uint8_t*>(data.data()));
}

std::string Sha256::hex() const {
  sha256_ctx copy = ctx_->ctx;
  std::uint8_t md[SHA256_DIGEST_SIZE];
  sha256_digest(&copy, sizeof md, md);
  return to_hex(md, sizeof md);
}

}  // namespace calbench::core
