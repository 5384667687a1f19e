// The files a projection is written as, in each tool's own format, and the
// readers of those whose formula can be checked (target_files.hpp).
//
// Sources, for each format (docs/calibration-file.md cites them):
//   Kalibr    aslam_offline_calibration/kalibr/python/kalibr_imu_camera_calibration/IccSensors.py,
//             ScaledMisalignedImu: a_m = M_a·(C_i_b·a) + b_a, ω_m = M_g·C_gyro_i·C_i_b·ω + A·(C_gyro_i·C_i_b·a) + b_g,
//             M_a and M_g lower-triangular (their MatrixBasicDv masks)
//   OpenVINS  ov_msckf/src/core/VioManagerOptions.h: Dw = Tw⁻¹, Da = Ta⁻¹, R_GYROtoIMU = R_IMUtoGYROᵀ,
//             the kalibr model keeping the lower triangles; config/*/kalibr_imu_chain.yaml
//   PX4       src/lib/sensor_calibration (Accelerometer::Correct: (raw − thermal offset − CAL offset) ∘ scale;
//             Gyroscope: raw − thermal offset − CAL offset), src/modules/temperature_compensation
//             (offset = x0 + x1·dT + x2·dT² + x3·dT³, dT = clamp(T, TMIN, TMAX) − TREF)
//   ArduPilot libraries/AP_InertialSensor/AP_InertialSensor_Backend.cpp (_rotate_and_correct_accel:
//             tcal, −offset, ∘scale), AP_InertialSensor_tempcal.cpp (v −= P(T − tmid) − P(caltemp − tmid),
//             P(x) = (c1 + (c2 + c3·x)·x)·x·1e−6, tmid = (TMIN + TMAX)/2, temperatures clamped to the range)
//   imu_tk    include/imu_tk/calibration.h: X' = T·K·(X − B); save(): T, K, B as numbers
//   ROS       imu_calib (accel_calib.cpp): corrected = SM·raw − bias, SM row-major; sensor_msgs/Imu
#include "calib/target_files.hpp"

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include <Eigen/LU>
#include <cmath>
#include <sstream>

#include "core/units.hpp"
#include "core/yaml_fields.hpp"

namespace calbench::calib {

namespace {

constexpr const char* kExportSchema = "calbench.export/1";

// A float YAML 1.1 reads as one (PyYAML wants a dot in the mantissa and a signed exponent).
std::string yf(double v) {
  std::string s = fmt::format("{:.17g}", v);
  if (s.find_first_of(".eEn") == std::string::npos) return s + ".0";
  if (const auto e = s.find('e'); e != std::string::npos && s.find('.') == std::string::npos) s.insert(e, ".0");
  return s;
}
std::string digits17(double v) {
  return fmt::format("{:.17g}", v);
}

std::string flow_row(const Eigen::Matrix3d& m, int r) {
  return fmt::format("[{}, {}, {}]", yf(m(r, 0)), yf(m(r, 1)), yf(m(r, 2)));
}
std::string flow3(const Eigen::Vector3d& v) {
  return fmt::format("[{}, {}, {}]", yf(v[0]), yf(v[1]), yf(v[2]));
}
void matrix_block(std::string& out, const std::string& indent, const std::string& key, const Eigen::Matrix3d& m) {
  out += indent + key + ":\n";
  for (int r = 0; r < 3; ++r) out += indent + "  - " + flow_row(m, r) + "\n";
}

// What every file says about itself, one line each (without the comment mark).
std::vector<std::string> about(const Projection& p) {
  std::vector<std::string> l;
  l.push_back(fmt::format("calbench export for {}: node {}{}{}, from the calibration {}", tool_name(p.target), p.serial,
                          p.model.empty() ? "" : " (" + p.model,
                          p.model.empty() ? "" : (p.firmware.empty() ? ")" : ", firmware " + p.firmware + ")"),
                          p.checksum));
  std::string methods;
  if (p.accel) methods += "accel " + p.accel->as_calbench.method;
  if (p.gyro) methods += std::string(methods.empty() ? "" : ", ") + "gyro " + p.gyro->as_calbench.method;
  l.push_back("methods: " + methods);
  l.push_back("frame: " + p.frame);
  if (p.target == Target::imu_tk)
    l.push_back(fmt::format("units: accelerometer m/s² (1 g = {} m/s²), gyroscope rad/s, from raw counts", p.gravity));
  else
    l.push_back("units: SI — m/s², rad/s; temperatures °C");
  if (p.reference_c) l.push_back(fmt::format("temperature reference: {:.2f} °C", *p.reference_c));
  for (const auto& n : p.notes) l.push_back(n);
  for (const auto& n : p.lost) l.push_back("lost: " + n);
  if (p.lost.empty()) l.push_back("lost: nothing (the target holds this calibration exactly)");
  for (const auto& n : p.clamped) l.push_back("clamped (--clamp): " + n);
  l.push_back("loss: " + loss_summary(p));
  return l;
}

std::string comment_block(const Projection& p, const std::string& mark) {
  std::string out;
  for (const auto& line : about(p)) out += mark + " " + line + "\n";
  return out;
}

// The block `apply` reads back: the input conversions the tool's numbers are on.
std::string calbench_block(const Projection& p, const std::string& indent) {
  std::string out = indent + "calbench:\n";
  const std::string in = indent + "  ";
  out += in + "schema: \"" + kExportSchema + "\"\n";
  out += in + "format: \"" + to_string(p.target) + "\"\n";
  out += in + "serial: \"" + p.serial + "\"\n";
  out += in + "calibration: \"" + p.checksum + "\"\n";
  out += in + "gravity: " + yf(p.gravity) + "\n";
  for (const auto* t : {&p.accel, &p.gyro}) {
    if (!*t) continue;
    out += in + ((*t)->sensor == Sensor::accel ? "accel_input" : "gyro_input") + ":\n";
    out += in + "  zero: " + flow3((*t)->input.zero) + "\n";
    out += in + "  counts_per_unit: " + flow3((*t)->input.counts_per_unit) + "\n";
    out += in + "  si_per_unit: " + yf((*t)->input.si_per_unit) + "\n";
  }
  return out;
}

std::string kalibr_text(const Projection& p) {
  const bool ov = p.target == Target::openvins;
  std::string out = ov ? "%YAML:1.0\n" : "";
  out += comment_block(p, "#");
  if (p.kalibr_noise)
    out += "# noise: the file's noise section (calbench noise on " + p.kalibr_noise->recording +
           "): each field the largest axis's fitted white noise N or random walk K, in Kalibr's units\n";
  else
    out +=
        "# noise: no noise characterisation exists for this node (calbench noise REC --into its calibration "
        "makes one), so the four noise fields (accelerometer_noise_density, accelerometer_random_walk, "
        "gyroscope_noise_density, gyroscope_random_walk) are left out: add them before " +
        std::string(ov ? "OpenVINS" : "Kalibr") + " reads this file\n";
  out += std::string("# ") + (ov ? "Tg" : "gyroscopes.A") +
         " (the g-sensitivity) is zero: calbench's models have none; the biases are the tool's to estimate "
         "(the input conversion removed calbench's)\n";
  out += "imu0:\n";
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topLeftCorner<3, 3>() = p.rotation.transpose();  // C_i_b: calbench's frame b into the IMU frame i
  out += "  T_i_b:\n";
  for (int r = 0; r < 4; ++r)
    out += fmt::format("    - [{}, {}, {}, {}]\n", yf(T(r, 0)), yf(T(r, 1)), yf(T(r, 2)), yf(T(r, 3)));
  if (p.kalibr_noise) {
    const auto& k = *p.kalibr_noise;
    out += "  accelerometer_noise_density: " + yf(k.accelerometer_noise_density) + "  # m/s^2/sqrt(Hz)\n";
    out += "  accelerometer_random_walk: " + yf(k.accelerometer_random_walk) + "  # m/s^3/sqrt(Hz)\n";
    out += "  gyroscope_noise_density: " + yf(k.gyroscope_noise_density) + "  # rad/s/sqrt(Hz)\n";
    out += "  gyroscope_random_walk: " + yf(k.gyroscope_random_walk) + "  # rad/s^2/sqrt(Hz)\n";
  }
  out += "  rostopic: /imu0\n";
  out += "  time_offset: 0.0\n";
  if (p.rate_hz) out += "  update_rate: " + yf(std::round(*p.rate_hz * 10) / 10) + "\n";
  Eigen::Matrix3d Ma = Eigen::Matrix3d::Identity(), Mg = Eigen::Matrix3d::Identity(), Cg = Eigen::Matrix3d::Identity();
  if (p.accel) {
    Ma = p.accel->P.inverse();
    Ma.triangularView<Eigen::StrictlyUpper>().setZero();  // lower-triangular: what is above is rounding
  }
  if (p.gyro) {
    Cg = p.gyro->axes;  // M_g·C_gyro_i = P⁻¹ (the projection's LQ decomposition)
    Mg = p.gyro->P.inverse() * Cg.transpose();
    Mg.triangularView<Eigen::StrictlyUpper>().setZero();
  }
  if (ov) {
    out += "  model: \"kalibr\"\n";
    matrix_block(out, "  ", "Tw", Mg);
    matrix_block(out, "  ", "R_IMUtoGYRO", Cg);
    matrix_block(out, "  ", "Ta", Ma);
    matrix_block(out, "  ", "R_IMUtoACC", Eigen::Matrix3d::Identity());
    matrix_block(out, "  ", "Tg", Eigen::Matrix3d::Zero());
  } else {
    out += "  model: scale-misalignment\n";
    out += "  accelerometers:\n";
    matrix_block(out, "    ", "M", Ma);
    out += "  gyroscopes:\n";
    matrix_block(out, "    ", "A", Eigen::Matrix3d::Zero());
    matrix_block(out, "    ", "C_gyro_i", Cg);
    matrix_block(out, "    ", "M", Mg);
  }
  out += calbench_block(p, "  ");
  return out;
}

// PX4's TC_An_/TC_Gn_ and ArduPilot's INS_TCALn_ hold up to a cubic.
std::array<double, 4> cubic(const std::vector<double>& c) {
  std::array<double, 4> out{};  // out[k]: coefficient of dT^k, k = 0..3
  for (std::size_t k = 0; k < c.size() && k < 3; ++k) out[k + 1] = c[k];
  return out;
}

std::string px4_text(const Projection& p, long accel_id, long gyro_id) {
  std::string out = "# Onboard parameters for Vehicle 1\n#\n";
  out += comment_block(p, "#");
  const int n = p.imu_index;
  if (p.accel && !accel_id)
    out += fmt::format(
        "# CAL_ACC{0}_ID is left out (give --accel-id): set it to the accelerometer's device id, "
        "as PX4 applies CAL_ACC{0}_* to the sensor whose id it holds\n",
        n);
  if (p.gyro && !gyro_id)
    out += fmt::format("# CAL_GYRO{0}_ID is left out (give --gyro-id): set it to the gyroscope's device id\n", n);
  out += "# targets PX4 v1.13 and later (per-sensor calibration by device id, no gyroscope scale)\n#\n";
  out += "# Vehicle-Id Component-Id Name Value Type\n";
  auto f = [&](const std::string& name, double v) { out += fmt::format("1\t1\t{}\t{}\t9\n", name, digits17(v)); };
  auto i32 = [&](const std::string& name, long v) { out += fmt::format("1\t1\t{}\t{}\t6\n", name, v); };
  if (p.accel) {
    if (accel_id) i32(fmt::format("CAL_ACC{}_ID", n), accel_id);
    for (int i = 0; i < 3; ++i) f(fmt::format("CAL_ACC{}_{}OFF", n, kTargetAxes[i]), p.accel->o[i]);
    for (int i = 0; i < 3; ++i) f(fmt::format("CAL_ACC{}_{}SCALE", n, kTargetAxes[i]), p.accel->P(i, i));
  }
  if (p.gyro) {
    if (gyro_id) i32(fmt::format("CAL_GYRO{}_ID", n), gyro_id);
    for (int i = 0; i < 3; ++i) f(fmt::format("CAL_GYRO{}_{}OFF", n, kTargetAxes[i]), p.gyro->o[i]);
  }
  for (const auto* t : {&p.accel, &p.gyro}) {
    if (!*t || !(*t)->thermal) continue;
    const std::string s = (*t)->sensor == Sensor::accel ? "A" : "G";
    const long id = (*t)->sensor == Sensor::accel ? accel_id : gyro_id;
    const auto& th = *(*t)->thermal;
    i32(fmt::format("TC_{}_ENABLE", s), 1);
    if (id) i32(fmt::format("TC_{}{}_ID", s, n), id);
    f(fmt::format("TC_{}{}_TREF", s, n), th.reference_c);
    f(fmt::format("TC_{}{}_TMIN", s, n), th.min_c);
    f(fmt::format("TC_{}{}_TMAX", s, n), th.max_c);
    for (int k = 0; k <= 3; ++k)
      for (int i = 0; i < 3; ++i)
        f(fmt::format("TC_{}{}_X{}_{}", s, n, k, i), cubic(th.coefficients[static_cast<std::size_t>(i)])[k]);
  }
  return out;
}

// ArduPilot's P(x) − P(caltemp − tmid) equals the bias polynomial b(T − T_ref) when
// caltemp = T_ref and c_k (of x = T − tmid) are b's coefficients re-centred on tmid.
std::array<double, 4> recentred(const std::vector<double>& b, double shift) {
  const auto c = cubic(b);  // b(d) = Σ c[j]·d^j, d = x + shift
  std::array<double, 4> out{};
  const double binom[4][4] = {{1, 0, 0, 0}, {1, 1, 0, 0}, {1, 2, 1, 0}, {1, 3, 3, 1}};
  for (int j = 0; j <= 3; ++j)
    for (int k = 0; k <= j; ++k) out[k] += c[j] * binom[j][k] * std::pow(shift, j - k);
  return out;
}

std::string ardupilot_text(const Projection& p) {
  std::string out = comment_block(p, "#");
  out += "# targets ArduPilot 4.1 and later (INS_TCALn_* appeared in 4.1.0; offsets and scales as since 3.x)\n";
  if (p.gyro)
    out +=
        "# ArduPilot measures the gyroscope offsets again at every boot while INS_GYR_CAL is 1 (its default): set "
        "INS_GYR_CAL 0 to keep these\n";
  const int n = p.imu_index;
  const std::string acc = n == 1 ? "INS_ACC" : fmt::format("INS_ACC{}", n);
  const std::string gyr = n == 1 ? "INS_GYR" : fmt::format("INS_GYR{}", n);
  auto f = [&](const std::string& name, double v) { out += fmt::format("{} {}\n", name, digits17(v)); };
  if (p.accel) {
    for (int i = 0; i < 3; ++i) f(fmt::format("{}OFFS_{}", acc, kTargetAxes[i]), p.accel->o[i]);
    for (int i = 0; i < 3; ++i) f(fmt::format("{}SCAL_{}", acc, kTargetAxes[i]), p.accel->P(i, i));
  }
  if (p.gyro)
    for (int i = 0; i < 3; ++i)
      f(fmt::format("{}OFFS_{}", gyr, kTargetAxes[i]), p.gyro->o[i]);  // INS_GYROFFS_X, INS_GYR2OFFS_X
  const TargetThermal* range = p.accel && p.accel->thermal ? &*p.accel->thermal
                               : p.gyro && p.gyro->thermal ? &*p.gyro->thermal
                                                           : nullptr;
  if (range) {
    const double tmid = 0.5 * (range->min_c + range->max_c);
    out += fmt::format("INS_TCAL{}_ENABLE 1\n", n);
    f(fmt::format("INS_TCAL{}_TMIN", n), range->min_c);
    f(fmt::format("INS_TCAL{}_TMAX", n), range->max_c);
    for (const auto* t : {&p.accel, &p.gyro}) {
      const bool is_acc = (*t) && (*t)->sensor == Sensor::accel;
      const std::string tag = is_acc ? "ACC" : "GYR";
      std::array<double, 4> c{};
      if (*t && (*t)->thermal) {
        f(fmt::format("INS_{}{}_CALTEMP", tag, n), (*t)->thermal->reference_c);
        for (int i = 0; i < 3; ++i) {
          const auto r =
              recentred((*t)->thermal->coefficients[static_cast<std::size_t>(i)], tmid - (*t)->thermal->reference_c);
          for (int k = 1; k <= 3; ++k) f(fmt::format("INS_TCAL{}_{}{}_{}", n, tag, k, kTargetAxes[i]), r[k] * 1e6);
        }
      } else if (*t) {
        for (int k = 1; k <= 3; ++k)
          for (int i = 0; i < 3; ++i) f(fmt::format("INS_TCAL{}_{}{}_{}", n, tag, k, kTargetAxes[i]), c[k]);
      }
    }
  }
  return out;
}

std::string imu_tk_calib(const Eigen::Matrix3d& P, const Eigen::Vector3d& B, bool upper) {
  // T·K = P with T's unit diagonal: K = diag(P), T = P·K⁻¹.
  const Eigen::Matrix3d K = P.diagonal().asDiagonal();
  Eigen::Matrix3d T = P * K.inverse();
  T.diagonal().setOnes();
  if (upper) T.triangularView<Eigen::StrictlyLower>().setZero();  // imu_tk's "body" frame: rounding below
  std::string out;
  const Eigen::Matrix3d* parts[] = {&T, &K};
  for (const auto* m : parts) {
    for (int r = 0; r < 3; ++r)
      out += fmt::format("{} {} {}\n", digits17((*m)(r, 0)), digits17((*m)(r, 1)), digits17((*m)(r, 2)));
    out += "\n";
  }
  out += fmt::format("{}\n{}\n{}\n\n", digits17(B[0]), digits17(B[1]), digits17(B[2]));
  return out;
}

std::string imu_tk_notes(const Projection& p) {
  std::string out = comment_block(p, "#");
  out += "# imu_tk's loader reads numbers only, so what its .calib files cannot say is here.\n";
  out += "calbench:\n";
  out += "  schema: \"" + std::string(kExportSchema) + "\"\n";
  out += "  format: \"imu-tk\"\n";
  out += "  serial: \"" + p.serial + "\"\n";
  out += "  calibration: \"" + p.checksum + "\"\n";
  out += "  gravity: " + yf(p.gravity) + "\n";
  matrix_block(out, "  ", "rotation_to_calbench", p.rotation);
  return out;
}

std::string covariance(const std::optional<Eigen::Vector3d>& sd) {
  if (!sd) return "[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]";
  const Eigen::Vector3d v = sd->cwiseAbs2();
  return fmt::format("[{}, 0.0, 0.0, 0.0, {}, 0.0, 0.0, 0.0, {}]", yf(v[0]), yf(v[1]), yf(v[2]));
}

std::string ros_text(const Projection& p) {
  std::string out = comment_block(p, "#");
  out +=
      "# imu_calib's apply_calib takes SM (row-major) and bias: corrected = SM·raw − bias, raw the driver's "
      "m/s²; gyro_SM and gyro_bias are the same for the gyroscope (rad/s)\n";
  if (!p.accel_noise_sd && !p.gyro_noise_sd)
    out +=
        "# covariances: no noise section and no captures at rest to measure the noise on, so they are all zero "
        "(sensor_msgs/Imu: \"covariance unknown\")\n";
  else
    out += "# covariances: " + p.noise_from + " (diagonal; sensor_msgs/Imu's row-major 3×3)\n";
  auto section = [&](const TargetSensor& t, const std::string& sm, const std::string& bias) {
    const Eigen::Vector3d b = t.P * t.o;
    out += fmt::format("{}: [{}, {}, {}, {}, {}, {}, {}, {}, {}]\n", sm, yf(t.P(0, 0)), yf(t.P(0, 1)), yf(t.P(0, 2)),
                       yf(t.P(1, 0)), yf(t.P(1, 1)), yf(t.P(1, 2)), yf(t.P(2, 0)), yf(t.P(2, 1)), yf(t.P(2, 2)));
    out += bias + ": " + flow3(b) + "\n";
  };
  if (p.accel) section(*p.accel, "SM", "bias");
  if (p.gyro) section(*p.gyro, "gyro_SM", "gyro_bias");
  out += "frame_id: imu_link\n";
  out += "orientation_covariance: [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]\n";
  out += "angular_velocity_covariance: " + covariance(p.gyro_noise_sd) + "\n";
  out += "linear_acceleration_covariance: " + covariance(p.accel_noise_sd) + "\n";
  out += calbench_block(p, "");
  return out;
}

}  // namespace

std::vector<ExportedFile> target_files(const Projection& p, long accel_id, long gyro_id) {
  const std::string& s = p.serial;
  switch (p.target) {
    case Target::kalibr:
      return {{s + ".imu.yaml", kalibr_text(p)}};
    case Target::openvins:
      return {{s + ".kalibr_imu_chain.yaml", kalibr_text(p)}};
    case Target::px4:
      return {{s + ".px4.params", px4_text(p, accel_id, gyro_id)}};
    case Target::ardupilot:
      return {{s + ".ardupilot.parm", ardupilot_text(p)}};
    case Target::imu_tk: {
      std::vector<ExportedFile> out;
      if (p.accel) out.push_back({s + "_acc.calib", imu_tk_calib(p.accel->P, p.accel->o, true)});
      if (p.gyro) out.push_back({s + "_gyro.calib", imu_tk_calib(p.gyro->P, p.gyro->o, false)});
      out.push_back({s + ".imu-tk.yaml", imu_tk_notes(p)});
      return out;
    }
    case Target::ros:
      return {{s + ".ros.yaml", ros_text(p)}};
  }
  return {};
}

// --- reading back ---------------------------------------------------------------

namespace {

std::string strip_opencv_directive(const std::string& text) {
  if (text.rfind("%YAML:", 0) == 0) {
    const auto nl = text.find('\n');
    return nl == std::string::npos ? "" : text.substr(nl + 1);
  }
  return text;
}

Expected<YAML::Node> load_yaml(const std::string& text, const std::string& source) {
  try {
    return YAML::Load(strip_opencv_directive(text));
  } catch (const YAML::Exception& e) {
    return tl::unexpected(core::yaml_error(e, source));
  }
}

Expected<Eigen::Matrix3d> matrix_at(const YAML::Node& n, const std::string& where, const std::string& source) {
  Eigen::Matrix3d m;
  if (!n || !n.IsSequence() || n.size() != 3)
    return fail(ErrorKind::integrity, fmt::format("{}: {} must be 3 rows of 3 numbers", source, where));
  for (std::size_t r = 0; r < 3; ++r) {
    if (!n[r].IsSequence() || n[r].size() != 3)
      return fail(ErrorKind::integrity, fmt::format("{}: {} row {} must be 3 numbers", source, where, r + 1));
    for (std::size_t c = 0; c < 3; ++c) {
      try {
        m(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(c)) = n[r][c].as<double>();
      } catch (const YAML::Exception&) {
        return fail(ErrorKind::integrity,
                    fmt::format("{}: {} row {} holds something not a number", source, where, r + 1));
      }
    }
  }
  if (!m.allFinite()) return fail(ErrorKind::integrity, fmt::format("{}: {} is not finite", source, where));
  return m;
}

Expected<std::vector<double>> numbers_at(const YAML::Node& n, std::size_t count, const std::string& where,
                                         const std::string& source) {
  if (!n || !n.IsSequence() || n.size() != count)
    return fail(ErrorKind::integrity, fmt::format("{}: {} must be {} numbers", source, where, count));
  std::vector<double> v;
  for (std::size_t i = 0; i < count; ++i) {
    try {
      v.push_back(n[i].as<double>());
    } catch (const YAML::Exception&) {
      return fail(ErrorKind::integrity, fmt::format("{}: {} holds something not a number", source, where));
    }
    if (!std::isfinite(v.back())) return fail(ErrorKind::integrity, fmt::format("{}: {} is not finite", source, where));
  }
  return v;
}

Expected<InputConversion> input_at(const YAML::Node& cb, const std::string& key, const std::string& source) {
  const YAML::Node n = cb[key];
  if (!n || !n.IsMap())
    return fail(ErrorKind::integrity, fmt::format("{}: calbench.{} is missing: the input conversion the numbers are "
                                                  "on (was the file made by calbench export?)",
                                                  source, key));
  InputConversion in;
  auto z = numbers_at(n["zero"], 3, "calbench." + key + ".zero", source);
  if (!z) return tl::unexpected(z.error());
  auto c = numbers_at(n["counts_per_unit"], 3, "calbench." + key + ".counts_per_unit", source);
  if (!c) return tl::unexpected(c.error());
  try {
    in.si_per_unit = n["si_per_unit"] ? n["si_per_unit"].as<double>() : 0;
  } catch (const YAML::Exception&) {
    in.si_per_unit = 0;
  }
  if (!std::isfinite(in.si_per_unit)) in.si_per_unit = 0;
  in.zero = Eigen::Vector3d((*z)[0], (*z)[1], (*z)[2]);
  in.counts_per_unit = Eigen::Vector3d((*c)[0], (*c)[1], (*c)[2]);
  if (in.counts_per_unit.cwiseAbs().minCoeff() == 0 || in.si_per_unit == 0)
    return fail(
        ErrorKind::integrity,
        fmt::format("{}: calbench.{} needs counts_per_unit other than 0 and a number si_per_unit", source, key));
  return in;
}

// The tool's y_t = P·(m − o) as a section on counts, in g or °/s, in the tool's frame.
SensorCalibration section_from(const InputConversion& in, const Eigen::Matrix3d& P, const Eigen::Vector3d& o, double s,
                               const std::string& method) {
  TargetSensor t;
  t.input = in;
  t.P = P;
  t.o = o;
  return calbench_section(t, Eigen::Matrix3d::Identity(), s, method);
}

Expected<CalibrationFile> checked(CalibrationFile f, const std::string& source) {
  for (const auto* s : {&f.accel, &f.gyro})
    if (*s)
      if (auto bad = model_problem((*s)->model); !bad.empty())
        return fail(ErrorKind::integrity, fmt::format("{}: {}", source, bad));
  if (!f.accel && !f.gyro) return fail(ErrorKind::integrity, fmt::format("{}: holds no calibration", source));
  return f;
}

std::string string_at(const YAML::Node& n, const std::string& fallback) {
  try {
    return n ? n.as<std::string>() : fallback;
  } catch (const YAML::Exception&) {
    return fallback;
  }
}

}  // namespace

bool is_target_export(const std::string& text, const std::string& source) {
  if (source.size() > 6 && source.compare(source.size() - 6, 6, ".calib") == 0) return true;
  return text.find(std::string("schema: \"") + kExportSchema + "\"") != std::string::npos;
}

Expected<CalibrationFile> read_target_export(const std::string& text, const std::string& source) {
  auto root = load_yaml(text, source);
  if (!root) return tl::unexpected(root.error());
  const bool in_imu0 = (*root)["imu0"] && (*root)["imu0"].IsMap();
  const YAML::Node base = in_imu0 ? (*root)["imu0"] : *root;
  const YAML::Node cb = base["calbench"];
  if (!cb || !cb.IsMap() || string_at(cb["schema"], "") != kExportSchema)
    return fail(ErrorKind::integrity,
                fmt::format("{}: no calbench.schema \"{}\" block: not a calbench export", source, kExportSchema));
  const std::string format = string_at(cb["format"], "");
  const auto target = parse_target(format);
  if (!target || *target == Target::px4 || *target == Target::ardupilot || *target == Target::imu_tk)
    return fail(ErrorKind::integrity, fmt::format("{}: calbench.format '{}' is not one apply reads here (kalibr, "
                                                  "openvins, ros; imu-tk from its .calib files)",
                                                  source, format));
  CalibrationFile f;
  f.serial = string_at(cb["serial"], "");
  f.method = format;
  f.software_version = "export";
  f.source = {{"export", source}, {"calibration", string_at(cb["calibration"], "")}};
  double gravity = kStandardGravity;
  try {
    gravity = cb["gravity"] ? cb["gravity"].as<double>() : kStandardGravity;
  } catch (const YAML::Exception&) {
    return fail(ErrorKind::integrity, fmt::format("{}: calbench.gravity is not a number", source));
  }
  // A sensor the tool's own fields hold needs the input conversion its numbers are on.
  const bool ov = *target == Target::openvins;
  const bool has_acc = *target == Target::ros ? static_cast<bool>(base["SM"])
                       : ov                   ? static_cast<bool>(base["Ta"])
                                              : static_cast<bool>(base["accelerometers"]);
  const bool has_gyr = *target == Target::ros ? static_cast<bool>(base["gyro_SM"])
                       : ov                   ? static_cast<bool>(base["Tw"])
                                              : static_cast<bool>(base["gyroscopes"]);
  if (*target == Target::ros) {
    // corrected = SM·m − bias = SM·(m − o), o = SM⁻¹·bias
    auto ros_section = [&](const char* input, const char* sm_key, const char* bias_key,
                           double s) -> Expected<SensorCalibration> {
      auto in = input_at(cb, input, source);
      if (!in) return tl::unexpected(in.error());
      auto sm = numbers_at(base[sm_key], 9, sm_key, source);
      if (!sm) return tl::unexpected(sm.error());
      auto bias = numbers_at(base[bias_key], 3, bias_key, source);
      if (!bias) return tl::unexpected(bias.error());
      const Eigen::Matrix3d P = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(sm->data());
      const Eigen::Vector3d o = P.fullPivLu().solve(Eigen::Vector3d((*bias)[0], (*bias)[1], (*bias)[2]));
      return section_from(*in, P, o, s, "ros");
    };
    if (has_acc) {
      auto sec = ros_section("accel_input", "SM", "bias", gravity);
      if (!sec) return tl::unexpected(sec.error());
      f.accel = std::move(*sec);
    }
    if (has_gyr) {
      auto sec = ros_section("gyro_input", "gyro_SM", "gyro_bias", core::kRad);
      if (!sec) return tl::unexpected(sec.error());
      f.gyro = std::move(*sec);
    }
    return checked(std::move(f), source);
  }
  // Kalibr and OpenVINS: m_a = M_a·y, m_g = M_g·C_gyro_i·ω (+ A·a, which must be zero here).
  if (has_acc) {
    auto in = input_at(cb, "accel_input", source);
    if (!in) return tl::unexpected(in.error());
    auto M = ov ? matrix_at(base["Ta"], "imu0.Ta", source)
                : matrix_at(base["accelerometers"]["M"], "imu0.accelerometers.M", source);
    if (!M) return tl::unexpected(M.error());
    if (ov) {
      auto Ra = matrix_at(base["R_IMUtoACC"], "imu0.R_IMUtoACC", source);
      if (!Ra) return tl::unexpected(Ra.error());
      *M = *M * *Ra;
    }
    f.accel = section_from(*in, M->inverse(), Eigen::Vector3d::Zero(), gravity, format);
  }
  if (has_gyr) {
    auto in = input_at(cb, "gyro_input", source);
    if (!in) return tl::unexpected(in.error());
    auto M =
        ov ? matrix_at(base["Tw"], "imu0.Tw", source) : matrix_at(base["gyroscopes"]["M"], "imu0.gyroscopes.M", source);
    if (!M) return tl::unexpected(M.error());
    auto C = ov ? matrix_at(base["R_IMUtoGYRO"], "imu0.R_IMUtoGYRO", source)
                : matrix_at(base["gyroscopes"]["C_gyro_i"], "imu0.gyroscopes.C_gyro_i", source);
    if (!C) return tl::unexpected(C.error());
    auto A =
        ov ? matrix_at(base["Tg"], "imu0.Tg", source) : matrix_at(base["gyroscopes"]["A"], "imu0.gyroscopes.A", source);
    if (!A) return tl::unexpected(A.error());
    if (!A->isZero(0))
      return fail(ErrorKind::integrity,
                  fmt::format("{}: {} is not zero: a g-sensitivity couples the gyroscope to the accelerometer, which "
                              "calbench's models do not",
                              source, ov ? "imu0.Tg" : "imu0.gyroscopes.A"));
    f.gyro = section_from(*in, (*M * *C).inverse(), Eigen::Vector3d::Zero(), core::kRad, format);
  }
  return checked(std::move(f), source);
}

namespace {

Expected<std::pair<Eigen::Matrix3d, Eigen::Vector3d>> parse_imu_tk_calib(const std::string& text,
                                                                         const std::string& source) {
  std::istringstream in(text);
  std::vector<double> v;
  std::string tok;
  while (in >> tok) {
    double d = 0;
    try {
      std::size_t used = 0;
      d = std::stod(tok, &used);
      if (used != tok.size()) throw std::invalid_argument(tok);
    } catch (const std::exception&) {
      return fail(ErrorKind::integrity,
                  fmt::format("{}: '{}' is not a number: an imu_tk .calib file is 21 numbers (T, K, B)", source,
                              tok.substr(0, 40)));
    }
    if (!std::isfinite(d)) return fail(ErrorKind::integrity, fmt::format("{}: a number is not finite", source));
    v.push_back(d);
  }
  if (v.size() != 21)
    return fail(ErrorKind::integrity,
                fmt::format("{}: {} numbers; an imu_tk .calib file is 21 (T 3×3, K 3×3, B 3)", source, v.size()));
  const Eigen::Matrix3d T = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(v.data());
  const Eigen::Matrix3d K = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(v.data() + 9);
  return std::pair{Eigen::Matrix3d(T * K), Eigen::Vector3d(v[18], v[19], v[20])};
}

}  // namespace

Expected<CalibrationFile> read_imu_tk(const std::string* acc_text, const std::string* gyro_text,
                                      const std::string* notes_text, const std::string& source) {
  CalibrationFile f;
  f.method = "imu-tk";
  f.software_version = "export";
  f.source = {{"export", source}};
  double gravity = kStandardGravity;
  if (notes_text) {
    auto root = load_yaml(*notes_text, source);
    if (!root) return tl::unexpected(root.error());
    const YAML::Node cb = (*root)["calbench"];
    if (cb && cb.IsMap()) {
      f.serial = string_at(cb["serial"], "");
      try {
        gravity = cb["gravity"] ? cb["gravity"].as<double>() : gravity;
      } catch (const YAML::Exception&) {
        return fail(ErrorKind::integrity, fmt::format("{}: calbench.gravity is not a number", source));
      }
    }
  }
  InputConversion counts;  // imu_tk calibrates raw counts
  if (acc_text) {
    auto tk = parse_imu_tk_calib(*acc_text, source);
    if (!tk) return tl::unexpected(tk.error());
    f.accel = section_from(counts, tk->first, tk->second, gravity, "imu-tk");
  }
  if (gyro_text) {
    auto tk = parse_imu_tk_calib(*gyro_text, source);
    if (!tk) return tl::unexpected(tk.error());
    f.gyro = section_from(counts, tk->first, tk->second, core::kRad, "imu-tk");
  }
  return checked(std::move(f), source);
}

}  // namespace calbench::calib
