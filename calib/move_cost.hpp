#pragma once
// The cost of a move between two rests, the gyroscope calibration of imu_tk
// (and of `--detect-static`): gravity measured before the move, turned by the
// calibrated rate sample by sample, must arrive at gravity measured after it.
// Also the closed-form scale a move-based fit starts from.
#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <Eigen/Core>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "calib/observations.hpp"
#include "calib/sensor_model.hpp"

namespace calbench::calib::detail {

// Turns p by the rotation vector aa (radians). Rodrigues' formula
//   p' = cos θ·p + (sin θ/θ)·(aa × p) + ((1 − cos θ)/θ²)·(aa·p)·aa,   θ = |aa|
// with its three coefficients as series in θ² when the angle is small, as it
// is for every step of a sampled move (0.05 rad at 300 °/s and 100 Hz): that
// spares a Jet's square root, sine, cosine and division, and the series'
// error (below θ⁶/720 ≤ 1.4e-9 for θ² < 0.01) is far below the data's.
template <typename T>
void rotate(const T* aa, const T* p, T* out) {
  const T t2 = aa[0] * aa[0] + aa[1] * aa[1] + aa[2] * aa[2];
  if (!(t2 < T(0.01))) {
    ceres::AngleAxisRotatePoint(aa, p, out);
    return;
  }
  const T cos_t = T(1) - t2 * (T(0.5) - t2 * T(1.0 / 24));
  const T sinc = T(1) - t2 * (T(1.0 / 6) - t2 * T(1.0 / 120));
  const T versine = T(0.5) - t2 * (T(1.0 / 24) - t2 * T(1.0 / 720));
  const T cross[3] = {aa[1] * p[2] - aa[2] * p[1], aa[2] * p[0] - aa[0] * p[2], aa[0] * p[1] - aa[1] * p[0]};
  const T dot = versine * (aa[0] * p[0] + aa[1] * p[1] + aa[2] * p[2]);
  for (int i = 0; i < 3; ++i) out[i] = cos_t * p[i] + sinc * cross[i] + dot * aa[i];
}

// A move between two rests (imu_tk's gyroscope calibration): starting from the
// gravity direction measured before the move, turn it by the calibrated rate
// sample by sample; it must arrive at the direction measured after. A vector
// fixed in the world turns by -ω·dt in the sensor frame. Residual in degrees.
// q and c may be null (the linear model).
struct TransitionCost {
  const SegmentObservation* seg;
  Eigen::Vector3d from, to, norm;
  template <typename T>
  bool operator()(const T* m, const T* b, const T* q, const T* c, T* r) const {
    constexpr double kRad = 3.14159265358979323846 / 180;
    T g[3] = {T(from[0]), T(from[1]), T(from[2])}, prev[3], cur[3], next[3];
    apply_matrix_model<T>(m, b, q, c, norm.data(), seg->gyr[0].data(), prev);
    for (std::size_t k = 1; k < seg->gyr.size(); ++k) {
      apply_matrix_model<T>(m, b, q, c, norm.data(), seg->gyr[k].data(), cur);
      const double dt = seg->t[k] - seg->t[k - 1];
      T aa[3];
      for (int i = 0; i < 3; ++i) {
        aa[i] = T(-0.5 * dt * kRad) * (prev[i] + cur[i]);
        prev[i] = cur[i];
      }
      rotate(aa, g, next);
      for (int i = 0; i < 3; ++i) g[i] = next[i];
    }
    for (int i = 0; i < 3; ++i) r[i] = (g[i] - T(to[i])) / T(kRad);
    return true;
  }
};

// The same under the linear model, on the matrix and bias alone, with its
// Jacobian carried forward in closed form rather than by Jets (this cost is
// most of a move-based fit's time). Step k turns gravity g by
//   g' = R(a)·g,  a = −h·M·(u_{k−1} + u_k),  h = dt/2 · π/180,  u = (V − b)/n
// so with G = ∂g/∂(M, b) (3×12, zero at the start, gravity being measured):
//   G' = R(a)·G + J(a, g)·∂a/∂(M, b)
//   ∂a_r/∂M_rc = −h·(u_{k−1} + u_k)_c,    ∂a_r/∂b_c = 2h·M_rc / n_c
// where R = C·I + A·[a]× + B·a·aᵀ and J = ∂(R·g)/∂a is, with t = |a|²,
//   J = 2·(C'·g + A'·(a × g) + B'·(a·g)·a)·aᵀ − A·[g]× + B·((a·g)·I + a·gᵀ)
// C = cos θ, A = sin θ/θ, B = (1 − cos θ)/θ² and C', A', B' their derivatives
// in t, as series when θ is small (as rotate() does). A test checks this
// Jacobian against automatic differentiation of TransitionCost.
class LinearTransitionCost final : public ceres::SizedCostFunction<3, 9, 3> {
 public:
  explicit LinearTransitionCost(const TransitionCost& move) : move_(move) {}

  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;

 private:
  TransitionCost move_;
};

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
                                 const std::map<std::string, Eigen::Vector3d>& gravity, const Eigen::Vector3d& bias);

}  // namespace calbench::calib::detail
