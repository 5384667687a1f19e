// Sessions on disk: an append-only journal that survives a crash mid-write,
// atomic files, and a finished session that refuses changes.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <fstream>

#include "bench/engine/run_events.hpp"
#include "bench/engine/run_records.hpp"
#include "bench/session/session.hpp"
#include "calib/calibration_file.hpp"
#include "calib/comparison.hpp"
#include "core/file_name.hpp"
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
  EXPECT_EQ(again->recovery_note(),
            (dir / "journal.jsonl").string() + ":2: dropped a record cut short by an interruption");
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
  EXPECT_EQ(s.error().message,
            (dir / "journal.jsonl").string() + ":2: the journal line is not a JSON record; the session is damaged");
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
  EXPECT_EQ(s.error().message, tmp.path().string() + " already exists and is not an empty folder; choose a new --out");
  auto ok = Session::create(tmp.path() / "new", {{"procedure", "paper"}});
  ASSERT_TRUE(ok);
  const auto dir = (tmp.path() / "new").string();
  auto again = Session::create(tmp.path() / "new", {{"procedure", "paper"}});
  ASSERT_FALSE(again);
  EXPECT_EQ(again.error().message,
            dir + " is an interrupted session; continue it with `calbench resume " + dir + "`, or choose a new --out");
  auto outside = ok->write_file("../escape.txt", "x");
  ASSERT_FALSE(outside);
  EXPECT_EQ(outside.error().message, "'../escape.txt' is not a path inside the session");
  auto none = Session::open(tmp.path() / "nope");
  ASSERT_FALSE(none);
  EXPECT_EQ(none.error().message.rfind((tmp.path() / "nope").string() + " is not a session: cannot open", 0), 0u)
      << none.error().message;
}

TEST(JournalRecords, AStepRecordReadsBackToWhatWasWritten) {
  StepDone r;
  r.step = "spin_z";
  r.kind = "spin";
  r.use = calib::SegmentUse::verify;
  r.samples = {400, 399};
  r.stats["SIM0001"] = {2.5, 24.5};
  r.stats["SIM0002"] = {};  // fewer than two samples: no statistics
  r.reference = StepReference{calib::ReferenceKind::rate, Eigen::Vector3d(0, 0, 200)};
  r.recaptures = 2;
  r.truth = StepTruth{Eigen::Vector3d::UnitZ(), Eigen::Vector3d(0, 0, 199.5), std::nullopt};
  r.checks = std::map<std::string, std::vector<calib::Verdict>>{
      {"SIM0001", {calib::Verdict{"spin_z", "noise_counts", 2.5, std::nullopt, 5.0, "PASS"}}}};
  r.clock_s = 12.25;
  const auto j = to_json(r);
  EXPECT_EQ(j["reference"], nlohmann::json::parse(R"({"rate_dps": [0.0, 0.0, 200.0]})"));
  EXPECT_EQ(j["stats"]["SIM0002"], nlohmann::json::object());
  auto back = step_done_from_json(j, "j");
  ASSERT_TRUE(back) << back.error().message;
  EXPECT_EQ(to_json(*back), j);
  EXPECT_EQ(back->samples, r.samples);
  EXPECT_EQ(back->use, calib::SegmentUse::verify);
  EXPECT_EQ(back->reference->kind, calib::ReferenceKind::rate);
  EXPECT_EQ(back->checks->at("SIM0001")[0].verdict, "PASS");
  // A static reference that is unknown has no value; a prompt record has nothing but its name.
  auto unknown = step_done_from_json(
      nlohmann::json::parse(R"({"event":"step_done","step":"free","reference":{"static":"unknown"}})"), "j");
  ASSERT_TRUE(unknown);
  EXPECT_EQ(unknown->reference->kind, calib::ReferenceKind::static_unknown);
  EXPECT_FALSE(unknown->has_capture());
}

TEST(JournalRecords, ARecordCalbenchCouldNotHaveWrittenIsNamedWithItsField) {
  test::TempDir tmp;
  const auto dir = tmp.path() / "s9";
  ASSERT_TRUE(Session::create(dir, {{"procedure", "paper"}}));
  const auto journal = dir / "journal.jsonl";
  const auto damaged = [&](const std::string& record) {
    test::write_file(journal, record + "\n");
    auto s = Session::open(dir);
    return s ? std::string("opened") : s.error().message;
  };
  const std::string head =
      journal.string() + ":1: the journal record is not one calbench wrote: the step_done record: ";
  EXPECT_EQ(damaged(R"({"event":"step_done","step":"a","samples":[-1]})"),
            head + "field 'samples[0]' must be a whole number from 0 to 18446744073709551615; the session is damaged");
  EXPECT_EQ(damaged(R"({"event":"step_done","step":"a","reference":{"static":[1,0]}})"),
            head + "field 'reference.static' must be [x, y, z]; the session is damaged");
  EXPECT_EQ(damaged(R"({"event":"step_done","step":"a","reference":{"spin":[1,0,0]}})"),
            head + "field 'reference' is none of static, rate_dps, rotation_deg; the session is damaged");
  EXPECT_EQ(damaged(R"({"event":"step_done","step":"../x"})"),
            head + "field 'step' cannot be a capture folder: " + core::file_name_problem("../x") +
                "; the session is damaged");
}

TEST(RunRecords, SummaryAndTruthCarryASchemaAndReadBack) {
  RunSummary summary;
  summary.nodes = {{"SIM0001", "full", "newton", "PASS", "SIM0001.calib.json", calib::NodeAction::flash,
                    "every limit passed", 0.0123, 0.045},
                   {"SIM0002", "full", "full", "FAIL", "SIM0002.calib.json", calib::NodeAction::reject,
                    "out of limits: check_30 …", std::nullopt, std::nullopt}};
  summary.bench_s = 58.5;
  const auto sj = to_json(summary);
  EXPECT_EQ(sj, nlohmann::json::parse(R"({"schema": 2, "bench_s": 58.5, "nodes": [
      {"serial": "SIM0001", "accel": "full", "gyro": "newton", "verdict": "PASS", "calibration": "SIM0001.calib.json",
       "action": "flash", "why": "every limit passed", "held_out": {"tilt_rmse_deg": 0.0123, "worst_rate_pct": 0.045}},
      {"serial": "SIM0002", "accel": "full", "gyro": "full", "verdict": "FAIL", "calibration": "SIM0002.calib.json",
       "action": "reject", "why": "out of limits: check_30 …"}]})"));
  auto back = run_summary_from_json(sj, "summary.json");
  ASSERT_TRUE(back) << back.error().message;
  EXPECT_EQ(to_json(*back), sj);
  EXPECT_EQ(closing_line(back->nodes[0]),
            "flash SIM0001.calib.json (accel full, gyro newton); held out: tilt 0.0123° RMS, rate 0.045 % at worst");
  EXPECT_EQ(closing_line(back->nodes[1]), "reject: out of limits: check_30 …");
  // The run as a whole: bench time per node for 1, 2 (this run) and 8 nodes, and the quality.
  EXPECT_EQ(run_totals_lines(*back, true),
            (std::vector<std::string>{
                "bench time 58.5 s (simulated): 58.5 s per node alone, 29.2 s each for the 2 here, 7.3 s each for 8 "
                "(every node is captured at once)",
                "calibration quality on the held-out steps (the recommended methods): tilt RMSE 0.0123°, worst rate "
                "error 0.045 % over 2 nodes"}));
  back->nodes[1].held_out_tilt_rmse_deg = 0.02;
  back->bench_s.reset();  // a journal from before steps were timed
  EXPECT_EQ(run_totals_lines(*back, false),
            (std::vector<std::string>{"calibration quality on the held-out steps (the recommended methods): tilt RMSE "
                                      "0.0123–0.0200°, worst rate error 0.045 % over 2 nodes"}));
  // calbench 0.1.0's summary had no schema; schema 1 had no file, action or why.
  EXPECT_TRUE(run_summary_from_json(nlohmann::json::parse(R"({"nodes": []})"), "old.json"));
  auto one = run_summary_from_json(
      nlohmann::json::parse(R"({"schema": 1, "nodes": [{"serial": "A", "accel": "full", "gyro": "full",
                                                         "verdict": "PASS"}]})"),
      "one.json");
  ASSERT_TRUE(one) << one.error().message;
  EXPECT_FALSE(one->nodes[0].action);
  EXPECT_EQ(closing_line(one->nodes[0]), "PASS");
  EXPECT_EQ(run_summary_from_json(nlohmann::json::parse(R"({"schema": 3, "nodes": []})"), "new.json").error().message,
            "new.json: field 'schema' is 3: written by a newer calbench (this one reads 2)");
  EXPECT_EQ(run_summary_from_json(
                nlohmann::json::parse(R"({"schema": 2, "nodes": [{"serial": "A", "accel": "full", "gyro": "full",
                    "verdict": "PASS", "calibration": "A.calib.json", "action": "burn", "why": ""}]})"),
                "s.json")
                .error()
                .message,
            "s.json: field 'nodes[0].action' is \"burn\"; expected flash, recalibrate or reject");
  EXPECT_EQ(run_summary_from_json(nlohmann::json::parse(R"({"nodes": [{"serial": 1}]})"), "bad.json").error().message,
            "bad.json: field 'nodes[0].serial' must be a string");

  SessionTruth truth;
  truth.nodes["SIM0001"]["x_up"] = StepTruth{Eigen::Vector3d::UnitX(), Eigen::Vector3d::Zero(), std::nullopt};
  const auto tj = to_json(truth);
  EXPECT_EQ(tj["schema"], 1);
  EXPECT_EQ(tj["nodes"]["SIM0001"]["x_up"]["acc_g"], nlohmann::json::parse("[1.0, 0.0, 0.0]"));
  auto t = session_truth_from_json(tj, "truth.json");
  ASSERT_TRUE(t) << t.error().message;
  EXPECT_EQ(t->nodes.at("SIM0001").at("x_up").acc_g, Eigen::Vector3d::UnitX());
  // calbench 0.1.0's truth.json: serials at the top.
  auto old = session_truth_from_json(
      nlohmann::json::parse(R"({"SIM0003": {"spin": {"acc_g": [0, 0, 1], "rate_dps": [0, 0, 200]}}})"), "t.json");
  ASSERT_TRUE(old) << old.error().message;
  EXPECT_EQ(old->nodes.at("SIM0003").at("spin").rate_dps, Eigen::Vector3d(0, 0, 200));
  EXPECT_EQ(session_truth_from_json(nlohmann::json::parse(R"({"SIM0003": {"spin": {"acc_g": [0, 1]}}})"), "t.json")
                .error()
                .message,
            "t.json: field 'SIM0003.spin.acc_g' must be [x, y, z]");
}

TEST(RunEvents, EachEventIsOneJsonObjectNamedByItsKind) {
  EXPECT_EQ(to_json(RunEvent{StepStarted{2, 9, "x_up", "pose", 10.5, 10.0, 90.0}}),
            nlohmann::json::parse(R"({"event": "step", "index": 2, "of": 9, "step": "x_up", "kind": "pose",
                                      "clock_s": 10.5, "elapsed_s": 10.0, "eta_s": 90.0})"));
  EXPECT_EQ(to_json(RunEvent{CaptureReading{"x_up", 0.5, 0, {1, 2, 3, -4, 5, 6}, 11.0}}),
            nlohmann::json::parse(R"({"event": "reading", "step": "x_up", "captured_s": 0.5, "node": 0,
                                      "raw": [1, 2, 3, -4, 5, 6], "clock_s": 11.0})"));
  EXPECT_EQ(to_json(RunEvent{TableReading{"spin", 199.9, 3.0}}),
            nlohmann::json::parse(R"({"event": "reading", "step": "spin", "table_dps": 199.9, "clock_s": 3.0})"));
  EXPECT_EQ(to_json(RunEvent{NodeOutcome{"SIM0001", "full", "newton", "PASS", "SIM0001.calib.json",
                                         calib::NodeAction::flash, "fine", 0.0125, std::nullopt}}),
            nlohmann::json::parse(R"({"event": "node_done", "serial": "SIM0001", "accel": "full", "gyro": "newton",
                                "verdict": "PASS", "calibration": "SIM0001.calib.json", "action": "flash",
                                "why": "fine", "held_out": {"tilt_rmse_deg": 0.0125}})"));
  NodeChecks checks{{"SIM0001", {calib::Verdict{"check", "noise_counts", 2.5, std::nullopt, 5.0, "PASS"}}}};
  const auto v = to_json(RunEvent{ChecksDone{"check", "is it quiet?", checks}});
  EXPECT_EQ(v["event"], "verify");
  EXPECT_EQ(v["checks"]["SIM0001"][0]["verdict"], "PASS");
  const auto f = to_json(RunEvent{RunFinished{"s1", RunSummary{}}});
  EXPECT_EQ(f,
            nlohmann::json::parse(R"({"event": "finished", "session": "s1", "summary": {"schema": 2, "nodes": []}})"));
}

// A session written by calbench 0.1.0 (fixtures/sessions/): every file reads
// through its typed record.
TEST(RunRecords, TheLastReleasesSessionReadsThroughTheTypedRecords) {
  const auto dir = test::source_dir() / "fixtures/sessions/full-short-2nodes";
  auto session = Session::open(dir);
  ASSERT_TRUE(session) << session.error().message;
  EXPECT_TRUE(session->finished());
  EXPECT_FALSE(session->steps().empty());
  auto summary = run_summary_from_json(nlohmann::json::parse(test::read_file(dir / "summary.json")), "summary.json");
  ASSERT_TRUE(summary) << summary.error().message;
  ASSERT_EQ(summary->nodes.size(), 2u);
  EXPECT_EQ(summary->nodes[0].serial, "SIM0001");
  auto truth = session_truth_from_json(nlohmann::json::parse(test::read_file(dir / "truth.json")), "truth.json");
  ASSERT_TRUE(truth) << truth.error().message;
  EXPECT_EQ(truth->nodes.size(), 2u);
  EXPECT_FALSE(truth->nodes.at("SIM0002").empty());
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    const auto name = e.path().filename().string();
    if (name.size() > 11 && name.substr(name.size() - 11) == ".calib.json") {
      auto cal = calib::parse_calibration(test::read_file(e.path()), name);
      ASSERT_TRUE(cal) << cal.error().message;
      ASSERT_TRUE(cal->accel && cal->accel->details) << name;
      EXPECT_EQ(calib::to_text(*cal), test::read_file(e.path())) << name << " reads back to its bytes";
    } else if (name.size() > 16 && name.substr(name.size() - 16) == ".comparison.json") {
      auto cmp = calib::comparison_from_json(nlohmann::json::parse(test::read_file(e.path())), name);
      ASSERT_TRUE(cmp) << cmp.error().message;
      EXPECT_TRUE(cmp->verdicts.has_value()) << name;
    }
  }
}
