// calbench export: every format reads back to the same calibration, and the
// C header compiles (strict C99) and calibrates exactly as `calbench apply`.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cstdlib>
#include <sstream>

#include "calib/calibration_export.hpp"
#include "tests/support.hpp"

using namespace calbench;

namespace {

// The bundled recording fitted with every method, once.
const std::filesystem::path& fitted() {
  static test::TempDir* tmp = new test::TempDir();
  static const auto dir = [] {
    const auto src = test::source_dir() / "fixtures/recordings";
    auto r = test::run_calbench(fmt::format("fit '{}' --refs '{}' --out '{}'", (src / "SIM0001.csv").string(),
                                            (src / "SIM0001.refs.yaml").string(), (tmp->path() / "cal").string()));
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return tmp->path() / "cal";
  }();
  return dir;
}

const char* kMethods[] = {"datasheet", "linear", "newton", "piecewise3", "piecewise5", "piecewise7", "full"};

std::filesystem::path recording() {
  return test::source_dir() / "fixtures/recordings/SIM0001.csv";
}

}  // namespace

TEST(Export, JsonYamlAndCsvReadBackToTheSameCalibration) {
  test::TempDir tmp;
  for (const char* m : kMethods) {
    const auto cal = fitted() / fmt::format("SIM0001.{}.calib.json", m);
    const auto want = test::run_calbench(fmt::format("apply '{}' '{}'", cal.string(), recording().string()));
    ASSERT_EQ(want.exit_code, 0) << want.err;
    for (const char* format : {"json", "yaml", "csv"}) {
      const auto out = tmp.path() / fmt::format("{}.{}", m, format);
      auto e = test::run_calbench(fmt::format("export '{}' --format {} -o '{}'", cal.string(), format, out.string()));
      ASSERT_EQ(e.exit_code, 0) << e.err;
      auto got = test::run_calbench(fmt::format("apply '{}' '{}'", out.string(), recording().string()));
      ASSERT_EQ(got.exit_code, 0) << m << " " << format << ": " << got.err;
      EXPECT_EQ(got.out, want.out) << m << " " << format;  // the same models, number for number
    }
    // JSON and YAML keep everything: exported again as JSON they are the file itself.
    for (const char* format : {"json", "yaml"}) {
      auto back = test::run_calbench(
          fmt::format("export '{}' --format json", (tmp.path() / fmt::format("{}.{}", m, format)).string()));
      EXPECT_EQ(back.out, test::read_file(cal)) << m << " " << format;
    }
  }
}

TEST(Export, EditedExportsAreRefused) {
  test::TempDir tmp;
  const auto cal = fitted() / "SIM0001.linear.calib.json";
  for (const char* format : {"yaml", "csv"}) {
    const auto out = tmp.path() / fmt::format("x.{}", format);
    ASSERT_EQ(test::run_calbench(fmt::format("export '{}' --format {} -o '{}'", cal.string(), format, out.string()))
                  .exit_code,
              0);
    std::string t = test::read_file(out);
    // One digit of a sensitivity changed, as a hand edit would.
    const auto digit =
        t.find_first_of("123456789", t.find(format == std::string("csv") ? "accel,sensitivity[0]," : "sensitivity:"));
    ASSERT_NE(digit, std::string::npos);
    t[digit] = t[digit] == '9' ? '8' : static_cast<char>(t[digit] + 1);
    test::write_file(out, t);
    auto r = test::run_calbench(fmt::format("apply '{}' '{}'", out.string(), recording().string()));
    EXPECT_EQ(r.exit_code, 1) << format;
    EXPECT_NE(r.err.find(out.string()), std::string::npos) << r.err;
    EXPECT_TRUE(r.err.find("checksum mismatch") != std::string::npos ||
                r.err.find("do not match their SHA-256") != std::string::npos)
        << r.err;
  }
  // A CSV cut short.
  const auto csv = tmp.path() / "cut.csv";
  ASSERT_EQ(test::run_calbench(fmt::format("export '{}' --format csv -o '{}'", cal.string(), csv.string())).exit_code,
            0);
  std::string t = test::read_file(csv);
  test::write_file(csv, t.substr(0, t.size() / 2));
  auto r = test::run_calbench(fmt::format("export '{}' --format json", csv.string()));
  EXPECT_EQ(
      r.err,
      fmt::format("error: {}: no closing 'end,rows_sha256' row: the file is cut short or not a calbench CSV export\n",
                  csv.string()));
  auto bad = test::run_calbench(fmt::format("export '{}' --format toml", cal.string()));
  EXPECT_EQ(bad.err,
            "error: unknown export format 'toml' (json, yaml, csv, c-header, kalibr, openvins, px4, ardupilot, imu-tk, "
            "ros)\n");
  EXPECT_EQ(bad.exit_code, 2);  // a command line refused (issue 27: `--format c_header` exited 1)
  bad = test::run_calbench(fmt::format("export '{}' --format c_header", cal.string()));
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_EQ(bad.err,
            "error: unknown export format 'c_header' (json, yaml, csv, c-header, kalibr, openvins, px4, ardupilot, "
            "imu-tk, ros)\n");
  bad = test::run_calbench("calibration SIM0001 --format c_header --store none");
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_EQ(bad.err, "error: unknown export format 'c_header' (json, yaml, csv, c-header)\n");
  auto missing = test::run_calbench(fmt::format("export '{}'", (tmp.path() / "none.json").string()));
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_NE(missing.err.find((tmp.path() / "none.json").string()), std::string::npos) << missing.err;
}

TEST(Export, TheCHeaderCompilesAndCalibratesLikeApply) {
  test::TempDir tmp;
  // A firmware-like program: raw counts in, calibrated values out, through the header only.
  test::write_file(tmp.path() / "main.c", R"(#include <stdio.h>
#include "calibration.h"
int main(void) {
  char line[512];
  double r[6];
  CALBENCH_REAL raw[3], out[3];
  int i;
  printf("%s %s %s\n", calbench_sim0001.serial, calbench_sim0001.method, calbench_sim0001.checksum);
  while (fgets(line, sizeof line, stdin)) {
    if (sscanf(line, "%lf %lf %lf %lf %lf %lf", &r[0], &r[1], &r[2], &r[3], &r[4], &r[5]) != 6) continue;
    for (i = 0; i < 3; ++i) raw[i] = (CALBENCH_REAL)r[i];
    if (calbench_apply(&calbench_sim0001.accel, raw, 25, out) == 0) printf("%.9g %.9g %.9g", (double)out[0], (double)out[1], (double)out[2]);
    for (i = 0; i < 3; ++i) raw[i] = (CALBENCH_REAL)r[3 + i];
    if (calbench_apply(&calbench_sim0001.gyro, raw, 25, out) == 0) printf(" %.9g %.9g %.9g", (double)out[0], (double)out[1], (double)out[2]);
    printf("\n");
  }
  return 0;
}
)");
  // The recording's raw counts, one row a line.
  std::string raw;
  {
    std::istringstream in(test::read_file(recording()));
    std::string line;
    std::getline(in, line);
    while (std::getline(in, line)) {
      std::vector<std::string> c;
      std::istringstream cells(line);
      for (std::string x; std::getline(cells, x, ',');) c.push_back(x);
      raw += fmt::format("{} {} {} {} {} {}\n", c[2], c[3], c[4], c[5], c[6], c[7]);
    }
  }
  test::write_file(tmp.path() / "raw.txt", raw);
  for (const char* m : kMethods) {
    const auto cal = fitted() / fmt::format("SIM0001.{}.calib.json", m);
    ASSERT_EQ(test::run_calbench(fmt::format("export '{}' --format c-header -o '{}'", cal.string(),
                                             (tmp.path() / "calibration.h").string()))
                  .exit_code,
              0);
    const auto want =
        test::csv_numbers(test::run_calbench(fmt::format("apply '{}' '{}'", cal.string(), recording().string())).out);
    for (const char* real : {"double", "float"}) {
      const auto exe = tmp.path() / fmt::format("fw_{}_{}", m, real);
      const std::string cc = fmt::format(
          "cc -std=c99 -pedantic -Wall -Wextra -Werror -Wconversion -Wno-sign-conversion "
          "-DCALBENCH_REAL={} -I'{}' '{}' -o '{}' 2>&1",
          real, tmp.path().string(), (tmp.path() / "main.c").string(), exe.string());
      int rc = -1;
      const std::string log = test::shell(cc, &rc);
      ASSERT_EQ(rc, 0) << m << " " << real << ":\n" << log;
      const std::string out =
          test::shell(fmt::format("'{}' < '{}'", exe.string(), (tmp.path() / "raw.txt").string()), &rc);
      ASSERT_EQ(rc, 0);
      std::istringstream lines(out);
      std::string head;
      std::getline(lines, head);
      const auto file = test::read_file(cal);
      const auto sum = file.substr(file.find("\"checksum\": \"") + 13, 71);
      const std::string method =
          std::string(m).rfind("piecewise", 0) == 0 ? "piecewise:" + std::string(m).substr(9) : m;
      EXPECT_EQ(head, fmt::format("SIM0001 {} {}", method, sum));
      std::size_t row = 0;
      double worst = 0;
      for (std::string line; std::getline(lines, line); ++row) {
        std::istringstream v(line);
        ASSERT_LT(row, want.size());
        for (std::size_t k = 0; k < want[row].size(); ++k) {
          double x = NAN;
          if (!(v >> x)) break;
          if (std::isnan(want[row][k])) continue;
          worst = std::max(worst, std::abs(x - want[row][k]) / std::max(1.0, std::abs(want[row][k])));
        }
      }
      EXPECT_EQ(row, want.size()) << m;
      // double: what apply computes (printed to 9 digits); float: to float's precision (an offset
      // near 2048 counts is held to 1.2e-4 counts, 4e-5 °/s at 2.73 counts per °/s).
      EXPECT_LT(worst, std::string(real) == "double" ? 2e-8 : 1e-4) << m << " " << real;
    }
  }
}

TEST(Export, CHeaderEscapesTheSerial) {
  calib::CalibrationFile f;
  f.serial = std::string("N\"1\\*/?") + "?=\n";
  f.method = "linear";
  f.accel = calib::SensorCalibration{"linear", calib::PerAxisLinear{}, std::nullopt, std::nullopt};
  const auto h = calib::export_calibration(f, calib::ExportFormat::c_header);
  EXPECT_NE(h.find(R"("N\"1\\*/\077\077=\012")"), std::string::npos) << h.substr(0, 400);
  EXPECT_EQ(h.find(std::string("*/?") + "?"), std::string::npos);  // cannot end the comment or form a trigraph
}
