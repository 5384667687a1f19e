#pragma once
// Debian's Chromium for the tests: found on PATH, its screenshots read back
// (libpng), and driven over the DevTools Protocol through a pipe
// (--remote-debugging-pipe: JSON messages ended by NUL on fds 3 and 4), so a
// test clicks and reads a page as a person would, with nothing downloaded.
#include <sys/types.h>

#include <chrono>
#include <cstddef>
#include <deque>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace calbench::test {

struct Pixels {
  int width = 0, height = 0;
  std::size_t distinct = 0;
  double not_white = 0;  // fraction of pixels that are not (nearly) white
};
Pixels read_png(const std::filesystem::path& p);

// "chromium" (or chromium-browser, google-chrome) when one is installed, else empty.
std::string chromium();

class Browser {
 public:
  // Starts headless Chromium with a fresh profile in `profile`; downloads go to `downloads`.
  Browser(const std::filesystem::path& profile, const std::filesystem::path& downloads);
  ~Browser();
  Browser(const Browser&) = delete;
  Browser& operator=(const Browser&) = delete;

  // A tab: its DevTools session.
  std::string open_tab(const std::string& url);
  void navigate(const std::string& tab, const std::string& url);
  void reload(const std::string& tab);
  // The value of a JavaScript expression (awaited when it is a promise).
  nlohmann::json eval(const std::string& tab, const std::string& expression);
  // Until the expression is true, or `timeout`: whether it became true.
  bool wait_for(const std::string& tab, const std::string& expression,
                std::chrono::milliseconds timeout = std::chrono::seconds(30));
  // A mouse click at the middle of the element `selector` names (scrolled into view first).
  void click(const std::string& tab, const std::string& selector);
  void screenshot(const std::string& tab, const std::filesystem::path& png);
  // Console errors and exceptions every tab reported so far.
  std::vector<std::string> console_errors() const { return errors_; }
  bool alive() const { return pid_ > 0; }

 private:
  nlohmann::json call(const std::string& method, const nlohmann::json& params, const std::string& session = "");
  void pump(const nlohmann::json& message);
  pid_t pid_ = -1;
  int to_browser_ = -1, from_browser_ = -1;
  int next_id_ = 1;
  std::string buffer_;
  std::vector<std::string> errors_;
  std::deque<nlohmann::json> events_;
};

}  // namespace calbench::test
