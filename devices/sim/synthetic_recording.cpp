#include "devices/sim/synthetic_recording.hpp"

#include <fmt/format.h>

#include <Eigen/Geometry>
#include <cmath>
#include <numbers>
#include <random>

namespace calbench::devices::sim {
using calib::ReferenceKind;
using calib::SegmentUse;

namespace {

constexpr double kRad = std::numbers::pi / 180;

Eigen::Vector3d tilt_randomly(const Eigen::Vector3d& g, double sd_deg, std::mt19937_64& rng) {
  if (sd_deg <= 0) return g;
  std::normal_distribution<double> n(0.0, sd_deg * kRad);
  const Eigen::Vector3d perp = g.unitOrthogonal();
  const Eigen::Vector3d perp2 = g.cross(perp);
  // One draw at a time (see node_truth.cpp: the same seed, the same pose, with any compiler).
  const double second = n(rng), first = n(rng);
  return (Eigen::AngleAxisd(first, perp) * Eigen::AngleAxisd(second, perp2) * g).normalized();
}

// Rate profile of a rotation: ramp up, hold, ramp down, turning `angle` in all.
struct RateProfile {
  double peak, ramp, hold;
  double total() const { return 2 * ramp + hold; }
  double at(double t) const {
    if (t < ramp) return peak * t / ramp;
    if (t < ramp + hold) return peak;
    if (t < total()) return peak * (total() - t) / ramp;
    return 0;
  }
  // Integral of at() from 0 to t.
  double angle_at(double t) const {
    if (t <= ramp) return 0.5 * peak * t * t / ramp;
    if (t <= ramp + hold) return 0.5 * peak * ramp + peak * (t - ramp);
    const double left = std::max(0.0, total() - t);
    return peak * (ramp + hold) - 0.5 * peak * left * left / ramp;
  }
};

}  // namespace

SyntheticRecording synthesize(const NodeTruth& node, const std::vector<SegmentPlan>& plan,
                              const SynthesisOptions& opt) {
  std::mt19937_64 rng(opt.seed);
  SyntheticRecording out;
  out.recording.source = fmt::format("synthetic:{}", node.serial);
  out.recording.has_gyro = true;
  out.references.source = out.recording.source + ".refs";
  out.references.node = node.info();
  const double dt = 1.0 / opt.sample_rate_hz;
  double t = 0;
  std::size_t line = 2;
  for (const auto& seg : plan) out.recording.has_temp |= seg.temp_c.has_value();
  for (const auto& seg : plan) {
    calib::SegmentReference ref;
    ref.name = seg.name;
    ref.kind = seg.kind;
    ref.use = seg.use;
    ref.tilt_axis = seg.tilt_axis;
    ref.line = out.references.segments.size() + 1;
    const Eigen::Vector3d g = tilt_randomly(seg.gravity.normalized(), opt.placement_error_deg, rng);
    std::size_t samples = static_cast<std::size_t>(std::llround(seg.seconds * opt.sample_rate_hz));
    RateProfile prof{0, 0, 0};
    Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();
    if (seg.kind == ReferenceKind::static_known) ref.value = seg.gravity.normalized();
    if (seg.kind == ReferenceKind::rate) ref.value = seg.rate;
    if (seg.kind == ReferenceKind::rotation) {
      axis = seg.rate.normalized();
      const double peak = seg.rate.norm() * (seg.rotation_deg < 0 ? -1 : 1);
      const double ramp = opt.ramp_s;
      prof = RateProfile{peak, ramp, std::abs(seg.rotation_deg) / seg.rate.norm() - ramp};
      samples = static_cast<std::size_t>(std::ceil(prof.total() / dt)) + 1;
      ref.value = axis * seg.rotation_deg;
    }
    for (std::size_t k = 0; k < samples; ++k) {
      const double tk = static_cast<double>(k) * dt;
      Eigen::Vector3d w = Eigen::Vector3d::Zero();
      Eigen::Vector3d gk = g;
      if (seg.kind == ReferenceKind::rate) w = seg.rate;
      if (seg.kind == ReferenceKind::rotation) {
        w = axis * prof.at(tk);
        // Gravity, fixed in the world, turns by minus the angle so far in the
        // node's frame (nothing changes for a vertical axis).
        gk = Eigen::AngleAxisd(-prof.angle_at(tk) * kRad, axis) * g;
      }
      calib::RecordingRow row;
      row.t = t + tk;
      const double temp = seg.temp_c.value_or(node.accel.thermal.reference_c);
      row.acc = node.accel.sample(gk, rng, temp, seg.hysteresis_state);
      row.gyr = node.gyro.sample(w, rng, temp, seg.hysteresis_state);
      row.temp_c = temp;
      row.line = static_cast<std::uint32_t>(line++);
      out.recording.add_row(row, seg.name);
    }
    t += static_cast<double>(samples) * dt + 1.0;  // a second between segments to move the node
    out.references.segments.push_back(ref);
  }
  return out;
}

std::vector<SegmentPlan> at_temperatures(const std::vector<SegmentPlan>& plan, const std::vector<double>& temps_c) {
  std::vector<SegmentPlan> out;
  for (const double temp : temps_c)
    for (auto seg : plan) {
      seg.name = fmt::format("{}@{:g}", seg.name, temp);
      seg.temp_c = temp;
      out.push_back(std::move(seg));
    }
  return out;
}

namespace {

SegmentPlan still(std::string name, Eigen::Vector3d g, double s, SegmentUse use = SegmentUse::fit) {
  SegmentPlan p;
  p.name = std::move(name);
  p.gravity = g;
  p.seconds = s;
  p.use = use;
  return p;
}

Eigen::Vector3d axis_vec(int a, double sign = 1) {
  return sign * Eigen::Vector3d::Unit(a);
}

}  // namespace

std::vector<SegmentPlan> six_faces(double s) {
  std::vector<SegmentPlan> p;
  for (int a = 0; a < 3; ++a) {
    p.push_back(still(fmt::format("{}_up", "xyz"[a]), axis_vec(a), s));
    p.push_back(still(fmt::format("{}_down", "xyz"[a]), axis_vec(a, -1), s));
  }
  return p;
}

std::vector<SegmentPlan> paper_protocol(double s) {
  auto p = six_faces(s);
  // Tilt series: axis a at θ from up, turned toward the next axis.
  for (int a = 0; a < 3; ++a)
    for (int deg : {30, 45, 60, 120, 135, 150}) {
      const double th = deg * kRad;
      const Eigen::Vector3d g = std::cos(th) * axis_vec(a) + std::sin(th) * axis_vec((a + 2) % 3);
      p.push_back(still(fmt::format("tilt_{}_{:03}", "xyz"[a], deg), g, s));
    }
  // Six free orientations: directions unknown to the fit (newton's case).
  const Eigen::Vector3d free_dirs[6] = {{1, 1, 1}, {-1, 1, -1}, {1, -1, -1}, {-1, -1, 1}, {2, -1, 0.5}, {-0.5, 2, -1}};
  for (int k = 0; k < 6; ++k) {
    auto f = still(fmt::format("free_{}", k + 1), free_dirs[k].normalized(), s);
    f.kind = ReferenceKind::static_unknown;
    p.push_back(f);
  }
  // Verification: the x axis swept from up (0°) to down (180°) in 10° steps.
  for (int deg = 0; deg <= 180; deg += 10) {
    const double th = deg * kRad;
    p.push_back(
        still(fmt::format("verify_{:03}", deg), Eigen::Vector3d(std::cos(th), 0, std::sin(th)), s, SegmentUse::verify));
  }
  // Gyroscope: spins with the axis vertical (gravity along it).
  auto spin = [&](int a, double rate, SegmentUse use) {
    SegmentPlan sp;
    sp.name = fmt::format("spin_{}_{}{:03}", "xyz"[a], rate < 0 ? "m" : "p", static_cast<int>(std::abs(rate)));
    sp.kind = ReferenceKind::rate;
    sp.gravity = axis_vec(a);
    sp.rate = axis_vec(a, rate);
    sp.seconds = s;
    sp.use = use;
    return sp;
  };
  for (int a = 0; a < 3; ++a) {
    for (double r : {200.0, -200.0, 270.0, -270.0}) p.push_back(spin(a, r, SegmentUse::fit));
    for (double r : {100.0, -150.0, 300.0}) p.push_back(spin(a, r, SegmentUse::verify));
  }
  for (int a = 0; a < 3; ++a) {
    SegmentPlan r;
    r.name = fmt::format("rot_{}", "xyz"[a]);
    r.kind = ReferenceKind::rotation;
    r.gravity = axis_vec(a);
    r.rate = axis_vec(a, 200);
    r.rotation_deg = 360;
    p.push_back(r);
  }
  return p;
}

}  // namespace calbench::devices::sim
