// full: the 3-axis model of sensor_model.hpp fitted with Ceres.
//
// Accelerometer, from static segments (the node at rest, so a is gravity):
//   known direction e_k:   r_k = M·w(V_k) - e_k            (3 residuals)
//   unknown direction:     r_k = |M·w(V_k)| - 1            (1 residual)
// With known directions spanning three axes M is a general 3x3 matrix (scale,
// cross-axis, misalignment to the reference frame); with only |a| = 1 g, M is
// upper triangular (6 parameters: the frame is then the sensor's own, x along
// the x axis, y in the x-y plane), as in Tedaldi et al.'s T·K.
// Per-axis quadratic and cubic terms join when every axis has enough distinct
// known levels to see them.
//
// Gyroscope, from segments with a known mean rate ω̄_k (static: 0; spin: its
// rate; rotation: angle / duration):
//   r_k = M·(V̄_k - b)/n - ω̄_k                             (3 residuals)
// V̄_k is the time-weighted mean count, so a rotation's residual is its
// integrated angle error divided by its duration: exact for this model.
//
// Rotations under the non-linear model are integrated sample by sample.
//   move between two rests (no known rate, imu_tk's method): gravity measured
//   before the move, turned by the calibrated rate, must match gravity after it.
//
// The linear model is solved first; the per-axis non-linearity terms are added
// when every axis has enough distinct reference levels to see them, and kept
// only if they lower the Bayesian information criterion. Both sensors use a
// Huber loss so that one bad segment cannot drag the fit, and take each
// parameter's standard uncertainty from the covariance at the solution, scaled
// by the residual variance (residuals are not pre-whitened).
#include <ceres/ceres.h>
#include <ceres/rotation.h>
#include <fmt/format.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <functional>
#include <map>
#include <memory>

#include "calib/fit_support.hpp"
#include "calib/full_api.hpp"
#include "calib/methods.hpp"
#include "calib/move_cost.hpp"

namespace calbench::calib {
using namespace detail;
namespace {

using RowMat = Eigen::Matrix<double, 3, 3, Eigen::RowMajor>;

struct KnownCost {
  Eigen::Vector3d raw, expected, norm;
  template <typename T>
  bool operator()(const T* m, const T* b, const T* q, const T* c, T* r) const {
    T out[3];
    apply_matrix_model(m, b, q, c, norm.data(), raw.data(), out);
    for (int i = 0; i < 3; ++i) r[i] = out[i] - T(expected[i]);
    return true;
  }
};

struct NormCost {
  Eigen::Vector3d raw, norm;
  template <typename T>
  bool operator()(const T* m, const T* b, const T* q, const T* c, T* r) const {
    T out[3];
    apply_matrix_model(m, b, q, c, norm.data(), raw.data(), out);
    r[0] = ceres::sqrt(out[0] * out[0] + out[1] * out[1] + out[2] * out[2]) - T(1.0);
    return true;
  }
};

struct RateCost {
  Eigen::Vector3d raw, rate, norm;
  template <typename T>
  bool operator()(const T* m, const T* b, const T* q, const T* c, T* r) const {
    T out[3];
    apply_matrix_model<T>(m, b, q, c, norm.data(), raw.data(), out);
    for (int i = 0; i < 3; ++i) r[i] = out[i] - T(rate[i]);
    return true;
  }
};

// A rotation under a non-linear model: the mean of the model is not the model
// of the mean, so integrate the calibrated rate sample by sample (eq. 3).
struct RotationCost {
  const SegmentObservation* seg;
  Eigen::Vector3d norm;
  template <typename T>
  bool operator()(const T* m, const T* b, const T* q, const T* c, T* r) const {
    T sum[3] = {T(0), T(0), T(0)}, prev[3], cur[3];
    apply_matrix_model<T>(m, b, q, c, norm.data(), seg->gyr[0].data(), prev);
    for (std::size_t k = 1; k < seg->gyr.size(); ++k) {
      apply_matrix_model<T>(m, b, q, c, norm.data(), seg->gyr[k].data(), cur);
      const double dt = seg->t[k] - seg->t[k - 1];
      for (int i = 0; i < 3; ++i) {
        sum[i] += T(0.5 * dt) * (prev[i] + cur[i]);
        prev[i] = cur[i];
      }
    }
    const Eigen::Vector3d want = seg->mean_rate();
    for (int i = 0; i < 3; ++i) r[i] = sum[i] / T(seg->duration) - T(want[i]);
    return true;
  }
};

// Closed-form affine fit y_k = A·x_k + c (12 unknowns): the start point.
bool affine_fit(const std::vector<Eigen::Vector3d>& x, const std::vector<Eigen::Vector3d>& y, Eigen::Matrix3d& a,
                Eigen::Vector3d& c) {
  const auto n = static_cast<Eigen::Index>(x.size());
  if (n < 4) return false;
  Eigen::MatrixXd design(n, 4);
  Eigen::MatrixXd rhs(n, 3);
  for (Eigen::Index k = 0; k < n; ++k) {
    design.row(k) << x[static_cast<std::size_t>(k)].transpose(), 1.0;
    rhs.row(k) = y[static_cast<std::size_t>(k)].transpose();
  }
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(design);
  if (qr.rank() < 4) return false;
  const Eigen::MatrixXd sol = qr.solve(rhs);  // 4x3
  a = sol.topRows<3>().transpose();
  c = sol.row(3).transpose();
  return std::abs(a.determinant()) > 0;
}

double rank_ratio(const std::vector<Eigen::Vector3d>& v) {
  if (v.size() < 3) return 0;
  Eigen::MatrixXd m(static_cast<Eigen::Index>(v.size()), 3);
  for (std::size_t k = 0; k < v.size(); ++k) m.row(static_cast<Eigen::Index>(k)) = v[k].normalized().transpose();
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(m);
  const auto s = svd.singularValues();
  return s[2] / s[0];
}

int distinct_levels(std::vector<double> v, double tol) {
  std::sort(v.begin(), v.end());
  int n = 0;
  for (std::size_t i = 0; i < v.size(); ++i)
    if (i == 0 || v[i] - v[i - 1] > tol) ++n;
  return n;
}

struct Blocks {
  RowMat m;
  Eigen::Vector3d b, q = Eigen::Vector3d::Zero(), c = Eigen::Vector3d::Zero();
};

SolverSummary run(ceres::Problem& problem, int max_iterations) {
  ceres::Solver::Options o;
  o.linear_solver_type = ceres::DENSE_QR;
  o.max_num_iterations = max_iterations;
  // Just above the cost's round-off (~1e-13 relative for these sums): below
  // it, a fit that has converged goes on proposing steps that round-off alone
  // rejects — imu_tk's gyroscope converged at iteration 4 and then spent six
  // more evaluations on steps that changed the cost by −2e-13 relative. A
  // rejected step changes nothing, so the solution is the same.
  o.function_tolerance = 1e-12;
  // Ceres's default. A start already at the least-squares solution (the
  // gyroscope's closed-form affine start, when every residual is inside the
  // Huber threshold) has a gradient of round-off, ~1e-12: below 1e-16 no step
  // could lower the cost, and Ceres gave up as "consecutive invalid steps"
  // instead of converging (about one node in a hundred).
  o.gradient_tolerance = 1e-10;
  o.parameter_tolerance = 1e-14;
  o.logging_type = ceres::SILENT;
  o.num_threads = 1;
  ceres::Solver::Summary s;
  ceres::Solve(o, &problem, &s);
  SolverSummary out;
  out.solver = "ceres (levenberg-marquardt, huber loss)";
  out.converged = s.termination_type == ceres::CONVERGENCE;
  out.termination = s.message;
  out.iterations = static_cast<int>(s.iterations.size()) - 1;
  out.initial_cost = s.initial_cost;
  out.final_cost = s.final_cost;
  return out;
}

void uncertainty(ceres::Problem& problem, Blocks& bl, bool nonlinear, std::size_t residual_count,
                 std::size_t parameter_count, FitResult& r) {
  ceres::Covariance::Options co;
  co.algorithm_type = ceres::DENSE_SVD;
  co.null_space_rank = -1;  // drop directions the data does not determine, rather than fail
  ceres::Covariance cov(co);
  std::vector<std::pair<const double*, const double*>> pairs = {{bl.m.data(), bl.m.data()}, {bl.b.data(), bl.b.data()}};
  if (nonlinear) {
    pairs.push_back({bl.q.data(), bl.q.data()});
    pairs.push_back({bl.c.data(), bl.c.data()});
  }
  if (!cov.Compute(pairs, &problem)) {
    r.notes.push_back("covariance could not be computed: parameter uncertainty is not available");
    return;
  }
  double cost = 0;
  problem.Evaluate(ceres::Problem::EvaluateOptions(), &cost, nullptr, nullptr, nullptr);
  const double dof = static_cast<double>(residual_count) - static_cast<double>(parameter_count);
  if (dof <= 0) {
    r.notes.push_back("as many parameters as residuals: no residual variance to scale the covariance");
    return;
  }
  const double sigma2 = 2 * cost / dof;
  double mcov[81], bcov[9], qcov[9], ccov[9];
  cov.GetCovarianceBlock(bl.m.data(), bl.m.data(), mcov);
  cov.GetCovarianceBlock(bl.b.data(), bl.b.data(), bcov);
  for (int i = 0; i < 9; ++i)
    r.uncertainty[fmt::format("matrix[{}][{}]", i / 3, i % 3)] = std::sqrt(std::max(0.0, sigma2 * mcov[i * 9 + i]));
  for (int i = 0; i < 3; ++i)
    r.uncertainty[fmt::format("bias[{}]", i)] = std::sqrt(std::max(0.0, sigma2 * bcov[i * 3 + i]));
  if (nonlinear) {
    cov.GetCovarianceBlock(bl.q.data(), bl.q.data(), qcov);
    cov.GetCovarianceBlock(bl.c.data(), bl.c.data(), ccov);
    for (int i = 0; i < 3; ++i) {
      r.uncertainty[fmt::format("quadratic[{}]", i)] = std::sqrt(std::max(0.0, sigma2 * qcov[i * 3 + i]));
      r.uncertainty[fmt::format("cubic[{}]", i)] = std::sqrt(std::max(0.0, sigma2 * ccov[i * 3 + i]));
    }
  }
}

// One solve of a fixed model structure. The parameter blocks live on the heap
// because the Ceres problem keeps pointers to them.
struct Attempt {
  std::unique_ptr<Blocks> bl;
  std::unique_ptr<ceres::Problem> problem;
  SolverSummary summary;
  std::size_t residuals = 0, params = 0;
  bool nonlinear = false;

  // Bayesian information criterion: lower is better; k·ln(n) is the price of
  // each parameter, so the non-linear terms must earn their place.
  double bic() const {
    const double n = static_cast<double>(residuals);
    const double rss = std::max(2 * summary.final_cost, 1e-300);
    return n * std::log(rss / n) + static_cast<double>(params) * std::log(n);
  }
};

// Adds the residual blocks of one attempt; returns the residual count.
using AddResiduals = std::function<std::size_t(ceres::Problem&, Blocks&, bool nonlinear)>;

Attempt solve_attempt(const Blocks& start, bool nonlinear, bool triangular, const AddResiduals& add,
                      const FullOptions& opt) {
  Attempt a;
  a.bl = std::make_unique<Blocks>(start);
  a.problem = std::make_unique<ceres::Problem>();
  a.nonlinear = nonlinear;
  a.residuals = add(*a.problem, *a.bl, nonlinear);
  a.params = triangular ? 9 : 12;
  if (triangular) a.problem->SetManifold(a.bl->m.data(), new ceres::SubsetManifold(9, {3, 6, 7}));
  if (nonlinear) {
    a.params += 6;
  } else {
    a.bl->q.setZero();
    a.bl->c.setZero();
    // (Costs of the linear model may leave the two out of the problem.)
    for (double* block : {a.bl->q.data(), a.bl->c.data()})
      if (a.problem->HasParameterBlock(block)) a.problem->SetParameterBlockConstant(block);
  }
  if (a.residuals > a.params) a.summary = run(*a.problem, opt.max_iterations);
  return a;
}

// The linear model first; the per-axis non-linearity terms are kept only when
// the data can see them (enough levels) and they lower the BIC.
Attempt select_model(const Blocks& start, bool allow_nonlinear, bool triangular, const AddResiduals& add,
                     const FullOptions& opt, std::vector<std::string>& notes) {
  Attempt best = solve_attempt(start, false, triangular, add, opt);
  if (!allow_nonlinear || !best.summary.converged) {
    notes.push_back("linear model (too few distinct reference levels per axis for non-linearity terms)");
    return best;
  }
  Attempt nl = solve_attempt(*best.bl, true, triangular, add, opt);
  if (nl.summary.converged && nl.bic() < best.bic()) {
    notes.push_back(
        fmt::format("per-axis quadratic and cubic terms fitted (BIC {:.1f} against {:.1f} for the linear "
                    "model)",
                    nl.bic(), best.bic()));
    return nl;
  }
  notes.push_back(fmt::format("linear model: non-linearity terms did not lower the BIC ({:.1f} against {:.1f})",
                              nl.bic(), best.bic()));
  return best;
}

Expected<FitResult> finish(Attempt& a, Sensor sensor, const Eigen::Vector3d& norm, std::vector<std::string> notes) {
  const char* what = sensor == Sensor::accel ? "accelerometer" : "gyroscope";
  if (a.residuals <= a.params)
    return fail(ErrorKind::insufficient,
                fmt::format("full: {} residuals cannot determine {} {} parameters; add references", a.residuals,
                            a.params, what));
  if (!a.summary.converged)
    return fail(ErrorKind::not_converged,
                fmt::format("full: the {} fit did not converge: {}", what, a.summary.termination));
  FitResult r;
  r.sensor = sensor;
  r.solver = a.summary;
  r.notes = std::move(notes);
  uncertainty(*a.problem, *a.bl, a.nonlinear, a.residuals, a.params, r);
  MatrixModel m;
  m.matrix = a.bl->m;
  m.bias = a.bl->b;
  m.normaliser = norm;
  m.quadratic = a.bl->q;
  m.cubic = a.bl->c;
  r.model = m;
  return r;
}

Expected<FitResult> fit_full_accel(const Observations& obs, const FullOptions& opt) {
  std::vector<const SegmentObservation*> known, unknown;
  for (const auto& s : obs.segments) {
    if (!is_fit(s) || !s.ref.is_static()) continue;
    (s.ref.kind == ReferenceKind::static_known ? known : unknown).push_back(&s);
  }
  std::vector<Eigen::Vector3d> dirs;
  for (auto* s : known) dirs.push_back(s->ref.value);
  const bool general = known.size() >= 4 && rank_ratio(dirs) >= 0.2;
  const std::size_t statics = known.size() + unknown.size();
  if (!general && statics < 9)
    return fail(ErrorKind::insufficient,
                fmt::format("full: the accelerometer needs known static directions that span three axes (e.g. each "
                            "axis up and down), or at least 9 static orientations of any direction; got {} known and "
                            "{} unknown",
                            known.size(), unknown.size()));

  Blocks start;
  Eigen::Vector3d norm;
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(INFINITY), hi = -lo;
  for (const auto& s : obs.segments)
    if (is_fit(s) && s.ref.is_static()) {
      lo = lo.cwiseMin(s.acc_mean);
      hi = hi.cwiseMax(s.acc_mean);
    }
  const Eigen::Vector3d range = hi - lo;
  if (general) {
    std::vector<Eigen::Vector3d> x, y;
    for (auto* s : known) {
      x.push_back(s->acc_mean);
      y.push_back(s->ref.value);
    }
    Eigen::Matrix3d a;
    Eigen::Vector3d c;
    if (!affine_fit(x, y, a, c))
      return fail(ErrorKind::degenerate,
                  "full: the known static directions do not determine the accelerometer's "
                  "3x3 model; use orientations along all three axes");
    for (int i = 0; i < 3; ++i) norm[i] = 1.0 / a.row(i).norm();
    start.b = -a.inverse() * c;
    start.m = a * norm.asDiagonal();
  } else {
    for (int i = 0; i < 3; ++i)
      if (range[i] < 0.25 * range.maxCoeff())
        return fail(ErrorKind::degenerate,
                    fmt::format("full: the static orientations do not excite accelerometer axis {}; turn the node "
                                "so that {} points up and down too",
                                kAxis[i], kAxis[i]));
    norm = range / 2;
    start.b = (hi + lo) / 2;
    start.m.setIdentity();
  }
  bool levels = general;
  for (int i = 0; i < 3 && levels; ++i) {
    std::vector<double> v;
    for (auto* s : known) v.push_back(s->ref.value[i]);
    levels = distinct_levels(v, 0.05) >= opt.nonlinear_min_levels;
  }
  const AddResiduals add = [&](ceres::Problem& problem, Blocks& bl, bool) {
    std::size_t n = 0;
    for (auto* s : known) {
      auto* cost =
          new ceres::AutoDiffCostFunction<KnownCost, 3, 9, 3, 3, 3>(new KnownCost{s->acc_mean, s->ref.value, norm});
      problem.AddResidualBlock(cost, new ceres::HuberLoss(opt.accel_huber_g), bl.m.data(), bl.b.data(), bl.q.data(),
                               bl.c.data());
      n += 3;
    }
    for (auto* s : unknown) {
      auto* cost = new ceres::AutoDiffCostFunction<NormCost, 1, 9, 3, 3, 3>(new NormCost{s->acc_mean, norm});
      problem.AddResidualBlock(cost, new ceres::HuberLoss(opt.accel_huber_g), bl.m.data(), bl.b.data(), bl.q.data(),
                               bl.c.data());
      n += 1;
    }
    return n;
  };
  std::vector<std::string> notes = {general ? "general 3x3 matrix: calibrated axes are the references' frame"
                                            : "upper-triangular matrix from |a| = 1 g: calibrated x is the sensor's x "
                                              "axis, y lies in the sensor's x-y plane"};
  Attempt a = select_model(start, levels, !general, add, opt, notes);
  auto r = finish(a, Sensor::accel, norm, std::move(notes));
  if (r) {
    for (auto* s : known) r->references.push_back(s->ref.name);
    for (auto* s : unknown) r->references.push_back(s->ref.name);
  }
  return r;
}

// Gravity direction of every static fitted segment under the accelerometer's
// full model: what the transitions start from and arrive at.
std::map<std::string, Eigen::Vector3d> gravity_directions(const Observations& obs, const FitResult& accel) {
  std::map<std::string, Eigen::Vector3d> g;
  for (const auto& s : obs.segments)
    if (s.ref.is_static()) g[s.ref.name] = calibrated_mean(accel.model, s.acc).normalized();
  return g;
}

// `accel_full` gives the accelerometer's full fit of `obs` (or why it failed),
// asked for only when there are moves between rests.
Expected<FitResult> full_gyro(const Observations& obs, const NodeInfo& node, const FullOptions& opt,
                              const std::function<Expected<FitResult>()>& accel_full) {
  if (!obs.has_gyro)
    return fail(ErrorKind::insufficient, fmt::format("full: {} has no gyroscope columns", obs.recording_source));
  std::vector<const SegmentObservation*> segs, moves;
  std::vector<Eigen::Vector3d> turning, x, y;
  double full_scale = 0;
  for (const auto& s : obs.segments) {
    if (!is_fit(s)) continue;
    if (s.ref.kind == ReferenceKind::transition) {
      moves.push_back(&s);
      continue;
    }
    segs.push_back(&s);
    x.push_back(s.gyr_time_mean());
    y.push_back(s.mean_rate());
    if (!s.ref.is_static()) turning.push_back(s.mean_rate());
    full_scale = std::max(full_scale, s.mean_rate().cwiseAbs().maxCoeff());
  }
  const bool by_rates = rank_ratio(turning) >= 0.1;
  constexpr std::size_t kMinMoves = 9;
  if (!by_rates && moves.size() < kMinMoves) {
    std::vector<std::string> about;
    for (const auto& w : turning) about.push_back(fmt_vec(w, 0));
    return fail(ErrorKind::insufficient,
                fmt::format("full: the gyroscope needs known rates or rotations about three independent axes; the "
                            "fitted references turn about {}{}",
                            about.empty() ? std::string("nothing") : fmt::format("{}", fmt::join(about, ", ")),
                            moves.empty() ? ""
                                          : fmt::format(" (and {} moves between rests; at least {} are needed)",
                                                        moves.size(), kMinMoves)));
  }
  std::map<std::string, Eigen::Vector3d> gravity;
  std::vector<std::string> notes;
  if (!moves.empty()) {
    const auto accel = accel_full();
    if (!accel) {
      if (!by_rates)
        return fail(ErrorKind::insufficient,
                    fmt::format("full: the gyroscope's moves between rests need the accelerometer's full model, "
                                "which failed: {}",
                                accel.error().message));
      notes.push_back("moves between rests not used: " + accel.error().message);
      moves.clear();
    } else {
      gravity = gravity_directions(obs, *accel);
    }
  }
  Blocks start;
  Eigen::Vector3d norm;
  if (by_rates) {
    Eigen::Matrix3d a;
    Eigen::Vector3d c;
    if (!affine_fit(x, y, a, c))
      return fail(ErrorKind::degenerate, "full: the gyroscope references do not determine its 3x3 model");
    // Normalise by the full scale of the references, so u is about ±1 like the
    // accelerometer's and the non-linearity terms are fractions of full scale.
    for (int i = 0; i < 3; ++i)
      norm[i] =
          full_scale * (node.gyro_datasheet ? std::abs(node.gyro_datasheet->sensitivity[i]) : 1.0 / a.row(i).norm());
    start.b = -a.inverse() * c;
    start.m = a * norm.asDiagonal();
  } else {
    // Only rests and moves: the bias from the rests; the scale from the
    // datasheet, or else the one scale s (deg/s per count, either sign) that
    // best turns gravity through the moves.
    Eigen::Vector3d bias = Eigen::Vector3d::Zero();
    double n = 0;
    for (auto* s : segs)
      if (s->ref.is_static()) {
        bias += s->gyr_mean * static_cast<double>(s->size());
        n += static_cast<double>(s->size());
      }
    if (n == 0)
      return fail(ErrorKind::insufficient, "full: the gyroscope's moves need static segments to give its bias");
    start.b = bias / n;
    const std::optional<double> scale = node.gyro_datasheet
                                            ? std::optional<double>(1.0 / node.gyro_datasheet->sensitivity.mean())
                                            : move_scale(moves, gravity, start.b);
    if (!scale || !std::isfinite(*scale) || *scale == 0)
      return fail(ErrorKind::insufficient,
                  fmt::format("full: none of the {} moves between rests turned more than 10° about one axis that is "
                              "not vertical, which the gyroscope's scale is started from; give node.datasheet.gyro in "
                              "the references, or add rates",
                              moves.size()));
    norm = Eigen::Vector3d::Constant(1.0 / std::abs(*scale));
    start.m = (*scale > 0 ? 1.0 : -1.0) * Eigen::Matrix3d::Identity();
    notes.push_back(fmt::format("scale from {} moves between rests, gravity measured by the accelerometer's full model",
                                moves.size()));
  }

  bool levels = by_rates;
  for (int i = 0; i < 3 && levels; ++i) {
    std::vector<double> v;
    for (auto* s : segs) {
      const Eigen::Vector3d w = s->mean_rate();
      if (s->ref.is_static())
        v.push_back(0);
      else if (std::abs(w[i]) >= 0.9 * w.norm())
        v.push_back(w[i]);
    }
    levels = distinct_levels(v, std::max(1.0, 0.01 * full_scale)) >= opt.nonlinear_min_levels;
  }
  const AddResiduals add = [&](ceres::Problem& problem, Blocks& bl, bool nonlinear) {
    for (std::size_t k = 0; k < segs.size(); ++k) {
      ceres::CostFunction* cost = nullptr;
      if (nonlinear && segs[k]->ref.kind == ReferenceKind::rotation)
        cost = new ceres::AutoDiffCostFunction<RotationCost, 3, 9, 3, 3, 3>(new RotationCost{segs[k], norm});
      else
        cost = new ceres::AutoDiffCostFunction<RateCost, 3, 9, 3, 3, 3>(new RateCost{x[k], y[k], norm});
      problem.AddResidualBlock(cost, new ceres::HuberLoss(opt.gyro_huber_dps), bl.m.data(), bl.b.data(), bl.q.data(),
                               bl.c.data());
    }
    for (auto* mv : moves) {
      const TransitionCost move{mv, gravity.at(mv->ref.from), gravity.at(mv->ref.to), norm};
      if (nonlinear)
        problem.AddResidualBlock(
            new ceres::AutoDiffCostFunction<TransitionCost, 3, 9, 3, 3, 3>(new TransitionCost(move)),
            new ceres::HuberLoss(opt.gyro_huber_dps), bl.m.data(), bl.b.data(), bl.q.data(), bl.c.data());
      else
        problem.AddResidualBlock(new LinearTransitionCost(move), new ceres::HuberLoss(opt.gyro_huber_dps), bl.m.data(),
                                 bl.b.data());
    }
    return 3 * (segs.size() + moves.size());
  };
  Attempt at = select_model(start, levels, false, add, opt, notes);
  auto r = finish(at, Sensor::gyro, norm, std::move(notes));
  if (!r) return r;
  for (auto* s : segs) r->references.push_back(s->ref.name);
  for (auto* mv : moves) r->references.push_back(mv->ref.name);
  if (!moves.empty()) {
    // How well the moves are explained: the angle by which predicted and
    // measured gravity disagree after each move.
    double ss = 0;
    for (auto* mv : moves) {
      TransitionCost tc{mv, gravity.at(mv->ref.from), gravity.at(mv->ref.to), norm};
      double res[3];
      tc(at.bl->m.data(), at.bl->b.data(), at.bl->q.data(), at.bl->c.data(), res);
      ss += res[0] * res[0] + res[1] * res[1] + res[2] * res[2];
    }
    const double rms = std::sqrt(ss / static_cast<double>(moves.size()));
    r->statistics["transition_gravity_rms_deg"] = rms;
    r->statistics["transitions"] = static_cast<double>(moves.size());
    r->notes.push_back(
        fmt::format("moves between rests: gravity predicted within {:.3f}° RMS over {} moves", rms, moves.size()));
  }
  return r;
}

}  // namespace

namespace full_solver {

Expected<FitResult> fit_full(const Observations& obs, Sensor sensor, const NodeInfo& node, const FullOptions& options) {
  if (auto bad = options.validate()) return fail(ErrorKind::invalid_input, *bad);
  auto r = sensor == Sensor::accel ? fit_full_accel(obs, options)
                                   : full_gyro(obs, node, options, [&] { return fit_full_accel(obs, options); });
  if (r) r->method = "full";
  return r;
}

Expected<FitResult> fit_full_gyro(const Observations& obs, const NodeInfo& node, const Expected<FitResult>& accel_full,
                                  const FullOptions& options) {
  if (auto bad = options.validate()) return fail(ErrorKind::invalid_input, *bad);
  auto r = full_gyro(obs, node, options, [&] { return accel_full; });
  if (r) r->method = "full";
  return r;
}

}  // namespace full_solver
}  // namespace calbench::calib
