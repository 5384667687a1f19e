#include "serve/security.hpp"

#include <fmt/format.h>
#include <openssl/crypto.h>
#include <openssl/evp.h>
#include <openssl/rand.h>
#include <openssl/sha.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <stdexcept>
#include <vector>

namespace calbench::serve {
namespace fs = std::filesystem;

bool BindAddress::loopback() const {
  return host == "localhost" || host == "::1" || host.rfind("127.", 0) == 0;
}

std::string BindAddress::to_string() const {
  return host.find(':') != std::string::npos ? fmt::format("[{}]:{}", host, port) : fmt::format("{}:{}", host, port);
}

Expected<BindAddress> parse_bind(const std::string& text) {
  const auto bad = [&](const std::string& why) {
    return fail(ErrorKind::invalid_input,
                fmt::format("--bind '{}': {}; write HOST:PORT, e.g. 127.0.0.1:8470", text, why));
  };
  BindAddress b;
  std::string port;
  if (!text.empty() && text.front() == '[') {
    const auto close = text.find(']');
    if (close == std::string::npos || close + 1 >= text.size() || text[close + 1] != ':') return bad("no ]:PORT");
    b.host = text.substr(1, close - 1);
    port = text.substr(close + 2);
  } else {
    const auto colon = text.rfind(':');
    if (colon == std::string::npos) return bad("no port");
    b.host = text.substr(0, colon);
    port = text.substr(colon + 1);
    if (b.host.find(':') != std::string::npos) return bad("an IPv6 address goes in brackets");
  }
  if (b.host.empty()) return bad("no host");
  const auto r = std::from_chars(port.data(), port.data() + port.size(), b.port);
  if (port.empty() || r.ec != std::errc() || r.ptr != port.data() + port.size() || b.port < 0 || b.port > 65535)
    return bad(fmt::format("port '{}' is not 0-65535", port));
  return b;
}

std::string random_token() {
  std::array<unsigned char, 32> bytes{};
  if (RAND_bytes(bytes.data(), static_cast<int>(bytes.size())) != 1)
    throw std::runtime_error("the system's random source failed");  // nothing safe to serve without it
  std::string out;
  for (unsigned char c : bytes) out += fmt::format("{:02x}", c);
  return out;
}

bool same_secret(const std::string& a, const std::string& b) {
  return a.size() == b.size() && CRYPTO_memcmp(a.data(), b.data(), a.size()) == 0;
}

bool host_is_ours(const std::string& host_header, const BindAddress& bind, int port) {
  BindAddress bound = bind;
  bound.port = port;
  if (host_header == bound.to_string()) return true;
  if (!bind.loopback()) return false;
  for (const char* h : {"localhost", "127.0.0.1", "[::1]"})
    if (host_header == fmt::format("{}:{}", h, port)) return true;
  return false;
}

bool origin_is_ours(const std::string& origin_header, const std::string& host_header) {
  return !origin_header.empty() && !host_header.empty() && origin_header == "http://" + host_header;
}

bool is_session_name(const std::string& name) {
  if (name.empty() || name.size() > 200 || name.front() == '.') return false;
  for (unsigned char c : name)
    if (!(std::isalnum(c) || c == '-' || c == '_' || c == '.' || c == '+')) return false;
  return true;
}

Expected<fs::path> resolve_inside(const fs::path& root, const std::string& relative) {
  const auto refuse = [&](const std::string& why) {
    return fail(ErrorKind::invalid_input,
                fmt::format("'{}' {}: only files inside the sessions folder are served", relative, why));
  };
  if (relative.find('\0') != std::string::npos) return refuse("holds a NUL");
  if (relative.find('\\') != std::string::npos) return refuse("holds a backslash");
  if (relative.find('%') != std::string::npos) return refuse("is encoded twice");
  if (!relative.empty() && relative.front() == '/') return refuse("is absolute");
  fs::path p = root;
  std::size_t start = 0;
  while (start <= relative.size()) {
    const auto end = std::min(relative.find('/', start), relative.size());
    const std::string seg = relative.substr(start, end - start);
    if (seg.empty() || seg == "." || seg == "..") return refuse("has an empty, '.' or '..' part");
    p /= seg;
    start = end + 1;
  }
  // What is there must stay inside once links are followed.
  std::error_code ec;
  const auto real_root = fs::weakly_canonical(root, ec);
  if (ec) return refuse("cannot be checked");
  const auto real = fs::weakly_canonical(p, ec);
  if (ec) return refuse("cannot be checked");
  if (std::mismatch(real_root.begin(), real_root.end(), real.begin(), real.end()).first != real_root.end())
    return refuse("leads outside (a link?)");
  return real;
}

std::string content_security_policy(const std::optional<std::string>& inline_style) {
  std::string style = "'self'";
  if (inline_style) {
    std::array<unsigned char, SHA256_DIGEST_LENGTH> digest{};
    SHA256(reinterpret_cast<const unsigned char*>(inline_style->data()), inline_style->size(), digest.data());
    std::vector<unsigned char> b64(4 * ((digest.size() + 2) / 3) + 1);
    EVP_EncodeBlock(b64.data(), digest.data(), static_cast<int>(digest.size()));
    style = fmt::format("'sha256-{}'", reinterpret_cast<const char*>(b64.data()));
  }
  return fmt::format(
      "default-src 'none'; script-src 'self'; style-src {}; img-src 'self' data:; connect-src 'self'; "
      "base-uri 'none'; form-action 'none'; frame-ancestors 'none'",
      style);
}

}  // namespace calbench::serve
