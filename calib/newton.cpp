// newton: paper eq. 8-9. Unknowns p = (S_x, S_y, S_z, O_x, O_y, O_z); for each
// static orientation k with mean counts V_k,
//
//   F_k(p) = sqrt( sum_i ((V_ki - O_i) / S_i)^2 ) - 1 = 0.
//
// With u_i = (V_ki - O_i)/S_i and r = |u| the analytic Jacobian is
//
//   dF_k/dS_i = -u_i^2 / (r S_i),    dF_k/dO_i = -u_i / (r S_i).
//
// Six orientations give a square system solved by Newton-Raphson (J·Δ = -F,
// with step halving so that |F| never grows). More orientations make it a
// least-squares problem, solved by Gauss-Newton with Levenberg-Marquardt
// damping. |a| is blind to the sign of S_i, so signs come from any
// known-orientation segment, else the datasheet, else positive.
#include <fmt/format.h>

#include <Eigen/Dense>
#include <cmath>

#include "calib/fit_support.hpp"
#include "calib/methods.hpp"

namespace calbench::calib {
using namespace detail;
namespace {

using Vec6 = Eigen::Matrix<double, 6, 1>;

struct System {
  std::vector<Eigen::Vector3d> v;

  void eval(const Vec6& p, Eigen::VectorXd& f, Eigen::MatrixXd* j) const {
    const auto m = static_cast<Eigen::Index>(v.size());
    f.resize(m);
    if (j) j->resize(m, 6);
    for (Eigen::Index k = 0; k < m; ++k) {
      Eigen::Vector3d u;
      for (int i = 0; i < 3; ++i) u[i] = (v[static_cast<std::size_t>(k)][i] - p[3 + i]) / p[i];
      const double r = u.norm();
      f[k] = r - 1.0;
      if (j)
        for (int i = 0; i < 3; ++i) {
          (*j)(k, i) = -u[i] * u[i] / (r * p[i]);
          (*j)(k, 3 + i) = -u[i] / (r * p[i]);
        }
    }
  }
};

struct Solve {
  Vec6 p;
  bool converged = false;
  std::string termination;
  int iterations = 0;
  double initial_cost = 0, final_cost = 0;
};

Solve solve(const System& sys, Vec6 p, const NewtonOptions& opt) {
  Solve s;
  Eigen::VectorXd f, f_new;
  Eigen::MatrixXd j;
  sys.eval(p, f, &j);
  s.initial_cost = 0.5 * f.squaredNorm();
  const bool square = sys.v.size() == 6;
  double lambda = 1e-3;
  for (s.iterations = 1; s.iterations <= opt.max_iterations; ++s.iterations) {
    Vec6 step;
    if (square) {
      Eigen::FullPivLU<Eigen::MatrixXd> lu(j);
      if (lu.rank() < 6) {
        s.termination = "the Jacobian became singular";
        break;
      }
      step = lu.solve(-f);
      double alpha = 1.0;
      for (int h = 0; h < 40; ++h, alpha *= 0.5) {
        sys.eval(p + alpha * step, f_new, nullptr);
        if (f_new.allFinite() && f_new.squaredNorm() <= f.squaredNorm()) break;
      }
      step *= alpha;
    } else {
      const Eigen::MatrixXd jtj = j.transpose() * j;
      const Eigen::VectorXd g = j.transpose() * f;
      bool accepted = false;
      for (int tries = 0; tries < 30 && !accepted; ++tries) {
        Eigen::MatrixXd a = jtj;
        a.diagonal() += lambda * jtj.diagonal();
        step = a.ldlt().solve(-g);
        sys.eval(p + step, f_new, nullptr);
        if (f_new.allFinite() && f_new.squaredNorm() <= f.squaredNorm()) {
          accepted = true;
          lambda = std::max(lambda / 10, 1e-12);
        } else {
          lambda *= 10;
        }
      }
      if (!accepted) step.setZero();
    }
    p += step;
    sys.eval(p, f, &j);
    if (!f.allFinite()) {
      s.termination = "the iteration diverged (a sensitivity went to zero)";
      break;
    }
    if (step.norm() <= opt.step_tolerance * p.norm() || f.squaredNorm() < 1e-28) {
      s.converged = true;
      s.termination = fmt::format("step below {:g} of the parameters", opt.step_tolerance);
      break;
    }
  }
  if (!s.converged && s.termination.empty())
    s.termination = fmt::format("no convergence in {} iterations", opt.max_iterations);
  s.iterations = std::min(s.iterations, opt.max_iterations);
  s.p = p;
  s.final_cost = 0.5 * f.squaredNorm();
  return s;
}

}  // namespace

Expected<FitResult> fit_newton(const Observations& obs, const NodeInfo& node, const NewtonOptions& opt) {
  if (auto bad = opt.validate()) return fail(ErrorKind::invalid_input, *bad);
  System sys;
  std::vector<std::string> names;
  for (const auto& s : obs.segments)
    if (is_fit(s) && s.ref.is_static()) {
      sys.v.push_back(s.acc_mean);
      names.push_back(s.ref.name);
    }
  if (sys.v.size() < 6)
    return fail(ErrorKind::insufficient,
                fmt::format("newton: needs at least 6 static orientations, got {} ({}); add static segments with "
                            "the node in other orientations",
                            sys.v.size(), names.empty() ? "none" : fmt::format("{}", fmt::join(names, ", "))));
  // Each axis must see gravity from both sides, or its S and O trade off.
  Eigen::Vector3d lo = sys.v[0], hi = sys.v[0];
  for (const auto& v : sys.v) {
    lo = lo.cwiseMin(v);
    hi = hi.cwiseMax(v);
  }
  const Eigen::Vector3d range = hi - lo;
  for (int a = 0; a < 3; ++a)
    if (range[a] < 0.25 * range.maxCoeff())
      return fail(ErrorKind::degenerate,
                  fmt::format("newton: the static orientations do not excite axis {} (its counts span {:.1f}, the "
                              "other axes up to {:.1f}); turn the node so that {} points up and down too",
                              kAxis[a], range[a], range.maxCoeff(), kAxis[a]));

  std::vector<Vec6> starts;
  Vec6 from_data;
  from_data << range / 2, (hi + lo) / 2;
  starts.push_back(from_data);
  if (node.accel_datasheet) {
    Vec6 d;
    d << node.accel_datasheet->sensitivity.cwiseAbs(), node.accel_datasheet->offset;
    starts.push_back(d);
  }
  Solve best;
  bool have = false;
  for (const auto& p0 : starts) {
    const Solve s = solve(sys, p0, opt);
    if (!have || (s.converged && !best.converged) ||
        (s.converged == best.converged && s.final_cost < best.final_cost)) {
      best = s;
      have = true;
    }
  }
  if (!best.converged)
    return fail(ErrorKind::not_converged,
                fmt::format("newton: {} after {} iterations (cost {:.3g}); check that the static segments really "
                            "are static",
                            best.termination, best.iterations, best.final_cost));
  Eigen::VectorXd f;
  Eigen::MatrixXd j;
  sys.eval(best.p, f, &j);
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(j, Eigen::ComputeFullV);
  const auto sv = svd.singularValues();
  if (sv[5] < 1e-9 * sv[0]) {
    Eigen::Index weakest = 0;
    svd.matrixV().col(5).cwiseAbs().maxCoeff(&weakest);
    return fail(ErrorKind::degenerate,
                fmt::format("newton: the orientations do not determine {} of axis {} (the system is singular); "
                            "use orientations that spread around the sphere",
                            weakest < 3 ? "the sensitivity" : "the offset", kAxis[weakest % 3]));
  }

  FitResult r;
  r.method = "newton";
  r.sensor = Sensor::accel;
  PerAxisLinear m;
  m.sensitivity = best.p.head<3>();
  m.offset = best.p.tail<3>();
  // Resolve the sign |a| cannot see.
  for (int a = 0; a < 3; ++a) {
    double corr = 0;
    for (const auto& s : obs.segments)
      if (is_fit(s) && s.ref.kind == ReferenceKind::static_known)
        corr += (s.acc_mean[a] - m.offset[a]) * s.ref.value[a];
    double sign = 1;
    if (corr != 0)
      sign = corr > 0 ? 1 : -1;
    else if (node.accel_datasheet && node.accel_datasheet->sensitivity[a] < 0)
      sign = -1;
    m.sensitivity[a] = sign * std::abs(m.sensitivity[a]);
  }
  r.model = m;
  r.references = names;
  r.solver = SolverSummary{sys.v.size() == 6 ? "newton-raphson" : "gauss-newton (levenberg-marquardt)",
                           true,
                           best.termination,
                           best.iterations,
                           best.initial_cost,
                           best.final_cost};
  if (sys.v.size() > 6) {
    const double sigma2 = f.squaredNorm() / static_cast<double>(sys.v.size() - 6);
    const Eigen::MatrixXd cov = sigma2 * (j.transpose() * j).inverse();
    for (int a = 0; a < 3; ++a) {
      r.uncertainty[fmt::format("sensitivity[{}]", a)] = std::sqrt(cov(a, a));
      r.uncertainty[fmt::format("offset[{}]", a)] = std::sqrt(cov(3 + a, 3 + a));
    }
  } else {
    r.notes.push_back("six orientations determine the six parameters exactly: no residual to estimate uncertainty");
  }
  return r;
}

}  // namespace calbench::calib
