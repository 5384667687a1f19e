// Hostile and mistaken input through the command line, as a new user meets
// it: each case ends as a clear error (exit 1–127, a message naming the file,
// line or field), never a signal, a hang, a write outside the output folder
// or a silent success. Also: one process per session, one per port.
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <spdlog/sinks/ostream_sink.h>
#include <spdlog/spdlog.h>
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <thread>

#include "app/commands.hpp"
#include "bench/engine/real_bench.hpp"
#include "bench/stream.hpp"
#include "calib/calibration_file.hpp"
#include "core/atomic_file.hpp"
#include "core/process_lock.hpp"
#include "devices/modbus/port.hpp"
#include "devices/sim/sim_node.hpp"
#include "tests/support.hpp"

using namespace calbench;
using namespace std::chrono_literals;
using nlohmann::json;
using test::run_calbench;
namespace fs = std::filesystem;

namespace {

const std::string kRec = "fixtures/recordings/SIM0001.csv";
const std::string kRefs = "fixtures/recordings/SIM0001.refs.yaml";

std::string q(const fs::path& p) {
  return "'" + p.string() + "'";
}

// Exit code in 1–127 (no signal) and stderr equal to `message`.
void expect_error(const test::CommandResult& r, int code, const std::string& message) {
  EXPECT_EQ(r.exit_code, code) << r.err;
  EXPECT_EQ(r.err, "error: " + message + "\n");
}

std::string replaced(std::string text, const std::string& what, const std::string& with) {
  const auto at = text.find(what);
  EXPECT_NE(at, std::string::npos) << what;
  if (at != std::string::npos) text.replace(at, what.size(), with);
  return text;
}

// The fixture's references with rate_dps 3.5 times what was spun about x: plausible for a gyroscope, but no
// calibration fits them. Written into `dir`; its path.
fs::path unfittable_rate_refs(const fs::path& dir) {
  std::string refs = test::read_file(test::source_dir() / kRefs);
  refs = replaced(refs, "spin_x_p200: {rate_dps: [200, 0, 0]}", "spin_x_p200: {rate_dps: [700, 0, 0]}");
  refs = replaced(refs, "spin_x_m200: {rate_dps: [-200, -0, -0]}", "spin_x_m200: {rate_dps: [-700, -0, -0]}");
  const auto bad = dir / "r.yaml";
  test::write_file(bad, refs);
  return bad;
}

// A folder with SIM0001's linear calibration and comparison.
fs::path fitted(const test::TempDir& tmp) {
  const auto cal = tmp.path() / "cal";
  const auto r = run_calbench(fmt::format("fit {} --refs {} --method linear --out {}", kRec, kRefs, q(cal)));
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return cal;
}

std::size_t line_of(const std::string& text, const std::string& token) {
  const auto at = text.find(token);
  return 1 + static_cast<std::size_t>(std::count(text.begin(), text.begin() + static_cast<std::ptrdiff_t>(at), '\n'));
}

std::map<std::string, int> journal_events(const fs::path& session) {
  std::map<std::string, int> n;
  std::ifstream in(session / "journal.jsonl");
  for (std::string line; std::getline(in, line);) {
    const auto r = json::parse(line);
    ++n[r["event"] == "step_done" ? "step_done " + r["step"].get<std::string>() : r["event"].get<std::string>()];
  }
  return n;
}

// Waits until `path` (a lock file) names process `pid` as its holder.
bool wait_for_holder(const fs::path& path, int pid) {
  for (int i = 0; i < 5000; ++i) {
    if (fs::exists(path) && test::read_file(path).rfind(fmt::format("pid {} ", pid), 0) == 0) return true;
    std::this_thread::sleep_for(1ms);
  }
  return false;
}

}  // namespace

// --- numbers beyond a double, nesting, non-finite models ----------------------

TEST(Hardening, ANumberBeyondADoubleInACalibrationFileIsNamedByApplyAndExport) {
  test::TempDir tmp;
  const auto cal = fitted(tmp);
  const std::string text = test::read_file(cal / "SIM0001.linear.calib.json");
  const auto bad = tmp.path() / "big.calib.json";
  test::write_file(bad, replaced(text, "\"schema\": \"calbench.calibration/2\"", "\"schema\": 1e400"));
  const std::string message = fmt::format("{}:{}: the number '1e400' is beyond the range of a double", bad.string(),
                                          line_of(text, "\"schema\""));
  expect_error(run_calbench(fmt::format("apply {} {}", q(bad), kRec)), 1, message);
  expect_error(run_calbench(fmt::format("export {} --format yaml", q(bad))), 1, message);
}

TEST(Hardening, ANumberBeyondADoubleInAComparisonIsNamedByReport) {
  test::TempDir tmp;
  const auto cal = fitted(tmp);
  const auto cmp = cal / "SIM0001.comparison.json";
  const std::string text = test::read_file(cmp);
  test::write_file(cmp, replaced(text, "\"held_out\": true", "\"held_out\": 1e400"));
  expect_error(run_calbench(fmt::format("report {}", q(cal))), 1,
               fmt::format("{}:{}: the number '1e400' is beyond the range of a double", cmp.string(),
                           line_of(text, "\"held_out\"")));
}

TEST(Hardening, ACorruptManifestIsNamedByResume) {
  test::TempDir tmp;
  const auto s = tmp.path() / "s";
  fs::create_directories(s);
  test::write_file(s / "manifest.json", "{\"bench\": {\"seed\": 1e400}}\n");
  test::write_file(s / "journal.jsonl", "");
  expect_error(run_calbench(fmt::format("resume {}", q(s))), 1,
               fmt::format("{}:1: the number '1e400' is beyond the range of a double", (s / "manifest.json").string()));
  test::write_file(s / "manifest.json", "{\"bench\": {\"seed\": \"one\"}}\n");
  expect_error(run_calbench(fmt::format("resume {}", q(s))), 1,
               fmt::format("{}: missing field 'software'", (s / "manifest.json").string()));
}

TEST(Hardening, JsonNestedOneHundredThousandDeepIsRefused) {
  test::TempDir tmp;
  const auto deep = tmp.path() / "deep.json";
  test::write_file(deep, std::string(100000, '[') + std::string(100000, ']'));
  expect_error(run_calbench(fmt::format("export {}", q(deep))), 1,
               deep.string() + ":1: JSON nested more than 64 levels deep; this is not a file calbench wrote");
  test::write_file(deep, "{\"a\":" + std::string(100000, '[') + std::string(100000, ']') + "}");
  expect_error(run_calbench(fmt::format("apply {} {}", q(deep), kRec)), 1,
               deep.string() + ":1: JSON nested more than 64 levels deep; this is not a file calbench wrote");
}

// Found by fuzz_calibration: a YAML key with control characters that yaml-cpp
// decodes to a byte that is not UTF-8, in a file that is (it used to abort).
TEST(Hardening, AYamlKeyThatDecodesToBytesNotUtf8IsNamed) {
  test::TempDir tmp;
  const auto cal = tmp.path() / "bad.calib.yaml";
  test::write_file(cal, std::string("    final\x07\0_cost: 0.06\n", 23));
  expect_error(run_calbench(fmt::format("export {} --format json", q(cal))), 1,
               cal.string() +
                   ": a YAML string decodes to bytes that are not UTF-8 (control characters in it?); not a "
                   "calbench YAML export");
}

TEST(Hardening, AModelThatYieldsNonFiniteValuesIsRefusedOnLoad) {
  test::TempDir tmp;
  const auto cal = fitted(tmp);
  auto file = calib::parse_calibration(test::read_file(cal / "SIM0001.linear.calib.json"), "x");
  ASSERT_TRUE(file) << file.error().message;
  std::get<calib::PerAxisLinear>(file->accel->model).sensitivity[0] = 1e-320;
  const auto tiny = tmp.path() / "tiny.calib.json";
  test::write_file(tiny, calib::to_text(*file));  // a valid checksum over the bad model
  const auto r = run_calbench(fmt::format("apply {} {}", q(tiny), kRec));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.err.rfind(fmt::format("error: {}: the accel.model cannot be applied: it turns raw counts [-2147483648, "
                                    "-2147483648, -2147483648] into [-inf, ",
                                    tiny.string()),
                        0),
            0u)
      << r.err;
  EXPECT_EQ(r.out, "");
}

// --- UTF-8 and names -----------------------------------------------------------

TEST(Hardening, InvalidUtf8InAProcedureNameLeavesNoSession) {
  test::TempDir tmp;
  const auto proc = tmp.path() / "bad.yaml";
  test::write_file(proc, replaced(test::read_file(test::source_dir() / "fixtures/procedures/full-short.yaml"),
                                  "procedure: full-short", "procedure: full\xff-short"));
  expect_error(run_calbench(fmt::format("run {} --out {}", q(proc), q(tmp.path() / "s"))), 1,
               proc.string() + ":4: not UTF-8 text (byte 0xFF at column 16); save the file as UTF-8");
  EXPECT_FALSE(fs::exists(tmp.path() / "s"));
}

TEST(Hardening, InvalidUtf8InReferencesWritesNoCalibration) {
  test::TempDir tmp;
  const std::string refs = test::read_file(test::source_dir() / kRefs);
  for (const auto& [what, with] :
       std::vector<std::pair<std::string, std::string>>{{"model: simnode-1", "model: sim\xc3node"},
                                                        {"serial: \"SIM0001\"", "serial: \"SIM\xfe\""},
                                                        {"  rot_x:", "  rot\xff:"}}) {
    const auto bad = tmp.path() / "bad.refs.yaml";
    const std::string text = replaced(refs, what, with);
    test::write_file(bad, text);
    const auto out = tmp.path() / "cal";
    const auto r = run_calbench(fmt::format("fit {} --refs {} --out {}", kRec, q(bad), q(out)));
    EXPECT_EQ(r.exit_code, 1) << what;
    EXPECT_EQ(r.err.rfind(fmt::format("error: {}:{}: not UTF-8 text (byte 0x", bad.string(), line_of(text, with)), 0),
              0u)
        << r.err;
    EXPECT_FALSE(fs::exists(out)) << "nothing written for " << what;
  }
}

TEST(Hardening, ASerialThatIsAPathWritesNothingOutsideTheFolder) {
  test::TempDir tmp;
  const auto out = tmp.path() / "a" / "b";
  for (const std::string& serial : std::vector<std::string>{"../../x", (tmp.path() / "abs").string()}) {
    expect_error(run_calbench(fmt::format("synth-recording --serial {} --out {}", q(serial), q(out))), 1,
                 fmt::format("--serial '{}' cannot be a file name: it contains '/'", serial));
  }
  EXPECT_FALSE(fs::exists(tmp.path() / "x.csv"));
  EXPECT_FALSE(fs::exists(tmp.path() / "abs.csv"));
  EXPECT_FALSE(fs::exists(out));
  // From a references file, and from --detect-static's --serial.
  const auto refs = tmp.path() / "r.yaml";
  test::write_file(refs,
                   replaced(test::read_file(test::source_dir() / kRefs), "serial: \"SIM0001\"", "serial: \"../SIM\""));
  expect_error(run_calbench(fmt::format("fit {} --refs {} --out {}", kRec, q(refs), q(out))), 1,
               refs.string() + ":2: node.serial '../SIM' cannot be a file name: it contains '/'");
  expect_error(run_calbench(fmt::format("fit {} --detect-static --serial ../x --out {}", kRec, q(out))), 1,
               "--serial '../x' cannot be a file name: it contains '/'");
}

TEST(Hardening, ALongStepNameIsRefusedWhenTheProcedureIsLoaded) {
  test::TempDir tmp;
  const auto proc = tmp.path() / "long.yaml";
  const std::string name(300, 'n');
  const std::string text = replaced(test::read_file(test::source_dir() / "fixtures/procedures/full-short.yaml"),
                                    "name: x_down", "name: " + name);
  test::write_file(proc, text);
  expect_error(
      run_calbench(fmt::format("run {} --out {}", q(proc), q(tmp.path() / "s"))), 1,
      fmt::format(
          "{}:{}: step 4 (pose).name '{}'… (300 bytes) cannot be a file name: it is 300 bytes long (at most 100)",
          proc.string(), line_of(text, name), std::string(80, 'n')));
  EXPECT_FALSE(fs::exists(tmp.path() / "s"));
}

TEST(Hardening, AMegabyteTokenIsQuotedAtMostEightyCharacters) {
  test::TempDir tmp;
  const auto proc = tmp.path() / "big.yaml";
  const std::string token(1 << 20, '7');
  test::write_file(proc, replaced(test::read_file(test::source_dir() / "fixtures/procedures/full-short.yaml"),
                                  "still_hold_s: 0.3", "still_hold_s: 7x" + token));
  const auto r = run_calbench(fmt::format("run {} --out {}", q(proc), q(tmp.path() / "s")));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.err, fmt::format("error: {}:7: defaults.settle.still_hold_s must be a number, not '7x{}'… ({} bytes)\n",
                               proc.string(), std::string(78, '7'), token.size() + 2));
}

// --- ranges ----------------------------------------------------------------

TEST(Hardening, SettleParametersOutsideTheirRangeAreRefusedBeforeAnythingMoves) {
  test::TempDir tmp;
  const std::string base = test::read_file(test::source_dir() / "fixtures/procedures/full-short.yaml");
  for (const auto& [field, value, message] : std::vector<std::tuple<std::string, std::string, std::string>>{
           {"still_hold_s: 0.3", "still_hold_s: 1e5",
            "defaults.settle.still_hold_s must be from 0 to 60 s, not 100000"},
           {"still_hold_s: 0.3", "still_hold_s: 1e12",
            "defaults.settle.still_hold_s must be from 0 to 60 s, not 1e+12"},
           {"timeout_s: 20", "timeout_s: 1e9",
            "defaults.settle.timeout_s must be above 0 and at most 3600 s, not 1e+09"},
           {"max_seconds: 4", "max_seconds: 1e7",
            "defaults.capture.max_seconds must be above 0 and at most 300 s, not 1e+07"},
           {"hold_s: 0.5,", "hold_s: -1,", "defaults.settle.hold_s must be from 0 to 600 s, not -1"}}) {
    const auto proc = tmp.path() / "p.yaml";
    const std::string text = replaced(base, field, value);
    test::write_file(proc, text);
    expect_error(run_calbench(fmt::format("run {} --out {}", q(proc), q(tmp.path() / "s"))), 1,
                 fmt::format("{}:{}: {}", proc.string(), line_of(text, value), message));
    EXPECT_FALSE(fs::exists(tmp.path() / "s"));
  }
}

TEST(Hardening, CommandLineDurationsAreBounded) {
  test::TempDir tmp;
  expect_error(run_calbench(fmt::format("stream --sim 1 --seconds 1e9 --rate 10000 --out {}", q(tmp.path() / "st"))), 1,
               "--seconds 1e+09 must be above 0 and at most a week (604800)");
  const auto r = run_calbench(fmt::format("synth-recording --seconds 1e9 --out {}", q(tmp.path() / "syn")));
  EXPECT_EQ(r.exit_code, 2);  // a command line that cannot be read
  EXPECT_NE(r.err.find("--seconds: Value 1e9 not in range 0.001000 to 600.000000"), std::string::npos) << r.err;
  const auto many =
      run_calbench(fmt::format("synth-recording --seconds 600 --rate 10000 --out {}", q(tmp.path() / "syn")));
  EXPECT_EQ(many.exit_code, 1);
  EXPECT_NE(many.err.find("rows over the protocol's"), std::string::npos) << many.err;
  EXPECT_FALSE(fs::exists(tmp.path() / "syn"));
}

// --- garbage that used to fit --------------------------------------------------

TEST(Hardening, ARotationNoGyroscopeCouldMakeIsRefused) {
  test::TempDir tmp;
  const auto refs = tmp.path() / "r.yaml";
  const std::string text = replaced(test::read_file(test::source_dir() / kRefs), "rot_x: {rotation_deg: [360, 0, 0]}",
                                    "rot_x: {rotation_deg: [2e9, 0, 0]}");
  test::write_file(refs, text);
  const auto r = run_calbench(fmt::format("fit {} --refs {} --out {}", kRec, q(refs), q(tmp.path() / "cal")));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.err.rfind(fmt::format("error: {}:{}: segment 'rot_x': rotation_deg of 2e+09° in ", refs.string(),
                                    line_of(text, "rot_x:")),
                        0),
            0u)
      << r.err;
  EXPECT_NE(r.err.find("beyond the gyroscope's full scale (node.adc, datasheet)"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(tmp.path() / "cal"));
  // Within any full scale, but not what the gyroscope turned.
  test::write_file(refs, replaced(test::read_file(test::source_dir() / kRefs), "rot_x: {rotation_deg: [360, 0, 0]}",
                                  "rot_x: {rotation_deg: [36, 0, 0]}"));
  const auto wrong = run_calbench(fmt::format("fit {} --refs {} --out {}", kRec, q(refs), q(tmp.path() / "cal")));
  EXPECT_EQ(wrong.exit_code, 1);
  EXPECT_NE(
      wrong.err.find("rotation_deg says the node turned 36°, but its gyroscope (read with the datasheet) turned 3"),
      std::string::npos)
      << wrong.err;
}

TEST(Hardening, ATimeJumpInARotationIsRefusedAndInAStaticSegmentWarned) {
  test::TempDir tmp;
  const std::string csv = test::read_file(test::source_dir() / kRec);
  const auto rec = tmp.path() / "rec.csv";
  // The last row of the rotation stamped at t = 2e9 (earlier rows: time going back is refused anyway).
  std::string jumped = csv;
  const auto last_rot = jumped.rfind("\nrot_x,") + 1;
  jumped.replace(last_rot + 6, jumped.find(',', last_rot + 6) - last_rot - 6, "2e9");
  test::write_file(rec, jumped);
  const std::size_t first = line_of(csv, "rot_x,"), end = first + 205;
  const auto r = run_calbench(fmt::format("fit {} --refs {} --out {}", q(rec), kRefs, q(tmp.path() / "cal")));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(
      r.err.rfind(
          fmt::format("error: segment 'rot_x' (lines {}-{}): time jumps by 2e+09 s between lines {} and {} (samples "
                      "are 0.01 s apart); a rotation cannot be integrated across it\n",
                      first, end, end - 1, end),
          0),
      0u)
      << r.err;
  // In a static segment the fit goes on, and says what it did not trust: the
  // last row of x_up stamped a million seconds later.
  std::string moved = csv;
  const auto last = moved.rfind("\nx_up,") + 1;
  moved.replace(last + 5, moved.find(',', last + 5) - last - 5, "1e6");
  test::write_file(rec, moved);
  const auto w =
      run_calbench(fmt::format("fit {} --refs {} --method linear --out {}", q(rec), kRefs, q(tmp.path() / "cal2")));
  EXPECT_EQ(w.exit_code, 0) << w.err;
  EXPECT_NE(w.err.find(fmt::format("warning: segment 'x_up' (lines {}-{}): time jumps by ", line_of(csv, "x_up,"),
                                   line_of(moved, "1e6"))),
            std::string::npos)
      << w.err;
  EXPECT_NE(w.err.find("; its duration is not trusted"), std::string::npos) << w.err;
}

// Issue 27, item 6: the datasheet's S and O are not fitted, so they draw no warning on a good node; a
// warning of a method that fits is said once in compare's text (its last lines), not also on stderr.
TEST(Hardening, OnlyMethodsThatFitAreWarnedAndCompareSaysItOnce) {
  const auto good = run_calbench(fmt::format("compare {} --refs {}", kRec, kRefs));
  ASSERT_EQ(good.exit_code, 0) << good.err;
  EXPECT_EQ((good.out + good.err).find("the fit leaves"), std::string::npos) << good.out << good.err;
  const auto fitted = run_calbench(fmt::format("compare {} --refs {} --json", kRec, kRefs));
  ASSERT_EQ(fitted.exit_code, 0) << fitted.err;
  EXPECT_EQ(json::parse(fitted.out).value("warnings", json::array()).size(), 0u) << fitted.out.substr(0, 300);

  test::TempDir tmp;
  const auto bad = unfittable_rate_refs(tmp.path());
  const auto r = run_calbench(fmt::format("compare {} --refs {} --method linear", kRec, q(bad)));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err.find("the fit leaves"), std::string::npos) << r.err;
  const auto at = r.out.find("warning: linear gyroscope: the fit leaves ");
  EXPECT_NE(at, std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("warning: linear gyroscope: the fit leaves ", at + 1), std::string::npos) << r.out;
}

TEST(Hardening, AFitBeyondASaneResidualIsWarnedInCompareAndTheComparison) {
  test::TempDir tmp;
  const auto bad = unfittable_rate_refs(tmp.path());
  const auto r = run_calbench(fmt::format("compare {} --refs {} --method linear --json", kRec, q(bad)));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("warning: linear gyroscope: the fit leaves "), std::string::npos) << r.err;
  const auto j = json::parse(r.out);
  ASSERT_TRUE(j.contains("warnings")) << r.out.substr(0, 500);
  EXPECT_NE(
      j["warnings"][0].get<std::string>().find("°/s RMS on its own references (a calibration leaves below 5 °/s); "
                                               "check the references and the recording"),
      std::string::npos);
}

// --- outputs ---------------------------------------------------------------

TEST(Hardening, ExportToDevNullLeavesTheDeviceAndDashIsStandardOutput) {
  test::TempDir tmp;
  const auto cal = fitted(tmp) / "SIM0001.linear.calib.json";
  const auto r = run_calbench(fmt::format("export {} --format yaml -o /dev/null", q(cal)));
  EXPECT_EQ(r.exit_code, 0) << r.err;
  struct stat st {};
  ASSERT_EQ(::stat("/dev/null", &st), 0);
  EXPECT_TRUE(S_ISCHR(st.st_mode)) << "/dev/null was replaced by a regular file";
  const auto dash = run_calbench(fmt::format("export {} --format csv -o -", q(cal)));
  EXPECT_EQ(dash.exit_code, 0);
  EXPECT_EQ(dash.out.rfind("section,parameter,value\n", 0), 0u);
  EXPECT_FALSE(fs::exists(test::source_dir() / "-"));
  const auto apply = run_calbench(fmt::format("apply {} {} -o -", q(cal), kRec));
  EXPECT_EQ(apply.out.rfind("segment,t,ax_g,ay_g,az_g,gx_dps,gy_dps,gz_dps\n", 0), 0u);
  const auto html = run_calbench(fmt::format("report {} --html -", q(cal.parent_path())));
  EXPECT_EQ(html.exit_code, 0) << html.err;
  EXPECT_EQ(html.out.rfind("<!DOCTYPE html>", 0), 0u) << html.out.substr(0, 100);
  ASSERT_EQ(::stat("/dev/null", &st), 0);
  EXPECT_TRUE(S_ISCHR(st.st_mode));
}

TEST(Hardening, FitRefusesToReplaceCalibrationFilesWithoutForce) {
  test::TempDir tmp;
  const auto cal = fitted(tmp);
  const auto before = test::read_file(cal / "SIM0001.linear.calib.json");
  expect_error(run_calbench(fmt::format("fit {} --refs {} --method linear --out {}", kRec, kRefs, q(cal))), 1,
               fmt::format("{} exists; give --force to replace the calibration files in {}, or choose another --out",
                           (cal / "SIM0001.comparison.json").string(), cal.string()));
  EXPECT_EQ(test::read_file(cal / "SIM0001.linear.calib.json"), before);
  EXPECT_EQ(
      run_calbench(fmt::format("fit {} --refs {} --method linear --out {} --force", kRec, kRefs, q(cal))).exit_code, 0);
}

// --- the last resort -------------------------------------------------------------

TEST(Hardening, AnExceptionThatEscapesACommandIsAnInternalErrorWithExit70) {
  std::ostringstream captured;
  auto logger = std::make_shared<spdlog::logger>("guard", std::make_shared<spdlog::sinks::ostream_sink_mt>(captured));
  logger->set_pattern("%l: %v");
  auto previous = spdlog::default_logger();
  spdlog::set_default_logger(logger);
  const int rc = cli::run_guarded("fit", []() -> int { throw std::runtime_error("boom"); });
  const int oom = cli::run_guarded("stream", []() -> int { throw std::bad_alloc(); });
  spdlog::set_default_logger(previous);
  EXPECT_EQ(rc, 70);
  EXPECT_EQ(oom, 70);
  EXPECT_EQ(
      captured.str(),
      "error: internal error in `calbench fit`: boom; this is a bug in calbench, please report it with the command\n"
      "error: internal error in `calbench stream`: out of memory\n");
}

// --- one process per session, one per port -------------------------------------

namespace {

// A session interrupted after a few steps (kill -9), to be resumed.
fs::path interrupted_session(const test::TempDir& tmp, const std::string& name) {
  const auto dir = tmp.path() / name;
  const int pid = test::spawn_calbench(fmt::format("run full-short --sim 2 --out {}", q(dir)));
  for (int i = 0; i < 5000; ++i) {
    if (fs::exists(dir / "journal.jsonl") && journal_events(dir).size() >= 4) break;
    std::this_thread::sleep_for(1ms);
  }
  ::kill(pid, SIGKILL);
  test::wait_exit(pid);
  return dir;
}

void expect_each_step_once_and_one_finished(const fs::path& dir) {
  for (const auto& [event, n] : journal_events(dir)) {
    if (event.rfind("step_done ", 0) == 0 || event == "finished") {
      EXPECT_EQ(n, 1) << event;
    }
  }
  EXPECT_EQ(journal_events(dir)["finished"], 1);
}

}  // namespace

TEST(SessionLock, TwoResumesAtOnceOneProceedsTheOtherNamesTheHolder) {
  test::TempDir tmp;
  const auto dir = interrupted_session(tmp, "s");
  ASSERT_FALSE(journal_events(dir).count("finished"));
  const auto err_a = tmp.path() / "a.err", err_b = tmp.path() / "b.err";
  const int a = test::spawn_calbench(fmt::format("resume {}", q(dir)), "/dev/null", err_a.string());
  ASSERT_TRUE(wait_for_holder(dir / ".calbench.lock", a));
  const int b = test::spawn_calbench(fmt::format("resume {}", q(dir)), "/dev/null", err_b.string());
  const int rc_b = test::wait_exit(b);
  const int rc_a = test::wait_exit(a);
  EXPECT_EQ(rc_a, 0) << test::read_file(err_a);
  EXPECT_EQ(rc_b, 1);
  const std::string msg = test::read_file(err_b);
  EXPECT_EQ(msg.rfind(fmt::format("error: session {} is in use by another calbench (pid {} host ", dir.string(), a), 0),
            0u)
      << msg;
  EXPECT_NE(msg.find(" since 20"), std::string::npos) << msg;
  EXPECT_NE(msg.find("resume"), std::string::npos) << "the holder's command is named: " << msg;
  expect_each_step_once_and_one_finished(dir);
}

TEST(SessionLock, AResumeWhileTheRunGoesOnIsRefused) {
  test::TempDir tmp;
  const auto dir = tmp.path() / "s";
  const int run = test::spawn_calbench(fmt::format("run paper --sim 4 --out {}", q(dir)));
  ASSERT_TRUE(wait_for_holder(dir / ".calbench.lock", run));
  const auto r = run_calbench(fmt::format("resume {}", q(dir)));
  EXPECT_EQ(test::wait_exit(run), 0);
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_EQ(r.err.rfind(fmt::format("error: session {} is in use by another calbench (pid {} ", dir.string(), run), 0),
            0u)
      << r.err;
  expect_each_step_once_and_one_finished(dir);
}

TEST(SessionLock, KillingTheHolderFreesTheSessionAndLeftoversAreCleaned) {
  test::TempDir tmp;
  const auto dir = interrupted_session(tmp, "s");
  const int a = test::spawn_calbench(fmt::format("resume {}", q(dir)));
  ASSERT_TRUE(wait_for_holder(dir / ".calbench.lock", a));
  ::kill(a, SIGKILL);
  test::wait_exit(a);
  // A write the kill cut between its temporary file and the rename.
  fs::create_directories(dir / "captures" / "x_up");
  test::write_file(dir / "captures" / "x_up" / ".SIM0002.csv.Zz9Yy8", "half a capture");
  const auto r = run_calbench(fmt::format("resume {}", q(dir)));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("removed 1 temporary file an interrupted write left"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "captures" / "x_up" / ".SIM0002.csv.Zz9Yy8"));
  for (const auto& e : fs::recursive_directory_iterator(dir))
    EXPECT_FALSE(core::is_atomic_temp_file(e.path())) << e.path();
  expect_each_step_once_and_one_finished(dir);
}

TEST(PortLock, ASecondRunOnTheSamePortIsRefusedNamingThePort) {
  test::TempDir tmp;
  const auto bench_file = tmp.path() / "lab.yaml";
  test::write_file(bench_file,
                   "bench: lab\n"
                   "inclinometer: {profile: witmotion-wt901c-485, port: \"tcp://127.0.0.1:1\"}\n"
                   "turntable: {profile: oriental-az, port: \"tcp://127.0.0.1:2\"}\n");
  auto port = devices::modbus::parse_port("tcp://127.0.0.1:2");
  ASSERT_TRUE(port);
  ::setenv("CALBENCH_LOCK_DIR", tmp.path().c_str(), 1);
  // This process holds the turntable's port, as another run would.
  auto held = core::ProcessLock::acquire(bench::port_lock_path(*port), "port tcp://127.0.0.1:2");
  ASSERT_TRUE(held) << held.error().message;
  const auto r = run_calbench(fmt::format("run paper --bench {} --out {}", q(bench_file), q(tmp.path() / "s")));
  ::unsetenv("CALBENCH_LOCK_DIR");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(
      r.err.rfind(fmt::format("error: {}: turntable: port tcp://127.0.0.1:2 is in use by another calbench (pid {} ",
                              bench_file.string(), ::getpid()),
                  0),
      0u)
      << r.err;
  EXPECT_FALSE(fs::exists(tmp.path() / "s"));
}

TEST(Signals, SigtermEndsTheStepUnderWayAndTheSessionResumes) {
  test::TempDir tmp;
  const auto dir = tmp.path() / "s";
  const auto err = tmp.path() / "err";
  const int pid = test::spawn_calbench(fmt::format("run paper --sim 2 --out {}", q(dir)), "/dev/null", err.string());
  for (int i = 0; i < 5000; ++i) {
    if (fs::exists(dir / "journal.jsonl") && journal_events(dir).size() >= 8) break;
    std::this_thread::sleep_for(1ms);
  }
  ::kill(pid, SIGTERM);
  EXPECT_EQ(test::wait_exit(pid), 75);  // interrupted as asked (EX_TEMPFAIL), not an error
  const std::string text = test::read_file(err);
  EXPECT_NE(text.find("warning: interrupted"), std::string::npos) << text;
  EXPECT_NE(
      text.find("stopped as asked; the turntable is stopped; continue with `calbench resume " + dir.string() + "`"),
      std::string::npos)
      << text;
  const auto r = run_calbench(fmt::format("resume {}", q(dir)));
  EXPECT_EQ(r.exit_code, 0) << r.err;
  expect_each_step_once_and_one_finished(dir);
}

#if defined(__SANITIZE_ADDRESS__)
#define CALBENCH_UNDER_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define CALBENCH_UNDER_ASAN 1
#endif
#endif
#ifndef CALBENCH_UNDER_ASAN
#define CALBENCH_UNDER_ASAN 0
#endif

namespace {
// Peak resident memory since the last reset, in kB (/proc/self/status VmHWM).
long peak_rss_kb() {
  std::ifstream in("/proc/self/status");
  for (std::string line; std::getline(in, line);)
    if (line.rfind("VmHWM:", 0) == 0) return std::stol(line.substr(6));
  return -1;
}
void reset_peak_rss() {
  std::ofstream("/proc/self/clear_refs") << "5";
}
}  // namespace

#if CALBENCH_UNDER_ASAN
// The stream test below measures the program's memory. AddressSanitizer holds
// freed blocks back (a 256 MB quarantine by default), which would read as
// growth: in this binary it holds at most 16 MB, still enough to catch a
// use-after-free of the recent past.
extern "C" const char* __asan_default_options() {
  return "quarantine_size_mb=16";
}
#endif

TEST(StreamMemory, SixteenNodesForFiveSimulatedMinutesRunInConstantMemory) {
  test::TempDir tmp;
  auto clock = std::make_shared<core::VirtualClock>();
  auto nodes = devices::sim::make_sim_nodes(16, 5, [clock] { return clock->now_s(); });
  std::vector<std::unique_ptr<devices::nodes::NodeLink>> owned;
  std::vector<std::unique_ptr<devices::nodes::NodeStream>> streams;
  std::vector<devices::nodes::NodeStream*> links;
  for (auto& n : nodes) {
    owned.push_back(n->link());
    streams.push_back(std::make_unique<devices::nodes::UsbNodeStream>(*owned.back()));
    links.push_back(streams.back().get());
  }
  bench::StreamOptions o;
  o.rate_hz = 1000;
  o.seconds = 300;
  o.out = tmp.path() / "rec";
  reset_peak_rss();
  const long before = peak_rss_kb();
  auto r = bench::stream_to_folder(links, o, clock);
  const long peak = peak_rss_kb();
  ASSERT_TRUE(r) << r.error().message;
  std::size_t samples = 0;
  for (const auto& n : *r) {
    ASSERT_FALSE(n.error) << n.error->message;
    EXPECT_EQ(n.samples, 300000u) << n.serial;
    samples += n.samples;
    EXPECT_FALSE(fs::exists(n.journal)) << "the journal is removed once the CSV is written";
  }
  // Held in memory, 4.8 M samples would take ≥ 150 MB (a sample and its host time,
  // the CSV text); streamed through the journal the peak stays flat.
  std::cout << fmt::format("[stream] 16 nodes × 300 s × 1 kHz = {} samples: peak RSS {} kB → {} kB\n", samples, before,
                           peak);
  // Under AddressSanitizer every block carries redzones and freed ones wait in
  // its quarantine, so the flat line sits higher (62 MB measured); held in
  // memory the samples would still take several times that.
  const long limit_kb = CALBENCH_UNDER_ASAN ? 100 * 1024 : 40 * 1024;
  EXPECT_LT(peak - before, limit_kb) << "peak RSS grew by " << (peak - before) << " kB";
  // The CSV is the recording import format, one row per sample.
  const auto rows = test::shell(fmt::format("wc -l < '{}'", (o.out / "SIM0007.csv").string()));
  EXPECT_EQ(std::stoul(rows), 300001u);
}
