// Serial nodes in the run and the stream (issue 28): a bracket of USB, MAVLink and text nodes on
// the simulated bench calibrated against the simulated truth; the timing of each node recorded
// and shown; `calbench stream` of nodes on pseudo-terminals decoding exactly what they sent.
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <thread>

#include "bench/profiles.hpp"
#include "bench/run_session.hpp"
#include "bench/simulated_nodes.hpp"
#include "calib/recording.hpp"
#include "devices/sim/pty_serial_node.hpp"
#include "tests/held_out.hpp"
#include "tests/support.hpp"

using namespace calbench;
using nlohmann::json;
namespace fs = std::filesystem;

namespace {

std::vector<json> journal_of(const fs::path& dir) {
  std::vector<json> out;
  std::istringstream in(test::read_file(dir / "journal.jsonl"));
  for (std::string line; std::getline(in, line);)
    if (!line.empty()) out.push_back(json::parse(line));
  return out;
}

}  // namespace

// Issue 28, "must show": `run full-short` with 2 USB, 2 MAVLink and 2 text nodes in one bracket:
// every node PASS, and the serial nodes' tilt and rate errors against the truth within 1.5× of the
// USB nodes'. Each capture records how each node was timed, and run, the report and the summary
// say it.
TEST(SerialRun, AMixedBracketPassesAndItsSerialNodesAreAsGoodAsItsUsbOnes) {
  test::TempDir tmp;
  const auto dir = tmp.path() / "s";
  auto r = test::run_calbench(
      fmt::format("run full-short --sim 6 --sim-as usb:2,mavlink2:2,text-lines:2 --out '{}'", dir.string()));
  ASSERT_EQ(r.exit_code, 0) << r.err << r.out;
  const json summary = json::parse(test::read_file(dir / "summary.json"));
  ASSERT_EQ(summary["nodes"].size(), 6u);
  const std::vector<std::string> source = {"round-trip",    "round-trip",    "device-stamps",
                                           "device-stamps", "device-stamps", "device-stamps"};
  double usb_tilt = 0, usb_rate = 0, serial_tilt = 0, serial_rate = 0;
  for (std::size_t i = 0; i < 6; ++i) {
    const auto& n = summary["nodes"][i];
    const std::string serial = n["serial"];
    EXPECT_EQ(serial, fmt::format("SIM{:04}", i + 1));
    EXPECT_EQ(n["verdict"], "PASS") << serial;
    EXPECT_EQ(n["action"], "flash") << serial << ": " << n["why"];
    EXPECT_EQ(n["timing"]["source"], source[i]) << serial;
    // Round trips on a simulated USB node: its reply delays; stamps on a simulated line: its carry.
    EXPECT_LT(n["timing"]["error_s"].get<double>(), 1e-3) << serial;
    const auto cal = test::load_calibration(dir / (serial + ".calib.json"));
    const auto s = test::held_out_scores(cal, dir, serial, {"check_30"}, {"check_z_150"});
    std::cout << fmt::format("[serial-run] {} ({}): tilt {:.4f}° vs truth, rate {:.4f} % vs truth\n", serial, source[i],
                             s.tilt_rmse_deg, s.worst_rate_pct);
    auto& tilt = i < 2 ? usb_tilt : serial_tilt;
    auto& rate = i < 2 ? usb_rate : serial_rate;
    tilt = std::max(tilt, s.tilt_rmse_deg);
    rate = std::max(rate, s.worst_rate_pct);
  }
  EXPECT_LE(serial_tilt, 1.5 * usb_tilt) << "worst serial tilt error " << serial_tilt << "°, USB " << usb_tilt << "°";
  EXPECT_LE(serial_rate, 1.5 * usb_rate) << "worst serial rate error " << serial_rate << " %, USB " << usb_rate << " %";
  // The journal: every capture's timing per node.
  std::size_t captures = 0;
  for (const auto& e : journal_of(dir)) {
    if (!e.contains("stats")) continue;
    ++captures;
    for (std::size_t i = 0; i < 6; ++i) {
      const auto serial = fmt::format("SIM{:04}", i + 1);
      ASSERT_TRUE(e["stats"][serial].contains("timing")) << e.dump();
      EXPECT_EQ(e["stats"][serial]["timing"]["source"], source[i]);
    }
    // The text nodes (csv-imu) carry no temperature: none is recorded, and the limit on it is not
    // applicable rather than unmeasured.
    EXPECT_FALSE(e["stats"]["SIM0005"].contains("temperature_c"));
    EXPECT_TRUE(e["stats"]["SIM0001"].contains("temperature_c"));
  }
  EXPECT_GE(captures, 19u);
  const json cmp = json::parse(test::read_file(dir / "SIM0005.comparison.json"));
  bool temperature_checked = false;
  for (const auto& v : cmp["verdicts"])
    if (v["measurement"] == "temperature_c") {
      EXPECT_EQ(v["verdict"], "NOT APPLICABLE");
      temperature_checked = true;
    }
  EXPECT_TRUE(temperature_checked) << cmp["verdicts"].dump();
  // run said it; the report says it.
  EXPECT_NE(r.out.find("node SIM0003: PASS — flash SIM0003.calib.json"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("timed by its own stamps to ±"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("timed by clock round trips to ±"), std::string::npos) << r.out;
  auto rep = test::run_calbench(fmt::format("report '{}'", dir.string()));
  ASSERT_EQ(rep.exit_code, 0) << rep.err;
  EXPECT_NE(rep.out.find("timing: the node's own stamps on the host clock (one-way translation), estimated error ±"),
            std::string::npos)
      << rep.out;
  EXPECT_NE(rep.out.find("timing: host times by clock round trips (offset and drift), estimated error ±"),
            std::string::npos);
  // The manifest keeps the mix, so that a resume builds the same bracket.
  const json manifest = json::parse(test::read_file(dir / "manifest.json"));
  EXPECT_EQ(manifest["bench"]["mix"], "usb:2,mavlink-raw-imu:2,csv-imu:2");
}

// A node that sends no time is timed on arrival, and an interrupted run of serial nodes resumes
// on the same bracket to the same files.
TEST(SerialRun, AnUnstampedNodeIsTimedOnArrivalAndAResumedRunIsTheSame) {
  test::TempDir tmp;
  const auto whole = tmp.path() / "whole", cut = tmp.path() / "cut";
  const std::string nodes = "--sim 2 --sim-as mpu6050-i2cdevlib:1,witmotion-0x55:1 --seed 4";
  auto r = test::run_calbench(fmt::format("run full-short {} --out '{}'", nodes, whole.string()));
  ASSERT_EQ(r.exit_code, 0) << r.err << r.out;
  const json summary = json::parse(test::read_file(whole / "summary.json"));
  EXPECT_EQ(summary["nodes"][0]["timing"]["source"], "arrival");
  EXPECT_EQ(summary["nodes"][1]["timing"]["source"], "device-stamps");  // WitMotion's 0x50 time frame
  for (const auto& n : summary["nodes"]) EXPECT_EQ(n["verdict"], "PASS") << n.dump();
  // Arrival on a 38400-baud line: the spread of the arrivals about the node's steady rate.
  EXPECT_LT(summary["nodes"][0]["timing"]["error_s"].get<double>(), 5e-3);
  // Stopped before its tenth step, then resumed: the uninterrupted run's calibrations.
  bench::RunRequest req;
  req.procedure = "full-short";
  req.seed = 4;
  req.nodes = 2;
  req.sim_as = "mpu6050-i2cdevlib:1,witmotion-0x55:1";
  req.out = cut.string();
  {
    auto first = bench::start_run(req);
    ASSERT_TRUE(first) << first.error().message;
    std::size_t started = 0;
    const auto events = [&](const bench::RunEvent& e) { started += std::holds_alternative<bench::StepStarted>(e); };
    const auto stopped = bench::run_to_end(
        *first, events, [&] { return started == 10; }, {}, bench::StoreOptions{"none", "test"});
    ASSERT_EQ(stopped.end, bench::RunOutcome::End::interrupted) << stopped.message;
  }
  auto again = bench::prepare_resume(cut, nullptr);
  ASSERT_TRUE(again) << again.error().message;
  const auto resumed = bench::run_to_end(*again, {}, {}, {}, bench::StoreOptions{"none", "test"});
  ASSERT_EQ(resumed.end, bench::RunOutcome::End::finished) << resumed.message;
  for (const char* serial : {"SIM0001", "SIM0002"}) {
    const json a = json::parse(test::read_file(whole / (std::string(serial) + ".calib.json")));
    const json b = json::parse(test::read_file(cut / (std::string(serial) + ".calib.json")));
    EXPECT_EQ(a["accel"]["model"], b["accel"]["model"]) << serial;
    EXPECT_EQ(a["gyro"]["model"], b["gyro"]["model"]) << serial;
  }
}

TEST(SerialRun, SimulatedMixMistakesAreNamed) {
  struct Case {
    std::string text;
    int total;
    std::string message;
  };
  for (const auto& c : std::vector<Case>{
           {"usb:2,mavlink2:2", 3, "simulated nodes 'usb:2,mavlink2:2' name more nodes than the 3 asked for"},
           {"usb:1,mavlink2:1", 3, "simulated nodes 'usb:1,mavlink2:1' name 2 nodes, and 3 are asked for"},
           {"usb,mavlink2", 2, "simulated nodes 'usb,mavlink2': several kinds need a count each (usb:2,mavlink2:2)"},
           {"usb:2,mavlink2", 3,
            "simulated nodes 'usb:2,mavlink2': 'mavlink2' has no count (write KIND:COUNT, e.g. usb:2,mavlink2:2)"},
           {"usb:x", 1, "simulated nodes 'usb:x': 'x' is not a count of nodes (1 or more)"},
           {"usb:0", 1, "simulated nodes 'usb:0': '0' is not a count of nodes (1 or more)"},
           {"oriental-az", 1,
            "simulated nodes 'oriental-az': 'oriental-az' is not usb, text-lines, witmotion-0x55, "
            "mavlink2 or a node profile ("},
       }) {
    auto m = bench::parse_simulated_mix(c.text, c.total);
    ASSERT_FALSE(m) << c.text;
    EXPECT_EQ(m.error().message.substr(0, c.message.size()), c.message) << m.error().message;
  }
  auto all = bench::parse_simulated_mix("text-lines", 3);
  ASSERT_TRUE(all) << all.error().message;
  EXPECT_EQ(bench::to_string(*all), "csv-imu:3");
  EXPECT_EQ(bench::to_string(*bench::parse_simulated_mix("", 2)), "usb:2");
  // On the command line, where a technician meets them.
  auto r = test::run_calbench("run quick --sim 2 --sim-as usb:3 --out /nonexistent/x");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.err, "error: simulated nodes 'usb:3' name more nodes than the 2 asked for\n");
  auto n = test::run_calbench("nodes --sim-as mavlink2");
  EXPECT_EQ(n.exit_code, 1);
  EXPECT_NE(n.err.find("--sim-as names the kinds of --sim N's nodes: give --sim"), std::string::npos) << n.err;
  auto listed = test::run_calbench("nodes --sim 3 --sim-as usb:1,mavlink2:1,text-lines:1 --json");
  ASSERT_EQ(listed.exit_code, 0) << listed.err;
  const json j = json::parse(listed.out);
  ASSERT_EQ(j["nodes"].size(), 3u);
  EXPECT_EQ(j["nodes"][1]["model"], "mavlink-raw-imu");
  EXPECT_EQ(j["nodes"][1]["stream_rate_hz"], 1000.0);
  EXPECT_EQ(j["nodes"][2]["model"], "csv-imu");
  EXPECT_EQ(j["nodes"][2]["stream_rate_hz"], 100.0);
}

// Issue 28, "must show": `calbench stream` against nodes on pseudo-terminals — text at 115200
// baud and 100 Hz, WitMotion at 115200 and 200 Hz, MAVLink RAW_IMU at 921600 and 1 kHz — decodes
// every sample to exactly what was sent, and counts exactly the injected faults. The nodes start
// once calbench has their ports open, and go quiet after a known count: the stream is to take
// exactly what was sent that got through.
TEST(SerialStream, CalbenchStreamRecordsExactlyWhatEachFormatSentAndCountsItsFaults) {
  struct Case {
    const char* profile;
    int flip_every, garbage_every;
    double seconds;
  };
  const std::vector<Case> cases = {
      {"csv-imu", 17, 23, 2.0}, {"witmotion-wt901-0x55", 19, 29, 2.0}, {"mavlink-raw-imu", 101, 131, 2.0}};
  std::vector<std::unique_ptr<devices::sim::PtySerialNode>> ptys;
  std::vector<devices::nodes::serial::NodeProfile> profiles;
  std::string serial_nodes;
  for (std::size_t i = 0; i < cases.size(); ++i) {
    auto p = bench::load_node_profile(cases[i].profile);
    ASSERT_TRUE(p) << p.error().message;
    devices::sim::SimSerialNodeOptions o;
    o.profile = *p;
    o.truth = devices::sim::serial_node_truth(*p, 30 + i, fmt::format("LAB{:04}", i + 1));
    // Sample k (from 0) is flipped when k + 1 is a multiple of flip_every, and garbage follows it
    // when k + 1 is one of garbage_every. The node sends N samples, N − ⌊N/flip_every⌋ of them
    // readable — exactly the seconds × rate the stream takes — the last one readable and no
    // garbage after it, then goes quiet: nothing is left for the stream to find or leave.
    const auto wanted = static_cast<std::size_t>(std::llround(cases[i].seconds * p->rate_hz));
    std::size_t N = wanted;
    const auto f = static_cast<std::size_t>(cases[i].flip_every);
    while (N - N / f != wanted || N % f == 0) ++N;
    auto g = static_cast<std::size_t>(cases[i].garbage_every);
    while (N % g == 0) ++g;
    o.faults.flip_every = cases[i].flip_every;
    o.faults.garbage_every = static_cast<int>(g);
    // A text line of garbage (it reads as no line of the profile); bytes between binary frames.
    if (p->format == devices::nodes::serial::SerialFormat::text_lines) o.faults.garbage = {'#', 'o', 'k', '\r', '\n'};
    o.faults.quiet_after_s = (static_cast<double>(N) - 0.5) / p->rate_hz;
    auto n = devices::sim::PtySerialNode::open(o);
    ASSERT_TRUE(n) << n.error().message;
    serial_nodes +=
        fmt::format("    - {{port: {}, profile: {}, serial: LAB{:04}}}\n", (*n)->port(), cases[i].profile, i + 1);
    ptys.push_back(std::move(*n));
    profiles.push_back(*p);
  }
  test::TempDir tmp;
  const auto file = tmp.path() / "bench.yaml";
  test::write_file(file,
                   "bench: serial-lab\n"
                   "inclinometer: {profile: witmotion-wt901c-485, port: \"tcp://127.0.0.1:9\", unit: 0x50}\n"
                   "turntable: {profile: oriental-az, port: \"tcp://127.0.0.1:9\", unit: 1}\n"
                   "nodes:\n  serial:\n" +
                       serial_nodes);
  const auto out = tmp.path() / "rec";
  const auto stdout_file = tmp.path() / "stream.out";
  const int pid = test::spawn_calbench(
      fmt::format("stream --bench '{}' --seconds 2 --out '{}' --json", file.string(), out.string()),
      stdout_file.string(), (tmp.path() / "stream.err").string());
  // The nodes are powered up once the stream has begun: calbench opens every port, then creates each
  // node's journal, then begins the streams (what waited on a port before is dropped), at once.
  const auto t0 = std::chrono::steady_clock::now();
  for (std::size_t i = 0; i < cases.size(); ++i)
    while (!fs::exists(out / fmt::format(".LAB{:04}.journal", i + 1)) &&
           std::chrono::steady_clock::now() - t0 < std::chrono::seconds(20))
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // past the begin, however loaded the machine
  for (auto& n : ptys) n->start();
  const int status = test::wait_exit(pid);
  for (auto& n : ptys) n->stop();
  ASSERT_EQ(status, 0) << test::read_file(tmp.path() / "stream.err") << test::read_file(stdout_file);
  const json streamed = json::parse(test::read_file(stdout_file));
  ASSERT_EQ(streamed["nodes"].size(), cases.size());
  for (std::size_t i = 0; i < cases.size(); ++i) {
    const auto& p = profiles[i];
    const auto& sent = ptys[i]->node().sent();
    const auto& j = streamed["nodes"][i];
    auto rec = calib::parse_recording_csv(test::read_file(out / fmt::format("LAB{:04}.csv", i + 1)), "rec.csv");
    ASSERT_TRUE(rec) << rec.error().message;
    std::vector<const devices::sim::SimSerialNode::Sent*> good;
    std::size_t flipped = 0;
    for (const auto& s : sent)
      if (s.flipped)
        ++flipped;
      else
        good.push_back(&s);
    ASSERT_EQ(rec->rows.size(), good.size()) << p.model;
    EXPECT_EQ(j["samples"], good.size()) << p.model;
    for (std::size_t k = 0; k < good.size(); ++k) {
      const auto& row = rec->rows[k];
      for (int a = 0; a < 3; ++a) {
        ASSERT_EQ(row.acc[a], good[k]->sample.values[static_cast<std::size_t>(a)] * p.accel_scale)
            << p.model << " sample " << k;
        ASSERT_EQ(row.gyr[a], good[k]->sample.values[static_cast<std::size_t>(3 + a)] * p.gyro_scale)
            << p.model << " sample " << k;
      }
    }
    EXPECT_EQ(ptys[i]->node().dropped_by_line(), 0u) << p.model << ": its line carries it";
    const std::size_t garbage = ptys[i]->node().garbage_bytes();
    const std::size_t garbage_lines = garbage / 5;
    if (p.format == devices::nodes::serial::SerialFormat::text_lines) {
      EXPECT_EQ(j["unparsable_lines"], flipped + garbage_lines) << p.model;  // a '?' in a line, and "#ok"
      EXPECT_EQ(j["ignored_frames"], 1) << p.model;                          // the header
      EXPECT_EQ(j["skipped_bytes"], 0) << p.model;
    } else {
      EXPECT_EQ(j["crc_errors"], flipped) << p.model;
      EXPECT_EQ(j["missing"], flipped) << p.model;
      // The garbage, and the bytes of each flipped frame after its first (resynchronised past).
      EXPECT_GE(j["skipped_bytes"].get<std::size_t>(), garbage) << p.model;
      EXPECT_EQ(j["unparsable_lines"], 0) << p.model;
    }
    EXPECT_GT(flipped, 0u);
    EXPECT_GT(garbage, 0u);
    EXPECT_EQ(j["time_source"], "device-stamps") << p.model;
    std::cout << fmt::format(
        "[serial-stream] {}: {} samples as sent, {} flipped and {} garbage bytes injected; "
        "counted {} bad checksums, {} unparsable lines, {} bytes skipped\n",
        p.model, good.size(), flipped, garbage, j["crc_errors"].get<int>(), j["unparsable_lines"].get<int>(),
        j["skipped_bytes"].get<int>());
  }
}

// A bench file read only for its nodes (`nodes --bench`, `stream --bench`) needs no instruments: a
// technician checking a sketch has no inclinometer to name yet. A run of it still needs them.
TEST(SerialStream, ABenchFileOfNodesAloneIsStreamedAndARunOfItNamesWhatItLacks) {
  auto p = bench::load_node_profile("mavlink-raw-imu");
  ASSERT_TRUE(p) << p.error().message;
  auto node = devices::sim::PtySerialNode::open(devices::sim::bench_serial_node(*p, 0, 5));
  ASSERT_TRUE(node) << node.error().message;
  (*node)->start();
  test::TempDir tmp;
  const auto file = tmp.path() / "nodes.yaml";
  test::write_file(file, fmt::format("bench: sketch-desk\nnodes:\n  serial:\n    - {{port: {}, profile: "
                                     "mavlink-raw-imu, serial: FC0001}}\n",
                                     (*node)->port()));
  auto r = test::run_calbench(
      fmt::format("stream --bench '{}' --seconds 0.5 --out '{}' --json", file.string(), (tmp.path() / "rec").string()));
  ASSERT_EQ(r.exit_code, 0) << r.err << r.out;
  const json j = json::parse(r.out);
  ASSERT_EQ(j["nodes"].size(), 1u);
  EXPECT_EQ(j["nodes"][0]["serial"], "FC0001");
  EXPECT_EQ(j["nodes"][0]["samples"], 500);
  EXPECT_TRUE(fs::exists(tmp.path() / "rec" / "FC0001.csv"));
  auto run = test::run_calbench(fmt::format("run full-short --bench '{}' --yes --store none --out '{}'", file.string(),
                                            (tmp.path() / "s").string()));
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_EQ(run.err, fmt::format("error: {}:1: the bench file has no 'inclinometer'\n", file.string()));
  (*node)->stop();
}
