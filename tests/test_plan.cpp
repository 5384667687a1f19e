// `calbench run PROCEDURE --plan`: the estimate by hand on a small procedure,
// against the simulated bench's own time for the shipped procedures, and its
// refusals — all before anything moves.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <sstream>
#include <tuple>
#include <vector>

#include "bench/engine/plan.hpp"
#include "tests/held_out.hpp"
#include "tests/support.hpp"

using namespace calbench;
using nlohmann::json;

TEST(Plan, ByHandOnASmallProcedure) {
  auto p = bench::parse_procedure(R"(procedure: small
defaults:
  settle: {rate_tolerance_dps: 0.5, hold_s: 0.5, still_std_deg: 0.02, still_hold_s: 0.3, timeout_s: 20}
steps:
  - pose: {name: z_up, gravity: [0, 0, 1]}
  - capture: {seconds: 2}
  - prompt: "Mount the bracket with z up on the turntable."
  - spin: {name: spin_z, rate_dps: 300, axis: z}
  - capture: {seconds: 1, target_sem_counts: 0.1, max_seconds: 4}
  - spin: {name: spin_z_back, rate_dps: -300, axis: z}
  - capture: {seconds: 1}
  - rotate: {name: turn_x, rate_dps: 90, axis: x, turns: 1}
  - prompt: "Take the bracket off."
)",
                                  "small.yaml");
  ASSERT_TRUE(p) << p.error().message;
  const auto plan = bench::plan_procedure(*p);  // 200 Hz, 1.53 and 1.0 counts, 600 deg/s²
  ASSERT_EQ(plan.steps.size(), 9u);
  // Pose: two inclinometer reads of 6 samples 50 ms apart, then 2 s.
  EXPECT_NEAR(plan.steps[0].seconds, 2 * 0.25 + 2, 1e-9);
  // Spin: a ramp of 0.5 s up, 0.5 s hold in polls (+1 poll); the adaptive capture is judged on the
  // gyroscope, (1.0 / 0.1)² = 100 samples = 0.5 s, so its first second; the table keeps turning into
  // the reverse spin on the same mounting.
  EXPECT_NEAR(plan.steps[3].seconds, 0.5 + 0.55 + 1.0, 1e-9);
  // The reverse: a ramp of 1 s from +300 to -300 deg/s, the hold, 1 s, the ramp down of 0.5 s and
  // 0.1 s at rest (+1 poll).
  EXPECT_NEAR(plan.steps[5].seconds, 1.0 + 0.55 + 1.0 + 0.5 + 0.15, 1e-9);
  // Rotation: one turn at 90 deg/s, ramps of 0.15 s.
  EXPECT_NEAR(plan.steps[7].seconds, 4.0 + 0.3 + 0.55 + 0.15, 1e-9);
  EXPECT_NEAR(plan.bench_s, 2.5 + 2.05 + 3.2 + 5.0, 1e-9);
  // By hand: the pose; the mounting asked with the prompt before it (one question); not the
  // reverse spin on the same axis; the rotation about a new axis; the last prompt.
  std::vector<bool> placed;
  for (const auto& s : plan.steps) placed.push_back(s.placement);
  EXPECT_EQ(placed, (std::vector<bool>{true, false, false, true, false, false, false, true, true}));
  EXPECT_EQ(plan.placements, 4);
}

// The estimate against the simulated bench for the shipped procedures (the
// issue asks within 10 %). `paper` takes 0.8 s of wall time for one node.
TEST(Plan, WithinTenPercentOfTheSimulatedBench) {
  test::TempDir tmp;
  for (const std::string procedure : {"full-short", "quick", "paper"}) {
    SCOPED_TRACE(procedure);
    auto plan = test::run_calbench(fmt::format("run {} --plan --json --sim 1", procedure));
    ASSERT_EQ(plan.exit_code, 0) << plan.err;
    const auto j = json::parse(plan.out);
    const double estimate = j["plan"]["bench_s"].get<double>();
    const auto session = tmp.path() / procedure;
    auto run = test::run_calbench(fmt::format("run {} --sim 1 --out '{}'", procedure, session.string()));
    ASSERT_EQ(run.exit_code, 0) << run.err;
    const double simulated = test::session_seconds(session);
    ASSERT_GT(simulated, 0);
    EXPECT_NEAR(estimate, simulated, 0.10 * simulated) << "estimate " << estimate << " s, simulated " << simulated;
    std::cout << procedure << ": estimate " << estimate << " s, simulated " << simulated << " s\n";
  }
}

TEST(Plan, NothingIsOpenedAndMistakesAreNamed) {
  test::TempDir tmp;
  const auto out = tmp.path() / "not-made";
  auto r = test::run_calbench(fmt::format("run full-short --plan --out '{}'", out.string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("expected bench time 42 s"), std::string::npos) << r.out;
  EXPECT_FALSE(std::filesystem::exists(out));  // no session
  auto missing = test::run_calbench("run no-such-procedure --plan");
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_NE(missing.err.find("no procedure 'no-such-procedure'"), std::string::npos) << missing.err;
  auto bench =
      test::run_calbench(fmt::format("run full-short --plan --bench '{}'", (tmp.path() / "none.yaml").string()));
  EXPECT_EQ(bench.exit_code, 1);
  EXPECT_NE(bench.err.find("no bench file '" + (tmp.path() / "none.yaml").string() + "'"), std::string::npos)
      << bench.err;
}

// With a bench file the time per node counts the nodes the file says are in
// the bracket: a rehearsal's simulated ones, or the serials it names; a file
// that takes every node found is counted as one, and says so.
TEST(Plan, ABenchFilesNodesAreCountedPerNode) {
  test::TempDir tmp;
  const std::string instruments =
      "bench: b\n"
      "inclinometer: {profile: witmotion-wt901c-485, port: \"tcp://127.0.0.1:5020\"}\n"
      "turntable: {profile: oriental-az, port: \"tcp://127.0.0.1:5020\", unit: 2}\n";
  const auto plan_of = [&](const std::string& nodes, const std::string& extra = "") {
    const auto file = tmp.path() / "bench.yaml";
    test::write_file(file, instruments + nodes);
    return test::run_calbench(fmt::format("run full-short --plan --bench '{}' {}", file.string(), extra));
  };
  for (const auto& [nodes, extra, count] : std::vector<std::tuple<std::string, std::string, int>>{
           {"nodes: {simulated: 3}\n", "", 3}, {"nodes: {serials: [N1, N2]}\n", "", 2}, {"", "--sim 5", 5}}) {
    SCOPED_TRACE(nodes + extra);
    auto r = plan_of(nodes, extra + " --json");
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const auto j = json::parse(r.out)["plan"];
    EXPECT_EQ(j["nodes"], count);
    EXPECT_EQ(j["nodes_known"], true);
    EXPECT_NEAR(j["per_node_s"].get<double>(), j["bench_s"].get<double>() / count, 1e-9);
  }
  // The operator's time (issue 27): the bench file's per placement, else 30 s, beside the bench time.
  for (const auto& [line, each] :
       std::vector<std::pair<std::string, double>>{{"", 30}, {"operator_placement_s: 45\n", 45}}) {
    auto r = plan_of(line, "--json");
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const auto j = json::parse(r.out)["plan"];
    EXPECT_EQ(j["assumed"]["operator_placement_s"], each);
    EXPECT_NEAR(j["operator_s"].get<double>(), each * j["placements"].get<int>(), 1e-9);
    EXPECT_NEAR(j["at_bench_s"].get<double>(), j["bench_s"].get<double>() + j["operator_s"].get<double>(), 1e-9);
    auto text = plan_of(line);
    EXPECT_NE(text.out.find(fmt::format("placements at {:.0f} s each; operator_placement_s in the bench file)", each)),
              std::string::npos)
        << text.out;
  }
  auto every = plan_of("");
  ASSERT_EQ(every.exit_code, 0) << every.err;
  EXPECT_NE(every.out.find(" s per node with 1 node captured at once (the bench file names no serials: every node "
                           "found, counted as 1); "),
            std::string::npos)
      << every.out;
}
