#pragma once
// SHA-256 of a byte string, as lower-case hex (OpenSSL's EVP digest).
#include <string>
#include <string_view>

namespace calbench::core {

std::string sha256_hex(std::string_view data);

}  // namespace calbench::core
