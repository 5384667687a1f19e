// A thermal calibration as a technician meets it: `apply` uses each row's
// temperature (or --temperature), clamps outside the fitted range and says
// so, refuses a recording without temperatures; every export reads back to
// the same file, and the C header's calbench_apply takes the temperature and
// calibrates as `apply` does.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "calib/calibration_file.hpp"
#include "calib/methods.hpp"
#include "calib/node_fit.hpp"
#include "devices/sim/synthetic_recording.hpp"
#include "tests/support.hpp"

using namespace calbench;
using nlohmann::json;

namespace {

struct ThermalFiles {
  test::TempDir tmp;
  std::filesystem::path calibration, recording, without_temperature;
};

// A node with temperature coefficients recorded at 10, 25, 35 and 45 °C, fitted with thermal-full.
const ThermalFiles& files() {
  static ThermalFiles* f = [] {
    auto* out = new ThermalFiles();
    auto truth = devices::sim::paper_node(7);
    devices::sim::draw_thermal(truth, 7, false);
    std::vector<devices::sim::SegmentPlan> fit;
    for (const auto& s : devices::sim::paper_protocol(1.0))
      if (s.use == calib::SegmentUse::fit && s.kind != calib::ReferenceKind::rotation) fit.push_back(s);
    const auto synth = devices::sim::synthesize(truth, devices::sim::at_temperatures(fit, {10, 25, 35, 45}));
    auto obs = calib::observe(synth.recording, synth.references);
    EXPECT_TRUE(obs) << obs.error().message;
    const auto node = calib::fit_node(*obs, truth.info(), {*calib::parse_method("thermal-full")});
    const auto cal = calib::make_calibration(node, node.methods[0], "2026-12-21T00:00:00Z", json::object());
    out->calibration = out->tmp.path() / "SIM0001.thermal-full.calib.json";
    test::write_file(out->calibration, calib::to_text(cal));
    // A recording made from 0 to 55 °C: beyond the fitted range at both ends.
    std::vector<devices::sim::SegmentPlan> some(fit.begin(), fit.begin() + 8);
    const auto wide = devices::sim::synthesize(truth, devices::sim::at_temperatures(some, {0, 20, 55}));
    std::ostringstream csv;
    calib::write_recording_csv(csv, wide.recording);
    out->recording = out->tmp.path() / "wide.csv";
    test::write_file(out->recording, csv.str());
    auto plain = wide.recording;
    plain.has_temp = false;
    std::ostringstream csv2;
    calib::write_recording_csv(csv2, plain);
    out->without_temperature = out->tmp.path() / "plain.csv";
    test::write_file(out->without_temperature, csv2.str());
    return out;
  }();
  return *f;
}

}  // namespace

TEST(ThermalFiles, ApplyUsesEachRowsTemperatureAndSaysWhatItClamped) {
  const auto& f = files();
  const auto out = f.tmp.path() / "applied.csv";
  auto r = test::run_calbench(
      fmt::format("apply '{}' '{}' -o '{}' --json", f.calibration.string(), f.recording.string(), out.string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // 8 segments at 0 °C and 8 at 55 °C are outside 10..45 °C; the 20 °C ones are not.
  const auto j = json::parse(r.out);
  const std::size_t rows = j["rows"].get<std::size_t>();
  EXPECT_EQ(j["clamped_rows"].get<std::size_t>(), rows * 2 / 3);
  EXPECT_NE(r.err.find(fmt::format("warning: {} of {} rows are outside 10.0..45.0 °C, the range accel thermal-full, "
                                   "gyro thermal-full was fitted on: their temperature was clamped to it",
                                   rows * 2 / 3, rows)),
            std::string::npos)
      << r.err;
  // Without a temperature column: refused, unless the temperature is given.
  auto none =
      test::run_calbench(fmt::format("apply '{}' '{}'", f.calibration.string(), f.without_temperature.string()));
  EXPECT_EQ(none.exit_code, 1);
  EXPECT_EQ(none.err, fmt::format("error: {} is a thermal calibration (accel thermal-full, gyro thermal-full) and {} "
                                  "has no temperature column (temp_c): give --temperature C, the temperature the "
                                  "recording was made at\n",
                                  f.calibration.string(), f.without_temperature.string()));
  auto given = test::run_calbench(
      fmt::format("apply '{}' '{}' --temperature 20", f.calibration.string(), f.without_temperature.string()));
  ASSERT_EQ(given.exit_code, 0) << given.err;
  // At 20 °C for every row: the 20 °C segment's rows match the run with the column.
  const auto with_column = test::csv_numbers(test::read_file(out)), at_20 = test::csv_numbers(given.out);
  ASSERT_EQ(with_column.size(), at_20.size());
  const std::size_t third = with_column.size() / 3;
  for (std::size_t k = third; k < 2 * third; ++k) EXPECT_EQ(with_column[k], at_20[k]) << "row " << k;
  EXPECT_NE(with_column[0], at_20[0]);
  auto silly = test::run_calbench(
      fmt::format("apply '{}' '{}' --temperature 900", f.calibration.string(), f.without_temperature.string()));
  EXPECT_NE(silly.exit_code, 0);
  EXPECT_NE(silly.err.find("--temperature: Value 900 not in range -100"), std::string::npos) << silly.err;
}

TEST(ThermalFiles, EveryExportReadsBackToTheSameFile) {
  const auto& f = files();
  const std::string original = test::read_file(f.calibration);
  for (const char* format : {"json", "yaml"}) {
    const auto exported = f.tmp.path() / fmt::format("export.{}", format);
    ASSERT_EQ(test::run_calbench(
                  fmt::format("export '{}' --format {} -o '{}'", f.calibration.string(), format, exported.string()))
                  .exit_code,
              0);
    auto back = test::run_calbench(fmt::format("export '{}' --format json", exported.string()));
    ASSERT_EQ(back.exit_code, 0) << back.err;
    EXPECT_EQ(back.out, original) << format;
  }
  // CSV keeps the models and the temperature correction (not the fit's details): applied, the same numbers.
  const auto csv = f.tmp.path() / "export.csv";
  ASSERT_EQ(test::run_calbench(fmt::format("export '{}' --format csv -o '{}'", f.calibration.string(), csv.string()))
                .exit_code,
            0);
  EXPECT_NE(test::read_file(csv).find("accel,thermal.reference_c,25"), std::string::npos);
  auto a = test::run_calbench(fmt::format("apply '{}' '{}'", f.calibration.string(), f.recording.string()));
  auto b = test::run_calbench(fmt::format("apply '{}' '{}'", csv.string(), f.recording.string()));
  ASSERT_EQ(b.exit_code, 0) << b.err;
  EXPECT_EQ(a.out, b.out);
}

TEST(ThermalFiles, TheCHeadersApplyTakesTheTemperature) {
  const auto& f = files();
  const auto dir = f.tmp.path() / "fw";
  std::filesystem::create_directories(dir);
  ASSERT_EQ(test::run_calbench(fmt::format("export '{}' --format c-header --symbol node -o '{}'",
                                           f.calibration.string(), (dir / "calibration.h").string()))
                .exit_code,
            0);
  test::write_file(dir / "main.c", R"(#include <stdio.h>
#include "calibration.h"
int main(void) {
  char line[512];
  double r[7];
  CALBENCH_REAL raw[3], out[3];
  int i;
  while (fgets(line, sizeof line, stdin)) {
    if (sscanf(line, "%lf %lf %lf %lf %lf %lf %lf", &r[0], &r[1], &r[2], &r[3], &r[4], &r[5], &r[6]) != 7) continue;
    for (i = 0; i < 3; ++i) raw[i] = (CALBENCH_REAL)r[i];
    if (calbench_apply(&node.accel, raw, (CALBENCH_REAL)r[6], out) == 0) printf("%.9g %.9g %.9g", (double)out[0], (double)out[1], (double)out[2]);
    for (i = 0; i < 3; ++i) raw[i] = (CALBENCH_REAL)r[3 + i];
    if (calbench_apply(&node.gyro, raw, (CALBENCH_REAL)r[6], out) == 0) printf(" %.9g %.9g %.9g", (double)out[0], (double)out[1], (double)out[2]);
    printf("\n");
  }
  return 0;
}
)");
  // The recording's counts and temperature, one row a line.
  std::string raw;
  {
    std::istringstream in(test::read_file(f.recording));
    std::string line;
    std::getline(in, line);
    while (std::getline(in, line)) {
      std::vector<std::string> c;
      std::istringstream cells(line);
      for (std::string x; std::getline(cells, x, ',');) c.push_back(x);
      raw += fmt::format("{} {} {} {} {} {} {}\n", c[2], c[3], c[4], c[5], c[6], c[7], c[8]);
    }
  }
  test::write_file(dir / "raw.txt", raw);
  const auto want = test::csv_numbers(
      test::run_calbench(fmt::format("apply '{}' '{}'", f.calibration.string(), f.recording.string())).out);
  int rc = -1;
  const std::string log = test::shell(
      fmt::format(
          "cc -std=c99 -pedantic -Wall -Wextra -Werror -Wconversion -Wno-sign-conversion -DCALBENCH_REAL=double "
          "-I'{0}' '{0}/main.c' -o '{0}/fw' 2>&1",
          dir.string()),
      &rc);
  ASSERT_EQ(rc, 0) << log;
  const std::string out = test::shell(fmt::format("'{0}/fw' < '{0}/raw.txt'", dir.string()), &rc);
  ASSERT_EQ(rc, 0);
  std::istringstream lines(out);
  std::size_t row = 0;
  double worst = 0;
  for (std::string line; std::getline(lines, line); ++row) {
    std::istringstream v(line);
    ASSERT_LT(row, want.size());
    for (const double w : want[row]) {
      double x = NAN;
      ASSERT_TRUE(v >> x);
      worst = std::max(worst, std::abs(x - w) / std::max(1.0, std::abs(w)));
    }
  }
  EXPECT_EQ(row, want.size());
  EXPECT_LT(worst, 2e-8);
}
