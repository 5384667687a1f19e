#include "tests/browser.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <openssl/evp.h>
#include <png.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fstream>
#include <set>
#include <stdexcept>
#include <thread>

#include "tests/support.hpp"

namespace calbench::test {
using nlohmann::json;

Pixels read_png(const std::filesystem::path& p) {
  png_image img{};
  img.version = PNG_IMAGE_VERSION;
  Pixels out;
  if (!png_image_begin_read_from_file(&img, p.c_str())) return out;
  img.format = PNG_FORMAT_RGB;
  std::vector<png_byte> buf(PNG_IMAGE_SIZE(img));
  if (!png_image_finish_read(&img, nullptr, buf.data(), 0, nullptr)) return out;
  out.width = static_cast<int>(img.width);
  out.height = static_cast<int>(img.height);
  std::set<std::uint32_t> colours;
  std::size_t dark = 0;
  for (std::size_t i = 0; i + 2 < buf.size(); i += 3) {
    colours.insert(static_cast<std::uint32_t>(buf[i] << 16 | buf[i + 1] << 8 | buf[i + 2]));
    if (buf[i] < 240 || buf[i + 1] < 240 || buf[i + 2] < 240) ++dark;
  }
  out.distinct = colours.size();
  out.not_white = static_cast<double>(dark) / static_cast<double>(buf.size() / 3);
  return out;
}

std::string chromium() {
  for (const char* c : {"chromium", "chromium-browser", "google-chrome"})
    if (shell(fmt::format("command -v {} 2>/dev/null", c)).size()) return c;
  return {};
}

Browser::Browser(const std::filesystem::path& profile, const std::filesystem::path& downloads) {
  const auto exe = chromium();
  if (exe.empty()) throw std::runtime_error("chromium is not installed: `./scripts/quickstart test` installs it");
  int in[2], out[2];  // in: we write, the browser reads on fd 3; out: it writes on fd 4
  if (pipe(in) != 0 || pipe(out) != 0) throw std::runtime_error("pipe failed");
  const std::string user_dir = "--user-data-dir=" + profile.string();
  pid_ = fork();
  if (pid_ == 0) {
    dup2(in[0], 3);
    dup2(out[1], 4);
    for (int fd : {in[0], in[1], out[0], out[1]})
      if (fd > 4) close(fd);
    const int devnull = open("/dev/null", O_WRONLY);
    dup2(devnull, 1);
    dup2(devnull, 2);
    execlp(exe.c_str(), exe.c_str(), "--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
           "--disable-background-networking", "--disable-extensions", "--no-first-run", "--hide-scrollbars",
           "--remote-debugging-pipe", "--window-size=1280,1000", user_dir.c_str(), "about:blank",
           static_cast<char*>(nullptr));
    _exit(127);
  }
  close(in[0]);
  close(out[1]);
  to_browser_ = in[1];
  from_browser_ = out[0];
  call("Browser.setDownloadBehavior", {{"behavior", "allow"}, {"downloadPath", downloads.string()}});
}

Browser::~Browser() {
  if (pid_ > 0) {
    try {
      call("Browser.close", json::object());
    } catch (const std::exception&) {
    }
    for (int i = 0; i < 50 && waitpid(pid_, nullptr, WNOHANG) == 0; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    kill(pid_, SIGKILL);
    waitpid(pid_, nullptr, 0);
  }
  if (to_browser_ >= 0) close(to_browser_);
  if (from_browser_ >= 0) close(from_browser_);
}

void Browser::pump(const json& m) {
  const auto method = m.value("method", "");
  if (method == "Runtime.exceptionThrown")
    errors_.push_back("exception: " + m["params"]["exceptionDetails"].dump());
  else if (method == "Runtime.consoleAPICalled" && m["params"].value("type", "") == "error")
    errors_.push_back("console.error: " + m["params"]["args"].dump());
  else if (method == "Log.entryAdded" && m["params"]["entry"].value("level", "") == "error")
    errors_.push_back("log: " + m["params"]["entry"].value("text", ""));
  events_.push_back(m);
  if (events_.size() > 1000) events_.pop_front();
}

json Browser::call(const std::string& method, const json& params, const std::string& session) {
  const int id = next_id_++;
  json msg = {{"id", id}, {"method", method}, {"params", params}};
  if (!session.empty()) msg["sessionId"] = session;
  const std::string text = msg.dump() + '\0';
  for (std::size_t at = 0; at < text.size();) {
    const auto n = write(to_browser_, text.data() + at, text.size() - at);
    if (n <= 0) throw std::runtime_error("the browser closed its pipe");
    at += static_cast<std::size_t>(n);
  }
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (true) {
    for (auto nul = buffer_.find('\0'); nul != std::string::npos; nul = buffer_.find('\0')) {
      const auto m = json::parse(buffer_.substr(0, nul));
      buffer_.erase(0, nul + 1);
      if (m.contains("id") && m["id"] == id) {
        if (m.contains("error")) throw std::runtime_error(method + ": " + m["error"].dump());
        return m.value("result", json::object());
      }
      pump(m);
    }
    if (std::chrono::steady_clock::now() > deadline) throw std::runtime_error(method + ": no answer in 60 s");
    pollfd p{from_browser_, POLLIN, 0};
    if (poll(&p, 1, 1000) <= 0) continue;
    char chunk[65536];
    const auto n = read(from_browser_, chunk, sizeof chunk);
    if (n <= 0) throw std::runtime_error("the browser closed its pipe");
    buffer_.append(chunk, static_cast<std::size_t>(n));
  }
}

std::string Browser::open_tab(const std::string& url) {
  const auto target = call("Target.createTarget", {{"url", "about:blank"}})["targetId"].get<std::string>();
  const auto session =
      call("Target.attachToTarget", {{"targetId", target}, {"flatten", true}})["sessionId"].get<std::string>();
  for (const char* domain : {"Page.enable", "Runtime.enable", "Log.enable"}) call(domain, json::object(), session);
  navigate(session, url);
  return session;
}

void Browser::navigate(const std::string& tab, const std::string& url) {
  call("Page.navigate", {{"url", url}}, tab);
  wait_for(tab, "document.readyState === 'complete'");
}

void Browser::reload(const std::string& tab) {
  call("Page.reload", json::object(), tab);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  wait_for(tab, "document.readyState === 'complete'");
}

json Browser::eval(const std::string& tab, const std::string& expression) {
  const auto r =
      call("Runtime.evaluate", {{"expression", expression}, {"returnByValue", true}, {"awaitPromise", true}}, tab);
  if (r.contains("exceptionDetails")) throw std::runtime_error(expression + ": " + r["exceptionDetails"].dump());
  return r["result"].value("value", json());
}

bool Browser::wait_for(const std::string& tab, const std::string& expression, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    try {
      if (eval(tab, "!!(" + expression + ")") == true) return true;
    } catch (const std::runtime_error&) {  // the page is between documents
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  return false;
}

void Browser::click(const std::string& tab, const std::string& selector) {
  // The point is taken with the tab in front, and the element must be what a
  // mouse there would hit: a page still laying out (a line of text filled in
  // above the button) moves it, and a click at its old place would land on
  // something else. So the point is looked for again until it holds.
  call("Page.bringToFront", json::object(), tab);
  const auto where_js = fmt::format(
      "(() => {{ const e = document.querySelector({}); if (!e) return 'none';"
      " e.scrollIntoView({{block: 'center'}}); const r = e.getBoundingClientRect();"
      " const x = r.left + r.width / 2, y = r.top + r.height / 2;"
      " const hit = document.elementFromPoint(x, y);"
      " return hit && (hit === e || e.contains(hit)) ? [x, y] : 'covered'; }})()",
      json(selector).dump());
  json where;
  for (int attempt = 0; attempt < 100; ++attempt) {
    where = eval(tab, where_js);
    if (where.is_array()) {
      // Still there a moment later: the layout has settled.
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
      if (eval(tab, where_js) == where) break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  if (where == "none") throw std::runtime_error("nothing to click at " + selector);
  if (!where.is_array()) throw std::runtime_error(selector + " is covered by another element, or still moving");
  for (const char* type : {"mousePressed", "mouseReleased"})
    call("Input.dispatchMouseEvent",
         {{"type", type}, {"x", where[0]}, {"y", where[1]}, {"button", "left"}, {"clickCount", 1}}, tab);
}

void Browser::screenshot(const std::string& tab, const std::filesystem::path& png) {
  call("Page.bringToFront", json::object(), tab);  // a tab behind another draws no frames to capture
  const auto data = call("Page.captureScreenshot", {{"format", "png"}}, tab)["data"].get<std::string>();
  std::vector<unsigned char> bytes(data.size());
  const int n =
      EVP_DecodeBlock(bytes.data(), reinterpret_cast<const unsigned char*>(data.data()), static_cast<int>(data.size()));
  if (n < 0) throw std::runtime_error("the screenshot is not base64");
  std::size_t size = static_cast<std::size_t>(n);
  for (std::size_t k = data.size(); k > 0 && data[k - 1] == '='; --k) --size;  // DecodeBlock counts the padding
  std::ofstream(png, std::ios::binary)
      .write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(size));
}

}  // namespace calbench::test
