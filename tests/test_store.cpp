// The calibration store against real servers: SQLite files, and a PostgreSQL
// cluster each test starts and stops itself (tests/pg_cluster.hpp). Runs on
// the simulated bench record into it as they finish; history, the
// calibration valid at a date, withdrawals, imports, concurrent writers, the
// outbox of an unreachable server, and what a broken store says.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cstdlib>
#include <nlohmann/json.hpp>

#include "calib/calibration_file.hpp"
#include "store/store.hpp"
#include "tests/pg_cluster.hpp"
#include "tests/support.hpp"

using namespace calbench;
using nlohmann::json;

namespace {

// The test's own outbox (XDG_DATA_HOME) and a store of the kind asked for.
class StoreTest : public ::testing::TestWithParam<std::string> {
 protected:
  void SetUp() override {
    ::setenv("XDG_DATA_HOME", (tmp_.path() / "xdg").c_str(), 1);
    ::unsetenv("CALBENCH_STORE");
    if (GetParam() == "postgresql") {
      if (auto why = test::PgCluster::unavailable()) GTEST_SKIP() << *why;
      pg_.emplace();
      uri_ = pg_->uri();
    } else {
      uri_ = "sqlite:" + (tmp_.path() / "store.db").string();
    }
  }
  void TearDown() override { ::setenv("CALBENCH_STORE", "none", 1); }
  std::string store() const { return fmt::format("--store '{}'", uri_); }

  test::TempDir tmp_;
  std::optional<test::PgCluster> pg_;
  std::string uri_;
};

std::string name_of(const ::testing::TestParamInfo<std::string>& p) {
  return p.param;
}

}  // namespace

TEST_P(StoreTest, TwoRunsAreTwoCalibrationsAndTheOneValidBetweenIsTheFirstByteForByte) {
  const auto a = tmp_.path() / "a", b = tmp_.path() / "b";
  auto r1 = test::run_calbench(fmt::format("run full-short --sim 2 --seed 1 --out '{}' {}", a.string(), store()));
  ASSERT_EQ(r1.exit_code, 0) << r1.err;
  EXPECT_NE(r1.err.find("store: " + a.string() + " recorded in "), std::string::npos) << r1.err;
  EXPECT_NE(r1.err.find("(2 new)"), std::string::npos) << r1.err;
  auto r2 = test::run_calbench(fmt::format("run full-short --sim 2 --seed 2 --out '{}' {}", b.string(), store()));
  ASSERT_EQ(r2.exit_code, 0) << r2.err;
  auto h = test::run_calbench(fmt::format("history SIM0001 --json {}", store()));
  ASSERT_EQ(h.exit_code, 0) << h.err;
  const auto j = json::parse(h.out);
  ASSERT_EQ(j["calibrations"].size(), 2u) << h.out;
  const auto& first = j["calibrations"][0];
  const auto& second = j["calibrations"][1];
  EXPECT_LT(first["finished"].get<std::string>(), second["finished"].get<std::string>());  // oldest first
  EXPECT_EQ(first["procedure"], "full-short");
  EXPECT_EQ(first["outcome"], "PASS");
  EXPECT_TRUE(first["change"].is_null());
  EXPECT_NE(first["linear"]["accel"]["sensitivity"], second["linear"]["accel"]["sensitivity"]);  // other nodes
  const double s0 = first["linear"]["accel"]["sensitivity"][0], s1 = second["linear"]["accel"]["sensitivity"][0];
  EXPECT_NEAR(second["change"]["accel"]["sensitivity"][0].get<double>(), s1 - s0, 1e-9);
  // Between the two runs: the first run's calibration, as the session wrote it.
  const auto f = tmp_.path() / "valid.json";
  auto c = test::run_calbench(
      fmt::format("calibration SIM0001 --at {} -o '{}' {}", first["finished"].get<std::string>(), f.string(), store()));
  ASSERT_EQ(c.exit_code, 0) << c.err;
  EXPECT_EQ(test::read_file(f), test::read_file(a / "SIM0001.calib.json"));
  auto now = test::run_calbench(fmt::format("calibration SIM0001 {}", store()));
  ASSERT_EQ(now.exit_code, 0) << now.err;
  EXPECT_EQ(now.out, test::read_file(b / "SIM0001.calib.json"));
  auto full = test::run_calbench(fmt::format("calibration SIM0001 --method full {}", store()));
  EXPECT_EQ(full.out, test::read_file(b / "SIM0001.full.calib.json"));
  auto p3 = test::run_calbench(fmt::format("calibration SIM0001 --method piecewise:3 {}", store()));
  EXPECT_EQ(p3.out, test::read_file(b / "SIM0001.piecewise3.calib.json"));
  auto bad = test::run_calbench(fmt::format("calibration SIM0001 --method cubic {}", store()));
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_EQ(bad.err.rfind("error: --method: ", 0), 0u) << bad.err;
  // Withdrawn: the one before is valid again; nothing is deleted.
  auto w = test::run_calbench(fmt::format("calibration withdraw SIM0001 --session {} --reason 'dropped' {}",
                                          second["session"].get<std::string>(), store()));
  ASSERT_EQ(w.exit_code, 0) << w.err;
  now = test::run_calbench(fmt::format("calibration SIM0001 {}", store()));
  EXPECT_EQ(now.out, test::read_file(a / "SIM0001.calib.json"));
  h = test::run_calbench(fmt::format("history SIM0001 --json {}", store()));
  EXPECT_EQ(json::parse(h.out)["calibrations"][1]["withdrawn"], "dropped");
  // The older one is handed out with a word (issue 27), and refused with --strict.
  const auto first_session = json::parse(h.out)["calibrations"][0]["session"].get<std::string>();
  const std::string said = fmt::format(
      "SIM0001's newer calibration (session {}, finished {}) is withdrawn (dropped): this is the one before it, "
      "from session {} (finished {}); calibrate the node again",
      second["session"].get<std::string>(), json::parse(h.out)["calibrations"][1]["finished"].get<std::string>(),
      first_session, json::parse(h.out)["calibrations"][0]["finished"].get<std::string>());
  EXPECT_EQ(now.err, "warning: " + said + "\n");
  auto strict = test::run_calbench(fmt::format("calibration SIM0001 --strict {}", store()));
  EXPECT_EQ(strict.exit_code, 1);
  EXPECT_EQ(strict.err, "error: " + said + "\n");
  // Withdrawn once: again is refused with when and why, and counted once.
  auto twice = test::run_calbench(fmt::format("calibration withdraw SIM0001 --session {} --reason 'again' {}",
                                              second["session"].get<std::string>(), store()));
  EXPECT_EQ(twice.exit_code, 1);
  EXPECT_NE(twice.err.find(fmt::format("the calibration of SIM0001 from session {} is already withdrawn: on ",
                                       second["session"].get<std::string>())),
            std::string::npos)
      << twice.err;
  EXPECT_NE(twice.err.find("(reason: dropped)"), std::string::npos) << twice.err;
  // Too old for --max-age: a warning, or with --strict an error.
  auto old = test::run_calbench(fmt::format("calibration SIM0001 --at 2099-01-01 {}", store()));
  EXPECT_EQ(old.exit_code, 0);
  EXPECT_NE(old.err.find("days old"), std::string::npos) << old.err;
  old = test::run_calbench(fmt::format("calibration SIM0001 --at 2099-01-01 --strict {}", store()));
  EXPECT_EQ(old.exit_code, 1);
  // Before any: named.
  auto none = test::run_calbench(fmt::format("calibration SIM0001 --at 2020-01-01 {}", store()));
  EXPECT_EQ(none.exit_code, 1);
  EXPECT_NE(none.err.find("has no recommended calibration of SIM0001 finished at or before 2020-01-01T23:59:59.999Z"),
            std::string::npos)
      << none.err;
  // Importing what is there already adds nothing.
  auto again = test::run_calbench(fmt::format("store import '{}' '{}' {}", a.string(), b.string(), store()));
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_EQ(again.out, fmt::format("{}: 2 nodes, 0 new\n{}: 2 nodes, 0 new\n", a.string(), b.string()));
  // The fleet: both nodes, SIM0001 due (its latest is withdrawn), parameters that moved, the page.
  const auto page = tmp_.path() / "fleet.html";
  auto fleet = test::run_calbench(fmt::format("fleet --json --html '{}' {}", page.string(), store()));
  ASSERT_EQ(fleet.exit_code, 0) << fleet.err;
  const auto fj = json::parse(fleet.out);
  ASSERT_EQ(fj["nodes"].size(), 2u);
  EXPECT_EQ(fj["nodes"][0]["serial"], "SIM0001");
  EXPECT_EQ(fj["nodes"][0]["due"], true);
  EXPECT_EQ(fj["nodes"][0]["withdrawn"], true);
  EXPECT_EQ(fj["nodes"][1]["due"], false);
  EXPECT_FALSE(fj["nodes"][1]["moved"].empty());  // other nodes, other parameters
  const std::string html = test::read_file(page);
  EXPECT_NE(html.find("<td>SIM0002</td>"), std::string::npos);
  EXPECT_NE(html.find("accel S x (eq. 6"), std::string::npos);
  EXPECT_NE(html.find("<svg"), std::string::npos);
  auto info = test::run_calbench(fmt::format("store info --json {}", store()));
  const auto i = json::parse(info.out);
  EXPECT_EQ(i["records"], 4);
  EXPECT_EQ(i["sessions"], 2);
  EXPECT_EQ(i["withdrawals"], 1);
  EXPECT_EQ(i["schema"], store::kStoreSchema);
}

TEST_P(StoreTest, ASerialThatLooksLikeSqlIsRecordedAndFoundAgain) {
  auto s = store::Store::open(uri_);
  ASSERT_TRUE(s) << s.error().message;
  store::NodeRecord r;
  r.session_id = "s1";
  r.serial = "x'); DROP TABLE calibrations; --";
  r.outcome = "PASS";
  r.finished_utc = r.started_utc = "2026-12-15T10:00:00.000Z";
  r.detail = "{}";
  r.files.push_back({"n.calib.json", "recommended", "{\"a\": \"'; DROP TABLE records; --\"}", ""});
  ASSERT_EQ(*(*s)->record({r}), 1);
  ASSERT_EQ(*(*s)->record({r}), 0);  // the same session again: one record
  auto h = (*s)->history(r.serial);
  ASSERT_TRUE(h) << h.error().message;
  ASSERT_EQ(h->size(), 1u);
  EXPECT_EQ((*h)[0].serial, r.serial);
  auto c = (*s)->calibration_at(r.serial, "2026-12-16T00:00:00.000Z", "recommended");
  ASSERT_TRUE(c && *c);
  EXPECT_EQ((**c).files[0].content, r.files[0].content);
  EXPECT_EQ((**c).files[0].sha256.size(), 64u);
  EXPECT_EQ((*s)->info()->records, 1);
}

// 4 processes × 25 sessions at once, then every session again from one: 100 records, none twice.
TEST_P(StoreTest, FourProcessesRecordingAtOnceLoseAndDuplicateNothing) {
  const auto base = tmp_.path() / "base";
  auto r = test::run_calbench(fmt::format("run full-short --sim 1 --out '{}' --store none", base.string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::vector<std::string> folders;
  for (int i = 0; i < 100; ++i) {
    const auto d = tmp_.path() / fmt::format("s{:03}", i);
    test::shell(fmt::format("cp -r '{}' '{}' && chmod -R u+w '{}'", base.string(), d.string(), d.string()));
    auto m = json::parse(test::read_file(d / "manifest.json"));
    m["id"] = fmt::format("session-{:03}", i);
    test::write_file(d / "manifest.json", m.dump());
    folders.push_back(d.string());
  }
  std::vector<int> pids;
  for (int p = 0; p < 4; ++p) {
    std::string args = "store import";
    for (int i = 0; i < 25; ++i) args += fmt::format(" '{}'", folders[static_cast<std::size_t>(p * 25 + i)]);
    pids.push_back(test::spawn_calbench(args + " " + store(), (tmp_.path() / fmt::format("out{}", p)).string(),
                                        (tmp_.path() / fmt::format("err{}", p)).string()));
  }
  for (std::size_t p = 0; p < pids.size(); ++p)
    EXPECT_EQ(test::wait_exit(pids[p]), 0) << test::read_file(tmp_.path() / fmt::format("err{}", p));
  std::string all = "store import";
  for (const auto& f : folders) all += " '" + f + "'";
  auto again = test::run_calbench(all + " " + store());
  EXPECT_EQ(again.exit_code, 0) << again.err;
  auto s = store::Store::open(uri_);
  ASSERT_TRUE(s) << s.error().message;
  const auto i = (*s)->info();
  EXPECT_EQ(i->records, 100);
  EXPECT_EQ(i->sessions, 100);
  auto h = (*s)->history("SIM0001");
  ASSERT_TRUE(h);
  EXPECT_EQ(h->size(), 100u);
}

// `calbench fit` records what it wrote; the same folder fitted again (a new file) is a new record.
TEST_P(StoreTest, AFitIsRecordedToo) {
  const auto out = tmp_.path() / "fit";
  const std::string fit = fmt::format(
      "fit fixtures/recordings/SIM0001.csv --refs fixtures/recordings/SIM0001.refs.yaml "
      "--out '{}' --operator 'A. Tech' {}",
      out.string(), store());
  auto r = test::run_calbench(fit);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("(1 new)"), std::string::npos) << r.err;
  auto h = test::run_calbench(fmt::format("history SIM0001 --json {}", store()));
  ASSERT_EQ(h.exit_code, 0) << h.err;
  auto j = json::parse(h.out);
  ASSERT_EQ(j["calibrations"].size(), 1u);
  EXPECT_EQ(j["calibrations"][0]["procedure"], "fit");
  EXPECT_EQ(j["calibrations"][0]["operator"], "A. Tech");
  auto c = test::run_calbench(fmt::format("calibration SIM0001 {}", store()));
  EXPECT_EQ(c.out, test::read_file(out / "SIM0001.calib.json"));
}

// A run that stops with an error is recorded as ERROR for each node, without a calibration.
TEST_P(StoreTest, ARunThatStopsWithAnErrorIsAnErrorRecord) {
  const auto proc = tmp_.path() / "never.yaml";
  test::write_file(
      proc,
      "procedure: never\nsteps:\n  - pose: {name: z_up, gravity: [0, 0, 1], settle: {timeout_s: 0.01, hold_s: 0.001}}\n"
      "  - capture: {seconds: 0.5}\n");
  auto r = test::run_calbench(
      fmt::format("run '{}' --sim 2 --out '{}' {}", proc.string(), (tmp_.path() / "s").string(), store()));
  ASSERT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("(2 new)"), std::string::npos) << r.err;
  auto h = test::run_calbench(fmt::format("history SIM0002 --json {}", store()));
  ASSERT_EQ(h.exit_code, 0) << h.err;
  const auto j = json::parse(h.out);
  ASSERT_EQ(j["calibrations"].size(), 1u);
  EXPECT_EQ(j["calibrations"][0]["outcome"], "ERROR");
  EXPECT_EQ(j["calibrations"][0]["procedure"], "never");
  auto c = test::run_calbench(fmt::format("calibration SIM0002 {}", store()));
  EXPECT_EQ(c.exit_code, 1);  // an ERROR has no calibration to give
  // A calibration, an ERROR, a calibration: the last one's change is from the first (issue 27: it was {}).
  const auto good = [&](const char* out, int seed) {
    return test::run_calbench(
        fmt::format("run full-short --sim 2 --seed {} --out '{}' {}", seed, (tmp_.path() / out).string(), store()));
  };
  ASSERT_EQ(good("a", 1).exit_code, 0);
  ASSERT_EQ(test::run_calbench(
                fmt::format("run '{}' --sim 2 --out '{}' {}", proc.string(), (tmp_.path() / "s2").string(), store()))
                .exit_code,
            1);
  ASSERT_EQ(good("b", 2).exit_code, 0);
  h = test::run_calbench(fmt::format("history SIM0002 --json {}", store()));
  const auto k = json::parse(h.out)["calibrations"];
  ASSERT_EQ(k.size(), 4u) << h.out;
  EXPECT_EQ(k[2]["outcome"], "ERROR");
  EXPECT_TRUE(k[1]["change"].is_null()) << "nothing before it has S and O";
  EXPECT_TRUE(k[3]["change"]["accel"]["sensitivity"].is_array()) << h.out;
}

INSTANTIATE_TEST_SUITE_P(Backends, StoreTest, ::testing::Values("sqlite", "postgresql"), name_of);

TEST(StoreOutbox, AServerThatIsDownKeepsTheRecordUntilSync) {
  if (auto why = test::PgCluster::unavailable()) GTEST_SKIP() << *why;
  test::TempDir tmp;
  ::setenv("XDG_DATA_HOME", (tmp.path() / "xdg").c_str(), 1);
  test::PgCluster pg;
  const std::string store = fmt::format("--store '{}'", pg.uri());
  ASSERT_EQ(test::run_calbench(fmt::format("store info {}", store)).exit_code, 0);
  pg.stop();
  const auto s = tmp.path() / "s";
  auto r = test::run_calbench(fmt::format("run full-short --sim 2 --out '{}' {}", s.string(), store));
  EXPECT_EQ(r.exit_code, 0) << r.err;  // the session finishes
  EXPECT_NE(r.err.find("not recorded now (cannot reach the store"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("`calbench store sync` sends it"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("password"), std::string::npos);
  auto down = test::run_calbench(fmt::format("store sync {}", store));
  EXPECT_EQ(down.exit_code, 1);
  // Another store's sync sends nothing of it, and says what waits and how it is sent (issue 27).
  auto other = test::run_calbench(fmt::format("store sync --store 'sqlite:{}'", (tmp.path() / "other.db").string()));
  ASSERT_EQ(other.exit_code, 0) << other.err;
  EXPECT_NE(other.out.find(": 0 records sent from the outbox\n1 folder in the outbox waits for another store (the "
                           "one it was recorded for; `calbench store sync --store URI` with it sends them): " +
                           std::filesystem::absolute(s).string() + "\n"),
            std::string::npos)
      << other.out;
  pg.start();
  auto sync = test::run_calbench(fmt::format("store sync {}", store));
  ASSERT_EQ(sync.exit_code, 0) << sync.err;
  EXPECT_NE(sync.out.find(": 2 records sent from the outbox"), std::string::npos) << sync.out;
  sync = test::run_calbench(fmt::format("store sync {}", store));
  EXPECT_NE(sync.out.find(": 0 records sent from the outbox"), std::string::npos) << sync.out;
  auto h = test::run_calbench(fmt::format("history SIM0001 --json {}", store));
  ASSERT_EQ(h.exit_code, 0) << h.err;
  EXPECT_EQ(json::parse(h.out)["calibrations"].size(), 1u);
  ::setenv("CALBENCH_STORE", "none", 1);
}

// Issue 27 (13): simulated nodes are SIM0001… for every seed, so a simulated run goes into a store
// only when one is named; the default store keeps the bench's real nodes apart from them.
TEST(StoreDefault, ASimulatedRunIsRecordedOnlyInANamedStore) {
  test::TempDir tmp;
  ::setenv("XDG_DATA_HOME", (tmp.path() / "xdg").c_str(), 1);
  ::unsetenv("CALBENCH_STORE");
  const auto s = tmp.path() / "s";
  auto r = test::run_calbench(fmt::format("run full-short --sim 1 --out '{}'", s.string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find(fmt::format("store: {} not recorded: its nodes are simulated, and a simulated node's serial "
                                   "(SIM0001…) is the same for every seed; name a store to record them (--store URI "
                                   "or CALBENCH_STORE)\n",
                                   s.string())),
            std::string::npos)
      << r.err;
  EXPECT_FALSE(std::filesystem::exists(tmp.path() / "xdg/calbench/calbench.db"));
  // Named, by option or by CALBENCH_STORE, it is recorded.
  const auto db = tmp.path() / "demo.db";
  auto named = test::run_calbench(
      fmt::format("run full-short --sim 1 --out '{}' --store 'sqlite:{}'", (tmp.path() / "s2").string(), db.string()));
  ASSERT_EQ(named.exit_code, 0) << named.err;
  EXPECT_NE(named.err.find("(1 new)"), std::string::npos) << named.err;
  ::setenv("CALBENCH_STORE", ("sqlite:" + db.string()).c_str(), 1);
  auto by_env =
      test::run_calbench(fmt::format("run full-short --sim 1 --seed 9 --out '{}'", (tmp.path() / "s3").string()));
  ASSERT_EQ(by_env.exit_code, 0) << by_env.err;
  EXPECT_NE(by_env.err.find("(1 new)"), std::string::npos) << by_env.err;
  ::setenv("CALBENCH_STORE", "none", 1);
}

TEST(StoreErrors, ABrokenNewerOrUnnamedStoreIsRefusedWithItsName) {
  test::TempDir tmp;
  ::setenv("XDG_DATA_HOME", (tmp.path() / "xdg").c_str(), 1);
  const auto junk = tmp.path() / "junk.db";
  test::write_file(junk, std::string(4096, 'x'));
  auto r = test::run_calbench(fmt::format("store info --store 'sqlite:{}'", junk.string()));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.err, fmt::format("error: the store sqlite:{0} cannot be read ({0}: file is not a database): is it a "
                               "calbench store?\n",
                               junk.string()));
  // Written by a newer calbench: refused, with both versions.
  const std::string db = "sqlite:" + (tmp.path() / "new.db").string();
  {
    auto s = store::Store::open(db);
    ASSERT_TRUE(s) << s.error().message;
    ASSERT_TRUE((*s)->database().query("UPDATE calbench_schema SET version = 7, software = '9.9.0'"));
  }
  auto s = store::Store::open(db);
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error().message,
            fmt::format("the store {} is at schema version 7 (written by calbench 9.9.0); this calbench reads "
                        "versions up to {}: use a newer calbench",
                        db, store::kStoreSchema));
  r = test::run_calbench("store info --store 'mysql://x'");
  EXPECT_EQ(r.err,
            "error: the store 'mysql://x' is neither sqlite:PATH, postgresql://… (or a libpq connection string such as "
            "'service=NAME'), nor none\n");
  // A mistyped URI is shown without its password.
  r = test::run_calbench("store info --store 'postgresq://bench:s3cret@db.example/calbench'");
  EXPECT_EQ(r.err,
            "error: the store 'postgresq://…@db.example/calbench' is neither sqlite:PATH, postgresql://… (or a libpq "
            "connection string such as 'service=NAME'), nor none\n");
  r = test::run_calbench("history SIM0001 --store none");
  EXPECT_EQ(r.err, "error: the store is off (--store none or CALBENCH_STORE=none): give --store URI\n");
  const std::string ok = fmt::format("--store 'sqlite:{}'", (tmp.path() / "ok.db").string());
  r = test::run_calbench("history NOSUCH " + ok);
  EXPECT_EQ(r.err,
            fmt::format("error: the store sqlite:{} has no calibration of NOSUCH\n", (tmp.path() / "ok.db").string()));
  r = test::run_calbench("calibration withdraw NOSUCH --session abc --reason x " + ok);
  EXPECT_EQ(r.err, fmt::format("error: the store sqlite:{} has no calibration of NOSUCH from session abc\n",
                               (tmp.path() / "ok.db").string()));
  r = test::run_calbench("calibration NOSUCH --at 2026-02-30 " + ok);
  EXPECT_EQ(r.err,
            "error: --at: '2026-02-30' is not a date: give ISO 8601, e.g. 2026-12-15 (the end of that day), "
            "2026-12-15T22:45:00Z or 2026-12-15T23:45:00+01:00\n");
  r = test::run_calbench(fmt::format("store import '{}' {}", tmp.path().string(), ok));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("is neither a session (manifest.json) nor a fit folder (SERIAL.comparison.json)"),
            std::string::npos)
      << r.err;
  ::setenv("CALBENCH_STORE", "none", 1);
}

TEST(StoreTimes, IsoDatesAsTheStoreWritesThem) {
  EXPECT_EQ(*store::parse_utc("2026-12-15"), "2026-12-15T23:59:59.999Z");
  EXPECT_EQ(*store::parse_utc("2026-12-15T22:45:00Z"), "2026-12-15T22:45:00.000Z");
  EXPECT_EQ(*store::parse_utc("2026-12-15T22:45"), "2026-12-15T22:45:00.000Z");
  EXPECT_EQ(*store::parse_utc("2026-12-15T23:45:00.5+01:00"), "2026-12-15T22:45:00.500Z");
  EXPECT_EQ(*store::parse_utc("2026-12-16T00:15:00-01:30"), "2026-12-16T01:45:00.000Z");
  for (const char* bad : {"2026-13-01", "2026-02-30", "yesterday", "2026-12-15T25:00", "2026-12-15T10:00Zjunk", ""})
    EXPECT_FALSE(store::parse_utc(bad)) << bad;
}

TEST(StoreFleet, ThePageShowsEachNodesTemperatureCoefficients) {
  test::TempDir tmp;
  const std::string store = fmt::format("--store 'sqlite:{}'", (tmp.path() / "s.db").string());
  const auto session = tmp.path() / "thermal";
  auto r = test::run_calbench(fmt::format("run thermal --sim 2 --out '{}' {}", session.string(), store));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto page = tmp.path() / "fleet.html";
  auto f = test::run_calbench(fmt::format("fleet --html '{}' {}", page.string(), store));
  ASSERT_EQ(f.exit_code, 0) << f.err;
  const std::string html = test::read_file(page);
  ASSERT_NE(html.find("<h2>Temperature coefficients</h2>"), std::string::npos);
  // Each node's row carries the linear bias term of its flashed file's gyroscope, as the file has it.
  for (const char* serial : {"SIM0001", "SIM0002"}) {
    const auto cal = calib::parse_calibration(test::read_file(session / (std::string(serial) + ".calib.json")), "f");
    ASSERT_TRUE(cal && cal->gyro && cal->gyro->thermal) << serial;
    const auto& x = cal->gyro->thermal->axes[0].bias;
    const std::string cell = x.order() ? fmt::format("<td>{:.4g}</td>", x.coefficients[0]) : "<td>0</td>";
    const auto row = html.find(fmt::format("<tr><td>{}</td><td>gyro</td>", serial));
    ASSERT_NE(row, std::string::npos) << serial;
    EXPECT_NE(html.substr(row, html.find("</tr>", row) - row).find(cell), std::string::npos) << serial << " " << cell;
  }
}

// Issue 27: `store import` dated a session by its file times, so a copy made days later was
// recorded as finished then; and it refused a fit folder of the last release without saying why.
TEST(StoreImport, ASessionIsDatedByItsOwnRecordsNotItsFileTimes) {
  test::TempDir tmp;
  ::setenv("XDG_DATA_HOME", (tmp.path() / "xdg").c_str(), 1);
  const std::string store = fmt::format("--store 'sqlite:{}'", (tmp.path() / "store.db").string());
  const auto made = tmp.path() / "made", copied = tmp.path() / "copied";
  ASSERT_EQ(test::run_calbench(fmt::format("run quick --sim 1 --out '{}' --store none", made.string())).exit_code, 0);
  // Copied later: every file time is another day's.
  ASSERT_EQ(test::shell(fmt::format("cp -r '{}' '{}' && find '{}' -exec touch -d 2031-01-02T03:04:05Z {{}} +",
                                    made.string(), copied.string(), copied.string())),
            "");
  auto imported = test::run_calbench(fmt::format("store import '{}' {}", copied.string(), store));
  ASSERT_EQ(imported.exit_code, 0) << imported.err;
  // The store writes times to the millisecond: 2026-12-16T10:11:12.000Z.
  const auto as_stored = [](std::string t) { return t.substr(0, t.size() - 1) + ".000Z"; };
  const auto created = json::parse(test::read_file(made / "SIM0001.calib.json"))["created"].get<std::string>();
  auto h = test::run_calbench(fmt::format("history SIM0001 --json {}", store));
  ASSERT_EQ(h.exit_code, 0) << h.err;
  const auto record = json::parse(h.out)["calibrations"][0];
  // Its end as the session recorded it (summary.json), to the millisecond.
  EXPECT_EQ(record["finished"], json::parse(test::read_file(made / "summary.json"))["finished"]) << h.out;
  EXPECT_LE(as_stored(created).substr(0, 19), record["finished"].get<std::string>().substr(0, 19));
  EXPECT_EQ(record["started"], as_stored(json::parse(test::read_file(made / "manifest.json"))["created"])) << h.out;
  // So the calibration valid on the day it was made is found.
  auto at = test::run_calbench(fmt::format("calibration SIM0001 --at {} {}", created.substr(0, 10), store));
  EXPECT_EQ(at.exit_code, 0) << at.err;
  // A fit folder without the node's calibration (as the last release wrote them) is refused, saying why.
  const auto fitted = tmp.path() / "fitted";
  const auto rec = test::source_dir() / "fixtures/recordings";
  ASSERT_EQ(test::run_calbench(fmt::format("fit '{}' --refs '{}' --method linear --out '{}' --store none",
                                           (rec / "SIM0001.csv").string(), (rec / "SIM0001.refs.yaml").string(),
                                           fitted.string()))
                .exit_code,
            0);
  std::filesystem::remove(fitted / "SIM0001.calib.json");
  auto old = test::run_calbench(fmt::format("store import '{}' {}", fitted.string(), store));
  EXPECT_EQ(old.exit_code, 1);
  EXPECT_NE(old.err.find(fmt::format("{}: no SIM0001.calib.json, the node's calibration, which the store hands out: "
                                     "the folder is from a calbench that did not write it; `calbench fit` its "
                                     "recording again into a new --out, and import that",
                                     fitted.string())),
            std::string::npos)
      << old.err;
  ::setenv("CALBENCH_STORE", "none", 1);
}
