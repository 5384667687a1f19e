#pragma once
// `calbench serve` started by a test as its own process on 127.0.0.1 (a free
// port), stopped by SIGINT as a technician's Ctrl-C stops it; with an HTTP
// client that speaks for the station's own page (its Origin and token).
#include <fmt/format.h>
#include <httplib.h>
// httplib.h brings <resolv.h>, whose `_res` macro breaks Eigen's headers (a parameter of that name).
#undef _res
#include <signal.h>

#include <chrono>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>

#include "tests/support.hpp"

namespace calbench::test {

class StationServer {
 public:
  // `store`: the --store URI; empty for an SQLite file in `dir`.
  explicit StationServer(const std::filesystem::path& dir, const std::string& extra = "", const std::string& store = "")
      : dir_(dir) {
    std::filesystem::create_directories(dir);
    pid_ = spawn_calbench(
        fmt::format("serve --bind 127.0.0.1:0 --json --sessions '{}' --store '{}' {}", (dir / "sessions").string(),
                    store.empty() ? "sqlite:" + (dir / "store.db").string() : store, extra),
        (dir / "serve.out").string(), (dir / "serve.err").string());
    for (int i = 0; i < 200 && port_ == 0; ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
      const auto out = read_file(dir / "serve.out");
      if (out.find('\n') == std::string::npos) continue;
      const auto j = nlohmann::json::parse(out.substr(0, out.find('\n')));
      port_ = j["port"];
      url_ = j["url"];
    }
  }
  ~StationServer() { stop(); }
  // SIGINT, then its exit status.
  int stop() {
    if (pid_ <= 0) return status_;
    kill(pid_, SIGINT);
    status_ = wait_exit(pid_);
    pid_ = -1;
    return status_;
  }
  int port() const { return port_; }
  const std::string& url() const { return url_; }
  std::string origin() const { return fmt::format("http://127.0.0.1:{}", port_); }
  std::string log() const { return read_file(dir_ / "serve.err"); }
  const std::filesystem::path& sessions() const { return dir_; }

  httplib::Client client() const {
    httplib::Client c("127.0.0.1", port_);
    c.set_read_timeout(std::chrono::seconds(30));
    return c;
  }
  // The token the page's POSTs carry (read from the page, as the page does).
  std::string page_token() const {
    auto r = client().Get("/");
    if (!r) return "";
    const std::string mark = "name=\"calbench-token\" content=\"";
    const auto at = r->body.find(mark);
    return at == std::string::npos ? "" : r->body.substr(at + mark.size(), 64);
  }
  httplib::Result post(const std::string& path, const nlohmann::json& body) const {
    return client().Post(path, {{"Origin", origin()}, {"X-Calbench-Token", page_token()}}, body.dump(),
                         "application/json");
  }
  nlohmann::json get_json(const std::string& path) const {
    auto r = client().Get(path);
    return r ? nlohmann::json::parse(r->body) : nlohmann::json();
  }

 private:
  std::filesystem::path dir_;
  int pid_ = -1, port_ = 0, status_ = -1;
  std::string url_;
};

}  // namespace calbench::test
