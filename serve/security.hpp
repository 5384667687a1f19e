#pragma once
// What keeps the station page to the people at the bench:
//
// - it listens on a loopback address unless a token is given (`--token`);
// - with a token every request carries it (the `?token=` of the printed
//   address once, then its cookie; or `Authorization: Bearer`);
// - state-changing requests are POSTs that carry the page's token in a header
//   a cross-site form cannot set, and whose Origin is this server;
// - the Host header names this server (a page elsewhere that rebinds its DNS
//   name to 127.0.0.1 reaches the socket but not the station);
// - a file is served only from inside the sessions folder: a request path is
//   taken apart segment by segment after decoding, `..`, `.` and empty
//   segments are refused, and what is left must resolve inside the folder.
#include <filesystem>
#include <optional>
#include <string>

#include "core/error.hpp"

namespace calbench::serve {

struct BindAddress {
  std::string host = "127.0.0.1";
  int port = 8470;
  bool loopback() const;
  std::string to_string() const;  // host:port ([::1]:port for IPv6)
};

// "127.0.0.1:8470", "0.0.0.0:9000", "[::1]:8470", "localhost:8470"; port 0: any free one.
Expected<BindAddress> parse_bind(const std::string& text);

// 32 random bytes as 64 hex digits (OpenSSL's RAND_bytes).
std::string random_token();

// Compares in time that does not depend on where they differ.
bool same_secret(const std::string& a, const std::string& b);

// The Host header names this server: the bound address, or for a loopback
// bind localhost / 127.0.0.1 / [::1] at the bound port.
bool host_is_ours(const std::string& host_header, const BindAddress& bind, int port);

// A POST's Origin is this server: "http://" + the Host header. A request
// without an Origin is refused (every browser sends one on POST).
bool origin_is_ours(const std::string& origin_header, const std::string& host_header);

// The file a request path names inside `root` (the sessions folder), or why
// not: `relative` is the decoded path under the route's prefix, "s1/report".
Expected<std::filesystem::path> resolve_inside(const std::filesystem::path& root, const std::string& relative);

// A session folder's name as the page uses it: one segment, no dots first.
bool is_session_name(const std::string& name);

// The Content-Security-Policy of every page: nothing from outside; scripts
// and styles only from this server, or an inline style block by its hash.
std::string content_security_policy(const std::optional<std::string>& inline_style = std::nullopt);

}  // namespace calbench::serve
