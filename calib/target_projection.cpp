// The projection of a calibration onto a downstream tool's model
// (target_projection.hpp has the maths).
#include "calib/target_projection.hpp"

#include <fmt/format.h>

#include <Eigen/LU>
#include <Eigen/QR>
#include <algorithm>
#include <cmath>
#include <limits>

#include "calib/metrics.hpp"
#include "calib/thermal_model.hpp"
#include "core/units.hpp"

namespace calbench::calib {

namespace {

// ArduPilot's limits (libraries/AP_InertialSensor/AP_InertialSensor.cpp, the
// INS_ACCSCAL_* and INS_ACCOFFS_* @Range; AccelCalibrator refuses the same), and
// AP_InertialSensor_tempcal.cpp's TMIN/TMAX @Range and its mid temperature above 0 °C.
constexpr double kArduPilotScaleMin = 0.8, kArduPilotScaleMax = 1.2;
constexpr double kArduPilotAccelOffsetMax = 3.5;  // m/s²
constexpr double kArduPilotTcalMinC = -70, kArduPilotTcalMaxC = 80;

}  // namespace

const std::vector<TargetInfo>& targets() {
  static const std::vector<TargetInfo> all = {
      {Target::kalibr, "kalibr", "Kalibr",
       "Kalibr's imu.yaml, model scale-misalignment (accelerometers.M, gyroscopes.M/A/C_gyro_i)", true},
      {Target::openvins, "openvins", "OpenVINS",
       "OpenVINS's kalibr_imu_chain.yaml (Tw, R_IMUtoGYRO, Ta, R_IMUtoACC, Tg), model kalibr", true},
      {Target::px4, "px4", "PX4",
       "a PX4 parameter file QGroundControl loads: CAL_ACCn_*OFF/*SCALE, CAL_GYROn_*OFF, TC_An_/TC_Gn_*", false},
      {Target::ardupilot, "ardupilot", "ArduPilot",
       "an ArduPilot .parm file: INS_ACCOFFS/ACCSCAL/GYROFFS, INS_TCALn_* (ArduPilot 4.1 and later)", false},
      {Target::imu_tk, "imu-tk", "imu_tk", "imu_tk's two .calib files (T, K, B on raw counts: X' = T·K·(X − B))", true},
      {Target::ros, "ros", "ROS (imu_calib)",
       "a ROS YAML: imu_calib's SM and bias per sensor, sensor_msgs/Imu covariances", true},
  };
  return all;
}

std::optional<Target> parse_target(const std::string& name) {
  for (const auto& t : targets())
    if (name == t.name) return t.target;
  if (name == "imu_tk") return Target::imu_tk;
  return std::nullopt;
}

const char* tool_name(Target target) {
  for (const auto& t : targets())
    if (t.target == target) return t.tool;
  return "?";
}

const char* to_string(Target target) {
  for (const auto& t : targets())
    if (t.target == target) return t.name;
  return "?";
}

std::string ProjectionOptions::validate(Target target) const {
  if (!(std::isfinite(gravity) && gravity > 9.7 && gravity < 9.9))
    return fmt::format("--gravity {} m/s² is not a gravity on Earth (9.7–9.9; standard 9.80665)", gravity);
  if (imu_index >= 0) {
    if (target == Target::px4 && imu_index > 3)
      return fmt::format("--imu-index {}: PX4 numbers its IMUs 0–3 (CAL_ACC0…CAL_ACC3)", imu_index);
    if (target == Target::ardupilot && (imu_index < 1 || imu_index > 3))
      return fmt::format("--imu-index {}: ArduPilot numbers its IMUs 1–3 (INS_ACCOFFS, INS_ACC2OFFS, INS_ACC3OFFS)",
                         imu_index);
    if (target != Target::px4 && target != Target::ardupilot)
      return fmt::format("--imu-index picks a flight controller's IMU slot: give it with px4 or ardupilot, not {}",
                         to_string(target));
  }
  for (const auto* ds : {&accel_datasheet, &gyro_datasheet})
    if (*ds && (!(*ds)->sensitivity.allFinite() || !(*ds)->offset.allFinite() ||
                (*ds)->sensitivity.cwiseAbs().minCoeff() == 0))
      return "a datasheet sensitivity must be a finite number other than 0 and its offset finite";
  return "";
}

Eigen::Vector3d InputConversion::to_si(const Eigen::Vector3d& counts) const {
  return scale() * (counts - zero);
}

Eigen::Matrix3d InputConversion::scale() const {
  return (Eigen::Vector3d::Constant(si_per_unit).cwiseQuotient(counts_per_unit)).asDiagonal();
}

Eigen::Vector3d TargetThermal::at(double temp_c) const {
  const double d = std::clamp(temp_c, min_c, max_c) - reference_c;
  Eigen::Vector3d v = Eigen::Vector3d::Zero();
  for (int i = 0; i < 3; ++i) {
    double p = d;
    for (const double c : coefficients[static_cast<std::size_t>(i)]) {
      v[i] += c * p;
      p *= d;
    }
  }
  return v;
}

Eigen::Vector3d TargetSensor::value(const Eigen::Vector3d& counts, double temp_c) const {
  Eigen::Vector3d m = input.to_si(counts);
  if (thermal) m -= thermal->at(temp_c);
  return P * (m - o);
}

namespace {

// One point per segment of the captures: its samples' counts at the reference
// temperature and calbench's values of them, each averaged over the segment, so
// that every pose weighs the same in the least-squares line however long it was held.
struct Sample {
  Eigen::Vector3d counts, value;
};

std::vector<Sample> segment_points(const Observations& obs, const SensorCalibration& sec, Sensor sensor) {
  std::vector<Sample> out;
  for (const auto& s : obs.segments) {
    const auto& v = sensor == Sensor::accel ? s.acc : s.gyr;
    if (v.empty()) continue;
    Sample p{Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()};
    for (std::size_t j = 0; j < v.size(); ++j) {
      const Eigen::Vector3d c = sec.thermal && j < s.temp.size() ? sec.thermal->at_reference(v[j], s.temp[j]) : v[j];
      p.counts += c / static_cast<double>(v.size());
      p.value += calibrate(sec.model, c) / static_cast<double>(v.size());
    }
    out.push_back(p);
  }
  return out;
}

// y = A·(V − b), the section at its reference temperature made affine in counts.
struct Affine {
  Eigen::Matrix3d A = Eigen::Matrix3d::Identity();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  std::string lost;  // what the affine part leaves out, or ""
};

bool is_affine(const SensorModel& m) {
  if (std::holds_alternative<PerAxisLinear>(m)) return true;
  if (const auto* x = std::get_if<MatrixModel>(&m)) return x->quadratic.isZero(0) && x->cubic.isZero(0);
  return false;
}

Expected<Affine> affine_part(const SensorCalibration& sec, const std::vector<Sample>& points) {
  Affine af;
  if (const auto* l = std::get_if<PerAxisLinear>(&sec.model)) {
    af.A = l->sensitivity.cwiseInverse().asDiagonal();
    af.b = l->offset;
    return af;
  }
  const auto* m = std::get_if<MatrixModel>(&sec.model);
  if (m && is_affine(sec.model)) {
    af.A = m->matrix * m->normaliser.cwiseInverse().asDiagonal();
    af.b = m->bias;
    return af;
  }
  // Non-linear: the least-squares line through calbench's own values on the captures' segments.
  if (points.size() < 8) {
    if (m) {
      af.A = m->matrix * m->normaliser.cwiseInverse().asDiagonal();
      af.b = m->bias;
      af.lost = "the non-linear terms (quadratic, cubic): dropped, no captures to fit a line over";
      return af;
    }
    // Piecewise without captures: per axis, the least-squares line through its knots.
    const auto& pw = std::get<Piecewise>(sec.model);
    af.A.setZero();
    for (int i = 0; i < 3; ++i) {
      const auto& ax = pw.axes[static_cast<std::size_t>(i)];
      const double n = static_cast<double>(ax.counts.size());
      double mx = 0, my = 0;
      for (std::size_t k = 0; k < ax.counts.size(); ++k) mx += ax.counts[k] / n, my += ax.values[k] / n;
      double sxy = 0, sxx = 0;
      for (std::size_t k = 0; k < ax.counts.size(); ++k)
        sxy += (ax.counts[k] - mx) * (ax.values[k] - my), sxx += (ax.counts[k] - mx) * (ax.counts[k] - mx);
      if (sxx == 0 || sxy == 0) return fail(ErrorKind::degenerate, "a piecewise axis has no slope");
      af.A(i, i) = sxy / sxx;
      af.b[i] = mx - my / af.A(i, i);
    }
    af.lost = "the piecewise knots: replaced by each axis's least-squares line through them (no captures)";
    return af;
  }
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : points) mean += p.counts / static_cast<double>(points.size());
  Eigen::MatrixXd X(static_cast<Eigen::Index>(points.size()), 4), Y(static_cast<Eigen::Index>(points.size()), 3);
  for (std::size_t k = 0; k < points.size(); ++k) {
    const auto r = static_cast<Eigen::Index>(k);
    X.row(r) << (points[k].counts - mean).transpose(), 1.0;
    Y.row(r) = points[k].value.transpose();
  }
  const Eigen::MatrixXd coef = X.colPivHouseholderQr().solve(Y);  // 4×3
  af.A = coef.topRows(3).transpose();
  if (!af.A.allFinite() || std::abs(af.A.determinant()) < 1e-300)
    return fail(ErrorKind::degenerate,
                fmt::format("the captures do not span the {} axes: no straight line to project onto", sec.method));
  af.b = mean - af.A.inverse() * coef.row(3).transpose();
  af.lost = fmt::format(
      "the {} (non-linear): replaced by the least-squares straight line through calbench's values "
      "on the {} segments of the captures",
      std::holds_alternative<Piecewise>(sec.model) ? "piecewise knots" : "quadratic and cubic terms", points.size());
  return af;
}

// X = L·Q, L lower-triangular with a positive diagonal, Q a rotation.
bool lq(const Eigen::Matrix3d& X, Eigen::Matrix3d& L, Eigen::Matrix3d& Q) {
  Eigen::HouseholderQR<Eigen::Matrix3d> qr(X.transpose());
  const Eigen::Matrix3d R = qr.matrixQR().triangularView<Eigen::Upper>();
  const Eigen::Matrix3d Q1 = qr.householderQ();
  Eigen::Vector3d s;
  for (int i = 0; i < 3; ++i) s[i] = R(i, i) < 0 ? -1 : 1;
  L = R.transpose() * s.asDiagonal();
  Q = s.asDiagonal() * Q1.transpose();
  return Q.determinant() > 0;
}

// X = Q·U, U upper-triangular with a positive diagonal, Q a rotation: Xᵀ's LQ decomposition, transposed.
bool qr_positive(const Eigen::Matrix3d& X, Eigen::Matrix3d& Q, Eigen::Matrix3d& U) {
  Eigen::Matrix3d L, Qt;
  const bool rotation = lq(X.transpose(), L, Qt);
  Q = Qt.transpose();
  U = L.transpose();
  return rotation;
}

double largest_off_diagonal(const Eigen::Matrix3d& P) {
  double worst = 0;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c)
      if (r != c) worst = std::max(worst, std::abs(P(r, c) / P(c, c)));
  return worst;
}

InputConversion input_for(Target target, Sensor sensor, const Affine& af, const ProjectionOptions& opt) {
  InputConversion in;
  const auto& ds = sensor == Sensor::accel ? opt.accel_datasheet : opt.gyro_datasheet;
  if (target == Target::imu_tk) {
    in.unit = "counts";
    in.source = "the raw counts (imu_tk calibrates counts)";
    return in;
  }
  in.si_per_unit = sensor == Sensor::accel ? opt.gravity : core::kRad;
  in.unit = sensor == Sensor::accel ? "m/s^2" : "rad/s";
  const Eigen::Vector3d fitted_sensitivity = af.A.diagonal().cwiseInverse();
  in.counts_per_unit = ds ? ds->sensitivity : fitted_sensitivity;
  const bool bias_online = target == Target::kalibr || target == Target::openvins;
  in.zero = bias_online || !ds ? af.b : ds->offset;
  const std::string sens = ds ? fmt::format("the datasheet's sensitivity ({})", opt.datasheet_source)
                              : "calbench's fitted per-axis sensitivity (no datasheet known)";
  if (bias_online)
    in.source = fmt::format("{}, zero at calbench's fitted bias ({} estimates the bias online; its file holds none)",
                            sens, to_string(target));
  else
    in.source = ds ? fmt::format("the datasheet's sensitivity and offset ({})", opt.datasheet_source)
                   : "calbench's fitted per-axis sensitivity and offset (no datasheet known, so the offsets "
                     "written are 0 and the scales near 1: give the node's datasheet for the driver it has)";
  return in;
}

}  // namespace

SensorCalibration calbench_section(const TargetSensor& t, const Eigen::Matrix3d& R, double s,
                                   const std::string& method) {
  const Eigen::Matrix3d D = t.input.scale();
  MatrixModel mm;
  mm.matrix = R * t.P * D / s;
  mm.bias = t.input.zero + D.inverse() * t.o;
  SensorCalibration out;
  out.method = method;
  out.model = mm;
  if (t.thermal) {
    ThermalCorrection tc;
    tc.reference_c = t.thermal->reference_c;
    tc.min_c = t.thermal->min_c;
    tc.max_c = t.thermal->max_c;
    for (std::size_t i = 0; i < 3; ++i)
      for (const double c : t.thermal->coefficients[i])
        tc.axes[i].bias.coefficients.push_back(c / D(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(i)));
    out.thermal = tc;
  }
  return out;
}

namespace {

// Points the calibration itself maps to known values: 26 gravity directions
// (accel), ±90 °/s about each axis (gyro), at the reference temperature.
Eigen::Vector3d counts_giving(const SensorCalibration& sec, const Eigen::Vector3d& physical) {
  Eigen::Vector3d x;
  if (auto c = counts_for(sec.model, physical)) {
    x = *c;
  } else {  // piecewise: each axis's knots inverted
    const auto& pw = std::get<Piecewise>(sec.model);
    for (int i = 0; i < 3; ++i) {
      const auto& ax = pw.axes[static_cast<std::size_t>(i)];
      std::size_t k = 0;
      while (k + 2 < ax.counts.size() && (physical[i] - ax.values[k + 1]) * (ax.values[k + 1] - ax.values[k]) > 0) ++k;
      const double slope = (ax.values[k + 1] - ax.values[k]) / (ax.counts[k + 1] - ax.counts[k]);
      x[i] = ax.counts[k] + (physical[i] - ax.values[k]) / slope;
    }
  }
  return x;  // at the reference temperature the thermal correction is the identity
}

Observations synthetic_observations(const CalibrationFile& file) {
  Observations obs;
  obs.recording_source = "(points the calibration maps to known values)";
  obs.has_gyro = file.gyro.has_value();
  const double ref_c = file.accel && file.accel->thermal ? file.accel->thermal->reference_c
                       : file.gyro && file.gyro->thermal ? file.gyro->thermal->reference_c
                                                         : 25;
  obs.has_temp = is_thermal(file);
  const Eigen::Vector3d still = Eigen::Vector3d::Zero(), up(0, 0, 1);
  auto add = [&](const std::string& name, ReferenceKind kind, const Eigen::Vector3d& value, const Eigen::Vector3d& g,
                 const Eigen::Vector3d& w) {
    SegmentObservation s;
    s.ref.name = name;
    s.ref.kind = kind;
    s.ref.value = value;
    s.ref.use = SegmentUse::verify;
    if (kind == ReferenceKind::static_known) {
      Eigen::Index ax = 0;
      value.cwiseAbs().minCoeff(&ax);  // the most horizontal axis: its tilt moves most
      s.ref.tilt_axis = static_cast<int>(ax);
    }
    const Eigen::Vector3d acc = file.accel ? counts_giving(*file.accel, g) : Eigen::Vector3d::Zero();
    const Eigen::Vector3d gyr = file.gyro ? counts_giving(*file.gyro, w) : Eigen::Vector3d::Zero();
    for (int k = 0; k < 2; ++k) {
      s.t.push_back(k);
      s.acc.push_back(acc);
      if (file.gyro) s.gyr.push_back(gyr);
      if (obs.has_temp) s.temp.push_back(ref_c);
    }
    s.first_line = s.last_line = 0;
    s.summarise();
    obs.segments.push_back(std::move(s));
  };
  for (int x = -1; x <= 1; ++x)
    for (int y = -1; y <= 1; ++y)
      for (int z = -1; z <= 1; ++z) {
        if (x == 0 && y == 0 && z == 0) continue;
        const Eigen::Vector3d d = Eigen::Vector3d(x, y, z).normalized();
        add(fmt::format("g({},{},{})", x, y, z), ReferenceKind::static_known, d, d, still);
      }
  if (file.gyro)
    for (int i = 0; i < 3; ++i)
      for (const double r : {-90.0, 90.0}) {
        Eigen::Vector3d w = Eigen::Vector3d::Zero();
        w[i] = r;
        add(fmt::format("{}{:+g}dps", "xyz"[i], r), ReferenceKind::rate, w, up, w);
      }
  return obs;
}

FitResult as_fit(const SensorCalibration& sec, Sensor sensor) {
  FitResult f;
  f.method = sec.method;
  f.sensor = sensor;
  f.model = sec.model;
  f.thermal = sec.thermal;
  return f;
}

// Pooled per-sample standard deviation of the calibrated values at rest, SI, per axis.
std::optional<Eigen::Vector3d> noise_at_rest(const Observations& obs, const SensorCalibration& sec, Sensor sensor,
                                             double s) {
  Eigen::Vector3d ss = Eigen::Vector3d::Zero();
  double dof = 0;
  for (const auto& seg : obs.segments) {
    if (!seg.ref.is_static()) continue;
    const auto& v = sensor == Sensor::accel ? seg.acc : seg.gyr;
    if (v.size() < 2) continue;
    std::vector<Eigen::Vector3d> y;
    y.reserve(v.size());
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (std::size_t k = 0; k < v.size(); ++k) {
      const double t = k < seg.temp.size() ? seg.temp[k] : (sec.thermal ? sec.thermal->reference_c : 25);
      y.push_back(apply_section(sec, v[k], t) * s);
      mean += y.back() / static_cast<double>(v.size());
    }
    for (const auto& e : y) ss += (e - mean).cwiseAbs2();
    dof += static_cast<double>(v.size() - 1);
  }
  if (dof < 1) return std::nullopt;
  return Eigen::Vector3d((ss / dof).cwiseSqrt());
}

std::string matrix_text(const Eigen::Matrix3d& m) {
  return fmt::format("[[{:.6f}, {:.6f}, {:.6f}], [{:.6f}, {:.6f}, {:.6f}], [{:.6f}, {:.6f}, {:.6f}]]", m(0, 0), m(0, 1),
                     m(0, 2), m(1, 0), m(1, 1), m(1, 2), m(2, 0), m(2, 1), m(2, 2));
}

}  // namespace

Expected<Projection> project(const CalibrationFile& file, Target target, const ProjectionOptions& opt,
                             const Observations* captures) {
  if (auto bad = opt.validate(target); !bad.empty()) return fail(ErrorKind::invalid_input, bad);
  if (!file.accel && !file.gyro)
    return fail(ErrorKind::insufficient, fmt::format("{} has no accelerometer and no gyroscope section", file.serial));
  Projection p;
  p.target = target;
  p.serial = file.serial;
  p.model = file.model;
  p.firmware = file.firmware;
  p.checksum = checksum(file);
  p.gravity = opt.gravity;
  p.imu_index = opt.imu_index >= 0 ? opt.imu_index : (target == Target::ardupilot ? 1 : 0);
  const bool flight_controller = target == Target::px4 || target == Target::ardupilot;
  const std::string tool = tool_name(target);
  // Without captures, points the calibration itself maps to known values (made only then).
  std::optional<Observations> synthetic;
  if (!captures) synthetic = synthetic_observations(file);
  const Observations& eval = captures ? *captures : *synthetic;

  // Each sensor's affine part, input conversion and P_b, o.
  struct Stage {
    Sensor sensor;
    const SensorCalibration* sec;
    Affine af;
    InputConversion in;
    double s;
    Eigen::Matrix3d Pb;
    Eigen::Vector3d o;
  };
  std::vector<Stage> stages;
  for (const auto sensor : {Sensor::accel, Sensor::gyro}) {
    const auto& sec = sensor == Sensor::accel ? file.accel : file.gyro;
    if (!sec) {
      p.notes.push_back(fmt::format(
          "no {} section: {}", sensor == Sensor::accel ? "accelerometer" : "gyroscope",
          file.skipped.count(to_string(sensor)) ? file.skipped.at(to_string(sensor)) : "the file has none"));
      continue;
    }
    auto af = affine_part(*sec, captures ? segment_points(*captures, *sec, sensor) : std::vector<Sample>{});
    if (!af) return tl::unexpected(af.error());
    if (!af->lost.empty()) p.lost.push_back(fmt::format("{}: {}", to_string(sensor), af->lost));
    Stage st{sensor, &*sec, *af, input_for(target, sensor, *af, opt), 0, {}, {}};
    st.s = sensor == Sensor::accel ? opt.gravity : core::kRad;
    const Eigen::Matrix3d D = st.in.scale();
    st.Pb = st.s * st.af.A * D.inverse();
    st.o = D * (st.af.b - st.in.zero);
    stages.push_back(st);
  }
  const Stage* acc = nullptr;
  const Stage* gyr = nullptr;
  for (const auto& st : stages) (st.sensor == Sensor::accel ? acc : gyr) = &st;

  // The frame: Kalibr's and OpenVINS's accelerometer triangle, imu_tk's "body" frame.
  if (acc && (target == Target::kalibr || target == Target::openvins)) {
    Eigen::Matrix3d M, C;
    if (!lq(acc->Pb.inverse(), M, C))
      return fail(ErrorKind::degenerate, fmt::format("{}: the accelerometer's axes form a left-handed frame: {} "
                                                     "takes a triangular scale-misalignment and a rotation",
                                                     file.serial, tool));
    p.rotation = C.transpose();
  }
  if (acc && target == Target::imu_tk) {
    Eigen::Matrix3d Q, U;
    if (!qr_positive(acc->Pb, Q, U))
      return fail(ErrorKind::degenerate,
                  fmt::format("{}: the accelerometer's axes form a left-handed frame: imu_tk takes a rotation and "
                              "an upper-triangular misalignment",
                              file.serial));
    p.rotation = Q;
  }
  const Eigen::Matrix3d& R = p.rotation;

  std::vector<std::string> refused;
  for (const auto& st : stages) {
    TargetSensor t;
    t.sensor = st.sensor;
    t.input = st.in;
    t.o = st.o;
    const std::string name = st.sensor == Sensor::accel ? "accelerometer" : "gyroscope";
    switch (target) {
      case Target::px4:
      case Target::ardupilot:
        if (st.sensor == Sensor::accel) {
          t.P = st.Pb.diagonal().asDiagonal();
          if (const double off = largest_off_diagonal(st.Pb); off > 0)
            p.lost.push_back(fmt::format(
                "accelerometer: the cross-axis and misalignment terms ({} holds a diagonal scale; the largest "
                "was {:.3f} % of its axis)",
                tool, 100 * off));
        } else {
          t.P.setIdentity();
          p.lost.push_back(fmt::format(
              "gyroscope: the scale and cross-axis terms ({} holds an offset only; the scale was {:.3f} % from 1 "
              "at worst, the cross-axis {:.3f} %)",
              tool, 100 * (st.Pb.diagonal().array() - 1).abs().maxCoeff(), 100 * largest_off_diagonal(st.Pb)));
        }
        break;
      case Target::kalibr:
      case Target::openvins:
        t.P = R.transpose() * st.Pb;
        if (st.sensor == Sensor::gyro) {
          // M_g·C_gyro_i = P⁻¹: an LQ decomposition; a reflection keeps its sign on M_g's last column.
          Eigen::Matrix3d M, C;
          if (!lq(t.P.inverse(), M, C)) C.row(2) *= -1;
          t.axes = C;
        }
        break;
      case Target::imu_tk:
        t.P = R.transpose() * st.Pb;
        break;
      case Target::ros:
        t.P = st.Pb;
        break;
    }
    // Temperature.
    if (st.sec->thermal) {
      const auto& th = *st.sec->thermal;
      bool has_scale = false;
      for (const auto& ax : th.axes) has_scale |= ax.scale.order() > 0;
      if (flight_controller) {
        TargetThermal tt;
        tt.reference_c = th.reference_c;
        tt.min_c = th.min_c;
        tt.max_c = th.max_c;
        const Eigen::Matrix3d D = st.in.scale();
        for (std::size_t i = 0; i < 3; ++i)
          for (const double c : th.axes[i].bias.coefficients)
            tt.coefficients[i].push_back(c * D(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(i)));
        t.thermal = tt;
        if (has_scale)
          p.lost.push_back(
              fmt::format("{}: the thermal scale polynomial ({} corrects the bias with temperature, "
                          "not the scale)",
                          name, tool));
        if (target == Target::ardupilot) {
          const double tmid = 0.5 * (tt.min_c + tt.max_c);
          if (tt.min_c < kArduPilotTcalMinC || tt.max_c > kArduPilotTcalMaxC || tmid <= 0) {
            const std::string why =
                tmid <= 0 ? fmt::format(
                                "its mid temperature {:.2f} °C: ArduPilot ignores a temperature calibration "
                                "whose (TMIN + TMAX)/2 is not above 0 °C",
                                tmid)
                          : fmt::format("its range {:.2f}..{:.2f} °C: INS_TCALn_TMIN and TMAX take {}..{} °C", tt.min_c,
                                        tt.max_c, kArduPilotTcalMinC, kArduPilotTcalMaxC);
            if (!opt.clamp) {
              refused.push_back(fmt::format("INS_TCAL{}_TMIN/TMAX ({}): {}", p.imu_index, name, why));
            } else {
              p.clamped.push_back(fmt::format("{}'s temperature calibration left out ({})", name, why));
              t.thermal.reset();
            }
          }
        }
      } else {
        p.lost.push_back(
            fmt::format("{}: the temperature correction ({} holds none): the file holds the "
                        "calibration at {:.2f} °C",
                        name, tool, th.reference_c));
      }
      p.reference_c = th.reference_c;
    }
    // Limits.
    if (target == Target::ardupilot && st.sensor == Sensor::accel) {
      const std::string prefix = p.imu_index == 1 ? "INS_ACC" : fmt::format("INS_ACC{}", p.imu_index);
      for (int i = 0; i < 3; ++i) {
        double& sc = t.P(i, i);
        if (!(sc >= kArduPilotScaleMin && sc <= kArduPilotScaleMax)) {
          const std::string param = fmt::format("{}SCAL_{}", prefix, kTargetAxes[i]);
          if (!opt.clamp) {
            refused.push_back(fmt::format("{} would be {:.4f}: ArduPilot takes {}–{}", param, sc, kArduPilotScaleMin,
                                          kArduPilotScaleMax));
          } else {
            const double was = sc;
            sc = std::clamp(sc, kArduPilotScaleMin, kArduPilotScaleMax);
            p.clamped.push_back(fmt::format("{} {:.4f} written as {}", param, was, sc));
          }
        }
        double& off = t.o[i];
        if (!(std::abs(off) <= kArduPilotAccelOffsetMax)) {
          const std::string param = fmt::format("{}OFFS_{}", prefix, kTargetAxes[i]);
          if (!opt.clamp) {
            refused.push_back(
                fmt::format("{} would be {:.4f} m/s²: ArduPilot takes ±{} m/s²", param, off, kArduPilotAccelOffsetMax));
          } else {
            const double was = off;
            off = std::clamp(off, -kArduPilotAccelOffsetMax, kArduPilotAccelOffsetMax);
            p.clamped.push_back(fmt::format("{} {:.4f} m/s² written as {}", param, was, off));
          }
        }
      }
    }
    if (target == Target::px4 && st.sensor == Sensor::accel)
      for (int i = 0; i < 3; ++i)
        if (!(t.P(i, i) > 0))
          refused.push_back(
              fmt::format("CAL_ACC{}_{}SCALE would be {:.4f}: PX4 takes a positive scale (an axis "
                          "pointing backwards is a rotation, CAL_ACC{}_ROT)",
                          p.imu_index, kTargetAxes[i], t.P(i, i), p.imu_index));
    t.as_calbench = calbench_section(t, R, st.s, fmt::format("{} ({})", to_string(target), st.sec->method));
    (st.sensor == Sensor::accel ? p.accel : p.gyro) = std::move(t);
  }
  if (!refused.empty()) {
    std::string msg = fmt::format("{}: {} cannot take this calibration:", file.serial, tool);
    for (const auto& r : refused) msg += "\n  " + r;
    msg += "\ngive --clamp to write the values at the limits and see what that loses";
    return fail(ErrorKind::invalid_input, msg);
  }

  // The frame and what the reader needs to know.
  switch (target) {
    case Target::px4:
      p.frame =
          "the sensor's own axes as calbench calibrated them; PX4 turns them by CAL_ACCn_ROT / CAL_GYROn_ROT "
          "after the offsets and scales (Calibration::Correct)";
      break;
    case Target::ardupilot:
      p.frame =
          "the sensor's own axes as calbench calibrated them; ArduPilot applies offsets and scales before "
          "AHRS_ORIENTATION's rotation (AP_InertialSensor_Backend::_rotate_and_correct_accel)";
      break;
    case Target::kalibr:
    case Target::openvins:
      p.frame = fmt::format(
          "the IMU frame i, the accelerometer's triangular frame {}: a vector in calbench's "
          "frame b is C_i_b·v in i (T_i_b's rotation), C_i_b = {}",
          target == Target::kalibr ? "(accelerometers.M lower-triangular)" : "(Ta lower-triangular, R_IMUtoACC = I)",
          matrix_text(R.transpose()));
      break;
    case Target::imu_tk:
      p.frame = fmt::format(
          "imu_tk's accelerometer \"body\" frame (T upper-triangular: x along the accelerometer's "
          "x, y in its x-y plane); calbench's frame = R·imu_tk's, R = {}",
          matrix_text(R));
      break;
    case Target::ros:
      p.frame = "calbench's frame: the node's axes as its references name them (REP 145: the IMU's own frame)";
      break;
  }
  for (const auto* t : {&p.accel, &p.gyro})
    if (*t)
      p.notes.push_back(
          fmt::format("{} input: m = (counts − zero)·{:.17g}/counts_per_unit in {}, zero = [{:.17g}, "
                      "{:.17g}, {:.17g}], counts_per_unit = [{:.17g}, {:.17g}, {:.17g}]: {}",
                      to_string((*t)->sensor), (*t)->input.si_per_unit, (*t)->input.unit, (*t)->input.zero[0],
                      (*t)->input.zero[1], (*t)->input.zero[2], (*t)->input.counts_per_unit[0],
                      (*t)->input.counts_per_unit[1], (*t)->input.counts_per_unit[2], (*t)->input.source));
  if (p.accel)
    p.notes.push_back(
        fmt::format("gravity: 1 g = {} m/s²{}", opt.gravity,
                    opt.gravity == kStandardGravity ? " (standard gravity; --gravity for a local one)" : ""));

  // The loss, the noise, the rate and the temperature from the evaluation segments.
  for (const auto& st : stages) {
    const auto& target_sensor = st.sensor == Sensor::accel ? *p.accel : *p.gyro;
    SensorLoss l;
    l.sensor = st.sensor;
    l.synthetic = captures == nullptr;
    const SegmentUse use = has_segments(eval, SegmentUse::verify, st.sensor) ? SegmentUse::verify : SegmentUse::fit;
    l.held_out = use == SegmentUse::verify;
    const Scores own = score(as_fit(*st.sec, st.sensor), eval, use);
    const Scores theirs = score(as_fit(target_sensor.as_calbench, st.sensor), eval, use);
    if (st.sensor == Sensor::accel) {
      l.segments = own.norm_count;
      l.calbench = own.tilt_rmse_deg, l.target = theirs.tilt_rmse_deg;
      l.calbench_other = own.norm_rms_g, l.target_other = theirs.norm_rms_g;
    } else {
      l.segments = own.rate_count + own.zero_rate_count;
      l.calbench = own.rate_rmse_dps, l.target = theirs.rate_rmse_dps;
      l.calbench_other = own.rate_vector_rmse_dps, l.target_other = theirs.rate_vector_rmse_dps;
    }
    p.loss.push_back(l);
    if (captures && !file.noise) {
      (st.sensor == Sensor::accel ? p.accel_noise_sd : p.gyro_noise_sd) =
          noise_at_rest(*captures, target_sensor.as_calbench, st.sensor, st.s);
      p.noise_from = "the per-sample variance of the calibrated values at rest on the captures' static segments";
    }
  }
  if (file.noise) {
    const auto& n = *file.noise;
    const double g = opt.gravity;
    if (n.accel && n.gyro) {
      Projection::KalibrNoise k;
      k.accelerometer_noise_density = n.accel->white.maxCoeff() * g;
      k.accelerometer_random_walk = n.accel->random_walk.maxCoeff() * g;
      k.gyroscope_noise_density = n.gyro->white.maxCoeff() * core::kRad;
      k.gyroscope_random_walk = n.gyro->random_walk.maxCoeff() * core::kRad;
      k.recording = n.recording;
      p.kalibr_noise = k;
    }
    // sensor_msgs/Imu's covariance is a message's: the white noise over one sample, N·√rate.
    const double rate = p.rate_hz.value_or(n.rate_hz);
    if (n.accel) p.accel_noise_sd = Eigen::Vector3d(n.accel->white * std::sqrt(rate) * g);
    if (n.gyro) p.gyro_noise_sd = Eigen::Vector3d(n.gyro->white * std::sqrt(rate) * core::kRad);
    p.noise_from =
        fmt::format("the white noise of the file's noise section (calbench noise on {}) at {:g} Hz", n.recording, rate);
  }
  if (captures) {
    double n = 0, sum = 0, tsum = 0, tn = 0;
    for (const auto& s : captures->segments) {
      if (s.size() > 1 && s.duration > 0) sum += static_cast<double>(s.size() - 1) / s.duration, ++n;
      if (s.ref.use == SegmentUse::fit && s.temp_mean) tsum += *s.temp_mean, ++tn;
    }
    if (n > 0) p.rate_hz = sum / n;
    if (!p.reference_c && tn > 0) p.reference_c = tsum / tn;
  }
  if (!p.reference_c)
    p.notes.push_back("temperature: not modelled, and no captures say at which temperature it was calibrated");
  else if (!is_thermal(file))
    p.notes.push_back(
        fmt::format("temperature: not modelled; the fitted captures' mean was {:.2f} °C", *p.reference_c));
  return p;
}

std::string loss_summary(const Projection& p) {
  std::string out;
  for (const auto& l : p.loss) {
    if (!out.empty()) out += "; ";
    const char* where = l.synthetic  ? "on points the calibration maps to known values (no captures)"
                        : l.held_out ? "on the held-out segments"
                                     : "on the fitted segments (nothing held out)";
    if (l.sensor == Sensor::accel)
      out += fmt::format(
          "accel tilt RMSE {:.4f}° (calbench {:.4f}°), |a| − 1 g RMS {:.5f} g (calbench {:.5f} g), {} "
          "segment{} {}",
          l.target, l.calbench, l.target_other, l.calbench_other, l.segments, l.segments == 1 ? "" : "s", where);
    else
      out += fmt::format(
          "gyro rate RMSE {:.4f} °/s (calbench {:.4f} °/s), |ω − ω_ref| RMS {:.4f} °/s (calbench "
          "{:.4f} °/s), {} segment{} {}",
          l.target, l.calbench, l.target_other, l.calbench_other, l.segments, l.segments == 1 ? "" : "s", where);
  }
  return out;
}

}  // namespace calbench::calib
