// The node's calibration (SERIAL.calib.json): the file to flash holds the
// recommended accelerometer model and the recommended gyroscope model, each
// from its own method, and calibrates exactly as those methods' files do; the
// C headers of many nodes go into one C99 program; what to do with a node is
// decided in one place.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <sstream>

#include "calib/c_header.hpp"
#include "calib/calibration_export.hpp"
#include "calib/methods.hpp"
#include "calib/node_decision.hpp"
#include "tests/support.hpp"

using namespace calbench;
namespace fs = std::filesystem;

namespace {

// run full-short with 32 simulated nodes, seed 1, once.
const fs::path& session() {
  static test::TempDir* tmp = new test::TempDir();
  static const fs::path dir = [] {
    const auto s = tmp->path() / "s1";
    auto r = test::run_calbench(fmt::format("run full-short --sim 32 --seed 1 --out '{}'", s.string()));
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return s;
  }();
  return dir;
}

nlohmann::json summary() {
  return nlohmann::json::parse(test::read_file(session() / "summary.json"));
}

std::string method_file(const std::string& serial, const std::string& method) {
  auto m = calib::parse_method(method);
  EXPECT_TRUE(m.has_value()) << method;
  return (session() / calib::calibration_file_name(serial, *m)).string();
}

// apply's rows, split into their cells.
std::vector<std::vector<std::string>> applied(const std::string& calfile, const fs::path& recording) {
  auto r = test::run_calbench(fmt::format("apply '{}' '{}'", calfile, recording.string()));
  EXPECT_EQ(r.exit_code, 0) << r.err;
  std::vector<std::vector<std::string>> rows;
  std::istringstream in(r.out);
  for (std::string line; std::getline(in, line);) {
    std::vector<std::string> cells;
    std::istringstream c(line);
    for (std::string x; std::getline(c, x, ',');) cells.push_back(x);
    rows.push_back(cells);
  }
  return rows;
}

// The first capture of the node (a spin: both sensors move).
fs::path a_capture(const std::string& serial) {
  return session() / "captures" / "spin_x_m200" / (serial + ".csv");
}

}  // namespace

TEST(NodeCalibration, EveryNodeOfARunHasOneFileThatAppliesItsTwoRecommendations) {
  const auto s = summary();
  ASSERT_EQ(s["nodes"].size(), 32u);
  int differ = 0;
  for (const auto& n : s["nodes"]) {
    const std::string serial = n["serial"], accel = n["accel"], gyro = n["gyro"];
    EXPECT_EQ(n["calibration"], serial + ".calib.json");
    const auto text = test::read_file(session() / (serial + ".calib.json"));
    auto cal = calib::read_calibration(text, serial);
    ASSERT_TRUE(cal.has_value()) << cal.error().message;
    ASSERT_TRUE(cal->accel && cal->gyro) << serial;
    EXPECT_EQ(cal->method, "recommended");
    EXPECT_EQ(cal->accel->method, accel);
    EXPECT_EQ(cal->gyro->method, gyro);
    EXPECT_EQ(cal->recommendation.at("accel").method, accel);
    EXPECT_EQ(cal->recommendation.at("gyro").method, gyro);
    EXPECT_NE(cal->recommendation.at("accel").reason.find("lowest"), std::string::npos);
    if (accel == gyro) continue;
    ++differ;
    // apply of the node's file: accel columns of the accel method's file, gyro columns of the gyro method's.
    const auto node = applied((session() / (serial + ".calib.json")).string(), a_capture(serial));
    const auto a = applied(method_file(serial, accel), a_capture(serial));
    const auto g = applied(method_file(serial, gyro), a_capture(serial));
    ASSERT_EQ(node.size(), a.size());
    ASSERT_EQ(node.size(), g.size());
    ASSERT_GT(node.size(), 100u);
    for (std::size_t r = 1; r < node.size(); ++r) {
      ASSERT_EQ(node[r].size(), 8u);
      for (std::size_t c = 2; c < 5; ++c) ASSERT_EQ(node[r][c], a[r][c]) << serial << " row " << r;
      for (std::size_t c = 5; c < 8; ++c) ASSERT_EQ(node[r][c], g[r][c]) << serial << " row " << r;
    }
  }
  // The issue counted 4-11 of 32 nodes whose recommendations differ; seed 1 has some.
  EXPECT_GE(differ, 4);
}

TEST(NodeCalibration, TheRunNamesTheFileToFlashPerNode) {
  const auto s = summary();
  EXPECT_EQ(s["schema"], 2);
  // What to do follows the verdict (which nodes pass depends on the fits, so on the compiler's
  // arithmetic: with clang, SIM0018's recommended piecewise:5 misses check_30).
  int flash = 0;
  for (const auto& n : s["nodes"]) {
    if (n["verdict"] == "FAIL") {
      EXPECT_EQ(n["action"], "reject") << n.dump();
      EXPECT_EQ(n["why"].get<std::string>().rfind("out of limits: ", 0), 0u) << n.dump();
    } else {
      ++flash;
      EXPECT_EQ(n["action"], "flash") << n.dump();
      EXPECT_EQ(n["why"], "every limit passed");
    }
  }
  EXPECT_GE(flash, 28);
  auto r = test::run_calbench(fmt::format("report '{}' --markdown", session().string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("| to do | calibration to flash |"), std::string::npos);
  EXPECT_NE(r.out.find("## What to do with each node"), std::string::npos);
  // The report's closing lines, as text (the Markdown escapes underscores).
  auto j = test::run_calbench(fmt::format("report '{}' --json", session().string()));
  ASSERT_EQ(j.exit_code, 0) << j.err;
  const auto to_do = nlohmann::json::parse(j.out)["to_do"];
  ASSERT_EQ(to_do.size(), s["nodes"].size());
  for (std::size_t k = 0; k < to_do.size(); ++k) {
    const auto& n = s["nodes"][k];
    const std::string serial = n["serial"];
    EXPECT_EQ(to_do[k], n["action"] == "flash"
                            ? fmt::format("{}: flash {}.calib.json (accel {}, gyro {})", serial, serial,
                                          n["accel"].get<std::string>(), n["gyro"].get<std::string>())
                            : fmt::format("{}: reject: {}", serial, n["why"].get<std::string>()));
  }
}

TEST(NodeCalibration, ARecommendationThatDisagreesWithItsSectionIsRefused) {
  calib::CalibrationFile f;
  f.serial = "N1";
  f.method = calib::kRecommendedMethod;
  f.accel = calib::SensorCalibration{"newton", calib::PerAxisLinear{}, std::nullopt, std::nullopt};
  f.recommendation["accel"] = {"full", "lowest tilt RMSE"};
  auto r = calib::parse_calibration(calib::to_text(f), "N1.calib.json");
  ASSERT_FALSE(r.has_value());
  EXPECT_EQ(r.error().message,
            "N1.calib.json: field 'recommendation.accel.method' is 'full' but the accel section is from 'newton'");
  f.recommendation.clear();
  f.recommendation["gyro"] = {"full", "lowest rate error"};
  r = calib::parse_calibration(calib::to_text(f), "N1.calib.json");
  ASSERT_FALSE(r.has_value());
  EXPECT_EQ(r.error().message, "N1.calib.json: field 'recommendation.gyro' names a sensor the file has no section for");
}

// --- what to do with a node -------------------------------------------------

namespace {
calib::Comparison comparison_with(std::vector<calib::Verdict> verdicts, double accel_residual = 0.001) {
  calib::Comparison c;
  c.serial = "N1";
  calib::MethodComparison m;
  m.method = "full";
  m.accel.fitted = true;
  m.accel.fit_residual_rms = accel_residual;
  c.methods.push_back(m);
  c.accel.method = "full";
  c.verdicts = std::move(verdicts);
  return c;
}
}  // namespace

TEST(NodeDecision, FlashRecalibrateOrReject) {
  const calib::Verdict pass{"check_30", "tilt_error_deg", 0.01, -0.2, 0.2, "PASS"};
  const calib::Verdict fail{"check_30", "tilt_error_deg", 0.31, -0.2, 0.2, "FAIL"};
  const calib::Verdict unmeasured{"check_30", "tilt_error_deg", std::nullopt, -0.2, 0.2, "NOT MEASURED"};
  auto d = calib::decide_node(comparison_with({pass}), true);
  EXPECT_EQ(d.action, calib::NodeAction::flash);
  EXPECT_EQ(d.why, "every limit passed");
  d = calib::decide_node(comparison_with({}), true);
  EXPECT_EQ(d.why, "calibrated; no limits were checked");
  // A FAIL rejects, before anything else: the sensor stays out of limits on a repeat run.
  d = calib::decide_node(comparison_with({pass, fail}, 0.2), false);
  EXPECT_EQ(d.action, calib::NodeAction::reject);
  EXPECT_EQ(d.why, "out of limits: check_30 tilt_error_deg = 0.31, limit [-0.2, 0.2]");
  d = calib::decide_node(comparison_with({pass}), false);
  EXPECT_EQ(d.action, calib::NodeAction::recalibrate);
  EXPECT_EQ(d.why, "no sensor could be calibrated from this data");
  d = calib::decide_node(comparison_with({unmeasured}), true);
  EXPECT_EQ(d.action, calib::NodeAction::recalibrate);
  EXPECT_EQ(d.why, "not measured: check_30 tilt_error_deg (limit [-0.2, 0.2])");
  d = calib::decide_node(comparison_with({pass}, 0.08), true);
  EXPECT_EQ(d.action, calib::NodeAction::recalibrate);
  EXPECT_EQ(d.why,
            "the recommended accelerometer fit (full) leaves 0.08 g RMS on its own references (a calibration "
            "leaves below 0.05): check the references and the bracket");
  EXPECT_STREQ(calib::action_name(calib::NodeAction::reject), "reject");
}

// --- C headers of many nodes in one build -----------------------------------

namespace {

// Two nodes (one whose recommendations differ) and the session's fleet header.
struct ThreeHeaders {
  std::string a, b;  // serials
};

ThreeHeaders pick_nodes() {
  ThreeHeaders h;
  const auto s = summary();
  for (const auto& n : s["nodes"]) {
    if (h.a.empty() && n["accel"] != n["gyro"]) h.a = n["serial"];
    if (h.b.empty() && n["accel"] == n["gyro"]) h.b = n["serial"];
  }
  return h;
}

std::string raw_lines(const fs::path& capture) {
  std::istringstream in(test::read_file(capture));
  std::string line, out;
  std::getline(in, line);
  while (std::getline(in, line)) {
    std::vector<std::string> c;
    std::istringstream cells(line);
    for (std::string x; std::getline(cells, x, ',');) c.push_back(x);
    out += fmt::format("{} {} {} {} {} {}\n", c[2], c[3], c[4], c[5], c[6], c[7]);
  }
  return out;
}

std::string compile(const fs::path& dir, const std::string& program, const std::string& exe) {
  test::write_file(dir / (exe + ".c"), program);
  int rc = -1;
  const std::string log = test::shell(
      fmt::format(
          "cc -std=c99 -pedantic -Wall -Wextra -Werror -Wconversion -Wno-sign-conversion -DCALBENCH_REAL=double "
          "-I'{0}' '{0}/{1}.c' -o '{0}/{1}' 2>&1",
          dir.string(), exe),
      &rc);
  return rc == 0 ? "" : log.empty() ? "failed" : log;
}

}  // namespace

TEST(NodeCalibration, TwoNodesHeadersAndTheFleetHeaderMakeOneC99Program) {
  test::TempDir tmp;
  const auto [a, b] = pick_nodes();
  ASSERT_FALSE(a.empty());
  ASSERT_FALSE(b.empty());
  for (const auto& serial : {a, b})
    ASSERT_EQ(test::run_calbench(fmt::format("export '{}' --format c-header -o '{}'",
                                             (session() / (serial + ".calib.json")).string(),
                                             (tmp.path() / (serial + ".h")).string()))
                  .exit_code,
              0);
  auto fleet = test::run_calbench(
      fmt::format("export '{}' --format c-header -o '{}'", session().string(), (tmp.path() / "fleet.h").string()));
  ASSERT_EQ(fleet.exit_code, 0) << fleet.err;
  const std::string header = test::read_file(tmp.path() / (a + ".h"));
  const std::string sym_a = calib::c_symbol_of(a), sym_b = calib::c_symbol_of(b);
  EXPECT_NE(header.find(fmt::format("#ifndef CALBENCH_{}_H", a)), std::string::npos);
  EXPECT_NE(header.find(fmt::format("static const calbench_calibration_t {} = {{", sym_a)), std::string::npos);
  // Node A through its header, node B through its header, every node through the fleet's lookup.
  const std::string program = fmt::format(R"(#define CALBENCH_MAX_KNOTS 16
#include <stdio.h>
#include "{0}.h"
#include "{1}.h"
#include "fleet.h"
static void print(const calbench_calibration_t* c, const CALBENCH_REAL r[6]) {{
  CALBENCH_REAL out[3];
  if (calbench_apply(&c->accel, r, 25, out) == 0) printf("%.9g %.9g %.9g", (double)out[0], (double)out[1], (double)out[2]);
  if (calbench_apply(&c->gyro, r + 3, 25, out) == 0) printf(" %.9g %.9g %.9g", (double)out[0], (double)out[1], (double)out[2]);
  printf("\n");
}}
int main(int argc, char** argv) {{
  char line[512];
  double d[6];
  CALBENCH_REAL r[6];
  int i;
  const calbench_calibration_t* c = argc > 1 ? calbench_fleet_find(argv[1]) : &{2};
  if (argc > 2) c = &{3};
  if (!c || calbench_fleet_find("no such node")) return 2;
  if (calbench_fleet_count != 32 || calbench_fleet_find("{0}") != &{2}) return 3;
  while (fgets(line, sizeof line, stdin)) {{
    if (sscanf(line, "%lf %lf %lf %lf %lf %lf", &d[0], &d[1], &d[2], &d[3], &d[4], &d[5]) != 6) continue;
    for (i = 0; i < 6; ++i) r[i] = (CALBENCH_REAL)d[i];
    print(c, r);
  }}
  return 0;
}}
)",
                                          a, b, sym_a, sym_b);
  ASSERT_EQ(compile(tmp.path(), program, "fw"), "");
  auto check = [&](const std::string& serial, const std::string& args) {
    const auto capture = a_capture(serial);
    test::write_file(tmp.path() / "raw.txt", raw_lines(capture));
    int rc = -1;
    const std::string out = test::shell(
        fmt::format("'{}' {} < '{}'", (tmp.path() / "fw").string(), args, (tmp.path() / "raw.txt").string()), &rc);
    ASSERT_EQ(rc, 0) << serial << " " << args;
    const auto want = applied((session() / (serial + ".calib.json")).string(), capture);
    std::istringstream lines(out);
    std::size_t row = 1;
    double worst = 0;
    for (std::string line; std::getline(lines, line); ++row) {
      ASSERT_LT(row, want.size());
      std::istringstream v(line);
      for (std::size_t k = 2; k < 8; ++k) {
        double x = NAN;
        ASSERT_TRUE(static_cast<bool>(v >> x)) << line;
        const double w = std::stod(want[row][k]);
        worst = std::max(worst, std::abs(x - w) / std::max(1.0, std::abs(w)));
      }
    }
    EXPECT_EQ(row, want.size()) << serial;
    EXPECT_LT(worst, 2e-8) << serial << " " << args;  // apply prints 9 digits
  };
  check(a, "");                      // A's own header
  check(b, fmt::format("{} b", b));  // B's own header
  const std::string third = summary()["nodes"][31]["serial"];
  check(third, third);  // a third node, found in the fleet header by its serial
}

TEST(NodeCalibration, TwoDifferentCalibrationsOfOneNodeStopTheCompiler) {
  test::TempDir tmp;
  const auto [a, b] = pick_nodes();
  // The node's file and one of its per-method files are two calibrations of the same serial.
  ASSERT_EQ(test::run_calbench(fmt::format("export '{}' --format c-header -o '{}'",
                                           (session() / (a + ".calib.json")).string(), (tmp.path() / "x.h").string()))
                .exit_code,
            0);
  ASSERT_EQ(test::run_calbench(fmt::format("export '{}' --format c-header -o '{}'", method_file(a, "full"),
                                           (tmp.path() / "y.h").string()))
                .exit_code,
            0);
  const auto log = compile(tmp.path(), "#include \"x.h\"\n#include \"y.h\"\nint main(void) { return 0; }\n", "two");
  EXPECT_NE(log.find(fmt::format("two different calibrations of node {} ({}) in one build", a, calib::c_symbol_of(a))),
            std::string::npos)
      << log;
  // --symbol names it apart, and both go in.
  ASSERT_EQ(test::run_calbench(fmt::format("export '{}' --format c-header --symbol node_full -o '{}'",
                                           method_file(a, "full"), (tmp.path() / "y.h").string()))
                .exit_code,
            0);
  EXPECT_EQ(compile(tmp.path(),
                    "#include \"x.h\"\n#include \"y.h\"\nint main(void) { return calbench_" +
                        calib::c_symbol_of(a).substr(9) + ".accel.kind == node_full.accel.kind ? 0 : 0; }\n",
                    "both"),
            "");
}

TEST(NodeCalibration, ExportErrorsNameWhatIsWrong) {
  test::TempDir tmp;
  const auto node = (session() / "SIM0001.calib.json").string();
  auto r = test::run_calbench(fmt::format("export '{}' --format c-header --symbol 9lives", node));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(r.err, "error: --symbol 9lives cannot be a C symbol: it starts with a digit\n");
  r = test::run_calbench(fmt::format("export '{}' --format c-header --symbol 'a-b'", node));
  EXPECT_EQ(r.err, "error: --symbol a-b cannot be a C symbol: C symbols are letters, digits and '_'\n");
  r = test::run_calbench(fmt::format("export '{}' --format yaml --symbol abc", node));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(r.err, "error: --symbol names the C header's symbol: give it with --format c-header\n");
  r = test::run_calbench(fmt::format("export '{}'", tmp.path().string()));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.err, fmt::format("error: {} holds no node calibration (SERIAL.calib.json): give a finished session or "
                               "the --out folder of `calbench fit` (an older calbench did not write them: fit again)\n",
                               tmp.path().string()));
}

TEST(NodeCalibration, AFleetExportIsOneDocumentOfEveryNode) {
  auto json = test::run_calbench(fmt::format("export '{}' --format json", session().string()));
  ASSERT_EQ(json.exit_code, 0) << json.err;
  const auto doc = nlohmann::json::parse(json.out);
  EXPECT_EQ(doc["schema"], "calbench.fleet/1");
  EXPECT_EQ(doc["session"], "s1");
  ASSERT_EQ(doc["nodes"].size(), 32u);
  // Each node in it is its calibration file, checksum and all.
  auto first = calib::parse_calibration(doc["nodes"][0].dump(), "nodes[0]");
  ASSERT_TRUE(first.has_value()) << first.error().message;
  EXPECT_EQ(calib::to_text(*first), test::read_file(session() / "SIM0001.calib.json"));
  auto yaml = test::run_calbench(fmt::format("export '{}/' --format yaml", session().string()));
  ASSERT_EQ(yaml.exit_code, 0) << yaml.err;
  EXPECT_EQ(yaml.out.rfind("# calbench calibrations of a session (schema calbench.fleet/1)", 0), 0u);
  EXPECT_NE(yaml.out.find("session: \"s1\""), std::string::npos);
  // CSV: a node's rows without their first column are its own CSV export.
  auto csv = test::run_calbench(fmt::format("export '{}' --format csv", session().string()));
  ASSERT_EQ(csv.exit_code, 0) << csv.err;
  auto own = test::run_calbench(fmt::format("export '{}' --format csv", (session() / "SIM0002.calib.json").string()));
  std::istringstream in(csv.out);
  std::string line, rebuilt = "section,parameter,value\n";
  std::getline(in, line);
  EXPECT_EQ(line, "serial,section,parameter,value");
  while (std::getline(in, line))
    if (line.rfind("SIM0002,", 0) == 0) rebuilt += line.substr(8) + "\n";
  EXPECT_EQ(rebuilt, own.out);
}
