#include "calib/observations.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <set>

namespace calbench::calib {

Eigen::Vector3d SegmentObservation::mean_rate() const {
  switch (ref.kind) {
    case ReferenceKind::rate:
      return ref.value;
    case ReferenceKind::rotation:
      return duration > 0 ? Eigen::Vector3d(ref.value / duration) : Eigen::Vector3d::Zero();
    default:
      return Eigen::Vector3d::Zero();
  }
}

Eigen::Vector3d SegmentObservation::gyr_time_mean() const {
  return duration > 0 ? Eigen::Vector3d(gyr_integral / duration) : gyr_mean;
}

std::string SegmentObservation::where() const {
  return fmt::format("segment '{}' (lines {}-{})", ref.name, first_line, last_line);
}

namespace {

constexpr const char* kAxis[3] = {"x", "y", "z"};

// A channel whose samples pile up on one extreme value (>= 80 % of them) while
// the sibling axes of the same sensor show noise has almost certainly hit the
// ADC rail.
std::optional<std::string> clipped(const std::vector<Eigen::Vector3d>& v, const Eigen::Vector3d& std_dev,
                                   const char* sensor, const SegmentObservation& seg) {
  if (v.size() < 50) return std::nullopt;
  for (int a = 0; a < 3; ++a) {
    double hi = -INFINITY, lo = INFINITY;
    for (const auto& s : v) {
      hi = std::max(hi, s[a]);
      lo = std::min(lo, s[a]);
    }
    std::size_t at_hi = 0, at_lo = 0;
    for (const auto& s : v) {
      at_hi += s[a] == hi;
      at_lo += s[a] == lo;
    }
    const double sibling_noise = std::max(std_dev[(a + 1) % 3], std_dev[(a + 2) % 3]);
    const std::size_t pile = std::max(at_hi, at_lo);
    // Unclipped noise of even half a count never puts 80 % of samples on its extreme value.
    if (sibling_noise >= 1.0 && 5 * pile >= 4 * v.size())
      return fmt::format(
          "{}: {} {} looks saturated ({} of {} samples sit at {} counts while the other axes "
          "vary); calibrate within the sensor's range, or give node.adc to check exactly",
          seg.where(), sensor, kAxis[a], pile, v.size(), at_hi >= at_lo ? hi : lo);
  }
  return std::nullopt;
}

std::optional<std::string> on_rail(const std::vector<Eigen::Vector3d>& v, const AdcRange& adc, const char* sensor,
                                   const SegmentObservation& seg, const std::string& recording,
                                   const std::string& references) {
  for (int a = 0; a < 3; ++a) {
    std::size_t at_rail = 0, beyond = 0;
    double worst = 0;
    for (const auto& s : v) {
      if (s[a] < adc.min || s[a] > adc.max) {
        if (!beyond || std::abs(s[a]) > std::abs(worst)) worst = s[a];
        ++beyond;
      } else if (s[a] == adc.min || s[a] == adc.max) {
        if (!beyond) worst = s[a];
        ++at_rail;
      }
    }
    // Counts the ADC cannot produce: the recording does not match its node.adc.
    if (beyond)
      return fmt::format(
          "{}: {}: {} {} has {} of {} samples outside the ADC's range {} to {} counts ({}: node.adc), "
          "e.g. {} counts; the recording is not from this node, or node.adc is wrong",
          recording, seg.where(), sensor, kAxis[a], beyond, v.size(), adc.min, adc.max, references, worst);
    if (at_rail)
      return fmt::format(
          "{}: {}: {} {} is saturated ({} of {} samples at {} counts, the ADC's {} in {}: node.adc); "
          "calibrate within the sensor's range",
          recording, seg.where(), sensor, kAxis[a], at_rail, v.size(), worst, worst <= adc.min ? "minimum" : "maximum",
          references);
  }
  return std::nullopt;
}

// Reference rates no gyroscope measures, or that the node's own gyroscope
// (read with its datasheet, when there is one) contradicts by more than 2×.
std::optional<std::string> implausible_rate(const SegmentObservation& seg, const References& refs) {
  const auto& ref = seg.ref;
  const std::string at = fmt::format("{}:{}: segment '{}'", refs.source, ref.line, ref.name);
  Eigen::Vector3d rate = Eigen::Vector3d::Zero();
  if (ref.kind == ReferenceKind::rate)
    rate = ref.value;
  else if (ref.kind == ReferenceKind::rotation && seg.duration > 0)
    rate = ref.value / seg.duration;
  else
    return std::nullopt;
  const double full_scale = [&] {
    if (!refs.node.adc || !refs.node.gyro_datasheet) return kMaxPlausibleRateDps;
    const auto& d = *refs.node.gyro_datasheet;
    double fs = kMaxPlausibleRateDps;
    for (int a = 0; a < 3; ++a)
      fs = std::min(fs,
                    std::max(std::abs(refs.node.adc->max - d.offset[a]), std::abs(refs.node.adc->min - d.offset[a])) /
                        std::abs(d.sensitivity[a]));
    return fs;
  }();
  const char* what = ref.kind == ReferenceKind::rate ? "rate_dps" : "rotation_deg";
  if (rate.norm() > full_scale)
    return ref.kind == ReferenceKind::rate
               ? fmt::format("{}: rate_dps of {:.6g} °/s is beyond {} (±{:.6g} °/s); the references are wrong", at,
                             rate.norm(),
                             full_scale < kMaxPlausibleRateDps ? "the gyroscope's full scale (node.adc, datasheet)"
                                                               : "any gyroscope",
                             full_scale)
               : fmt::format(
                     "{}: rotation_deg of {:.6g}° in {:.6g} s is {:.6g} °/s, beyond {} (±{:.6g} °/s); the "
                     "references are wrong",
                     at, ref.value.norm(), seg.duration, rate.norm(),
                     full_scale < kMaxPlausibleRateDps ? "the gyroscope's full scale (node.adc, datasheet)"
                                                       : "any gyroscope",
                     full_scale);
  if (ref.kind == ReferenceKind::rotation && refs.node.gyro_datasheet && seg.duration > 0) {
    const auto& d = *refs.node.gyro_datasheet;
    const Eigen::Vector3d turned =
        ((seg.gyr_integral - d.offset * seg.duration).array() / d.sensitivity.array()).matrix();
    const double said = ref.value.norm(), seen = turned.norm();
    if (said > 30 && (seen > 2 * said || seen < said / 2))
      return fmt::format(
          "{}: {} says the node turned {:.6g}°, but its gyroscope (read with the datasheet) turned {:.6g}° "
          "in {:.6g} s; the references do not match the recording",
          at, what, said, seen, seg.duration);
  }
  return std::nullopt;
}

void stats(const std::vector<Eigen::Vector3d>& v, Eigen::Vector3d& mean, Eigen::Vector3d& sd) {
  mean.setZero();
  for (const auto& s : v) mean += s;
  mean /= static_cast<double>(v.size());
  sd.setZero();
  for (const auto& s : v) sd += (s - mean).cwiseAbs2();
  sd = (sd / static_cast<double>(std::max<std::size_t>(v.size() - 1, 1))).cwiseSqrt();
}

}  // namespace

void SegmentObservation::summarise() {
  stats(acc, acc_mean, acc_std);
  duration = t.back() - t.front();
  gyr_integral.setZero();
  if (!gyr.empty()) {
    stats(gyr, gyr_mean, gyr_std);
    if (contiguous)
      for (std::size_t k = 1; k < t.size(); ++k) gyr_integral += 0.5 * (gyr[k - 1] + gyr[k]) * (t[k] - t[k - 1]);
    else
      gyr_integral = gyr_mean * duration;
  }
  temp_mean.reset();
  if (!temp.empty()) {
    double sum = 0;
    for (const double v : temp) sum += v;
    temp_mean = sum / static_cast<double>(temp.size());
  }
}

Expected<Observations> observe(const Recording& rec, const References& refs) {
  Observations obs;
  obs.recording_source = rec.source;
  obs.references_source = refs.source;
  obs.has_gyro = rec.has_gyro;
  obs.has_temp = rec.has_temp;

  // Group row indices by segment, remembering whether each segment is one stretch.
  std::vector<std::vector<std::size_t>> by_id;
  for (std::size_t i = 0; i < rec.rows.size(); ++i) {
    const auto id = rec.rows[i].segment;
    if (id == 0) continue;
    if (by_id.size() <= id) by_id.resize(id + 1);
    by_id[id].push_back(i);
  }
  std::map<std::string, std::vector<std::size_t>> rows;
  for (std::size_t id = 1; id < by_id.size(); ++id)
    if (!by_id[id].empty()) rows.emplace(rec.segment_name(static_cast<std::uint32_t>(id)), std::move(by_id[id]));

  std::set<std::string> unreferenced;
  for (const auto& [name, idx] : rows)
    if (!refs.find(name)) unreferenced.insert(name);
  if (!unreferenced.empty())
    obs.notes.push_back(fmt::format("segments in {} without a reference in {} are ignored: {}", rec.source, refs.source,
                                    fmt::join(unreferenced, ", ")));

  for (const auto& ref : refs.segments) {
    auto it = rows.find(ref.name);
    if (it == rows.end())
      return fail(ErrorKind::insufficient,
                  fmt::format("{}:{}: segment '{}' has no samples in {}", refs.source, ref.line, ref.name, rec.source));
    const auto& idx = it->second;
    SegmentObservation seg;
    seg.ref = ref;
    seg.first_line = rec.rows[idx.front()].line;
    seg.last_line = rec.rows[idx.back()].line;
    if (idx.size() < 2)
      return fail(ErrorKind::insufficient,
                  fmt::format("{}: has {} sample; a segment needs at least 2", seg.where(), idx.size()));
    const bool contiguous = idx.back() - idx.front() + 1 == idx.size();
    const bool integrated = ref.kind == ReferenceKind::rotation || ref.kind == ReferenceKind::transition;
    if (integrated && !contiguous)
      return fail(ErrorKind::invalid_input,
                  fmt::format("{}: the {} is split by other segments; it must be one unbroken stretch of samples "
                              "to be integrated",
                              seg.where(), to_string(ref.kind)));
    if ((ref.kind == ReferenceKind::rate || integrated) && !rec.has_gyro)
      return fail(ErrorKind::insufficient,
                  fmt::format("{}:{}: segment '{}' is a gyroscope reference but {} has no gyroscope columns",
                              refs.source, ref.line, ref.name, rec.source));
    seg.t.reserve(idx.size());
    seg.acc.reserve(idx.size());
    if (rec.has_gyro) seg.gyr.reserve(idx.size());
    if (rec.has_temp) seg.temp.reserve(idx.size());
    for (std::size_t i : idx) {
      seg.t.push_back(rec.rows[i].t);
      seg.acc.push_back(rec.rows[i].acc);
      if (rec.has_gyro) seg.gyr.push_back(rec.rows[i].gyr);
      if (rec.has_temp) seg.temp.push_back(rec.rows[i].temp_c);
    }
    seg.contiguous = contiguous;
    seg.summarise();
    // A sample stamped far from its neighbours (a clock glitch, a row pasted in)
    // would stretch the segment's duration and every rate taken from it.
    if (seg.t.size() >= 3) {
      std::vector<double> dt;
      dt.reserve(seg.t.size() - 1);
      for (std::size_t k = 1; k < seg.t.size(); ++k) dt.push_back(seg.t[k] - seg.t[k - 1]);
      std::vector<double> sorted = dt;
      std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2), sorted.end());
      const double median = sorted[sorted.size() / 2];
      const double allowed = std::max(1.0, 50 * median);
      for (std::size_t k = 0; k < dt.size(); ++k) {
        if (!(dt[k] > allowed) || !contiguous) continue;
        const std::string what =
            fmt::format("{}: time jumps by {:.6g} s between lines {} and {} (samples are {:.6g} s apart)", seg.where(),
                        dt[k], rec.rows[idx[k]].line, rec.rows[idx[k + 1]].line, median);
        if (integrated) return fail(ErrorKind::invalid_input, what + "; a rotation cannot be integrated across it");
        obs.notes.push_back("warning: " + what + "; its duration is not trusted");
        break;
      }
    }
    if (integrated && !(seg.duration > 0))
      return fail(ErrorKind::invalid_input, fmt::format("{}: time does not advance, so the {} cannot be integrated",
                                                        seg.where(), to_string(ref.kind)));
    if (auto e = implausible_rate(seg, refs)) return fail(ErrorKind::invalid_input, *e);
    if (refs.node.adc) {
      if (auto e = on_rail(seg.acc, *refs.node.adc, "accelerometer", seg, rec.source, refs.source))
        return fail(ErrorKind::invalid_input, *e);
      if (rec.has_gyro)
        if (auto e = on_rail(seg.gyr, *refs.node.adc, "gyroscope", seg, rec.source, refs.source))
          return fail(ErrorKind::invalid_input, *e);
    }
    if (ref.is_static())
      if (auto e = clipped(seg.acc, seg.acc_std, "accelerometer", seg)) return fail(ErrorKind::invalid_input, *e);
    if (rec.has_gyro && ref.is_static())
      if (auto e = clipped(seg.gyr, seg.gyr_std, "gyroscope", seg)) return fail(ErrorKind::invalid_input, *e);
    obs.segments.push_back(std::move(seg));
  }
  return obs;
}

}  // namespace calbench::calib
