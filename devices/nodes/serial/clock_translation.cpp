#include "devices/nodes/serial/clock_translation.hpp"

#include <algorithm>
#include <cmath>

#include "core/median.hpp"

namespace calbench::devices::nodes::serial {

namespace {
// > 0 when o → a → b turns left (counter-clockwise).
double cross(double od, double oy, double ad, double ay, double bd, double by) {
  return (ad - od) * (by - oy) - (ay - oy) * (bd - od);
}

}  // namespace

void OneWayClockTranslation::add(double device_s, double receive_s) {
  if (!points_.empty() && device_s <= points_.back().d) {  // the device's clock went back: it restarted
    hull_.clear();
    points_.clear();
    sum_d_ = 0;
  }
  const Point p{device_s, receive_s - device_s};
  points_.push_back(p);
  sum_d_ += device_s;
  // Andrew's monotone chain, lower half: drop the last point while it is not below the new edge.
  while (hull_.size() >= 2 &&
         cross(hull_[hull_.size() - 2].d, hull_[hull_.size() - 2].y, hull_.back().d, hull_.back().y, p.d, p.y) <= 0)
    hull_.pop_back();
  hull_.push_back(p);
}

std::optional<ClockLine> OneWayClockTranslation::line() const {
  if (hull_.size() < 2) return std::nullopt;
  const double mean_d = sum_d_ / static_cast<double>(points_.size());
  // The hull's edge over the mean device time.
  std::size_t k = 1;
  while (k + 1 < hull_.size() && hull_[k].d < mean_d) ++k;
  const auto& a = hull_[k - 1];
  const auto& b = hull_[k];
  ClockLine l;
  l.drift = (b.y - a.y) / (b.d - a.d);
  l.offset_s = a.y - l.drift * a.d;
  return l;
}

ClockTranslationStats OneWayClockTranslation::stats() const {
  ClockTranslationStats s;
  s.points = points_.size();
  const auto l = line();
  if (!l) return s;
  std::vector<double> delays;
  delays.reserve(points_.size());
  for (const auto& p : points_) delays.push_back(p.y - (l->offset_s + l->drift * p.d));
  s.delay_s = core::median(delays);
  {
    std::vector<double> sorted = delays;
    const auto k = static_cast<std::ptrdiff_t>(0.05 * static_cast<double>(sorted.size() - 1));
    std::nth_element(sorted.begin(), sorted.begin() + k, sorted.end());
    s.floor_s = sorted[static_cast<std::size_t>(k)];
  }
  std::vector<double> dev;
  dev.reserve(delays.size());
  for (const double d : delays) dev.push_back(std::abs(d - s.delay_s));
  s.jitter_s = 1.4826 * core::median(dev);
  return s;
}

}  // namespace calbench::devices::nodes::serial
