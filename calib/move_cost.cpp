#include "calib/move_cost.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

namespace calbench::calib::detail {

bool LinearTransitionCost::Evaluate(double const* const* parameters, double* residuals, double** jacobians) const {
  // Without Jacobians (a step's candidate cost), the forward pass alone and nothing kept: the same
  // arithmetic, so the cost Ceres compares is the one the Jacobian was taken at.
  const bool with_jacobian = jacobians && (jacobians[0] || jacobians[1]);
  constexpr double kRad = 3.14159265358979323846 / 180;
  const Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> m(parameters[0]);
  const Eigen::Map<const Eigen::Vector3d> b(parameters[1]);
  const Eigen::Vector3d inv_n = move_.norm.cwiseInverse();
  const auto& seg = *move_.seg;
  // Reverse mode: a forward pass turns gravity step by step and keeps each
  // step's R_k, J_k and ∂a_k/∂M's row s_k = −h·(u_{k−1} + u_k); a backward pass
  // then carries P = ∂g_N/∂g_k (3×3) from the end, so that
  //   ∂g_N/∂M_rc = Σ_k (P·J_k)_{·r}·s_kc,   ∂g_N/∂b = (Σ_k 2h_k·P·J_k)·M·diag(1/n)
  // — a 3×3 product per step where carrying G = ∂g/∂(M, b) forward took a 3×12.
  struct Step {
    Eigen::Matrix3d rot, jac;
    Eigen::RowVector3d s;
    double two_h;
  };
  thread_local std::vector<Step> steps;
  steps.resize(with_jacobian && !seg.gyr.empty() ? seg.gyr.size() - 1 : 0);
  Eigen::Vector3d g = move_.from;
  Eigen::Vector3d u_prev = (seg.gyr[0] - b).cwiseProduct(inv_n);
  for (std::size_t k = 1; k < seg.gyr.size(); ++k) {
    const Eigen::Vector3d u = (seg.gyr[k] - b).cwiseProduct(inv_n);
    const Eigen::Vector3d sum = u_prev + u;
    u_prev = u;
    const double h = 0.5 * (seg.t[k] - seg.t[k - 1]) * kRad;
    const Eigen::Vector3d a = -h * (m * sum);
    const double t = a.squaredNorm();
    const Eigen::Vector3d axg = a.cross(g);
    const double adg = a.dot(g);
    // C, A, B, as series when the step is small (as rotate() does)
    const bool small = t < 0.01;
    const double th = small ? 0 : std::sqrt(t), sn = small ? 0 : std::sin(th), cs = small ? 0 : std::cos(th);
    const double c = small ? 1 - t * (0.5 - t / 24) : cs;
    const double sa = small ? 1 - t * (1.0 / 6 - t / 120) : sn / th;
    const double vb = small ? 0.5 - t * (1.0 / 24 - t / 720) : (1 - cs) / t;
    if (!with_jacobian) {
      g = c * g + sa * axg + vb * adg * a;
      continue;
    }
    // and their derivatives in t
    const double dc = small ? -0.5 + t / 12 : -sn / (2 * th);
    const double da = small ? -1.0 / 6 + t / 60 : (th * cs - sn) / (2 * t * th);
    const double db = small ? -1.0 / 24 + t / 360 : (th * sn - 2 * (1 - cs)) / (2 * t * t);
    // R = C·I + A·[a]× + B·a·aᵀ and J = w·aᵀ − A·[g]× + B·((a·g)·I + a·gᵀ), w = 2·(C'·g + A'·(a × g) + B'·(a·g)·a),
    // element by element (Eigen's outer-product assignments were a fifth of the time).
    Step& st = steps[k - 1];
    const Eigen::Vector3d w = 2 * (dc * g + da * axg + db * adg * a);
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) {
        st.rot(i, j) = vb * a[i] * a[j];
        st.jac(i, j) = w[i] * a[j] + vb * a[i] * g[j];
      }
    for (int i = 0; i < 3; ++i) {
      st.rot(i, i) += c;
      st.jac(i, i) += vb * adg;
    }
    // + A·[a]× in R, − A·[g]× in J
    st.rot(0, 1) -= sa * a[2], st.rot(0, 2) += sa * a[1], st.rot(1, 2) -= sa * a[0];
    st.rot(1, 0) += sa * a[2], st.rot(2, 0) -= sa * a[1], st.rot(2, 1) += sa * a[0];
    st.jac(0, 1) += sa * g[2], st.jac(0, 2) -= sa * g[1], st.jac(1, 2) += sa * g[0];
    st.jac(1, 0) -= sa * g[2], st.jac(2, 0) += sa * g[1], st.jac(2, 1) -= sa * g[0];
    st.s = -h * sum.transpose();
    st.two_h = 2 * h;
    g = c * g + sa * axg + vb * adg * a;
  }
  for (int i = 0; i < 3; ++i) residuals[i] = (g[i] - move_.to[i]) / kRad;
  if (!with_jacobian) return true;
  Eigen::Matrix3d p = Eigen::Matrix3d::Identity(), dm[3], gb = Eigen::Matrix3d::Zero();
  for (auto& d : dm) d.setZero();
  // The 3×3 products by hand: Eigen's generic assignment loops took a tenth of this pass.
  const auto product = [](const Eigen::Matrix3d& x, const Eigen::Matrix3d& y, Eigen::Matrix3d& out) {
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) out(i, j) = x(i, 0) * y(0, j) + x(i, 1) * y(1, j) + x(i, 2) * y(2, j);
  };
  Eigen::Matrix3d pj, next;
  for (std::size_t k = steps.size(); k-- > 0;) {
    const Step& st = steps[k];
    product(p, st.jac, pj);
    for (int r = 0; r < 3; ++r)
      for (int i = 0; i < 3; ++i)
        for (int c = 0; c < 3; ++c) dm[r](i, c) += pj(i, r) * st.s[c];
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) gb(i, j) += st.two_h * pj(i, j);
    product(p, st.rot, next);
    p = next;
  }
  if (jacobians[0]) {
    Eigen::Map<Eigen::Matrix<double, 3, 9, Eigen::RowMajor>> jm(jacobians[0]);
    for (int r = 0; r < 3; ++r) jm.block<3, 3>(0, 3 * r) = dm[r] / kRad;
  }
  if (jacobians[1]) {
    Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> jb(jacobians[1]);
    jb = gb * (m * inv_n.asDiagonal()) / kRad;
  }
  return true;
}

// The gyroscope's scale s (deg/s per count, either sign) from the moves
// between rests, in closed form: the start of the fit when there is neither a
// datasheet nor a known rate. With M = s·I, a move about one fixed axis turns
// the node by φ = |s|·|I| about the direction û of I = ∫(V − b) dt
// (bias-corrected counts·s), and gravity, fixed in the world, turns by −s·I
// in the sensor frame. So the rests' gravity directions g0, g1 satisfy
// (Rodrigues, c = û·g0)
//   g0·g1 = c² + (1 − c²)·cos φ,    sign(s) = −sign((g0 × g1)·û)
// Hand moves often turn about several axes in turn, and then I is not the
// rotation: only moves that kept to one axis are used, i.e. |I| is at least
// 90 % of the path ∫|V − b| dt, whose axis is not near the vertical
// (1 − c² ≥ 0.25, so φ is well determined) and which turned more than 10°.
// s is the median of their σ_k·φ_k/|I_k| (a median, so that one odd move does
// not move it). Without any, the moves are not enough to start the fit.
std::optional<double> move_scale(const std::vector<const SegmentObservation*>& moves,
                                 const std::map<std::string, Eigen::Vector3d>& gravity, const Eigen::Vector3d& bias) {
  constexpr double kDeg = 180 / 3.14159265358979323846;
  std::vector<double> ratios;
  for (const auto* mv : moves) {
    const Eigen::Vector3d integral = mv->gyr_integral - bias * mv->duration;
    const double turned = integral.norm();
    double path = 0;
    for (std::size_t k = 1; k < mv->gyr.size(); ++k)
      path += 0.5 * ((mv->gyr[k - 1] - bias).norm() + (mv->gyr[k] - bias).norm()) * (mv->t[k] - mv->t[k - 1]);
    if (!(turned > 0) || turned < 0.9 * path) continue;
    const Eigen::Vector3d axis = integral / turned;
    const Eigen::Vector3d g0 = gravity.at(mv->ref.from).normalized(), g1 = gravity.at(mv->ref.to).normalized();
    const double c = axis.dot(g0), across = 1 - c * c;
    if (across < 0.25) continue;
    const double phi = std::acos(std::clamp((g0.dot(g1) - c * c) / across, -1.0, 1.0)) * kDeg;
    if (phi < 10) continue;
    ratios.push_back((g0.cross(g1).dot(axis) > 0 ? -1.0 : 1.0) * phi / turned);
  }
  if (ratios.empty()) return std::nullopt;
  std::nth_element(ratios.begin(), ratios.begin() + static_cast<std::ptrdiff_t>(ratios.size() / 2), ratios.end());
  return ratios[ratios.size() / 2];
}

}  // namespace calbench::calib::detail
