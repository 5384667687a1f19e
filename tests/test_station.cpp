// calbench serve without a browser: the security rules (security.hpp) on
// hand-made cases, and the station's HTTP API against a real `calbench serve`
// process — refused binds, tokens, origins, hosts, path traversal, one run at
// a time, a run driven through the API giving `calbench run`'s files, and
// Ctrl-C on the server ending a run so that it resumes.
#include <arpa/inet.h>
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <nlohmann/json.hpp>
#include <thread>

#include "bench/session/session.hpp"
#include "serve/security.hpp"
#include "tests/station_server.hpp"
#include "tests/support.hpp"

using namespace calbench;
using nlohmann::json;
namespace fs = std::filesystem;

namespace {

// The status line's code of a request sent byte for byte as written (no client normalises the path).
int raw_status(int port, const std::string& path, std::string* body = nullptr) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    close(fd);
    return -1;
  }
  const auto req = fmt::format("GET {} HTTP/1.1\r\nHost: 127.0.0.1:{}\r\nConnection: close\r\n\r\n", path, port);
  if (write(fd, req.data(), req.size()) < 0) return -1;
  std::string reply;
  char buf[4096];
  for (ssize_t n; (n = read(fd, buf, sizeof buf)) > 0;) reply.append(buf, static_cast<std::size_t>(n));
  close(fd);
  if (body) *body = reply;
  return reply.size() > 12 ? std::stoi(reply.substr(9, 3)) : -1;
}

// Strips what says when and where a file was written, not what it calibrates.
json without_provenance(const fs::path& p) {
  auto j = json::parse(test::read_file(p));
  std::function<void(json&)> strip = [&](json& v) {
    if (v.is_object()) {
      for (const char* k : {"created", "checksum", "session"}) v.erase(k);
      for (auto& [k, x] : v.items()) strip(x);
    } else if (v.is_array()) {
      for (auto& x : v) strip(x);
    }
  };
  strip(j);
  return j;
}

// Answers every question with Done until the run ends; how many it answered.
int answer_all(const test::StationServer& s, int limit = 400) {
  int answered = 0;
  for (int i = 0; i < limit; ++i) {
    const auto st = s.get_json("/api/state");
    if (!st.value("running", false)) return answered;
    if (st.contains("asking")) {
      auto r = s.post("/api/answer", {{"step", st["asking"]}, {"answer", "done"}});
      if (r && r->status == 200) ++answered;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return answered;
}

}  // namespace

TEST(StationSecurity, BindAddressesAreReadAndBadOnesNamed) {
  auto b = serve::parse_bind("127.0.0.1:8470");
  ASSERT_TRUE(b);
  EXPECT_TRUE(b->loopback());
  EXPECT_EQ(b->port, 8470);
  EXPECT_FALSE(serve::parse_bind("0.0.0.0:9000")->loopback());
  EXPECT_TRUE(serve::parse_bind("[::1]:0")->loopback());
  EXPECT_EQ(serve::parse_bind("[::1]:80")->to_string(), "[::1]:80");
  EXPECT_EQ(serve::parse_bind("localhost").error().message,
            "--bind 'localhost': no port; write HOST:PORT, e.g. 127.0.0.1:8470");
  EXPECT_EQ(serve::parse_bind("127.0.0.1:99999").error().message,
            "--bind '127.0.0.1:99999': port '99999' is not 0-65535; write HOST:PORT, e.g. 127.0.0.1:8470");
  EXPECT_EQ(serve::parse_bind("::1:80").error().message,
            "--bind '::1:80': an IPv6 address goes in brackets; write HOST:PORT, e.g. 127.0.0.1:8470");
}

TEST(StationSecurity, OnlyFilesInsideTheSessionsFolderResolve) {
  test::TempDir tmp;
  const auto root = tmp.path() / "sessions";
  fs::create_directories(root / "s1");
  test::write_file(root / "s1/SIM0001.calib.json", "{}");
  test::write_file(tmp.path() / "secret.txt", "secret");
  fs::create_symlink(tmp.path() / "secret.txt", root / "s1/link.txt");
  auto ok = serve::resolve_inside(root, "s1/SIM0001.calib.json");
  ASSERT_TRUE(ok) << ok.error().message;
  EXPECT_EQ(*ok, fs::weakly_canonical(root / "s1/SIM0001.calib.json"));
  const std::string tail = ": only files inside the sessions folder are served";
  EXPECT_EQ(serve::resolve_inside(root, "s1/../../secret.txt").error().message,
            "'s1/../../secret.txt' has an empty, '.' or '..' part" + tail);
  EXPECT_EQ(serve::resolve_inside(root, "s1/%2e%2e/x").error().message, "'s1/%2e%2e/x' is encoded twice" + tail);
  EXPECT_EQ(serve::resolve_inside(root, "/etc/passwd").error().message, "'/etc/passwd' is absolute" + tail);
  EXPECT_EQ(serve::resolve_inside(root, "s1\\..\\x").error().message, "'s1\\..\\x' holds a backslash" + tail);
  EXPECT_EQ(serve::resolve_inside(root, "s1/link.txt").error().message, "'s1/link.txt' leads outside (a link?)" + tail);
  EXPECT_FALSE(serve::resolve_inside(root, "s1//x"));
  EXPECT_FALSE(serve::resolve_inside(root, std::string("s1/a\0b", 6)));
  EXPECT_TRUE(serve::is_session_name("quick-20261221-151126"));
  EXPECT_FALSE(serve::is_session_name(".."));
  EXPECT_FALSE(serve::is_session_name("a/b"));
}

TEST(StationSecurity, HostsOriginsTokensAndThePolicy) {
  const auto loop = *serve::parse_bind("127.0.0.1:0");
  EXPECT_TRUE(serve::host_is_ours("127.0.0.1:8000", loop, 8000));
  EXPECT_TRUE(serve::host_is_ours("localhost:8000", loop, 8000));
  EXPECT_FALSE(serve::host_is_ours("evil.example:8000", loop, 8000));  // a rebound DNS name
  EXPECT_FALSE(serve::host_is_ours("127.0.0.1:8001", loop, 8000));
  EXPECT_TRUE(serve::origin_is_ours("http://127.0.0.1:8000", "127.0.0.1:8000"));
  EXPECT_FALSE(serve::origin_is_ours("", "127.0.0.1:8000"));
  EXPECT_FALSE(serve::origin_is_ours("http://evil.example", "127.0.0.1:8000"));
  EXPECT_TRUE(serve::same_secret("abc", "abc"));
  EXPECT_FALSE(serve::same_secret("abc", "abd"));
  EXPECT_FALSE(serve::same_secret("abc", "abcd"));
  const auto t1 = serve::random_token(), t2 = serve::random_token();
  EXPECT_EQ(t1.size(), 64u);
  EXPECT_NE(t1, t2);
  // SHA-256("a") in base64, by hand: ypeBEsobvcr6wjGzmiPcTaeG7/gUfE5yuYB3ha/uSLs=
  EXPECT_NE(serve::content_security_policy("a").find("style-src 'sha256-ypeBEsobvcr6wjGzmiPcTaeG7/gUfE5yuYB3ha/uSLs='"),
            std::string::npos);
  EXPECT_NE(serve::content_security_policy().find("default-src 'none'; script-src 'self'; style-src 'self'"),
            std::string::npos);
}

TEST(Station, ANonLoopbackBindWithoutATokenIsRefusedAtStartUp) {
  auto r = test::run_calbench("serve --bind 0.0.0.0:0 --store none");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("error: --bind 0.0.0.0:0: not a loopback address, so anyone who can reach it could drive "
                       "the bench; give --token TOKEN (or --token auto) to require it on every request"),
            std::string::npos)
      << r.err;
  r = test::run_calbench("serve --bind 127.0.0.1:0 --token short --store none");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--token: at least 16 characters (or --token auto)"), std::string::npos) << r.err;
  r = test::run_calbench("serve --bind nonsense --store none");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--bind 'nonsense': no port"), std::string::npos) << r.err;
}

TEST(Station, WithATokenEveryRequestWithoutItIsRefused) {
  test::TempDir tmp;
  test::StationServer s(tmp.path(), "--token 0123456789abcdef0123");
  ASSERT_GT(s.port(), 0) << s.log();
  EXPECT_EQ(s.url(), fmt::format("http://127.0.0.1:{}/?token=0123456789abcdef0123", s.port()));
  auto c = s.client();
  auto r = c.Get("/api/state");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 401);
  EXPECT_NE(r->body.find("this station needs its token"), std::string::npos) << r->body;
  EXPECT_EQ(c.Get("/")->status, 401);
  EXPECT_EQ(c.Get("/?token=wrong-token-wrong-token")->status, 401);
  r = c.Get("/?token=0123456789abcdef0123");
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(r->get_header_value("Set-Cookie"),
            "calbench_token=0123456789abcdef0123; HttpOnly; SameSite=Strict; Path=/");
  EXPECT_EQ(c.Get("/api/state", {{"Cookie", "calbench_token=0123456789abcdef0123"}})->status, 200);
  EXPECT_EQ(c.Get("/api/state", {{"Authorization", "Bearer 0123456789abcdef0123"}})->status, 200);
  EXPECT_EQ(c.Get("/api/events", {{"Cookie", "x=1"}})->status, 401);
  EXPECT_EQ(s.stop(), 0);
}

TEST(Station, ChangesComeOnlyFromTheStationsOwnPageAndHost) {
  test::TempDir tmp;
  test::StationServer s(tmp.path());
  ASSERT_GT(s.port(), 0) << s.log();
  auto c = s.client();
  const std::string body = R"({"procedure": "quick", "nodes": 1})";
  auto r = c.Post("/api/start", body, "application/json");  // no Origin: a script elsewhere, curl
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 403);
  EXPECT_EQ(json::parse(r->body)["error"], "a change must come from this station's own page (its Origin)");
  r = c.Post("/api/start", {{"Origin", "http://evil.example"}, {"X-Calbench-Token", s.page_token()}}, body,
             "application/json");
  EXPECT_EQ(r->status, 403);
  r = c.Post("/api/start", {{"Origin", s.origin()}}, body, "application/json");  // a cross-site form has no token
  EXPECT_EQ(r->status, 403);
  EXPECT_EQ(json::parse(r->body)["error"], "a change must carry the page's token");
  r = c.Get("/api/state", {{"Host", fmt::format("evil.example:{}", s.port())}});
  EXPECT_EQ(r->status, 403);
  EXPECT_EQ(c.Delete("/api/state")->status, 405);
  EXPECT_FALSE(s.get_json("/api/state")["running"]);  // nothing started
  // Bad requests are named.
  r = s.post("/api/start", {{"procedure", "no-such-procedure"}});
  EXPECT_EQ(r->status, 400);
  EXPECT_NE(json::parse(r->body)["error"].get<std::string>().find("no procedure 'no-such-procedure'"),
            std::string::npos)
      << r->body;
  r = s.post("/api/start", {{"procedure", "quick"}, {"nodes", "four"}});
  EXPECT_EQ(r->status, 400);
  EXPECT_NE(r->body.find("a field has the wrong type"), std::string::npos) << r->body;
  r = s.post("/api/answer", {{"step", "x_up"}, {"answer", "done"}});
  EXPECT_EQ(r->status, 409);
  EXPECT_EQ(json::parse(r->body)["error"], "nothing asks about step 'x_up' now");
  r = s.client().Post("/api/start", {{"Origin", s.origin()}, {"X-Calbench-Token", s.page_token()}}, "{not json",
                      "application/json");
  EXPECT_EQ(r->status, 400);
  EXPECT_EQ(s.stop(), 0);
}

TEST(Station, NoRequestReadsAFileOutsideTheSessionsFolder) {
  test::TempDir tmp;
  test::StationServer s(tmp.path());
  ASSERT_GT(s.port(), 0) << s.log();
  const auto session = tmp.path() / "sessions/s1";
  fs::create_directories(session);
  test::write_file(session / "SIM0001.calib.json", "{\"inside\": 1}");
  test::write_file(tmp.path() / "secret.json", "SECRET");
  fs::create_symlink(tmp.path() / "secret.json", session / "link.json");
  std::string body;
  EXPECT_EQ(raw_status(s.port(), "/sessions/s1/files/SIM0001.calib.json", &body), 200);
  EXPECT_NE(body.find("{\"inside\": 1}"), std::string::npos);
  for (const std::string path :
       {"/sessions/s1/files/../../secret.json", "/sessions/s1/files/..%2F..%2Fsecret.json",
        "/sessions/s1/files/%2e%2e/%2e%2e/secret.json", "/sessions/s1/files/%252e%252e/secret.json",
        "/sessions/s1/files/link.json", "/sessions/..%2F/files/secret.json", "/sessions/%2e%2e/files/secret.json",
        "/sessions/s1/files/%2Fetc%2Fpasswd", "/sessions/s1/files/..\\..\\secret.json",
        "/sessions/s1/files/.%2e/.%2e/secret.json", "/sessions/s1/files/%00/x", "/../secret.json",
        "/sessions/s1/report/../../secret.json", "/sessions/..%2F..%2F/report"}) {
    const int code = raw_status(s.port(), path, &body);
    EXPECT_TRUE(code == 403 || code == 404 || code == 400) << path << ": " << code;
    EXPECT_EQ(body.find("SECRET"), std::string::npos) << path;
    EXPECT_EQ(body.find("root:"), std::string::npos) << path;
  }
  EXPECT_EQ(s.stop(), 0);
}

TEST(Station, ARunThroughTheApiGivesTheCommandLinesFilesAndOneRunHoldsTheBench) {
  test::TempDir tmp;
  test::StationServer s(tmp.path());
  ASSERT_GT(s.port(), 0) << s.log();
  auto r = s.post("/api/start", {{"procedure", "full-short"}, {"nodes", 2}, {"seed", 3}, {"operator", "Ana"}});
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  const std::string name = json::parse(r->body)["session"];
  // A second Start, from anywhere, is refused while the run holds the bench.
  r = s.post("/api/start", {{"procedure", "quick"}, {"nodes", 1}});
  EXPECT_EQ(r->status, 409);
  EXPECT_EQ(json::parse(r->body)["error"],
            fmt::format("a run holds the bench: session {} (open it from Sessions)", name));
  EXPECT_GT(answer_all(s), 3);
  const auto sessions = s.get_json("/api/sessions")["sessions"];
  ASSERT_EQ(sessions.size(), 1u);
  EXPECT_EQ(sessions[0]["state"], "finished");
  EXPECT_EQ(sessions[0]["operator"], "Ana");
  EXPECT_EQ(sessions[0]["verdicts"], (json{{"SIM0001", "PASS"}, {"SIM0002", "PASS"}}));
  // The same procedure and seed from the command line: the same calibrations.
  const auto cli = tmp.path() / "cli";
  auto run = test::run_calbench(fmt::format("run full-short --sim 2 --seed 3 --out '{}' --store none", cli.string()));
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const auto page = tmp.path() / "sessions" / name;
  for (const auto* f :
       {"SIM0001.calib.json", "SIM0002.calib.json", "SIM0001.full.calib.json", "SIM0002.comparison.json"})
    EXPECT_EQ(without_provenance(page / f), without_provenance(cli / f)) << f;
  // Downloads carry the file byte for byte; the list says its SHA-256.
  const auto files = s.get_json(fmt::format("/api/sessions/{}/files", name))["files"];
  std::string listed;
  for (const auto& f : files)
    if (f["name"] == "SIM0001.calib.json") listed = f["sha256"];
  auto dl = s.client().Get(fmt::format("/sessions/{}/files/SIM0001.calib.json", name));
  ASSERT_EQ(dl->status, 200);
  EXPECT_EQ(dl->body, test::read_file(page / "SIM0001.calib.json"));
  EXPECT_EQ(dl->get_header_value("Content-Disposition"), "attachment; filename=\"SIM0001.calib.json\"");
  EXPECT_EQ(listed, test::shell(fmt::format("sha256sum '{}' | cut -c1-64 | tr -d '\\n'",
                                            (page / "SIM0001.calib.json").string())));
  auto header = s.client().Get(fmt::format("/sessions/{}/export/SIM0001?format=c-header", name));
  EXPECT_EQ(header->status, 200);
  EXPECT_NE(header->body.find("calbench_apply"), std::string::npos);
  // The tools' forms: what `calbench export` writes from the same session, byte for byte.
  for (const auto& [query, file] :
       std::vector<std::pair<std::string, std::string>>{{"kalibr", "SIM0001.imu.yaml"},
                                                        {"px4&imu_index=2", "SIM0001.px4.params"},
                                                        {"imu-tk&part=gyro", "SIM0001_gyro.calib"},
                                                        {"imu-tk&part=notes", "SIM0001.imu-tk.yaml"}}) {
    const std::string format = query.substr(0, query.find('&'));
    const auto dir = tmp.path() / ("export-" + format);
    auto cli_export =
        test::run_calbench(fmt::format("export '{}' --format {} --out '{}'{}", (page / "SIM0001.calib.json").string(),
                                       format, dir.string(), format == "px4" ? " --imu-index 2" : ""));
    ASSERT_EQ(cli_export.exit_code, 0) << cli_export.err;
    auto got = s.client().Get(fmt::format("/sessions/{}/export/SIM0001?format={}", name, query));
    ASSERT_EQ(got->status, 200) << query << ": " << got->body;
    EXPECT_EQ(got->body, test::read_file(dir / file)) << query;
    EXPECT_EQ(got->get_header_value("Content-Disposition"), fmt::format("attachment; filename=\"{}\"", file));
  }
  auto refused = s.client().Get(fmt::format("/sessions/{}/export/SIM0001?format=px4&imu_index=7", name));
  EXPECT_EQ(refused->status, 422);
  EXPECT_NE(refused->body.find("PX4 numbers its IMUs 0–3"), std::string::npos) << refused->body;
  auto no_part = s.client().Get(fmt::format("/sessions/{}/export/SIM0001?format=imu-tk&part=mag", name));
  EXPECT_EQ(no_part->status, 404);
  EXPECT_NE(no_part->body.find("no mag part in the imu-tk export of SIM0001 (acc, gyro, notes)"), std::string::npos)
      << no_part->body;
  // The report, with a policy that allows its own style block and nothing else.
  auto report = s.client().Get(fmt::format("/sessions/{}/report", name));
  EXPECT_EQ(report->status, 200);
  EXPECT_NE(report->body.find("SIM0002"), std::string::npos);
  EXPECT_NE(report->get_header_value("Content-Security-Policy").find("style-src 'sha256-"), std::string::npos);
  // The store has the node's history.
  const auto history = s.get_json("/api/nodes?serial=SIM0001");
  ASSERT_EQ(history["calibrations"].size(), 1u) << history.dump();
  EXPECT_EQ(history["calibrations"][0]["outcome"], "PASS");
  EXPECT_EQ(history["calibrations"][0]["operator"], "Ana");
  // ... written by the same writer as `calbench history --json`: the same object, and the store it came from.
  auto cli_history =
      test::run_calbench(fmt::format("history SIM0001 --json --store 'sqlite:{}'", (tmp.path() / "store.db").string()));
  ASSERT_EQ(cli_history.exit_code, 0) << cli_history.err;
  json page_history = history;
  EXPECT_EQ(page_history["store"], "sqlite:" + (tmp.path() / "store.db").string());
  page_history.erase("store");
  EXPECT_EQ(page_history["current"], history["calibrations"][0]["session"]);
  EXPECT_TRUE(page_history["warning"].is_null());
  page_history.erase("current");
  page_history.erase("warning");
  EXPECT_EQ(page_history, json::parse(cli_history.out));
  auto current = s.client().Get("/api/nodes/SIM0001/export?format=json");
  EXPECT_EQ(current->status, 200) << current->body;
  EXPECT_EQ(json::parse(current->body)["node"]["serial"], "SIM0001");
  EXPECT_FALSE(current->has_header("X-Calbench-Warning"));
  EXPECT_EQ(s.get_json("/api/nodes?serial=NOPE")["calibrations"].size(), 0u);
  // Issue 27 (5): a newer calibration, withdrawn: the station's export hands out the one before it and
  // says so, as `calbench calibration` does; ?strict=1 refuses it.
  const std::string store = fmt::format("--store 'sqlite:{}'", (tmp.path() / "store.db").string());
  auto newer = test::run_calbench(
      fmt::format("run full-short --sim 1 --seed 4 --out '{}' {}", (tmp.path() / "newer").string(), store));
  ASSERT_EQ(newer.exit_code, 0) << newer.err;
  const std::string newer_id = json::parse(test::read_file(tmp.path() / "newer/manifest.json"))["id"];
  auto w = test::run_calbench(
      fmt::format("calibration withdraw SIM0001 --session {} --reason 'dropped' {}", newer_id, store));
  ASSERT_EQ(w.exit_code, 0) << w.err;
  auto cli_warning = test::run_calbench(fmt::format("calibration SIM0001 {}", store));
  ASSERT_EQ(cli_warning.exit_code, 0) << cli_warning.err;
  const auto said = s.get_json("/api/nodes?serial=SIM0001");
  ASSERT_TRUE(said["warning"].is_string()) << said.dump();
  EXPECT_EQ("warning: " + said["warning"].get<std::string>() + "\n", cli_warning.err);
  EXPECT_EQ(said["current"], history["calibrations"][0]["session"]);
  auto warned = s.client().Get("/api/nodes/SIM0001/export?format=json");
  EXPECT_EQ(warned->status, 200);
  EXPECT_EQ(warned->get_header_value("X-Calbench-Warning"), said["warning"].get<std::string>());
  auto strict = s.client().Get("/api/nodes/SIM0001/export?format=json&strict=1");
  EXPECT_EQ(strict->status, 409);
  EXPECT_EQ(json::parse(strict->body)["error"], said["warning"]);
  EXPECT_EQ(s.stop(), 0);
}

// Issue 28: a Start may say what the simulated nodes are, as `run --sim-as` does.
TEST(Station, StartTakesSerialSimulatedNodesAndNamesAMixItCannotBuild) {
  test::TempDir tmp;
  test::StationServer s(tmp.path());
  ASSERT_GT(s.port(), 0) << s.log();
  auto r = s.post("/api/start", {{"procedure", "quick"}, {"nodes", 2}, {"as", "usb:3"}});
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 400);
  EXPECT_NE(json::parse(r->body)["error"].get<std::string>().find(
                "simulated nodes 'usb:3' name more nodes than the 2 asked for"),
            std::string::npos)
      << r->body;
  r = s.post("/api/start", {{"procedure", "full-short"}, {"nodes", 2}, {"as", "usb:1,mavlink2:1"}});
  ASSERT_EQ(r->status, 200) << r->body;
  const std::string name = json::parse(r->body)["session"];
  EXPECT_GT(answer_all(s), 3);
  const auto sessions = s.get_json("/api/sessions")["sessions"];
  ASSERT_EQ(sessions.size(), 1u);
  EXPECT_EQ(sessions[0]["state"], "finished");
  EXPECT_EQ(sessions[0]["verdicts"], (json{{"SIM0001", "PASS"}, {"SIM0002", "PASS"}}));
  const auto manifest = json::parse(test::read_file(tmp.path() / "sessions" / name / "manifest.json"));
  EXPECT_EQ(manifest["bench"]["mix"], "usb:1,mavlink-raw-imu:1");
  EXPECT_EQ(manifest["nodes"][1]["model"], "mavlink-raw-imu");
  EXPECT_EQ(s.stop(), 0);
}

TEST(Station, CtrlCOnTheServerEndsTheRunAndItResumes) {
  test::TempDir tmp;
  test::StationServer s(tmp.path());
  ASSERT_GT(s.port(), 0) << s.log();
  auto r = s.post("/api/start", {{"procedure", "full-short"}, {"nodes", 1}});
  ASSERT_EQ(r->status, 200) << r->body;
  const std::string name = json::parse(r->body)["session"];
  // Answer a few questions, then Ctrl-C while the next is asked.
  for (int answered = 0, i = 0; answered < 3 && i < 400; ++i) {
    const auto st = s.get_json("/api/state");
    if (st.contains("asking") && s.post("/api/answer", {{"step", st["asking"]}, {"answer", "done"}})->status == 200)
      ++answered;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_EQ(s.stop(), 0);
  EXPECT_NE(s.log().find("the run was ended with the table stopped"), std::string::npos) << s.log();
  const auto dir = tmp.path() / "sessions" / name;
  auto session = bench::Session::open(dir);
  ASSERT_TRUE(session) << session.error().message;
  EXPECT_FALSE(session->finished());
  EXPECT_GE(test::steps_done(dir), 3u);
  auto resumed = test::run_calbench(fmt::format("resume '{}' --store none", dir.string()));
  EXPECT_EQ(resumed.exit_code, 0) << resumed.err;
  EXPECT_TRUE(bench::Session::open(dir)->finished());
}

TEST(Station, TheNodesPageSaysWhenThereIsNoStoreOrNoSerial) {
  test::TempDir tmp;
  test::StationServer s(tmp.path(), "", "none");
  ASSERT_GT(s.port(), 0) << s.log();
  const char* off = "the store is off (--store none or CALBENCH_STORE=none): give --store URI";
  auto history = s.client().Get("/api/nodes?serial=SIM0001");
  ASSERT_TRUE(history);
  EXPECT_EQ(history->status, 404);
  EXPECT_EQ(json::parse(history->body)["error"], off);
  auto current = s.client().Get("/api/nodes/SIM0001/export?format=yaml");
  ASSERT_TRUE(current);
  EXPECT_EQ(current->status, 404);
  EXPECT_EQ(json::parse(current->body)["error"], off);
  auto no_serial = s.client().Get("/api/nodes?serial=");
  ASSERT_TRUE(no_serial);
  EXPECT_EQ(no_serial->status, 400);
  EXPECT_EQ(json::parse(no_serial->body)["error"], "give a serial");
  EXPECT_EQ(s.stop(), 0);
}

TEST(Station, StartTakesTheBenchThePageChoseAndNamesOneItCannotUse) {
  test::TempDir tmp;
  const auto benches = tmp.path() / "benches";
  std::filesystem::create_directories(benches);
  test::StationServer s(tmp.path(), fmt::format("--benches '{}'", benches.string()));
  ASSERT_GT(s.port(), 0) << s.log();
  const auto missing = (benches / "lab.yaml").string();
  auto refused = s.post("/api/start", {{"procedure", "quick"}, {"bench", missing}});
  ASSERT_TRUE(refused);
  EXPECT_EQ(refused->status, 400);
  EXPECT_EQ(json::parse(refused->body)["error"],
            fmt::format("no bench file '{}': cannot open {}: No such file or directory", missing, missing));
  auto plan = s.client().Get("/api/plan?procedure=quick&nodes=2&bench=" + missing);
  ASSERT_TRUE(plan);
  EXPECT_EQ(plan->status, 400);
  EXPECT_NE(plan->body.find(fmt::format("no bench file '{}'", missing)), std::string::npos) << plan->body;
  EXPECT_FALSE(s.get_json("/api/state")["running"].get<bool>());
  // An empty bench is the simulated one.
  auto started = s.post("/api/start", {{"procedure", "quick"}, {"bench", ""}, {"nodes", 1}});
  ASSERT_TRUE(started);
  EXPECT_EQ(started->status, 200) << started->body;
  EXPECT_EQ(s.stop(), 0);
}
