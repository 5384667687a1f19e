// The station under load and attack: clients that hold connections open,
// send their headers slowly or open many event streams do not lock the page
// out; the limits answer 503 with a Retry-After or cut the connection; a page
// may start runs only with the files the operator allowed, and no answer
// quotes a byte of a file. (Timings are the benchmark's: bench_station_load.)
#include <arpa/inet.h>
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <thread>
#include <vector>

#include "tests/station_server.hpp"
#include "tests/support.hpp"

using namespace calbench;
using nlohmann::json;
using namespace std::chrono_literals;

namespace {

// A raw client socket: what a browser tab, an idle connection or an attacker holds.
class Socket {
 public:
  explicit Socket(int port) {
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<std::uint16_t>(port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (::connect(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
      ::close(fd_);
      fd_ = -1;
    }
  }
  ~Socket() {
    if (fd_ >= 0) ::close(fd_);
  }
  Socket(const Socket&) = delete;
  Socket& operator=(const Socket&) = delete;
  bool ok() const { return fd_ >= 0; }
  bool send(const std::string& text) {
    return ::send(fd_, text.data(), text.size(), MSG_NOSIGNAL) == ssize_t(text.size());
  }
  // What arrives within `wait`, or until `enough` has; `closed` is set when the server closed the connection.
  std::string read_for(std::chrono::milliseconds wait, bool* closed = nullptr, const std::string& enough = "") {
    std::string out;
    const auto until = std::chrono::steady_clock::now() + wait;
    while (std::chrono::steady_clock::now() < until && (enough.empty() || out.find(enough) == std::string::npos)) {
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, 20) <= 0) continue;
      char buf[4096];
      const auto n = ::recv(fd_, buf, sizeof buf, 0);
      if (n <= 0) {
        if (closed) *closed = true;
        break;
      }
      out.append(buf, static_cast<std::size_t>(n));
    }
    return out;
  }

 private:
  int fd_ = -1;
};

// A chunked body's text so far: what `raw` holds of whole chunks is moved to `text`.
void dechunk(std::string& raw, std::string& text) {
  while (true) {
    const auto eol = raw.find("\r\n");
    if (eol == std::string::npos) return;
    if (eol == 0) {  // the end of a chunk read before
      raw.erase(0, 2);
      continue;
    }
    const auto size = std::stoul(raw.substr(0, eol), nullptr, 16);
    if (raw.size() < eol + 2 + size + 2) return;
    text.append(raw, eol + 2, size);
    raw.erase(0, eol + 2 + size + 2);
  }
}

std::string get_request(const std::string& path, int port) {
  return fmt::format("GET {} HTTP/1.1\r\nHost: 127.0.0.1:{}\r\n\r\n", path, port);
}

// No run of eight bytes of `file` in `message`: it quotes nothing of it.
void quotes_nothing_of(const std::string& message, const std::string& file) {
  for (std::size_t i = 0; i + 8 <= file.size(); ++i) {
    const auto window = file.substr(i, 8);
    if (window.find('\n') != std::string::npos) continue;
    ASSERT_EQ(message.find(window), std::string::npos) << "'" << window << "' of the file is in: " << message;
  }
}

}  // namespace

TEST(StationLoad, HeldConnectionsSlowSendersAndOpenStreamsDoNotLockThePageOut) {
  // Past 1,024 open files on both sides: the bench's Modbus sockets (libmodbus waits with
  // select(), blind past FD_SETSIZE) must still work with that many clients connected.
  rlimit files{};
  ::getrlimit(RLIMIT_NOFILE, &files);
  files.rlim_cur = std::max<rlim_t>(files.rlim_cur, std::min<rlim_t>(files.rlim_max, 4096));
  ::setrlimit(RLIMIT_NOFILE, &files);
  const int idle = files.rlim_cur >= 2048 ? 1100 : 200;
  test::TempDir tmp;
  test::StationServer s(tmp.path());
  ASSERT_GT(s.port(), 0) << s.log();
  // More streams and slow senders than the old server had threads (32), and idle connections.
  std::vector<std::unique_ptr<Socket>> held;
  for (int i = 0; i < 48; ++i) {
    held.push_back(std::make_unique<Socket>(s.port()));
    ASSERT_TRUE(held.back()->send(get_request("/api/events", s.port())));
  }
  for (int i = 0; i < 48; ++i) {
    held.push_back(std::make_unique<Socket>(s.port()));
    ASSERT_TRUE(held.back()->send("GET /api/state HTTP/1.1\r\nHost: 127.0.0.1\r\n"));  // and never the rest
  }
  for (int i = 0; i < idle; ++i) held.push_back(std::make_unique<Socket>(s.port()));
  for (auto& h : held) ASSERT_TRUE(h->ok());
  // Each stream has its first bytes: none waits for a thread.
  for (int i = 0; i < 48; ++i)
    EXPECT_NE(held[i]->read_for(5000ms, nullptr, "retry: 1000").find("retry: 1000"), std::string::npos) << i;
  auto state = s.client().Get("/api/state");
  ASSERT_TRUE(state) << "the station did not answer with 48 streams, 48 slow senders and " << idle
                     << " idle connections open";
  EXPECT_EQ(state->status, 200);
  EXPECT_EQ(json::parse(state->body)["streams"]["open"], 48);
  // A run from the page goes on while they are held, and its events reach an open stream.
  auto started = s.post("/api/start", {{"procedure", "quick"}, {"nodes", 1}});
  ASSERT_TRUE(started);
  ASSERT_EQ(started->status, 200) << started->body;
  // The page's part: every question answered "done", from the events of an open stream.
  std::string seen, unread, raw;
  const auto token = s.page_token();
  for (int i = 0; i < 1200 && seen.find("\"run_ended\"") == std::string::npos; ++i) {
    raw += held[0]->read_for(100ms);
    std::string got;
    dechunk(raw, got);
    seen += got;
    unread += got;
    for (auto end = unread.find("\n\n"); end != std::string::npos; end = unread.find("\n\n")) {
      const auto record = unread.substr(0, end);
      unread.erase(0, end + 2);
      const auto data = record.find("data: ");
      if (data == std::string::npos) continue;
      const auto e = json::parse(record.substr(data + 6), nullptr, false);
      if (e.is_object() && e.value("event", "") == "operator")
        s.client().Post("/api/answer", {{"Origin", s.origin()}, {"X-Calbench-Token", token}},
                        json{{"step", e["step"]}, {"answer", "done"}}.dump(), "application/json");
    }
  }
  EXPECT_NE(seen.find("\"run_started\""), std::string::npos);
  EXPECT_NE(seen.find("\"end\":\"finished\""), std::string::npos) << seen.substr(0, 2000);
  held.clear();
  EXPECT_EQ(s.stop(), 0) << s.log();
}

TEST(StationLoad, StreamsBeyondTheLimitsAreRefusedWith503AndARetryAfter) {
  test::TempDir tmp;
  test::StationServer s(tmp.path(), "--max-streams 5 --max-streams-per-peer 3");
  ASSERT_GT(s.port(), 0) << s.log();
  std::vector<std::unique_ptr<Socket>> streams;
  for (int i = 0; i < 3; ++i) {
    streams.push_back(std::make_unique<Socket>(s.port()));
    ASSERT_TRUE(streams.back()->send(get_request("/api/events", s.port())));
    ASSERT_NE(streams.back()->read_for(5000ms, nullptr, "retry: 1000").find("200 OK"), std::string::npos);
  }
  Socket fourth(s.port());
  ASSERT_TRUE(fourth.send(get_request("/api/events", s.port())));
  const auto refused = fourth.read_for(5000ms, nullptr, "close a tab (retrying in 5 s)");
  EXPECT_NE(refused.find("HTTP/1.1 503"), std::string::npos) << refused;
  EXPECT_NE(refused.find("Retry-After: 5"), std::string::npos) << refused;
  EXPECT_NE(refused.find("this address has 3 event streams open, the most one address may; close a tab (retrying "
                         "in 5 s)"),
            std::string::npos)
      << refused;
  // The page's probe hears the same, and opens nothing; with room again it is a 204.
  auto probe = s.client().Get("/api/events?probe=1");
  ASSERT_TRUE(probe);
  EXPECT_EQ(probe->status, 503);
  EXPECT_EQ(probe->get_header_value("Retry-After"), "5");
  streams.pop_back();
  for (int i = 0; i < 50 && s.get_json("/api/state")["streams"]["open"] != 2; ++i) std::this_thread::sleep_for(20ms);
  auto room = s.client().Get("/api/events?probe=1");
  ASSERT_TRUE(room);
  EXPECT_EQ(room->status, 204);
  EXPECT_EQ(s.get_json("/api/state")["streams"]["open"], 2);
  streams.clear();
  EXPECT_EQ(s.stop(), 0) << s.log();
}

TEST(StationLoad, ASlowSenderIsCutAndTooManyConnectionsFromOneAddressAreClosed) {
  test::TempDir tmp;
  test::StationServer s(tmp.path(), "--header-timeout 1 --max-connections-per-peer 8");
  ASSERT_GT(s.port(), 0) << s.log();
  // A header line every 300 ms never finishes its request: cut after its second.
  Socket slow(s.port());
  ASSERT_TRUE(slow.send("GET /api/state HTTP/1.1\r\n"));
  bool closed = false;
  for (int i = 0; i < 40 && !closed; ++i) {
    slow.send(fmt::format("X-Slow-{}: 1\r\n", i));
    slow.read_for(300ms, &closed);
  }
  EXPECT_TRUE(closed) << "a request whose headers take 12 s was not cut at --header-timeout 1";
  // Eight held connections from 127.0.0.1: the ninth is closed at once, unanswered.
  std::vector<std::unique_ptr<Socket>> held;
  for (int i = 0; i < 8; ++i) held.push_back(std::make_unique<Socket>(s.port()));
  std::this_thread::sleep_for(200ms);
  Socket ninth(s.port());
  ninth.send(get_request("/api/state", s.port()));
  bool ninth_closed = false;
  EXPECT_EQ(ninth.read_for(2000ms, &ninth_closed), "");
  EXPECT_TRUE(ninth_closed);
  held.clear();
  std::this_thread::sleep_for(200ms);
  auto state = s.client().Get("/api/state");
  ASSERT_TRUE(state);
  EXPECT_EQ(state->status, 200);
  EXPECT_EQ(s.stop(), 0) << s.log();
}

TEST(StationFiles, APageStartsOnlyWithTheFilesTheOperatorAllowedAndNoAnswerQuotesOne) {
  test::TempDir tmp;
  const auto benches = tmp.path() / "benches", forbidden = tmp.path() / "forbidden";
  std::filesystem::create_directories(benches);
  std::filesystem::create_directories(forbidden);
  const std::string secret = "root:$6$s3cr3tSALT$QWERTYUIOPasdfghjkl:20228:0:99999:7:::\ndaemon:*:20228:0:99999:7:::\n";
  test::write_file(forbidden / "shadow.yaml", secret);
  std::filesystem::create_symlink(forbidden / "shadow.yaml", benches / "link.yaml");
  // A file the station allows, with a secret of its own in it: its errors name the line, not the text.
  test::write_file(benches / "inside.yaml", secret);
  test::StationServer s(tmp.path(), fmt::format("--benches '{}'", benches.string()));
  ASSERT_GT(s.port(), 0) << s.log();
  const auto shadow = test::read_file("/etc/shadow"), passwd = test::read_file("/etc/passwd");
  struct Case {
    std::string asked, content;
  };
  const std::vector<Case> refused = {{"/etc/shadow", shadow},
                                     {"../../etc/passwd", passwd},
                                     {"../../../../../../../etc/passwd", passwd},
                                     {(benches / "link.yaml").string(), secret},
                                     {(benches / ".." / "forbidden" / "shadow.yaml").string(), secret}};
  for (const char* field : {"bench", "procedure"})
    for (const auto& c : refused) {
      json body = {{"procedure", "quick"}, {"nodes", 1}};
      body[field] = c.asked;
      auto r = s.post("/api/start", body);
      ASSERT_TRUE(r);
      EXPECT_EQ(r->status, 400) << field << " " << c.asked;
      const auto message = json::parse(r->body)["error"].get<std::string>();
      EXPECT_NE(message.find(fmt::format("the {} '{}' is not one this station may open",
                                         field == std::string("bench") ? "bench file" : "procedure", c.asked)),
                std::string::npos)
          << message;
      quotes_nothing_of(message, c.content);
      auto plan = s.client().Get(fmt::format("/api/plan?procedure={}&bench={}",
                                             field == std::string("procedure") ? c.asked : "quick",
                                             field == std::string("bench") ? c.asked : ""));
      ASSERT_TRUE(plan);
      EXPECT_EQ(plan->status, 400);
      quotes_nothing_of(plan->body, c.content);
    }
  // Inside the allowed folder: opened, and the error names the file and the line only.
  const auto inside = (benches / "inside.yaml").string();
  for (const char* field : {"bench", "procedure"}) {
    json body = {{"procedure", "quick"}, {"nodes", 1}};
    body[field] = inside;
    auto r = s.post("/api/start", body);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 400);
    const auto message = json::parse(r->body)["error"].get<std::string>();
    EXPECT_NE(message.find(inside + ": line 1"), std::string::npos) << message;
    quotes_nothing_of(message, secret);
  }
  // The command line, for whoever may read the file, still shows what is wrong in it.
  auto check = test::run_calbench(fmt::format("check quick --bench '{}'", inside));
  EXPECT_NE((check.out + check.err).find("unknown field 'root:$6$s3cr3tSALT"), std::string::npos) << check.err;
  EXPECT_FALSE(s.get_json("/api/state")["running"].get<bool>());
  // What the page may offer.
  const auto files = s.get_json("/api/files");
  EXPECT_EQ(files["files"], json::array({inside}));  // not the link out of the folder
  // A session that is not there is named, without the server's paths or the command line's advice.
  for (const char* path : {"/sessions/nope/report", "/api/sessions/nope/files", "/sessions/nope/files/a.json"}) {
    auto r = s.client().Get(path);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 404) << path;
    EXPECT_EQ(json::parse(r->body)["error"], "no session 'nope'") << path;
  }
  EXPECT_EQ(s.stop(), 0) << s.log();
}
