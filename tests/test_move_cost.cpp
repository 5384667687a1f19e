// The move-based gyroscope fit (imu_tk's method, `--detect-static`): the
// closed-form Jacobian of a move's cost against automatic differentiation, the
// closed-form starting scale, and the fit from rests and moves alone against a
// node with known parameters.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>

#include "calib/fit_support.hpp"
#include "calib/methods.hpp"
#include "calib/move_cost.hpp"
#include "calib/observations.hpp"

using namespace calbench;
using namespace calbench::calib;

namespace {

constexpr double kPi = 3.14159265358979323846;

// A node whose gyroscope reads V = M⁻¹·ω + b (so that M·(V − b) = ω, deg/s)
// and whose accelerometer reads 2048 counts per g about 2048.
struct TrueNode {
  Eigen::Matrix3d m;
  Eigen::Vector3d b{32771, 32458, 32513};
  TrueNode() {
    m << 1.0, 0.006, 0.001, 0.008, 1.0, -0.05, 0.025, -0.002, 1.0;
    m *= 0.012;
  }
};

// Rests and moves between them, each move about one fixed axis of the sensor
// (or, with `two_axes`, about one axis and then another), sampled at `rate_hz`.
struct Session {
  Recording rec;
  References refs;
};

Session rests_and_moves(const TrueNode& node, int moves, bool two_axes, double rate_hz = 200) {
  std::mt19937_64 rng(11);
  std::normal_distribution<double> noise(0, 0.3);
  std::uniform_real_distribution<double> uni(-1, 1);
  Session s;
  s.rec.has_gyro = true;
  s.rec.source = "moves.csv";
  s.refs.source = "moves.refs";
  s.refs.node.serial = "MOVES";
  Eigen::Vector3d g(0.2, -0.3, 0.93);  // gravity in the sensor frame, g
  g.normalize();
  double t = 0;
  const double dt = 1 / rate_hz;
  auto add = [&](const std::string& name, const Eigen::Vector3d& w) {
    RecordingRow r;
    r.t = t;
    r.acc = 2048 * g + Eigen::Vector3d::Constant(2048) + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    r.gyr = node.m.inverse() * w + node.b + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    s.rec.add_row(r, name);
    t += dt;
  };
  auto rest = [&](int k) {
    const std::string name = "rest_" + std::to_string(k);
    for (int i = 0; i < 2 * rate_hz; ++i) add(name, Eigen::Vector3d::Zero());
    SegmentReference ref;
    ref.name = name;
    ref.kind = ReferenceKind::static_unknown;
    s.refs.segments.push_back(ref);
  };
  // Turns about `axis` by `deg` with a rate of sin² shape; gravity turns back.
  auto turn = [&](const std::string& name, Eigen::Vector3d axis, double deg, double seconds) {
    axis.normalize();
    const int n = static_cast<int>(seconds * rate_hz);
    for (int i = 0; i <= n; ++i) {
      const double x = static_cast<double>(i) / n;
      const double w = deg / seconds * 2 * std::pow(std::sin(kPi * x), 2);  // ∫ = deg
      add(name, axis * w);
      if (i < n) {
        const double x1 = static_cast<double>(i + 1) / n;
        const double w1 = deg / seconds * 2 * std::pow(std::sin(kPi * x1), 2);
        g = Eigen::AngleAxisd(-0.5 * (w + w1) * dt * kPi / 180, axis) * g;
      }
    }
  };
  rest(0);
  for (int k = 0; k < moves; ++k) {
    const std::string name = "move_" + std::to_string(k);
    Eigen::Vector3d axis(uni(rng), uni(rng), uni(rng));
    axis -= axis.dot(g) * g;  // mostly across gravity, so that the move is seen
    axis += 0.2 * g;
    const double deg = 60 + 60 * std::abs(uni(rng));
    if (two_axes) {
      turn(name, g.cross(axis), deg, 0.8);
      turn(name, axis.cross(g).cross(g), deg, 0.8);
    } else {
      turn(name, axis, deg * (k % 2 ? -1 : 1), 1.5);
    }
    rest(k + 1);
    SegmentReference ref;
    ref.name = name;
    ref.kind = ReferenceKind::transition;
    ref.from = "rest_" + std::to_string(k);
    ref.to = "rest_" + std::to_string(k + 1);
    s.refs.segments.push_back(ref);
  }
  return s;
}

// TransitionCost under the linear model, differentiated by Jets.
struct AutoLinear {
  detail::TransitionCost move;
  template <typename T>
  bool operator()(const T* m, const T* b, T* r) const {
    return move(m, b, static_cast<const T*>(nullptr), static_cast<const T*>(nullptr), r);
  }
};

void expect_same_jacobian(const SegmentObservation& seg, const Eigen::Vector3d& to) {
  const detail::TransitionCost move{&seg, Eigen::Vector3d(0.2, -0.3, 0.93).normalized(), to,
                                    Eigen::Vector3d::Constant(80)};
  detail::LinearTransitionCost closed(move);
  ceres::AutoDiffCostFunction<AutoLinear, 3, 9, 3> automatic(new AutoLinear{move});
  // Away from the truth, so that every term of the Jacobian matters.
  double m[9] = {0.97, 0.01, -0.02, 0.015, 1.03, 0.04, -0.01, 0.02, 0.99};
  double b[3] = {32760, 32470, 32500};
  const double* params[2] = {m, b};
  double r1[3], r2[3], jm1[27], jm2[27], jb1[9], jb2[9];
  double* j1[2] = {jm1, jb1};
  double* j2[2] = {jm2, jb2};
  ASSERT_TRUE(closed.Evaluate(params, r1, j1));
  ASSERT_TRUE(automatic.Evaluate(params, r2, j2));
  double scale = 0;
  for (int i = 0; i < 27; ++i) scale = std::max(scale, std::abs(jm2[i]));
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(r1[i], r2[i], 1e-9 * (1 + std::abs(r2[i])));
  for (int i = 0; i < 27; ++i) EXPECT_NEAR(jm1[i], jm2[i], 1e-8 * scale) << "d r" << i / 9 << " / d m" << i % 9;
  for (int i = 0; i < 9; ++i) EXPECT_NEAR(jb1[i], jb2[i], 1e-8 * scale) << "d r" << i / 3 << " / d b" << i % 3;
  double r3[3];
  ASSERT_TRUE(closed.Evaluate(params, r3, nullptr));  // the residual alone, as the line search asks
  for (int i = 0; i < 3; ++i) EXPECT_DOUBLE_EQ(r3[i], r1[i]);
}

const SegmentObservation& segment(const Observations& obs, const std::string& name) {
  for (const auto& s : obs.segments)
    if (s.ref.name == name) return s;
  throw std::runtime_error(name);
}

}  // namespace

TEST(MoveCost, ClosedFormJacobianIsAutomaticDifferentiations) {
  const TrueNode node;
  for (double rate_hz : {200.0, 4.0}) {  // small steps (the series) and large ones (sin and cos)
    SCOPED_TRACE(rate_hz);
    auto s = rests_and_moves(node, 3, false, rate_hz);
    auto obs = observe(s.rec, s.refs);
    ASSERT_TRUE(obs) << obs.error().message;
    expect_same_jacobian(segment(*obs, "move_1"), Eigen::Vector3d(0.1, 0.5, 0.86).normalized());
  }
}

TEST(MoveCost, ScaleInClosedFormAndTheFitRecoverTheNode) {
  const TrueNode node;
  auto s = rests_and_moves(node, 14, false);
  auto obs = observe(s.rec, s.refs);
  ASSERT_TRUE(obs) << obs.error().message;
  auto accel = fit_full(*obs, Sensor::accel, s.refs.node);
  ASSERT_TRUE(accel) << accel.error().message;
  std::map<std::string, Eigen::Vector3d> gravity;
  std::vector<const SegmentObservation*> moves;
  for (const auto& seg : obs->segments) {
    if (seg.ref.is_static()) gravity[seg.ref.name] = detail::calibrated_mean(accel->model, seg.acc).normalized();
    if (seg.ref.kind == ReferenceKind::transition) moves.push_back(&seg);
  }
  // The closed form sees the mean scale of the matrix (0.012 deg/s per count)
  // to within the misalignment the identity start leaves out.
  const auto scale = detail::move_scale(moves, gravity, node.b);
  ASSERT_TRUE(scale);
  EXPECT_NEAR(*scale, 0.012, 0.012 * 0.03);

  // No datasheet, no known rate: the matrix and bias from the moves alone.
  auto gyro = fit_full(*obs, Sensor::gyro, s.refs.node);
  ASSERT_TRUE(gyro) << gyro.error().message;
  EXPECT_TRUE(gyro->solver.converged);
  const auto& mm = std::get<MatrixModel>(gyro->model);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c)
      EXPECT_NEAR(mm.matrix(r, c) / mm.normaliser[c], node.m(r, c), 0.012 * 0.002) << "matrix " << r << "," << c;
    EXPECT_NEAR(mm.bias[r], node.b[r], 0.5) << "bias " << r;
  }
  EXPECT_LT(gyro->statistics.at("transition_gravity_rms_deg"), 0.05);

  // Given the accelerometer's fit, the gyroscope uses it rather than fitting it again: the same result.
  auto given = fit_full_gyro(*obs, s.refs.node, accel);
  ASSERT_TRUE(given) << given.error().message;
  EXPECT_EQ(std::get<MatrixModel>(given->model).matrix, mm.matrix);
  EXPECT_EQ(std::get<MatrixModel>(given->model).bias, mm.bias);
  EXPECT_EQ(given->statistics, gyro->statistics);
  // ... and what it is given is what it uses: an accelerometer fit that failed leaves the moves unusable.
  const Expected<FitResult> failed = fail(ErrorKind::insufficient, "full: the accelerometer failed here");
  auto without = fit_full_gyro(*obs, s.refs.node, failed);
  ASSERT_FALSE(without);
  EXPECT_EQ(without.error().message,
            "full: the gyroscope's moves between rests need the accelerometer's full model, which failed: full: the "
            "accelerometer failed here");
}

TEST(MoveCost, MovesThatNeverKeepToOneAxisCannotStartTheFit) {
  auto s = rests_and_moves(TrueNode(), 12, true);
  auto obs = observe(s.rec, s.refs);
  ASSERT_TRUE(obs) << obs.error().message;
  auto gyro = fit_full(*obs, Sensor::gyro, s.refs.node);
  ASSERT_FALSE(gyro);
  EXPECT_EQ(gyro.error().message,
            "full: none of the 12 moves between rests turned more than 10° about one axis that is not vertical, "
            "which the gyroscope's scale is started from; give node.datasheet.gyro in the references, or add rates");
}
