// Sessions on disk: an append-only journal that survives a crash mid-write,
// atomic files, and a finished session that refuses changes.
#include <fstream>
#include <sys/stat.h>

#include <gtest/gtest.h>

#include "bench/session/session.hpp"
#include "tests/support.hpp"

using namespace calbench;
using namespace calbench::bench;

TEST(Session, CreateAppendReopen) {
  test::TempDir tmp;
  const auto dir = tmp.path() / "s1";
  auto s = Session::create(dir, {{"procedure", "paper"}, {"seed", 7}});
  ASSERT_TRUE(s) << s.error().message;
  ASSERT_TRUE(s->append({{"event", "step_done"}, {"step", "x_up"}}));
  ASSERT_TRUE(s->append({{"event", "step_done"}, {"step", "x_down"}}));
  ASSERT_TRUE(s->write_file("captures/x_up/SIM0001.csv", "segment,t,ax,ay,az\n"));
  auto again = Session::open(dir);
  ASSERT_TRUE(again) << again.error().message;
  EXPECT_EQ(again->manifest()["seed"], 7);
  EXPECT_EQ(again->journal().size(), 2u);
  EXPECT_EQ(again->completed_steps(), (std::set<std::string>{"x_up", "x_down"}));
  EXPECT_EQ(test::read_file(dir / "captures" / "x_up" / "SIM0001.csv"), "segment,t,ax,ay,az\n");
  EXPECT_TRUE(again->recovery_note().empty());
}

TEST(Session, ARecordCutShortByACrashIsDropped) {
  test::TempDir tmp;
  const auto dir = tmp.path() / "s2";
  auto s = Session::create(dir, {{"procedure", "paper"}});
  ASSERT_TRUE(s);
  ASSERT_TRUE(s->append({{"event", "step_done"}, {"step", "x_up"}}));
  {
    std::ofstream j(dir / "journal.jsonl", std::ios::app);
    j << "{\"event\":\"step_done\",\"st";  // kill -9 in the middle of a write
  }
  s = tl::unexpected(Error{});  // the process that crashed is gone: its lock with it
  auto again = Session::resume(dir);
  ASSERT_TRUE(again) << again.error().message;
  EXPECT_EQ(again->completed_steps(), (std::set<std::string>{"x_up"}));
  EXPECT_EQ(again->recovery_note(), (dir / "journal.jsonl").string() + ":2: dropped a record cut short by an interruption");
  ASSERT_TRUE(again->append({{"event", "step_done"}, {"step", "x_down"}}));
  auto third = Session::open(dir);
  ASSERT_TRUE(third) << third.error().message;
  EXPECT_EQ(third->completed_steps(), (std::set<std::string>{"x_up", "x_down"}));
}

TEST(Session, DamageBeforeTheEndIsAnIntegrityError) {
  test::TempDir tmp;
  const auto dir = tmp.path() / "s3";
  ASSERT_TRUE(Session::create(dir, {{"procedure", "paper"}}));
  test::write_file(dir / "journal.jsonl", "{\"event\":\"a\"}\nnot json\n{\"event\":\"b\"}\n");
  auto s = Session::open(dir);
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error().kind, ErrorKind::integrity);
  EXPECT_EQ(s.error().message, (dir / "journal.jsonl").string() + ":2: the journal line is not a JSON record; the session is damaged");
}

TEST(Session, FinishedIsReadOnly) {
  test::TempDir tmp;
  const auto dir = tmp.path() / "s4";
  auto s = Session::create(dir, {{"procedure", "paper"}});
  ASSERT_TRUE(s);
  ASSERT_TRUE(s->finish());
  auto again = Session::open(dir);
  ASSERT_TRUE(again);
  EXPECT_TRUE(again->finished());
  auto a = again->append({{"event", "step_done"}, {"step", "late"}});
  ASSERT_FALSE(a);
  EXPECT_EQ(a.error().message, dir.string() + " is finished and read-only");
  EXPECT_FALSE(again->write_file("x.txt", "x"));
  struct stat st {};
  ASSERT_EQ(::stat((dir / "manifest.json").c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0444u);
}

TEST(Session, CreateRefusesAnOccupiedFolderAndPathsOutside) {
  test::TempDir tmp;
  test::write_file(tmp.path() / "junk", "x");
  auto s = Session::create(tmp.path(), {{"procedure", "paper"}});
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error().message,
            tmp.path().string() + " already exists and is not an empty folder; choose a new --out, or resume it");
  auto ok = Session::create(tmp.path() / "new", {{"procedure", "paper"}});
  ASSERT_TRUE(ok);
  auto outside = ok->write_file("../escape.txt", "x");
  ASSERT_FALSE(outside);
  EXPECT_EQ(outside.error().message, "'../escape.txt' is not a path inside the session");
  auto none = Session::open(tmp.path() / "nope");
  ASSERT_FALSE(none);
  EXPECT_EQ(none.error().message.rfind((tmp.path() / "nope").string() + " is not a session: cannot open", 0), 0u)
      << none.error().message;
}
