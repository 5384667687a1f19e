// calbench export for the tools downstream (Kalibr, OpenVINS, PX4, ArduPilot,
// imu_tk, ROS). Each tool's formula is written here from its own source or
// documentation — not from calbench's code — and applied to a session's raw
// captures: it must give calbench's projected result to 1e-9. What a tool
// cannot hold is said and measured; a value beyond its limits is refused.
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <Eigen/Dense>
#include <cmath>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>

#include "bench/export_sources.hpp"
#include "bench/inputs.hpp"
#include "calib/target_files.hpp"
#include "calib/target_projection.hpp"
#include "tests/support.hpp"

using namespace calbench;
namespace fs = std::filesystem;

namespace {

constexpr double kG = 9.80665;
constexpr double kRad = 3.14159265358979323846 / 180.0;

// Sessions on the simulated bench, made once: two nodes through full-short, one through thermal.
const fs::path& sessions() {
  static test::TempDir* tmp = new test::TempDir();
  static const fs::path dir = [] {
    auto r = test::run_calbench(
        fmt::format("run full-short --nodes 2 --rate 50 --seed 4 --out '{}'", (tmp->path() / "short").string()));
    EXPECT_EQ(r.exit_code, 0) << r.err;
    r = test::run_calbench(
        fmt::format("run thermal --nodes 1 --seed 2 --out '{}'", (tmp->path() / "thermal").string()));
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return tmp->path();
  }();
  return dir;
}

fs::path short_session() {
  return sessions() / "short";
}
fs::path thermal_session() {
  return sessions() / "thermal";
}

Eigen::Matrix3d matrix(const YAML::Node& n) {
  Eigen::Matrix3d m;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m(r, c) = n[r][c].as<double>();
  return m;
}
Eigen::Vector3d vec(const YAML::Node& n) {
  return {n[0].as<double>(), n[1].as<double>(), n[2].as<double>()};
}
YAML::Node load(const fs::path& p) {
  std::string text = test::read_file(p);
  if (text.rfind("%YAML:", 0) == 0) text = text.substr(text.find('\n') + 1);  // OpenCV's directive
  return YAML::Load(text);
}

// The node's datasheet as the session's manifest recorded it: the driver's conversion.
struct Conversion {
  Eigen::Vector3d zero, per_unit;
  double si;
  Eigen::Vector3d operator()(const Eigen::Vector3d& counts) const {
    return (counts - zero).cwiseQuotient(per_unit) * si;
  }
};
Conversion manifest_conversion(const fs::path& session, const std::string& serial, const std::string& sensor) {
  const auto m = nlohmann::json::parse(test::read_file(session / "manifest.json"));
  for (const auto& n : m["nodes"])
    if (n["serial"] == serial) {
      const auto& d = n["datasheet"][sensor];
      auto v3 = [](const nlohmann::json& j) {
        return j.is_array() ? Eigen::Vector3d(j[0], j[1], j[2]) : Eigen::Vector3d::Constant(j.get<double>());
      };
      return {v3(d["offset"]), v3(d["sensitivity"]), sensor == "accel" ? kG : kRad};
    }
  ADD_FAILURE() << serial << " not in " << session;
  return {};
}
// The input conversion a kalibr/openvins/ros file carries in its calbench block.
Conversion block_conversion(const YAML::Node& cb, const std::string& key) {
  return {vec(cb[key]["zero"]), vec(cb[key]["counts_per_unit"]), cb[key]["si_per_unit"].as<double>()};
}

// "NAME VALUE" (ArduPilot) or "1 1 NAME VALUE TYPE" (QGroundControl) lines.
std::map<std::string, double> parameters(const fs::path& p) {
  std::map<std::string, double> out;
  std::istringstream in(test::read_file(p));
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream f(line);
    std::vector<std::string> w;
    for (std::string s; f >> s;) w.push_back(s);
    if (w.size() == 2) out[w[0]] = std::stod(w[1]);
    if (w.size() == 5) out[w[2]] = std::stod(w[3]);
  }
  return out;
}

struct Projected {
  bench::ExportSource src;
  calib::Projection p;
};
Projected project(const fs::path& calfile, calib::Target target, calib::ProjectionOptions o = {}) {
  auto src = bench::export_source_for_file(calfile, nullptr);
  EXPECT_TRUE(src) << (src ? "" : src.error().message);
  auto p =
      calib::project(src->file, target, bench::projection_options(*src, o), src->captures ? &*src->captures : nullptr);
  EXPECT_TRUE(p) << (p ? "" : p.error().message);
  return {std::move(*src), std::move(*p)};
}

// The tool's formula and calbench's projected result agree on every raw sample of the captures.
template <typename Formula>
void expect_formula(const Projected& x, calib::Sensor sensor, Formula formula, const std::string& what) {
  const auto& t = sensor == calib::Sensor::accel ? x.p.accel : x.p.gyro;
  ASSERT_TRUE(t) << what;
  ASSERT_TRUE(x.src.captures) << what;
  double worst = 0;
  std::size_t n = 0;
  for (const auto& seg : x.src.captures->segments) {
    const auto& v = sensor == calib::Sensor::accel ? seg.acc : seg.gyr;
    for (std::size_t k = 0; k < v.size(); ++k, ++n) {
      const double temp = k < seg.temp.size() ? seg.temp[k] : 25;
      worst = std::max(worst, (formula(v[k], temp) - t->value(v[k], temp)).cwiseAbs().maxCoeff());
    }
  }
  EXPECT_GT(n, 1000u) << what;
  EXPECT_LT(worst, 1e-9) << what << ": worst difference over " << n << " samples";
}

calib::Target target(const char* name) {
  return *calib::parse_target(name);
}

}  // namespace

TEST(ToolExports, KalibrsAndOpenVinsFormulasGiveTheProjection) {
  test::TempDir tmp;
  const auto cal = short_session() / "SIM0002.calib.json";
  for (const char* format : {"kalibr", "openvins"}) {
    auto r = test::run_calbench(
        fmt::format("export '{}' --format {} --out '{}'", cal.string(), format, tmp.path().string()));
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const bool ov = std::string(format) == "openvins";
    const auto file = tmp.path() / (ov ? "SIM0002.kalibr_imu_chain.yaml" : "SIM0002.imu.yaml");
    const YAML::Node imu0 = load(file)["imu0"];
    const Conversion ca = block_conversion(imu0["calbench"], "accel_input");
    const Conversion cg = block_conversion(imu0["calbench"], "gyro_input");
    const auto x = project(cal, target(format));
    if (ov) {
      // OpenVINS (VioManagerOptions.h, propagation docs): a_I = R_ACCtoIMU·Da·a_m, ω_I = R_GYROtoIMU·Dw·(ω_m − Tg·a_I),
      // Da = Ta⁻¹, Dw = Tw⁻¹, R_XtoIMU = R_IMUtoXᵀ; the kalibr model keeps the lower triangles.
      const Eigen::Matrix3d Ta = matrix(imu0["Ta"]), Tw = matrix(imu0["Tw"]), Tg = matrix(imu0["Tg"]);
      const Eigen::Matrix3d Ra = matrix(imu0["R_IMUtoACC"]).transpose(), Rg = matrix(imu0["R_IMUtoGYRO"]).transpose();
      EXPECT_EQ(imu0["model"].as<std::string>(), "kalibr");
      EXPECT_TRUE(Ta.isLowerTriangular(0)) << Ta;
      EXPECT_TRUE(Tw.isLowerTriangular(0)) << Tw;
      EXPECT_TRUE(Ra.isIdentity(0));
      expect_formula(
          x, calib::Sensor::accel, [&](auto v, double) { return Eigen::Vector3d(Ra * Ta.inverse() * ca(v)); },
          "openvins accel");
      // ω needs a_I: take the accelerometer's zero-g (Tg is zero, which the file shows).
      EXPECT_TRUE(Tg.isZero(0));
      expect_formula(
          x, calib::Sensor::gyro, [&](auto v, double) { return Eigen::Vector3d(Rg * Tw.inverse() * cg(v)); },
          "openvins gyro");
    } else {
      // Kalibr (IccSensors.py, ScaledMisalignedImu): a_m = M_a·a_i + b_a, ω_m = M_g·C_gyro_i·ω_i + A·C_gyro_i·a_i +
      // b_g; the biases are Kalibr's online estimates (the file's input conversion already removed calbench's).
      EXPECT_EQ(imu0["model"].as<std::string>(), "scale-misalignment");
      const Eigen::Matrix3d Ma = matrix(imu0["accelerometers"]["M"]), Mg = matrix(imu0["gyroscopes"]["M"]);
      const Eigen::Matrix3d C = matrix(imu0["gyroscopes"]["C_gyro_i"]), A = matrix(imu0["gyroscopes"]["A"]);
      EXPECT_TRUE(Ma.isLowerTriangular(0)) << Ma;
      EXPECT_TRUE(Mg.isLowerTriangular(0)) << Mg;
      EXPECT_NEAR((C * C.transpose() - Eigen::Matrix3d::Identity()).norm(), 0, 1e-12);
      EXPECT_NEAR(C.determinant(), 1, 1e-12);
      EXPECT_TRUE(A.isZero(0));
      expect_formula(
          x, calib::Sensor::accel, [&](auto v, double) { return Eigen::Vector3d(Ma.inverse() * ca(v)); },
          "kalibr accel");
      expect_formula(
          x, calib::Sensor::gyro, [&](auto v, double) { return Eigen::Vector3d((Mg * C).inverse() * cg(v)); },
          "kalibr gyro");
      // T_i_b holds the frame: calbench's frame b into the IMU frame i, a rotation.
      Eigen::Matrix3d Cib;
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) Cib(r, c) = imu0["T_i_b"][r][c].as<double>();
      EXPECT_NEAR((Cib * Cib.transpose() - Eigen::Matrix3d::Identity()).norm(), 0, 1e-12);
      EXPECT_NEAR((Cib - x.p.rotation.transpose()).norm(), 0, 1e-15);
      // The noise fields are left out, and the file says so.
      EXPECT_FALSE(imu0["accelerometer_noise_density"]);
      EXPECT_NE(test::read_file(file).find("no noise characterisation"), std::string::npos);
    }
    // Nothing but the non-linear terms is lost: the gyroscope (linear) scores exactly as calbench's.
    for (const auto& l : x.p.loss)
      if (l.sensor == calib::Sensor::gyro) {
        EXPECT_NEAR(l.target, l.calbench, 1e-9);
      }
  }
}

TEST(ToolExports, Px4AndArduPilotFormulasGiveTheProjectionWithTemperature) {
  test::TempDir tmp;
  const auto cal = thermal_session() / "SIM0001.thermal-bias.calib.json";
  const Conversion ca = manifest_conversion(thermal_session(), "SIM0001", "accel");
  const Conversion cg = manifest_conversion(thermal_session(), "SIM0001", "gyro");
  const char* axis = "XYZ";
  {
    auto r =
        test::run_calbench(fmt::format("export '{}' --format px4 --imu-index 1 --accel-id 1310988 --gyro-id "
                                       "1310989 -o '{}'",
                                       cal.string(), (tmp.path() / "p.params").string()));
    ASSERT_EQ(r.exit_code, 0) << r.err;
    auto P = parameters(tmp.path() / "p.params");
    EXPECT_EQ(P.at("CAL_ACC1_ID"), 1310988);
    EXPECT_EQ(P.at("TC_G1_ID"), 1310989);
    calib::ProjectionOptions o;
    o.imu_index = 1;
    const auto x = project(cal, calib::Target::px4, o);
    // PX4 (TemperatureCompensation, Calibration::Accelerometer::Correct):
    //   offset_i = Σ_k TC_A1_Xk_i · dT^k, dT = clamp(T, TMIN, TMAX) − TREF; a = (raw − offset − CAL_OFF) ∘ CAL_SCALE.
    auto thermal = [&](const std::string& s, int i, double T) {
      const double dT =
          std::clamp(T, P.at("TC_" + s + "1_TMIN"), P.at("TC_" + s + "1_TMAX")) - P.at("TC_" + s + "1_TREF");
      double off = 0;
      for (int k = 0; k <= 3; ++k) off += P.at(fmt::format("TC_{}1_X{}_{}", s, k, i)) * std::pow(dT, k);
      return off;
    };
    expect_formula(
        x, calib::Sensor::accel,
        [&](auto v, double T) {
          const Eigen::Vector3d m = ca(v);
          Eigen::Vector3d a;
          for (int i = 0; i < 3; ++i)
            a[i] = (m[i] - thermal("A", i, T) - P.at(fmt::format("CAL_ACC1_{}OFF", axis[i]))) *
                   P.at(fmt::format("CAL_ACC1_{}SCALE", axis[i]));
          return a;
        },
        "px4 accel");
    expect_formula(
        x, calib::Sensor::gyro,
        [&](auto v, double T) {
          const Eigen::Vector3d m = cg(v);
          Eigen::Vector3d w;
          for (int i = 0; i < 3; ++i) w[i] = m[i] - thermal("G", i, T) - P.at(fmt::format("CAL_GYRO1_{}OFF", axis[i]));
          return w;
        },
        "px4 gyro");
    EXPECT_EQ(P.count("CAL_GYRO1_XSCALE"), 0u);  // PX4 has no gyroscope scale
  }
  {
    auto r = test::run_calbench(
        fmt::format("export '{}' --format ardupilot -o '{}'", cal.string(), (tmp.path() / "a.parm").string()));
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const std::string text = test::read_file(tmp.path() / "a.parm");
    EXPECT_NE(text.find("ArduPilot 4.1 and later"), std::string::npos);
    auto P = parameters(tmp.path() / "a.parm");
    const auto x = project(cal, calib::Target::ardupilot);
    // ArduPilot (AP_InertialSensor_tempcal.cpp, _rotate_and_correct_accel): with T and caltemp clamped to
    // [TMIN, TMAX] and tmid their mean, v −= P(T − tmid) − P(caltemp − tmid), P(x) = (c1 + (c2 + c3·x)·x)·x·1e-6;
    // then accel −= INS_ACCOFFS, accel ∘= INS_ACCSCAL; gyro −= INS_GYROFFS.
    const double tmin = P.at("INS_TCAL1_TMIN"), tmax = P.at("INS_TCAL1_TMAX"), tmid = 0.5 * (tmin + tmax);
    auto tcal = [&](const std::string& s, int i, double T, double caltemp) {
      auto poly = [&](double x) {
        const double c1 = P.at(fmt::format("INS_TCAL1_{}1_{}", s, axis[i]));
        const double c2 = P.at(fmt::format("INS_TCAL1_{}2_{}", s, axis[i]));
        const double c3 = P.at(fmt::format("INS_TCAL1_{}3_{}", s, axis[i]));
        return (c1 + (c2 + c3 * x) * x) * x * 1e-6;
      };
      return poly(std::clamp(T, tmin, tmax) - tmid) - poly(std::clamp(caltemp, tmin, tmax) - tmid);
    };
    expect_formula(
        x, calib::Sensor::accel,
        [&](auto v, double T) {
          const Eigen::Vector3d m = ca(v);
          Eigen::Vector3d a;
          for (int i = 0; i < 3; ++i)
            a[i] = (m[i] - tcal("ACC", i, T, P.at("INS_ACC1_CALTEMP")) - P.at(fmt::format("INS_ACCOFFS_{}", axis[i]))) *
                   P.at(fmt::format("INS_ACCSCAL_{}", axis[i]));
          return a;
        },
        "ardupilot accel");
    expect_formula(
        x, calib::Sensor::gyro,
        [&](auto v, double T) {
          const Eigen::Vector3d m = cg(v);
          Eigen::Vector3d w;
          for (int i = 0; i < 3; ++i)
            w[i] = m[i] - tcal("GYR", i, T, P.at("INS_GYR1_CALTEMP")) - P.at(fmt::format("INS_GYROFFS_{}", axis[i]));
          return w;
        },
        "ardupilot gyro");
  }
}

TEST(ToolExports, ImuTkAndRosFormulasGiveTheProjection) {
  test::TempDir tmp;
  const auto cal = short_session() / "SIM0001.calib.json";
  auto r = test::run_calbench(
      fmt::format("export '{}' --format imu-tk -o '{}'", cal.string(), (tmp.path() / "node").string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // imu_tk (calibration.h): X' = T·K·(X − B); the file is T, K (row-major) and B.
  auto read_triad = [](const fs::path& p) {
    std::istringstream in(test::read_file(p));
    std::vector<double> v;
    for (double d; in >> d;) v.push_back(d);
    EXPECT_EQ(v.size(), 21u) << p;
    v.resize(21);
    Eigen::Matrix3d T, K;
    for (int k = 0; k < 9; ++k) T(k / 3, k % 3) = v[static_cast<std::size_t>(k)], K(k / 3, k % 3) = v[9 + k];
    return std::tuple{T, K, Eigen::Vector3d(v[18], v[19], v[20])};
  };
  // (named copies: clang 15 cannot capture structured bindings in a lambda)
  const auto acc_triad = read_triad(tmp.path() / "node_acc.calib");
  const auto gyro_triad = read_triad(tmp.path() / "node_gyro.calib");
  const Eigen::Matrix3d Ta = std::get<0>(acc_triad), Ka = std::get<1>(acc_triad);
  const Eigen::Matrix3d Tg = std::get<0>(gyro_triad), Kg = std::get<1>(gyro_triad);
  const Eigen::Vector3d Ba = std::get<2>(acc_triad), Bg = std::get<2>(gyro_triad);
  EXPECT_TRUE(Ta.isUpperTriangular(0)) << Ta;  // imu_tk's "body" frame
  EXPECT_TRUE(Ta.diagonal().isOnes(0) && Tg.diagonal().isOnes(0));
  EXPECT_TRUE(Ka.isDiagonal(0) && Kg.isDiagonal(0));
  const auto x = project(cal, calib::Target::imu_tk);
  expect_formula(
      x, calib::Sensor::accel, [&](auto v, double) { return Eigen::Vector3d(Ta * Ka * (v - Ba)); }, "imu_tk accel");
  expect_formula(
      x, calib::Sensor::gyro, [&](auto v, double) { return Eigen::Vector3d(Tg * Kg * (v - Bg)); }, "imu_tk gyro");

  r = test::run_calbench(fmt::format("export '{}' --format ros --out '{}'", cal.string(), tmp.path().string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const YAML::Node ros = load(tmp.path() / "SIM0001.ros.yaml");
  // imu_calib (accel_calib.cpp): corrected = SM·raw − bias, SM row-major.
  auto sm = [](const YAML::Node& n) {
    Eigen::Matrix3d m;
    for (int k = 0; k < 9; ++k) m(k / 3, k % 3) = n[k].as<double>();
    return m;
  };
  const Conversion ca = block_conversion(ros["calbench"], "accel_input");
  const Conversion cg = block_conversion(ros["calbench"], "gyro_input");
  const auto y = project(cal, calib::Target::ros);
  expect_formula(
      y, calib::Sensor::accel,
      [&](auto v, double) { return Eigen::Vector3d(sm(ros["SM"]) * ca(v) - vec(ros["bias"])); }, "ros accel");
  expect_formula(
      y, calib::Sensor::gyro,
      [&](auto v, double) { return Eigen::Vector3d(sm(ros["gyro_SM"]) * cg(v) - vec(ros["gyro_bias"])); }, "ros gyro");
  // sensor_msgs/Imu: orientation unknown (−1), covariances from the rests' noise, diagonal and positive.
  EXPECT_EQ(ros["orientation_covariance"][0].as<double>(), -1);
  for (const char* key : {"linear_acceleration_covariance", "angular_velocity_covariance"})
    for (int i = 0; i < 9; ++i) {
      const double c = ros[key][i].as<double>();
      if (i % 4 == 0) {
        EXPECT_GT(c, 0) << key;
      } else {
        EXPECT_EQ(c, 0) << key;
      }
    }
}

TEST(ToolExports, ApplyReadsTheReadableFormatsBackToTheToolsNumbers) {
  test::TempDir tmp;
  const auto cal = short_session() / "SIM0002.calib.json";
  const auto capture = short_session() / "captures" / "tilt_x_045" / "SIM0002.csv";
  for (const char* format : {"kalibr", "openvins", "ros", "imu-tk"}) {
    const bool tk = std::string(format) == "imu-tk";
    auto r = test::run_calbench(
        fmt::format("export '{}' --format {} --out '{}'", cal.string(), format, (tmp.path() / format).string()));
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const auto files = calib::target_files(project(cal, target(format)).p);
    const auto x = project(cal, target(format));
    const auto exported = tmp.path() / format / files.front().name;
    auto applied = test::run_calbench(fmt::format("apply '{}' '{}'", exported.string(), capture.string()));
    ASSERT_EQ(applied.exit_code, 0) << format << ": " << applied.err;
    const auto rows = test::csv_numbers(applied.out);
    // The recording's own rows, to compute the tool's numbers from.
    const auto raw = test::csv_numbers(test::read_file(capture));
    ASSERT_EQ(rows.size(), raw.size());
    ASSERT_GT(rows.size(), 10u);
    double worst_a = 0, worst_g = 0;
    for (std::size_t k = 0; k < rows.size(); ++k) {
      const Eigen::Vector3d acc(raw[k][0], raw[k][1], raw[k][2]), gyr(raw[k][3], raw[k][4], raw[k][5]);
      const Eigen::Vector3d a = x.p.accel->value(acc, 25) / kG, w = x.p.gyro->value(gyr, 25) / kRad;
      for (int i = 0; i < 3; ++i) {
        worst_a = std::max(worst_a, std::abs(rows[k][static_cast<std::size_t>(i)] - a[i]));
        worst_g = std::max(worst_g,
                           std::abs(rows[k][static_cast<std::size_t>(3 + i)] - w[i]) / std::max(1.0, std::abs(w[i])));
      }
    }
    // apply prints 9 significant digits.
    EXPECT_LT(worst_a, 1e-8) << format;
    EXPECT_LT(worst_g, 1e-8) << format;
    if (tk) {
      EXPECT_EQ(files.size(), 3u);
    }
  }
}

TEST(ToolExports, Px4SaysWhatItCannotHoldAndTheLossIsMeasured) {
  test::TempDir tmp;
  auto r = test::run_calbench(
      fmt::format("export '{}' --format px4 --out '{}' --json", short_session().string(), tmp.path().string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j["nodes"].size(), 2u);  // a session exports every node, one file each, named by serial
  for (const auto& n : j["nodes"]) {
    const std::string serial = n["serial"];
    EXPECT_TRUE(fs::exists(tmp.path() / (serial + ".px4.params"))) << serial;
    std::string lost;
    for (const auto& l : n["lost"]) lost += l.get<std::string>() + "\n";
    EXPECT_NE(lost.find("cross-axis and misalignment terms (PX4 holds a diagonal scale"), std::string::npos) << lost;
    EXPECT_NE(lost.find("gyroscope: the scale and cross-axis terms (PX4 holds an offset only"), std::string::npos)
        << lost;
    ASSERT_EQ(n["loss"].size(), 2u);
    for (const auto& l : n["loss"]) {
      EXPECT_TRUE(l["held_out"].get<bool>());
      EXPECT_FALSE(l["synthetic"].get<bool>());
      if (l["sensor"] == "gyro") {
        // The nodes' gyroscope scales are off their datasheet by a few per cent: PX4 keeps none of it.
        EXPECT_GT(l["target_rate_rmse_dps"].get<double>(), 5 * l["calbench_rate_rmse_dps"].get<double>()) << l;
      } else {
        EXPECT_GT(l["target_tilt_rmse_deg"].get<double>(), l["calbench_tilt_rmse_deg"].get<double>()) << l;
      }
    }
    // The same, as a comment in the file.
    const std::string text = test::read_file(tmp.path() / (serial + ".px4.params"));
    EXPECT_NE(text.find("# loss: accel tilt RMSE"), std::string::npos);
    EXPECT_NE(text.find("# lost: gyroscope: the scale"), std::string::npos);
    EXPECT_NE(text.find("# frame: the sensor's own axes"), std::string::npos);
    EXPECT_NE(text.find("# temperature reference:"), std::string::npos);
  }
}

TEST(ToolExports, ALinearCalibrationLosesNothingInKalibrAndIsScoredOnItsOwnPointsWithoutCaptures) {
  test::TempDir tmp;
  // The linear method's file alone, away from its session: no captures, no datasheet.
  fs::copy_file(short_session() / "SIM0001.linear.calib.json", tmp.path() / "SIM0001.linear.calib.json");
  auto r = test::run_calbench(fmt::format("export '{}' --format kalibr -o '{}' --json",
                                          (tmp.path() / "SIM0001.linear.calib.json").string(),
                                          (tmp.path() / "imu.yaml").string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  const auto& n = j["nodes"][0];
  EXPECT_TRUE(n["lost"].empty()) << n["lost"];
  EXPECT_TRUE(n["captures"].is_null());
  for (const auto& l : n["loss"]) {
    EXPECT_TRUE(l["synthetic"].get<bool>());
    for (const auto& [k, v] : l.items())
      if (k.rfind("target_", 0) == 0) {
        EXPECT_NEAR(v.get<double>(), l["calbench_" + k.substr(7)].get<double>(), 1e-9) << k;
      }
  }
  EXPECT_NE(test::read_file(tmp.path() / "imu.yaml").find("no captures"), std::string::npos);
  EXPECT_NE(n["accel_input"]["source"].get<std::string>().find("no datasheet known"), std::string::npos);
  // A per-axis model in PX4 loses nothing of the accelerometer either.
  r = test::run_calbench(fmt::format("export '{}' --format px4 --json -o '{}'",
                                     (tmp.path() / "SIM0001.linear.calib.json").string(),
                                     (tmp.path() / "p.params").string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto px4 = nlohmann::json::parse(r.out);  // kept: a range-for over a temporary's member would dangle
  for (const auto& l : px4["nodes"][0]["loss"])
    if (l["sensor"] == "accel") {
      EXPECT_NEAR(l["target_tilt_rmse_deg"].get<double>(), l["calbench_tilt_rmse_deg"].get<double>(), 1e-9);
    }
}

TEST(ToolExports, ArduPilotRefusesAScaleBeyondItsRangeAndClampShowsTheLoss) {
  test::TempDir tmp;
  const auto cal = short_session() / "SIM0001.calib.json";
  // A driver converting with 500 counts/g where the node gives ~410: a scale near 1.22.
  auto r = test::run_calbench(fmt::format("export '{}' --format ardupilot --accel-datasheet 500,2048 -o '{}'",
                                          cal.string(), (tmp.path() / "a.parm").string()));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("SIM0001: ArduPilot cannot take this calibration"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("INS_ACCSCAL_X would be 1.2"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("ArduPilot takes 0.8–1.2"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("give --clamp"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(tmp.path() / "a.parm"));
  // The second IMU's names, with --clamp: written at the limit, the loss shown.
  r = test::run_calbench(
      fmt::format("export '{}' --format ardupilot --accel-datasheet 500,2048 --imu-index 2 --clamp -o '{}' --json",
                  cal.string(), (tmp.path() / "a.parm").string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto P = parameters(tmp.path() / "a.parm");
  for (const char* a : {"X", "Y", "Z"}) EXPECT_EQ(P.at(fmt::format("INS_ACC2SCAL_{}", a)), 1.2) << a;
  EXPECT_TRUE(P.count("INS_GYR2OFFS_X"));
  const auto j = nlohmann::json::parse(r.out)["nodes"][0];
  ASSERT_FALSE(j["clamped"].empty());
  EXPECT_NE(j["clamped"][0].get<std::string>().find("INS_ACC2SCAL_X 1.2"), std::string::npos) << j["clamped"];
  for (const auto& l : j["loss"])
    if (l["sensor"] == "accel") {
      // A scale 1–4 % short in every axis leaves |a| about as far off.
      EXPECT_GT(l["target_norm_rms_g"].get<double>(), 0.005) << l;
    }
  EXPECT_NE(test::read_file(tmp.path() / "a.parm").find("# clamped (--clamp): INS_ACC2SCAL_X"), std::string::npos);
  // An offset beyond ±3.5 m/s² is refused too.
  r = test::run_calbench(fmt::format("export '{}' --format ardupilot --accel-datasheet 409.6,1900 -o -", cal.string()));
  EXPECT_EQ(r.exit_code, 1);
  // (2048 − 1900 counts of offset and the node's own ~+3 %: about 3.7 m/s²)
  const auto at = r.err.find("INS_ACCOFFS_Y would be ");
  ASSERT_NE(at, std::string::npos) << r.err;
  EXPECT_NEAR(std::stod(r.err.substr(at + 23)), 3.7, 0.1) << r.err;
  EXPECT_NE(r.err.find("ArduPilot takes ±3.5 m/s²"), std::string::npos) << r.err;
}

TEST(ToolExports, ImuTkSampleDataResidualsAreNoWorseThanImuTksOwn) {
  const auto acc = test::datasets_dir() / "imu_tk" / "xsens_acc.mat";
  const auto gyr = test::datasets_dir() / "imu_tk" / "xsens_gyro.mat";
  if (!fs::exists(acc)) GTEST_SKIP() << "dataset not found: " << acc;
  test::TempDir tmp;
  auto r = test::run_calbench(fmt::format("fit '{}' --gyro-file '{}' --detect-static --out '{}'", acc.string(),
                                          gyr.string(), (tmp.path() / "fit").string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // imu_tk's test_imu_calib calibrates this recording with g = 9.81744.
  constexpr double g = 9.81744;
  r =
      test::run_calbench(fmt::format("export '{}' --format imu-tk --gravity {} -o '{}' --recording '{}' --gyro-file "
                                     "'{}' --detect-static --json",
                                     (tmp.path() / "fit" / "xsens_acc.calib.json").string(), g,
                                     (tmp.path() / "xsens").string(), acc.string(), gyr.string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out)["nodes"][0];
  EXPECT_NE(j["captures"].get<std::string>().find("xsens_acc.mat"), std::string::npos);
  std::istringstream in(test::read_file(tmp.path() / "xsens_acc.calib"));
  std::vector<double> v;
  for (double d; in >> d;) v.push_back(d);
  ASSERT_EQ(v.size(), 21u);
  Eigen::Matrix3d T, K;
  for (int k = 0; k < 9; ++k) T(k / 3, k % 3) = v[static_cast<std::size_t>(k)], K(k / 3, k % 3) = v[9 + k];
  const Eigen::Vector3d B(v[18], v[19], v[20]);
  // The static samples, as calbench detects them in imu_tk's own recording.
  bench::InputOptions o;
  o.recording.path = acc.string();
  o.recording.gyro_file = gyr.string();
  o.detect_static = true;
  auto loaded = bench::load_input(o);
  ASSERT_TRUE(loaded) << loaded.error().message;
  double ss = 0;
  std::size_t n = 0;
  for (const auto& seg : loaded->observations.segments) {
    if (!seg.ref.is_static()) continue;
    for (const auto& raw : seg.acc) {
      const double e = (T * K * (raw - B)).norm() - g;  // imu_tk's X' = T·K·(X − B)
      ss += e * e;
      ++n;
    }
  }
  const double rms = std::sqrt(ss / static_cast<double>(n));
  EXPECT_LE(rms, 0.00818) << n << " samples";  // imu_tk's own calibration of this recording
  RecordProperty("imu_tk_residual_rms_m_s2", fmt::format("{:.6f}", rms));
}

TEST(ToolExports, ReadBackRefusesWhatIsNotACalbenchExport) {
  test::TempDir tmp;
  const auto cal = short_session() / "SIM0001.calib.json";
  const auto capture = short_session() / "captures" / "tilt_x_045" / "SIM0001.csv";
  ASSERT_EQ(test::run_calbench(fmt::format("export '{}' --format kalibr --out '{}'", cal.string(), tmp.path().string()))
                .exit_code,
            0);
  // A Kalibr file without calbench's block: its numbers are on an input conversion nobody stated.
  std::string text = test::read_file(tmp.path() / "SIM0001.imu.yaml");
  const std::string edited = text.substr(0, text.find("  calbench:")) +
                             "  calbench:\n    schema: \"calbench.export/1\"\n    format: \"kalibr\"\n";
  test::write_file(tmp.path() / "edited.imu.yaml", edited);
  auto r =
      test::run_calbench(fmt::format("apply '{}' '{}'", (tmp.path() / "edited.imu.yaml").string(), capture.string()));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("calbench.accel_input is missing"), std::string::npos) << r.err;
  // A g-sensitivity: calbench's models have none.
  std::string with_a = text;
  const auto a = with_a.find("    A:\n      - [0.0, 0.0, 0.0]");
  ASSERT_NE(a, std::string::npos);
  with_a.replace(a, std::string("    A:\n      - [0.0").size(), "    A:\n      - [0.1");
  test::write_file(tmp.path() / "a.imu.yaml", with_a);
  r = test::run_calbench(fmt::format("apply '{}' '{}'", (tmp.path() / "a.imu.yaml").string(), capture.string()));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("imu0.gyroscopes.A is not zero"), std::string::npos) << r.err;
  // An imu_tk file one number short.
  test::write_file(tmp.path() / "x_acc.calib", "1 0 0\n0 1 0\n0 0 1\n\n1 0 0\n0 1 0\n0 0 1\n\n0\n0\n");
  r = test::run_calbench(fmt::format("apply '{}' '{}'", (tmp.path() / "x_acc.calib").string(), capture.string()));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("20 numbers; an imu_tk .calib file is 21"), std::string::npos) << r.err;
  test::write_file(tmp.path() / "y_acc.calib", "1 0 0 0 1 0 0 0 one");
  r = test::run_calbench(fmt::format("apply '{}' '{}'", (tmp.path() / "y_acc.calib").string(), capture.string()));
  EXPECT_NE(r.err.find("'one' is not a number"), std::string::npos) << r.err;
}

TEST(ToolExports, CommandLineMistakesAreNamed) {
  test::TempDir tmp;
  const auto cal = (short_session() / "SIM0001.calib.json").string();
  struct Case {
    std::string args, says;
    int code;
  };
  const std::vector<Case> cases = {
      {"--format matlab",
       "unknown export format 'matlab' (json, yaml, csv, c-header, kalibr, openvins, px4, "
       "ardupilot, imu-tk, ros)",
       2},
      {"--format px4 --imu-index 4", "--imu-index 4: PX4 numbers its IMUs 0–3", 2},
      {"--format ardupilot --imu-index 0", "--imu-index 0: ArduPilot numbers its IMUs 1–3", 2},
      {"--format kalibr --imu-index 1", "--imu-index picks a flight controller's IMU slot", 2},
      {"--format yaml --clamp", "are for a tool's export", 2},
      {"--format kalibr --accel-id 3", "--accel-id and --gyro-id are PX4's device ids", 2},
      {"--format imu-tk", "imu-tk writes two .calib files and their notes: give -o PREFIX", 2},
      {"--format kalibr --json", "--json says what was written", 1},
      {"--format px4 --accel-datasheet 409.6", "give SENSITIVITY,OFFSET (2 numbers)", 2},
      {"--format px4 --accel-datasheet 409.6,abc", "'abc' is not a number", 2},
      {"--format px4 --accel-datasheet 0,2048", "a datasheet sensitivity must be a finite number other than 0", 2},
      {"--format kalibr --gravity 1.62", "--gravity 1.62 m/s² is not a gravity on Earth", 2},
      {"--format kalibr --recording x.csv", "--recording needs its references", 2},
      {"--format kalibr -o a --out b", "give -o FILE (one node) or --out DIR", 2},
  };
  for (const auto& c : cases) {
    auto r = test::run_calbench(fmt::format("export '{}' {}", cal, c.args));
    EXPECT_EQ(r.exit_code, c.code) << c.args << ": " << r.err;
    EXPECT_NE(r.err.find(c.says), std::string::npos) << c.args << ": " << r.err;
  }
  auto r = test::run_calbench(fmt::format("export '{}' --format px4", short_session().string()));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("give --out DIR"), std::string::npos) << r.err;
  // --help lists every format with one line.
  r = test::run_calbench("export --help");
  for (const auto& t : calib::targets()) {
    EXPECT_NE(r.out.find(fmt::format("  {:<10} {}", t.name, t.summary)), std::string::npos) << t.name;
  }
}
