#include "calib/move_cost.hpp"

#include <algorithm>
#include <cmath>

namespace calbench::calib::detail {
namespace {

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d s;
  s << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return s;
}
}  // namespace

bool LinearTransitionCost::Evaluate(double const* const* parameters, double* residuals, double** jacobians) const {
  if (!jacobians || (!jacobians[0] && !jacobians[1]))
    return move_(parameters[0], parameters[1], static_cast<const double*>(nullptr), static_cast<const double*>(nullptr),
                 residuals);
  constexpr double kRad = 3.14159265358979323846 / 180;
  const Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> m(parameters[0]);
  const Eigen::Map<const Eigen::Vector3d> b(parameters[1]);
  const Eigen::Vector3d inv_n = move_.norm.cwiseInverse();
  const auto& seg = *move_.seg;
  Eigen::Vector3d g = move_.from;
  Eigen::Matrix<double, 3, 12> dg = Eigen::Matrix<double, 3, 12>::Zero();
  Eigen::Vector3d u_prev = (seg.gyr[0] - b).cwiseProduct(inv_n);
  for (std::size_t k = 1; k < seg.gyr.size(); ++k) {
    const Eigen::Vector3d u = (seg.gyr[k] - b).cwiseProduct(inv_n);
    const Eigen::Vector3d sum = u_prev + u;
    u_prev = u;
    const double h = 0.5 * (seg.t[k] - seg.t[k - 1]) * kRad;
    const Eigen::Vector3d a = -h * (m * sum);
    const double t = a.squaredNorm();
    double c, sa, vb, dc, da, db;  // C, A, B and their derivatives in t
    if (t < 0.01) {
      c = 1 - t * (0.5 - t / 24);
      sa = 1 - t * (1.0 / 6 - t / 120);
      vb = 0.5 - t * (1.0 / 24 - t / 720);
      dc = -0.5 + t / 12;
      da = -1.0 / 6 + t / 60;
      db = -1.0 / 24 + t / 360;
    } else {
      const double th = std::sqrt(t), sn = std::sin(th), cs = std::cos(th);
      c = cs;
      sa = sn / th;
      vb = (1 - cs) / t;
      dc = -sn / (2 * th);
      da = (th * cs - sn) / (2 * t * th);
      db = (th * sn - 2 * (1 - cs)) / (2 * t * t);
    }
    const Eigen::Vector3d axg = a.cross(g);
    const double adg = a.dot(g);
    Eigen::Matrix3d rot = c * Eigen::Matrix3d::Identity() + vb * a * a.transpose();
    rot += sa * skew(a);
    Eigen::Matrix3d jac = 2 * (dc * g + da * axg + db * adg * a) * a.transpose();
    jac += -sa * skew(g) + vb * (adg * Eigen::Matrix3d::Identity() + a * g.transpose());
    // dg ← rot·dg + jac·∂a/∂p. ∂a/∂p is sparse — row r of ∂a/∂M is −h·sumᵀ in
    // columns 3r..3r+2 and zero elsewhere — so its product is three outer
    // products and one 3×3 block: half the work of the dense 3×12 product,
    // with the same sums.
    const Eigen::RowVector3d da_dm = -h * sum.transpose();
    const Eigen::Matrix3d da_db = 2 * h * m * inv_n.asDiagonal();
    Eigen::Matrix<double, 3, 12> next = rot * dg;
    for (int r = 0; r < 3; ++r) next.block<3, 3>(0, 3 * r).noalias() += jac.col(r) * da_dm;
    next.rightCols<3>().noalias() += jac * da_db;
    dg = next;
    g = c * g + sa * axg + vb * adg * a;
  }
  for (int i = 0; i < 3; ++i) residuals[i] = (g[i] - move_.to[i]) / kRad;
  if (jacobians[0]) {
    Eigen::Map<Eigen::Matrix<double, 3, 9, Eigen::RowMajor>> jm(jacobians[0]);
    jm = dg.leftCols<9>() / kRad;
  }
  if (jacobians[1]) {
    Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> jb(jacobians[1]);
    jb = dg.rightCols<3>() / kRad;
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
